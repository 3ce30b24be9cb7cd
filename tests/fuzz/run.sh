#!/usr/bin/env bash
# Builds the fuzz targets with clang (libFuzzer + ASan + UBSan) in build-fuzz/, replays each
# seed corpus, then fuzzes each target for its time budget. Fails on any crash.
# New inputs go to build-fuzz/work/<target>, crashes to build-fuzz/artifacts/ (never the repo).
#   FUZZ_TARGETS="dbc nmea"   limits the targets (default: all, decoders then daemon parsers)
#   FUZZ_SECONDS=N            seconds per target for every target
#   FUZZ_SECONDS_<target>=N   seconds for one target (wins over FUZZ_SECONDS)
# Without either, decoder targets get 60 s and the daemon parsers (ini route profile obdpoll
# jsonscan) 30 s.
# tests/fuzz/<target>.dict, when present, is passed as the libFuzzer dictionary.
# FUZZ_JOBS is not used (one core per target).
set -euo pipefail
cd "$(dirname "$0")/../.."
targets=${FUZZ_TARGETS:-"dbc frame isotp nmea candump frameblock ini route profile obdpoll jsonscan"}
out=${FUZZ_BUILD_DIR:-build-fuzz}
cc=${FUZZ_CC:-clang}
mkdir -p "$out/artifacts"
flags=(-std=c17 -D_POSIX_C_SOURCE=200809L -O1 -g -fno-omit-frame-pointer
       -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
       -Wall -Wextra -Idecoders -Itests/fuzz)
dec_srcs=(decoders/dbc.c decoders/candump.c decoders/nmea.c decoders/isotp.c decoders/obd.c
          decoders/sigmap.c decoders/decoders.c decoders/frameblock.c)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

# The daemon parsers need the embedded preset tables that formats/CMakeLists.txt generates:
# the same cmake/embed_run.cmake script, run by hand into $out/gen.
gen="$out/gen"
embedded=0
embed_all() {
  local prefix dir ext files
  command -v "${CMAKE:-cmake}" > /dev/null || { echo "run.sh: cmake is needed to embed data/" >&2; exit 1; }
  mkdir -p "$gen"
  gen=$(cd "$gen" && pwd)
  specs=(vehicles:data/vehicles:ini motors:data/motors:ini packs:data/packs:ini
         cycles:data/cycles:csv)
  embeds=()
  for spec in "${specs[@]}"; do
    IFS=: read -r prefix dir ext <<< "$spec"
    files=$(printf '%s;' "$PWD/$dir"/*."$ext")
    "${CMAKE:-cmake}" -DOUT="$gen/embed_$prefix.c" -DPREFIX="$prefix" "-DFILES=${files%;}" \
      -P cmake/embed_run.cmake
    embeds+=("$gen/embed_$prefix.c")
  done
  embedded=1
}
if pkg-config --exists gsl 2> /dev/null; then
  read -r -a gsl_libs <<< "$(pkg-config --libs gsl)"
  read -r -a gsl_cflags <<< "$(pkg-config --cflags gsl)"
else
  gsl_libs=(-lgsl -lgslcblas -lm)
  gsl_cflags=()
fi

# srcs_for TARGET: sets srcs, libs and extra (flags) for the code under test besides
# tests/fuzz/fuzz_TARGET.c.
srcs_for() {
  case "$1" in
    ini)
      srcs=(formats/ini.c); libs=(-lm); extra=(-Iformats) ;;
    jsonscan) # the collector's payload check: network input from any client of the central broker
      srcs=(fleet/jsonscan.c); libs=(-lm); extra=(-Ifleet) ;;
    route | profile)
      [ "$embedded" = 1 ] || embed_all
      srcs=(formats/fileio.c formats/ini.c formats/presets.c formats/profile.c formats/route.c model/*.c
            "${embeds[@]}")
      # (fileio.c reads zstd-compressed files too: libzstd)
      libs=("${gsl_libs[@]}" -lzstd -lm); extra=(-Iformats -Imodel "${gsl_cflags[@]}") ;;
    obdpoll)
      srcs=("${dec_srcs[@]}" pipeline/obdpoll.c); libs=(-lm); extra=(-Ipipeline -Iformats -Imodel) ;;
    *)
      srcs=("${dec_srcs[@]}"); libs=(-lm); extra=() ;;
  esac
}

secs_for() {
  local var="FUZZ_SECONDS_$1" def=60
  case "$1" in ini | route | profile | obdpoll | jsonscan) def=30 ;; esac
  echo "${!var:-${FUZZ_SECONDS:-$def}}"
}

status=0
summary=""
for t in $targets; do
  secs=$(secs_for "$t")
  echo "== fuzz_$t: build"
  srcs_for "$t"
  "$cc" "${flags[@]}" "${extra[@]}" "${srcs[@]}" "tests/fuzz/fuzz_$t.c" -o "$out/fuzz_$t" "${libs[@]}"
  mkdir -p "$out/work/$t"
  dict=()
  [ -f "tests/fuzz/$t.dict" ] && dict=(-dict="tests/fuzz/$t.dict")
  echo "== fuzz_$t: replay corpus"
  "$out/fuzz_$t" -runs=0 -artifact_prefix="$out/artifacts/$t-replay-" "tests/fuzz/corpus/$t" \
    > "$out/replay_$t.log" 2>&1 ||
    { tail -30 "$out/replay_$t.log"; echo "fuzz_$t: corpus replay FAILED"; status=1; continue; }
  echo "== fuzz_$t: fuzzing ${secs}s"
  if "$out/fuzz_$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
       "${dict[@]}" -artifact_prefix="$out/artifacts/$t-" -print_final_stats=1 \
       "$out/work/$t" "tests/fuzz/corpus/$t" > "$out/fuzz_$t.log" 2>&1; then
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$out/fuzz_$t.log" | grep -o '[0-9]*$' || echo "?")
    cov=$(grep -o 'cov: [0-9]*' "$out/fuzz_$t.log" | tail -1 || true)
    summary+="fuzz_$t: ${secs}s, ${runs} executions, ${cov}, no crash"$'\n'
  else
    tail -40 "$out/fuzz_$t.log"
    summary+="fuzz_$t: CRASH (see $out/artifacts/)"$'\n'
    status=1
  fi
done
echo "== fuzz summary"
printf '%s' "$summary"
exit $status
