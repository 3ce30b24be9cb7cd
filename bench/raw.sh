#!/usr/bin/env bash
# bench/raw.sh: the raw-frame path of `evtelem ingest --raw` against its storage floor, side by
# side in one run: a 1 h drive (evtelem synth, the NetGain's 20 frames/s) on a bus carrying
# 250 frames/s of other ECUs, about 1 M frames; then the same drive's frames stored by
# bench_raw_baseline (the same parser, the same frames table and index, one prepared statement,
# transactions of 1000 rows). Prints CPU time, frames/s, peak RSS and the ratios (targets:
# --raw at >= 0.8x the floor's rate, RSS under 16 MB on any size: a 4 h drive's RSS is printed
# beside the 1 h one's); never fails on time. Needs GNU time. ~2 min.
# Usage: bench/raw.sh [BUILD_DIR] [OTHER_ECU_HZ]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
hz=${2:-250}
bin=$build/evtelem
base=$build/bench/bench_raw_baseline
[ -x /usr/bin/time ] || { echo "bench/raw.sh needs GNU time (apt-get install time)"; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# bus DIR SECONDS: a drive of SECONDS with the other ECUs' frames added to its can.log
bus() {
  "$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
    --seed 42 --duration "$2" --bundle "$1" > /dev/null
  python3 - "$1/can.log" "$hz" <<'PY'
import sys
path, hz = sys.argv[1], float(sys.argv[2])
src = open(path).read().splitlines(True)
t0, t1 = float(src[0].split()[0][1:-1]), float(src[-1].split()[0][1:-1])
out, j, k = [], 0, 0
t = t0
while t < t1:
    while j < len(src) and float(src[j].split()[0][1:-1]) <= t:
        out.append(src[j]); j += 1
    out.append("(%.6f) can0 %03X#%016X\n" % (t, 0x100 + k % 0x500, k * 2654435761 % (1 << 64)))
    k += 1; t = t0 + k / hz
out.extend(src[j:])
open(path, "w").writelines(out)
PY
}
bus "$tmp/b" 3600
frames=$(wc -l < "$tmp/b/can.log")

run() { # run NAME CMD...: CPU seconds (user + sys) and peak RSS (kB) into NAME_cpu, NAME_rss
  local name=$1; shift
  /usr/bin/time -f "%U %S %M" -o "$tmp/t" "$@" > /dev/null 2> "$tmp/err" || { cat "$tmp/err"; exit 1; }
  read -r u s rss < "$tmp/t"
  eval "${name}_cpu=$(awk -v a="$u" -v b="$s" 'BEGIN { print a + b }') ${name}_rss=$rss"
}
# interleaved, three times, the fastest of each kept: the machine is shared
for i in 1 2 3; do
  rm -f "$tmp"/*.db*
  run plain$i "$bin" ingest "$tmp/b" --db "$tmp/p.db" --no-progress
  run raw$i "$bin" ingest "$tmp/b" --db "$tmp/r.db" --no-progress --raw
  run floor$i "$base" "$tmp/b/can.log" "$tmp/f.db" schema/*.sql
done
stored=$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/r.db').execute('select count(*) from frames').fetchone()[0])")
floor_stored=$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/f.db').execute('select count(*) from frames').fetchone()[0])")

# memory on a drive four times as long (target: the same; logs are streamed)
rm -f "$tmp"/*.db*
bus "$tmp/b4" 14400
frames4=$(wc -l < "$tmp/b4/can.log")
run raw4h "$bin" ingest "$tmp/b4" --db "$tmp/r4.db" --no-progress --raw
rm -rf "$tmp/b4" "$tmp"/r4.db*
python3 - "$frames" "$stored" "$floor_stored" "$plain1_cpu" "$plain2_cpu" "$plain3_cpu" \
  "$raw1_cpu" "$raw2_cpu" "$raw3_cpu" "$floor1_cpu" "$floor2_cpu" "$floor3_cpu" "$plain1_rss" \
  "$plain2_rss" "$plain3_rss" "$raw1_rss" "$raw2_rss" "$raw3_rss" "$floor1_rss" "$floor2_rss" \
  "$floor3_rss" "$frames4" "$raw4h_rss" <<'PY'
import sys
f, stored, fstored = map(int, sys.argv[1:4])
f4, rss4 = int(sys.argv[22]), float(sys.argv[23]) / 1024
p, r, b = (min(map(float, sys.argv[i:i + 3])) for i in (4, 7, 10))
pr, rr, br = (max(map(float, sys.argv[i:i + 3])) / 1024 for i in (13, 16, 19))
print(f"{f} CAN frames (1 h drive, NetGain 20/s + other ECUs); frames stored: --raw {stored}, floor {fstored}")
for name, c, m in (("evtelem ingest (no --raw)", p, pr), ("evtelem ingest --raw", r, rr),
                   ("floor: parse + prepared batched insert", b, br)):
    print(f"  {name:40s} CPU {c:6.2f} s  {f / c:10,.0f} frames/s  peak RSS {m:5.1f} MB")
print(f"ratio --raw / floor (frames/s, whole ingest):        {b / r:.2f}x  (target >= 0.8)")
inc = r - p
print(f"ratio raw storage only ((--raw - plain) CPU vs floor): {b / inc:.2f}x" if inc > 0 else
      "raw storage only: no measurable increment")
print(f"peak RSS --raw: {rr:.1f} MB (target < 16); on a 4 h drive ({f4} frames): {rss4:.1f} MB")
PY
