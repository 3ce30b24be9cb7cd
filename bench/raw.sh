#!/usr/bin/env bash
# bench/raw.sh (issue 22): the raw frames' blocks on traffic that looks like a real bus
# (bench/realbus.py: 90 messages of opendbc's VW MQB and Tesla DBCs at their own rates, their
# signals encoded by canmatrix, counters, checksums, event-driven ids, three ids of random
# payload; about 2,060 frames a second), side by side in one run:
#   size     bytes a frame: the archive (its file, and the blocks' data alone) against the
#            candump text, the text through zstd -19 and xz -9, python-can's BLF (Vector's
#            format, zlib containers) and the floor's one row per frame;
#   rate     CPU of `evtelem ingest --raw` against the C floor (bench_raw_baseline: the same
#            parser, one prepared INSERT of a row per frame, transactions of 1000), best of 3;
#   memory   peak RSS on 10 min and on a 4 h log (the 10 min repeated, its times shifted);
#   disk     bytes written to the disk per hour of bus (what wears an SD card: ru_oublock), by
#            the ingest and by the daemon's way (bench_raw_live: a block committed each second);
#   reading  `evtelem export --format candump` of one minute out of the 4 h session (to
#            standard output and to a file), best of 5; and the SQL extension's count of it.
# Targets: <= 6 bytes a frame; >= 1.5x the floor's rate; RSS < 16 MB on any length; the minute
# under 50 ms. Never fails on a figure. Needs GNU time, zstd, xz, /usr/bin/python3 with
# python3-canmatrix and python3-can (.ci/deps). ~6 min and 3 GB of scratch space.
# Usage: bench/raw.sh [BUILD_DIR] [SECONDS]   (SECONDS of realbus traffic, default 600)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
secs=${2:-600}
bin=$build/evtelem
py=/usr/bin/python3
for t in /usr/bin/time zstd xz; do
  command -v "$t" > /dev/null || { echo "bench/raw.sh needs $t (.ci/deps)"; exit 1; }
done
"$py" -c "import canmatrix, can" 2> /dev/null ||
  { echo "bench/raw.sh needs python3-canmatrix and python3-can (.ci/deps)"; exit 1; }
tmp=$(mktemp -d "${TMPDIR:-/var/tmp}/evtelem-raw.XXXXXX") # on a disk, not a tmpfs: ru_oublock
trap 'rm -rf "$tmp"' EXIT

echo "== traffic: $secs s of bench/realbus.py"
mkdir -p "$tmp/b" "$tmp/b4"
"$py" bench/realbus.py "$tmp/b/can.log" "$secs" 22
frames=$(wc -l < "$tmp/b/can.log")
text=$(stat -c %s "$tmp/b/can.log")

run() { # run NAME CMD...: CPU s, peak RSS kB, 512-byte blocks written, into NAME_cpu/_rss/_out
  local name=$1; shift
  sync
  /usr/bin/time -f "%U %S %M %O" -o "$tmp/t" "$@" > /dev/null 2> "$tmp/err" || { cat "$tmp/err"; exit 1; }
  read -r u s rss out < "$tmp/t"
  eval "${name}_cpu=$(awk -v a="$u" -v b="$s" 'BEGIN { print a + b }') ${name}_rss=$rss ${name}_out=$out"
}
best() { printf '%s\n' "$@" | sort -g | head -1; }

