#!/usr/bin/env bash
# bench/long.sh: the archive under company and time (issue 20), measured side by side in one
# run; figures only, never pass/fail on time.
#   1. ROUNDS rounds of two ingests of one bundle started together into a new archive: how
#      often it is stored exactly once (and no "table meta already exists");
#   2. a day-long drive (86,400 s): ingest wall, CPU and peak RSS against a 1 h drive's, and
#      evtelemd's live analysis on it (bench_live_window: the whole session, and the default
#      [residual] window_s of 3600 s: what one turn of the daemon's loop spends on it);
#   3. a week-long CAN log (7 x 86,400 s, the NetGain's 20 frames/s, 12 million frames):
#      ingest wall, CPU and peak RSS (streamed: target under 20 MB);
#   4. as root, on a 40 MiB tmpfs of its own: a 2 h drive ingested while a reader holds a
#      read transaction for 40 s (retention must wait for it): the drive's rows stored.
# Usage: bench/long.sh [BUILD_DIR] [ROUNDS]   (needs GNU time: apt-get install time)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
bin=$build/evtelem
rounds=${2:-100}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

run() { # run CMD...: wall s, CPU s and peak RSS (kB) into wall cpu rss
  /usr/bin/time -f "%e %U %S %M" -o "$tmp/t" "$@" >"$tmp/out" 2>"$tmp/err" || { cat "$tmp/err"; exit 1; }
  read -r wall u s rss <"$tmp/t"
  cpu=$(awk -v a="$u" -v b="$s" 'BEGIN { print a + b }')
}

echo "== 1. two ingests of one bundle at once, $rounds rounds"
"$bin" synth --vehicle vw-beetle --seed 5 --duration 600 --bundle "$tmp/b" >/dev/null
once=0 twice=0 failed=0
for r in $(seq "$rounds"); do
  rm -f "$tmp/w.db"*
  "$bin" ingest "$tmp/b" --db "$tmp/w.db" --no-progress >/dev/null 2>"$tmp/e1" & p1=$!
  "$bin" ingest "$tmp/b" --db "$tmp/w.db" --no-progress >/dev/null 2>"$tmp/e2" & p2=$!
  r1=0 r2=0
  wait $p1 || r1=$?
  wait $p2 || r2=$?
  n=$(sqlite3 "$tmp/w.db" "SELECT count(*) FROM sessions")
  if [ "$r1$r2" != 00 ]; then failed=$((failed + 1)); elif [ "$n" = 1 ]; then once=$((once + 1)); else twice=$((twice + 1)); fi
done
echo "stored once: $once of $rounds; stored twice: $twice; an ingest failed: $failed"

echo "== 2. a day-long drive"
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 42 \
  --duration 3600 --bundle "$tmp/h" >/dev/null
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 42 \
  --duration 86400 --bundle "$tmp/d" >/dev/null
run "$bin" ingest "$tmp/h" --db "$tmp/h.db" --no-progress
h_wall=$wall h_cpu=$cpu h_rss=$rss
run "$bin" ingest "$tmp/d" --db "$tmp/d.db" --no-progress
d_wall=$wall d_cpu=$cpu d_rss=$rss
grep -q "read whole into memory" "$tmp/out" && mode="read whole" || mode="streamed"
printf '%-14s %8s %8s %10s\n' drive "wall s" "CPU s" "RSS kB"
printf '%-14s %8s %8s %10s\n' "1 h" "$h_wall" "$h_cpu" "$h_rss" "24 h ($mode)" "$d_wall" "$d_cpu" "$d_rss"
echo "RSS 24 h / 1 h: $(awk -v a="$d_rss" -v b="$h_rss" 'BEGIN { printf "%.2f", a / b }')"
echo "evtelemd's live analysis of the 24 h session (rows read, CPU, wall; the best of 3):"
"$build/bench/bench_live_window" "$tmp/d.db" 1 "vw-beetle" 0 3600
run "$bin" residual --db "$tmp/d.db" --session 1
echo "residual --db of the 24 h session: wall $wall s, CPU $cpu s, RSS $rss kB ($(grep -o 'analysed in [^;]*' "$tmp/out" || echo "at its own step"))"

echo "== 3. a week-long CAN log"
for k in 0 1 2 3 4 5 6; do
  "$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
    --seed $((100 + k)) --duration 86400 --bundle "$tmp/day$k" >/dev/null
done
mkdir "$tmp/week"
python3 - "$tmp" <<'PY'
import sys
d = sys.argv[1]
with open(d + "/week/can.log", "w") as out:
    for k in range(7):
        for line in open("%s/day%d/can.log" % (d, k)):
            t, rest = line.split(" ", 1)
            # a second between the days: a day's first frame may come a little before the
            # 86,400th second of the last one's, and a log that ever steps back is read whole
            out.write("(%.6f) %s" % (float(t[1:-1]) + k * 86401.0, rest))
open(d + "/week/bundle.ini", "w").write(open(d + "/day0/bundle.ini").read())
PY
for k in 0 1 2 3 4 5 6; do rm -rf "$tmp/day$k"; done
run "$bin" ingest "$tmp/week" --db "$tmp/week.db" --no-progress
grep -q "read whole into memory" "$tmp/out" && mode="read whole" || mode="streamed"
echo "$(wc -l <"$tmp/week/can.log") frames over 7 days ($mode): wall $wall s, CPU $cpu s, RSS $rss kB"
rm -rf "$tmp/week" "$tmp/week.db"*

echo "== 4. retention with a reader"
if [ "$(id -u)" != 0 ] || ! command -v unshare >/dev/null; then
  echo "skipped: needs root and unshare (a private 40 MiB tmpfs)"
  exit 0
fi
for k in 1 2 3; do
  "$bin" synth --vehicle vw-beetle --seed $k --duration 7200 --bundle "$tmp/r$k" >/dev/null
done
BIN=$bin TMP=$tmp unshare -m --propagation private bash -c '
  set -e
  mkdir "$TMP/disk"; mount -t tmpfs -o size=40m tmpfs "$TMP/disk"
  "$BIN" ingest "$TMP/r1" --db "$TMP/disk/a.db" --no-progress >/dev/null
  "$BIN" ingest "$TMP/r2" --db "$TMP/disk/a.db" --no-progress >/dev/null
  python3 - "$TMP/disk/a.db" <<PY &
import sqlite3, sys, time
c = sqlite3.connect(sys.argv[1], isolation_level=None)
c.execute("BEGIN"); c.execute("SELECT count(*) FROM samples").fetchone()
time.sleep(40); c.execute("COMMIT")
PY
  sleep 1
  s=$(date +%s)
  "$BIN" ingest "$TMP/r3" --db "$TMP/disk/a.db" --no-progress 2>&1 | grep -E "waiting|could not take" || true
  echo "the 2 h drive: $(sqlite3 "$TMP/disk/a.db" "SELECT count(*) FROM samples WHERE session = 3") of 72001 rows, state $(sqlite3 "$TMP/disk/a.db" "SELECT state FROM sessions WHERE id = 3"), $(( $(date +%s) - s )) s"
  wait
  umount "$TMP/disk"'
