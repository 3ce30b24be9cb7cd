#!/usr/bin/env bash
# Builds the decoder fuzz targets with clang (libFuzzer + ASan + UBSan) in build-fuzz/, replays
# each seed corpus, then fuzzes each target for FUZZ_SECONDS (default 60). Fails on any crash.
# New inputs go to build-fuzz/work/<target>, crashes to build-fuzz/artifacts/ (never the repo).
# FUZZ_TARGETS="dbc nmea" limits the targets; FUZZ_JOBS is not used (one core per target).
set -euo pipefail
cd "$(dirname "$0")/../.."
secs=${FUZZ_SECONDS:-60}
targets=${FUZZ_TARGETS:-"dbc frame isotp nmea candump"}
out=${FUZZ_BUILD_DIR:-build-fuzz}
cc=${FUZZ_CC:-clang}
mkdir -p "$out/artifacts"
flags=(-std=c17 -D_POSIX_C_SOURCE=200809L -O1 -g -fno-omit-frame-pointer
       -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
       -Wall -Wextra -Idecoders -Itests/fuzz)
srcs=(decoders/dbc.c decoders/candump.c decoders/nmea.c decoders/isotp.c decoders/obd.c
      decoders/sigmap.c decoders/decoders.c)
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
status=0
summary=""
for t in $targets; do
  echo "== fuzz_$t: build"
  "$cc" "${flags[@]}" "${srcs[@]}" "tests/fuzz/fuzz_$t.c" -o "$out/fuzz_$t" -lm
  mkdir -p "$out/work/$t"
  echo "== fuzz_$t: replay corpus"
  "$out/fuzz_$t" -runs=0 "tests/fuzz/corpus/$t" > "$out/replay_$t.log" 2>&1 ||
    { tail -30 "$out/replay_$t.log"; echo "fuzz_$t: corpus replay FAILED"; status=1; continue; }
  echo "== fuzz_$t: fuzzing ${secs}s"
  if "$out/fuzz_$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=4096 \
       -artifact_prefix="$out/artifacts/$t-" -print_final_stats=1 \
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