echo "== rate: ingest --raw and the floor, interleaved, 3 times"
for i in 1 2 3; do
  rm -f "$tmp"/*.db*
  run raw$i "$bin" ingest "$tmp/b" --db "$tmp/r.db" --no-progress --raw
  run floor$i "$build/bench/bench_raw_baseline" "$tmp/b/can.log" "$tmp/f.db" schema/*.sql
done
sync
rm -f "$tmp"/l.db*
run live "$build/bench/bench_raw_live" "$tmp/b/can.log" "$tmp/l.db"

echo "== anchors: zstd -19, xz -9, python-can's BLF"
zstd -q -19 -T1 "$tmp/b/can.log" -o "$tmp/c.zst"
xz -9 -T1 -k -c "$tmp/b/can.log" > "$tmp/c.xz"
"$py" - "$tmp/b/can.log" "$tmp/c.blf" <<'PY'
import sys, can
with can.BLFWriter(sys.argv[2]) as w:
    for m in can.CanutilsLogReader(sys.argv[1]):
        w.on_message_received(m)
PY

echo "== 4 h: the traffic repeated, its times shifted"
"$py" - "$tmp/b/can.log" "$tmp/b4/can.log" "$secs" <<'PY'
import sys
src, out, secs = sys.argv[1], sys.argv[2], float(sys.argv[3])
lines = open(src).read().splitlines(True)
span = int(secs) + 1
with open(out, "w") as f:
    for k in range(int(4 * 3600 / span + 0.999)):
        if k == 0:
            f.writelines(lines); continue
        add = k * span
        f.writelines("(%d%s" % (int(l[1:l.index(".")]) + add, l[l.index("."):]) for l in lines)
PY
frames4=$(wc -l < "$tmp/b4/can.log")
run raw4h "$bin" ingest "$tmp/b4" --db "$tmp/r4.db" --no-progress --raw
rm -f "$tmp/b4/can.log"
"$py" - "$bin" "$tmp/r4.db" "$build/pipeline/evtelem_rawsql.so" "$tmp" > "$tmp/read.txt" <<'PY'
import sqlite3, subprocess, sys, time
bin, db, ext, tmp = sys.argv[1:]
def best(args, out):
    b = 1e9
    for _ in range(5):
        t = time.perf_counter()
        subprocess.run(args, check=True, stdout=out)
        b = min(b, time.perf_counter() - t)
    return b * 1e3
cmd = [bin, "export", "--db", db, "--session", "1", "--format", "candump", "--from", "7200", "--to", "7260"]
with open("/dev/null", "w") as null:
    a = best(cmd, null)
    b = best(cmd + ["-o", tmp + "/minute.log"], null)
    base = best([bin, "export", "--db", db, "--session", "1", "--format", "candump", "--from", "0", "--to", "0"], null)
n = sum(1 for _ in open(tmp + "/minute.log"))
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
c.enable_load_extension(True)
c.load_extension(ext[:-3])
t = time.perf_counter()
k = c.execute("SELECT count(*) FROM raw_frames(1, 7200, 7260)").fetchone()[0]
s = (time.perf_counter() - t) * 1e3
blocks = c.execute("SELECT count(*) FROM frame_blocks").fetchone()[0]
print(f"export of 1 min (7200-7260 s) of the 4 h session ({blocks} blocks): {n} frames, "
      f"{a:.1f} ms to stdout, {b:.1f} ms to a file (target < 50); the command with nothing to "
      f"read {base:.1f} ms; SQL count(*) FROM raw_frames(1, 7200, 7260): {k} in {s:.1f} ms")
PY

"$py" - <<PY
import sqlite3
f, f4, text = $frames, $frames4, $text
c = sqlite3.connect("file:$tmp/r.db?mode=ro", uri=True)
blocks, data = c.execute("SELECT count(*), sum(length(data)) FROM frame_blocks").fetchone()
lb, ldata = sqlite3.connect("file:$tmp/l.db?mode=ro", uri=True).execute(
    "SELECT count(*), sum(length(data)) FROM frame_blocks").fetchone()
import os
size = lambda p: os.stat(p).st_size
r = min($raw1_cpu, $raw2_cpu, $raw3_cpu)
b = min($floor1_cpu, $floor2_cpu, $floor3_cpu)
hours = $secs / 3600.0
print(f"{f} frames, {f / $secs:.0f} frames/s over $secs s")
print("bytes a frame (target <= 6):")
for name, n in (("candump text", text), ("zstd -19 of the text", size("$tmp/c.zst")),
                ("xz -9 of the text", size("$tmp/c.xz")), ("python-can BLF (zlib)", size("$tmp/c.blf")),
                ("floor: a row per frame (file)", size("$tmp/f.db")),
                (f"ingest --raw: the file ({blocks} blocks of <= 4096 frames / 2 s)", size("$tmp/r.db")),
                ("ingest --raw: the blocks' data alone", data),
                (f"the daemon's way: the file ({lb} blocks, one a second)", size("$tmp/l.db")),
                ("the daemon's way: the blocks' data alone", ldata)):
    print(f"  {name:58s} {n / f:6.2f}")
print(f"rate: ingest --raw {f / r:,.0f} frames/s ({r:.2f} s CPU), floor {f / b:,.0f} frames/s "
      f"({b:.2f} s): {b / r:.2f}x the floor (target >= 1.5)")
print(f"peak RSS: ingest --raw {max($raw1_rss, $raw2_rss, $raw3_rss) / 1024:.1f} MB on $secs s, "
      f"{$raw4h_rss / 1024:.1f} MB on 4 h ({f4} frames) (target < 16); floor "
      f"{max($floor1_rss, $floor2_rss, $floor3_rss) / 1024:.1f} MB")
w = lambda blocks512: blocks512 * 512 / hours / 1e6
print(f"written to the disk per hour of bus: ingest --raw {w(min($raw1_out, $raw2_out, $raw3_out)):.0f} MB, "
      f"the daemon's way {w($live_out):.0f} MB (a WAL commit a second), floor "
      f"{w(min($floor1_out, $floor2_out, $floor3_out)):.0f} MB; the 4 h ingest {$raw4h_out * 512 / 4 / 1e6:.0f} MB/h")
PY
cat "$tmp/read.txt"
