#!/usr/bin/env bash
# Mutation harness (outside CI): applies each one-line mutant of tests/mutation/mutants.txt to a
# scratch copy of the tree, builds it, runs the fast tests, and reports per mutant whether a
# test caught it (failed) or it survived, and the score caught / (caught + survived).
#
#   tests/mutation/run.sh [-n] [-k REGEX] [-o FILE] [-l LIST]
#     -n        only check that every fragment is found once (no build, a second)
#     -k REGEX  only the mutants whose id or description matches (grep -E)
#     -o FILE   also write the report there (default: the scratch folder's report.txt)
#     -l LIST   the mutant list (default: tests/mutation/mutants.txt)
#   MUT_TESTS_EXCLUDE  ctest -E of what is never run (default: UML, the broker outage, the
#                      daemon's host tests, the 50 cars, the slow dashboard, packaging, layout)
#   MUT_KEEP=1         keep the scratch folder
#
# The list: one mutant per line, four fields separated by " | ": the file, an exact fragment of
# one line that occurs exactly once in the file, its replacement, and what the mistake is:
#   model/sim.c | s->stopped_s + in->dt_s : 0.0 | s->stopped_s + in->dt_s : s->stopped_s | idle timer never reset
# Inside a field "\|" stands for "|". "#" starts a comment line. A mutant whose fragment is no longer found (or found twice) is
# skipped and reported as such, so that the list survives later changes: fix its fragment.
# A mutant that does not compile is reported and left out of the score.
# Ids count the mutants from M01 in the order of the list; a line "#@ M200" makes the next one
# M200 (and the ones after it count on from there), so that a block keeps its ids when others
# add mutants above it. An id that would go back (a block grown into the next) is a BADLINE.
#
# One scratch copy and one build folder serve every mutant (only the mutated file and what
# links it are rebuilt); everything runs under nice. The tests run in three stages, cheap ones
# first, each stopping at the first failure: the unit and shell tests, then the long shell
# tests, then the ones with real servers (PostgreSQL and mosquitto for the fleet, Chromium for
# the reports and the demo's page). About 30 s per caught mutant, 4 min per survivor.
set -uo pipefail
# bash reads a script as it runs: run a copy, so that editing this file meanwhile is safe
if [ -z "${MUT_RUNNING_COPY:-}" ]; then
  copy=$(mktemp "${TMPDIR:-/tmp}/evtelem-mutation-run.XXXXXX")
  cp "$0" "$copy"
  MUT_RUNNING_COPY=$copy MUT_SRC=$(cd "$(dirname "$0")/../.." && pwd) exec bash "$copy" "$@"
fi
src=$MUT_SRC
list=$src/tests/mutation/mutants.txt
filter=""
report=""
check_only=0
while getopts "nk:o:l:" opt; do
  case $opt in
    n) check_only=1 ;;
    k) filter=$OPTARG ;;
    o) report=$OPTARG ;;
    l) list=$OPTARG ;;
    *) sed -n '2,13p' "$0" >&2; exit 2 ;;
  esac
done
[ -f "$list" ] || { echo "run.sh: no mutant list $list" >&2; exit 2; }
command -v python3 > /dev/null || { echo "run.sh: python3 is needed to apply mutants" >&2; exit 2; }

exclude=${MUT_TESTS_EXCLUDE:-'_uml|mqtt|daemon_host|daemon_faults|package|layout|man_pages|systemd_verify|fleet_50_cars|browser_dashboard'}
slow='^(cli|test_store|test_residual)$' # the second stage
servers='^(fleet_collect|fleet_tls|browser_report|browser_demo)$' # the third
scratch=$(mktemp -d "${TMPDIR:-/tmp}/evtelem-mutation.XXXXXX")
# (mktemp's 0700 would keep mosquitto, which drops to its own user, from the tree's shipped
# ACL files: the fleet's tests failed in the scratch copy alone)
chmod 755 "$scratch"
if [ "${MUT_KEEP:-0}" = 1 ]; then
  trap 'rm -f "$MUT_RUNNING_COPY"' EXIT
else
  trap 'rm -rf "$scratch"; rm -f "$MUT_RUNNING_COPY"' EXIT
fi
tree=$scratch/tree
build=$scratch/build
# the list as it is now, for the same reason as the script (a run takes hours)
cp "$list" "$scratch/mutants.txt"
list=$scratch/mutants.txt
report=${report:-$scratch/report.txt}
log=$scratch/build.log

