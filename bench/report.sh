#!/usr/bin/env bash
# bench/report.sh: `evtelem report` of a 2 h session (a synthetic drive: 72,000 aligned rows at
# 10 Hz) beside `evtelem export --format csv` of the same session, best of 3 runs each (wall,
# CPU, max RSS), the report's size, and the time Chromium takes to draw it (load to every plot
# drawn, with the network refused). Prints figures and ratios; never fails on time.
# Needs GNU time; the load time also chromium and node_modules. Usage: bench/report.sh [BUILD]
set -euo pipefail
cd "$(dirname "$0")/.."
build=$(cd "${1:-build}" && pwd)
bin=$build/evtelem
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
  --seed 42 --duration 7200 --bundle "$tmp/b" >/dev/null
"$bin" ingest "$tmp/b" --db "$tmp/d.db" --no-progress >/dev/null
best() { # best LABEL VAR CMD...: the fastest of 3 runs; its wall time into VAR
  local label=$1 var=$2 b=
  shift 2
  for _ in 1 2 3; do
    /usr/bin/time -f "%e %U %S %M" -o "$tmp/t" "$@" >/dev/null 2>"$tmp/err" || { cat "$tmp/err"; exit 1; }
    read -r wall u s rss <"$tmp/t"
    if [ -z "$b" ] || awk -v a="$wall" -v b="$b" 'BEGIN { exit !(a < b) }'; then
      b=$wall; bcpu=$(awk -v a="$u" -v c="$s" 'BEGIN { print a + c }'); brss=$rss
    fi
  done
  printf '| %s | %s | %s | %.1f |\n' "$label" "$b" "$bcpu" "$(awk -v r="$brss" 'BEGIN { print r / 1024 }')"
  printf -v "$var" '%s' "$b"
}
rows=$(python3 -c 'import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute("select count(*) from samples").fetchone()[0])' "$tmp/d.db")
echo "a 2 h session: $rows aligned rows"
echo "| command | wall [s] | CPU [s] | max RSS [MB] |"
echo "|---|---|---|---|"
best "evtelem report (every 4th row of 72,000 in the plots)" report_wall \
  "$bin" report --db "$tmp/d.db" --session 1 -o "$tmp/r.html"
best "evtelem export --format csv (every row)" csv_wall \
  "$bin" export --db "$tmp/d.db" --session 1 --format csv -o "$tmp/e.csv"
echo "report $(du -k "$tmp/r.html" | cut -f1) kB; csv $(du -k "$tmp/e.csv" | cut -f1) kB;" \
     "report / csv wall: $(awk -v a="$report_wall" -v b="$csv_wall" 'BEGIN { printf "%.2f", a / b }')"
if [ -x /usr/bin/chromium ] && [ -d node_modules/playwright-core ]; then
  node bench/report-load.mjs "$tmp/r.html"
fi
