#!/usr/bin/env bash
# bench/ingest.sh: end-to-end ingest of a 1 h drive (72,000 CAN frames, 18,000 GPS lines,
# 3,600 wind lines), and of the same drive on a busy bus (7.3 million frames), side by side in one run with python-can's SqliteWriter on the same
# can.log and with raw batched SQLite inserts of the same frames (the storage floor).
# Prints figures and ratios; never fails on time. Needs GNU time and python3-can (Debian:
# apt-get install time python3-can). Usage: bench/ingest.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-build}/evtelem
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
py=/usr/bin/python3 # Debian's, which has python3-can

"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
  --seed 42 --duration 3600 --bundle "$tmp/b" >/dev/null
frames=$(wc -l <"$tmp/b/can.log")

run() { # run CMD...: wall seconds, CPU seconds (user + sys) and max RSS (kB)
  /usr/bin/time -f "%e %U %S %M" -o "$tmp/t" "$@" >/dev/null 2>"$tmp/err" || { cat "$tmp/err"; exit 1; }
  read -r wall u s rss <"$tmp/t"
  cpu=$(awk -v a="$u" -v b="$s" "BEGIN { print a + b }")
}

run "$bin" ingest "$tmp/b" --db "$tmp/e.db" --no-progress
e_wall=$wall e_rss=$rss e_cpu=$cpu
run "$bin" ingest "$tmp/b" --db "$tmp/e2.db" --no-progress --raw
r_wall=$wall r_rss=$rss r_cpu=$cpu

# The same drive on a busy bus: the NetGain's 20 frames/s among 2,000 frames/s of other ECUs
# (ids outside the DBC, decoded as "not ours"), 7.2 million lines: here the frames, not the
# aligned rows, are the work, and the log is streamed, never held in memory.
mkdir -p "$tmp/busy"
cp "$tmp/b/gps.nmea" "$tmp/b/wind.nmea" "$tmp/b/bundle.ini" "$tmp/busy/"
$py - "$tmp/b/can.log" "$tmp/busy/can.log" <<'PY'
import sys
src = [l.split(" ", 1) for l in open(sys.argv[1])]
t0, t1 = float(src[0][0][1:-1]), float(src[-1][0][1:-1])
out, j, k = open(sys.argv[2], "w"), 0, 0
t = t0
while t < t1 + 0.0005:
    while j < len(src) and float(src[j][0][1:-1]) <= t:
        out.write(src[j][0] + " " + src[j][1]); j += 1
    out.write("(%.6f) can0 %03X#%016X\n" % (t, 0x100 + k % 0x500, k * 2654435761 % (1 << 64)))
    k += 1; t = t0 + k / 2000.0
for x in src[j:]: out.write(x[0] + " " + x[1])
PY
busy=$(wc -l <"$tmp/busy/can.log")
run "$bin" ingest "$tmp/busy" --db "$tmp/e3.db" --no-progress
b_wall=$wall b_rss=$rss b_cpu=$cpu

cat >"$tmp/pycan.py" <<'PY'
import sys, can
with can.SqliteWriter(sys.argv[2]) as w:
    for msg in can.CanutilsLogReader(sys.argv[1]):
        w.on_message_received(msg)
PY
cat >"$tmp/raw.py" <<'PY'
import sqlite3, sys
db = sqlite3.connect(sys.argv[2])
db.execute("PRAGMA journal_mode=WAL"); db.execute("PRAGMA synchronous=NORMAL")
db.execute("CREATE TABLE frames (ts REAL, iface TEXT, id INTEGER, data BLOB)")
batch = []
for line in open(sys.argv[1]):
    t, iface, fr = line.split()
    i, d = fr.split("#")
    batch.append((float(t[1:-1]), iface, int(i, 16), bytes.fromhex(d)))
    if len(batch) == 1000:
        with db: db.executemany("INSERT INTO frames VALUES (?,?,?,?)", batch)
        batch = []
with db: db.executemany("INSERT INTO frames VALUES (?,?,?,?)", batch)
PY
if $py -c "import can" 2>/dev/null; then
  run $py "$tmp/pycan.py" "$tmp/b/can.log" "$tmp/p.db"
  p_wall=$wall p_rss=$rss p_cpu=$cpu
else
  p_wall=nan p_rss=nan p_cpu=nan; echo "note: python3-can is not installed (apt-get install python3-can)"
fi
run $py "$tmp/raw.py" "$tmp/b/can.log" "$tmp/r.db"
w_wall=$wall w_rss=$rss w_cpu=$cpu

$py - "$frames" "$e_wall" "$e_rss" "$r_wall" "$r_rss" "$p_wall" "$p_rss" "$w_wall" "$w_rss" \
  "$e_cpu" "$r_cpu" "$p_cpu" "$w_cpu" "$busy" "$b_wall" "$b_rss" "$b_cpu" <<'PY'
import math, sys
f = int(sys.argv[1]); e, er, r, rr, p, pr, w, wr, ec, rc, pc, wc = map(float, sys.argv[2:14])
busy = int(sys.argv[14]); bw, br, bc = map(float, sys.argv[15:18])
cpu = {e: ec, r: rc, p: pc, w: wc}
def line(name, t, rss):
    c = cpu.get(t, float("nan"))
    print(f"  {name:52s} wall {t:5.2f} s, CPU {c:5.2f} s: {f / c:10,.0f} frames/s per core, "
          f"{3600 / t:6.0f} drive-s/s, RSS {rss / 1024:5.1f} MB")
print(f"1 h drive: {f} CAN frames")
line("evtelem ingest (decode, align 10 Hz, model, archive)", e, er)
line("evtelem ingest --raw (also every frame stored)", r, rr)
if not math.isnan(p): line("python-can SqliteWriter (frames only)", p, pr)
line("raw batched SQLite inserts, python (frames only)", w, wr)
print(f"1 h drive on a busy bus (2,000 frames/s of other ECUs): {busy} CAN frames")
print(f"  {'evtelem ingest':52s} wall {bw:5.2f} s, CPU {bc:5.2f} s: {busy / bc:10,.0f} frames/s per core, "
      f"{3600 / bw:6.0f} drive-s/s, RSS {br / 1024:5.1f} MB")
print("ratios (CPU time): ingest --raw / raw inserts %.2f" % (rc / wc), end="")
if not math.isnan(p): print(", python-can / ingest --raw %.2f" % (pc / rc), end="")
print()
PY