# Runs the three stages (for a mutant in the fleet's files, whose tests are the servers', the
# third first); prints the first failing test's name, or nothing if all passed.
run_tests() {
  local out stage order="1 2 3"
  case "${1:-}" in fleet/*) order="3 1 2" ;; esac
  for stage in $order; do
    if [ $stage = 1 ]; then
      out=$(cd "$build" && nice -n 15 ctest -E "$exclude|$slow|$servers" -j2 --timeout 120 --stop-on-failure 2>&1)
    elif [ $stage = 2 ]; then
      out=$(cd "$build" && nice -n 15 ctest -E "$exclude" -R "$slow" -j2 --timeout 300 --stop-on-failure 2>&1)
    else
      out=$(cd "$build" && nice -n 15 ctest -E "$exclude" -R "$servers" -j2 --timeout 300 --stop-on-failure 2>&1)
    fi
    if ! grep -q "100% tests passed" <<< "$out"; then
      grep -E '\*\*\*|Failed|Timeout|Exception' <<< "$out" | grep -oE 'Test +#[0-9]+: [^ ]+' |
        head -1 | sed 's/.*: //'
      grep -qE '\*\*\*|Failed|Timeout|Exception' <<< "$out" || echo "(ctest: no test ran)"
      return
    fi
  done
}

if [ $check_only = 1 ]; then
  tree=$src
else
  mkdir -p "$tree"
  # the working tree as it is (tracked and new files, not the build output); outside a git
  # checkout (an exported old release, to score its tests), everything but build folders
  if git -C "$src" rev-parse --is-inside-work-tree > /dev/null 2>&1; then
    (cd "$src" && git ls-files -z -co --exclude-standard | xargs -0 cp --parents -t "$tree")
  else
    (cd "$src" && find . -path './build*' -prune -o -type f -print0 | xargs -0 cp --parents -t "$tree")
  fi
  # the installed npm packages (ignored by git; the reports embed their chart code)
  [ -d "$src/node_modules" ] && [ ! -e "$tree/node_modules" ] && ln -s "$src/node_modules" "$tree/node_modules"
  echo "mutation: scratch copy in $scratch; configuring and building the unmutated tree"
  if ! nice -n 15 cmake -S "$tree" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$log" 2>&1 ||
     ! nice -n 15 cmake --build "$build" -j2 >> "$log" 2>&1; then
    tail -30 "$log"; echo "mutation: the unmutated tree does not build" >&2; exit 1
  fi
  echo "mutation: baseline tests"
  base=$(run_tests)
  if [ -n "$base" ]; then
    echo "mutation: the unmutated tree fails $base: fix that first" >&2; exit 1
  fi
fi

: > "$report"
n=0 total=0 caught=0 survived=0 skipped=0 broken=0
survivors=()
while IFS= read -r line || [ -n "$line" ]; do
  if [[ $line =~ ^'#@ M'([0-9]+)[[:space:]]*$ ]]; then
    next=$((10#${BASH_REMATCH[1]}))
    if [ "$next" -le "$n" ]; then
      printf 'M%02d BADLINE  %s (the ids so far reach M%02d)\n' "$next" "$line" "$n" | tee -a "$report"
      skipped=$((skipped + 1))
    else
      n=$((next - 1))
    fi
    continue
  fi
  case "$line" in ''|'#'*) continue ;; esac
  n=$((n + 1)) total=$((total + 1))
  id=$(printf 'M%02d' "$n")
  # four fields split on " | "; "\|" is a literal "|" inside a field
  mapfile -t f < <(python3 -c 'import re, sys
p = re.split(r" (?<!\\)\| ", sys.argv[1])
print("\n".join(x.replace("\\|", "|") for x in p))' "$line")
  if [ ${#f[@]} != 4 ]; then
    printf '%s BADLINE  %s\n' "$id" "$line" | tee -a "$report"; skipped=$((skipped + 1)); continue
  fi
  file=${f[0]} orig=${f[1]} repl=${f[2]} desc=${f[3]}
  if [ -n "$filter" ] && ! grep -qE -- "$filter" <<< "$id $file $desc"; then
    continue
  fi
  target=$tree/$file
  count=0
  [ -f "$target" ] && count=$(python3 -c 'import sys; print(open(sys.argv[1]).read().count(sys.argv[2]))' "$target" "$orig")
  if [ "$count" != 1 ]; then
    skipped=$((skipped + 1))
    printf '%s SKIPPED  %-22s %s (fragment found %s times: %s)\n' "$id" "$file" "$desc" "$count" "$orig" | tee -a "$report"
    continue
  fi
  if [ $check_only = 1 ]; then
    printf '%s found    %-22s %s\n' "$id" "$file" "$desc"; continue
  fi
  t0=$SECONDS
  cp "$target" "$scratch/orig"
  python3 -c 'import sys; p=sys.argv[1]; t=open(p).read(); open(p,"w").write(t.replace(sys.argv[2], sys.argv[3], 1))' "$target" "$orig" "$repl"
  if ! nice -n 15 cmake --build "$build" -j2 > "$log" 2>&1; then
    broken=$((broken + 1))
    printf '%s NOBUILD  %-22s %s\n' "$id" "$file" "$desc" | tee -a "$report"
  else
    by=$(run_tests "$file")
    if [ -n "$by" ]; then
      caught=$((caught + 1))
      printf '%s caught   %-22s %s  [%s, %d s]\n' "$id" "$file" "$desc" "$by" $((SECONDS - t0)) | tee -a "$report"
    else
      survived=$((survived + 1))
      survivors+=("$id $file: $desc")
      printf '%s SURVIVED %-22s %s  [%d s]\n' "$id" "$file" "$desc" $((SECONDS - t0)) | tee -a "$report"
    fi
  fi
  cp "$scratch/orig" "$target"
  touch "$target"
done < "$list"

if [ $check_only = 1 ]; then
  echo "mutation: $total mutants, $skipped not found or bad"; [ $skipped = 0 ]; exit
fi
scored=$((caught + survived))
{
  echo "mutation: $scored mutants scored: $caught caught, $survived survived" \
       "($skipped skipped: fragment not found; $broken did not build)"
  [ $scored -gt 0 ] && echo "mutation score: $((100 * caught / scored)) % ($caught/$scored)"
  for s in "${survivors[@]}"; do echo "  survivor: $s"; done
} | tee -a "$report"
[ "${MUT_KEEP:-0}" = 1 ] && echo "mutation: report in $report"
exit 0
