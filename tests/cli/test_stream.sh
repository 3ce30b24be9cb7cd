#!/usr/bin/env bash
# test_stream: ingest streams the logs (a scan, then a second read a little ahead of the grid)
# and must store exactly what reading them whole into memory and sorting them stores
# (--in-memory, the older way, kept for logs out of time order). Each bundle below is ingested
# both ways; the rows of samples, model, events and frames, and the printed summary, must be
# identical. The bundles cover what the stream must get right: the GPS clock estimated (+2.5 s)
# or given (-7 s), a wind log shifted 20 s by bundle.ini, error frames as events, a drive split
# into sessions, --raw frames, a log out of time order (read whole instead: said so), and a
# GPS log that ends long before the CAN log (its channels end early; the rows still come).
# Usage: test_stream.sh PATH/TO/evtelem
. "$(dirname "$0")/lib.sh"
need python3

# dump DB: every row of the tables a session fills, one line each (sorted: some tables have
# no rowid)
dump() {
  python3 - "$1" <<'PY'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
for t in ("samples", "model", "events"):
    for r in sorted(repr(r) for r in c.execute(f"SELECT * FROM {t}")):
        print(t, r)
sessions = [r[0] for r in c.execute("SELECT id FROM sessions ORDER BY id")]
print(" ".join(map(str, sessions)), file=open(sys.argv[1] + ".ids", "w"))
PY
  # the raw frames, as the archive gives them back (their blocks' bytes may differ with the
  # order equal times came in; the frames may not)
  local n
  for n in $(cat "$1.ids"); do
    "$bin" export --db "$1" --session "$n" --format candump | sed "s/^/frames $n /"
  done
}

# both NAME BUNDLE [ingest options]: the two ways, compared; the streamed way's output kept
both() {
  local name=$1 b=$2; shift 2
  rm -f "$tmp"/s.db* "$tmp"/m.db*
  "$bin" ingest "$b" --db "$tmp/s.db" --no-progress "$@" > "$tmp/$name.s.out" 2> "$tmp/err" ||
    { bad "$name: streamed ingest failed: $(cat "$tmp/err")"; return; }
  "$bin" ingest "$b" --db "$tmp/m.db" --no-progress --in-memory "$@" > "$tmp/$name.m.out" 2> "$tmp/err" ||
    { bad "$name: in-memory ingest failed: $(cat "$tmp/err")"; return; }
  grep -v "read whole into memory" "$tmp/$name.s.out" | diff - "$tmp/$name.m.out" > /dev/null ||
    bad "$name: the summaries differ: $(diff "$tmp/$name.s.out" "$tmp/$name.m.out")"
  dump "$tmp/s.db" > "$tmp/s.rows"
  dump "$tmp/m.db" > "$tmp/m.rows"
  [ -s "$tmp/s.rows" ] || bad "$name: no rows stored"
  cmp -s "$tmp/s.rows" "$tmp/m.rows" ||
    bad "$name: the rows differ (first: $(diff "$tmp/s.rows" "$tmp/m.rows" | head -3 | cut -c1-200))"
  echo "$name: $(wc -l < "$tmp/s.rows") rows identical"
}

"$bin" synth --vehicle vw-beetle --seed 7 --duration 900 --bundle "$tmp/est" > /dev/null
both estimated "$tmp/est"
grep -q "GPS clock offset +2.50 s (estimated" "$tmp/estimated.s.out" ||
  bad "estimated: $(grep offset "$tmp/estimated.s.out")"
grep -q "read whole" "$tmp/estimated.s.out" && bad "estimated: an ordered bundle was not streamed"

# given offsets, the wind 20 s off, error frames in the CAN log, raw frames stored
"$bin" synth --vehicle vw-beetle --seed 8 --duration 900 --gps-offset -7 --bundle "$tmp/given" > /dev/null
printf '[bundle]\nvehicle = vw-beetle\ngps_offset_s = -7\nwind_offset_s = 20\n' > "$tmp/given/bundle.ini"
python3 - "$tmp/given/can.log" <<'PY'
import sys
p = sys.argv[1]
lines = open(p).read().splitlines(True)
out = []
for i, l in enumerate(lines):
    out.append(l)
    if i % 997 == 500: # a bus error at this line's time (candump's error-frame id)
        t = l.split()[0]
        out.append(f"{t} can0 20000088#0000080000000000\n")
open(p, "w").writelines(out)
PY
both given "$tmp/given" --raw
grep -q "GPS clock offset -7.00 s (from bundle.ini)" "$tmp/given.s.out" ||
  bad "given: $(grep offset "$tmp/given.s.out")"
[ "$(grep -c '^events' "$tmp/s.rows")" -ge 5 ] || bad "given: the error frames made no events"
[ "$(grep -c '^frames' "$tmp/s.rows")" -gt 9000 ] || bad "given: --raw stored $(grep -c '^frames' "$tmp/s.rows") frames"

both split "$tmp/est" --split --stop-after 20

# two GPS lines swapped: out of time order, read whole and sorted (and said so)
cp -r "$tmp/est" "$tmp/swap"
python3 - "$tmp/swap/gps.nmea" <<'PY'
import sys
p = sys.argv[1]
l = open(p).read().splitlines(True)
l[400], l[410] = l[410], l[400]
open(p, "w").writelines(l)
PY
both swapped "$tmp/swap"
grep -q "logs out of time order (or a channel in two logs): read whole" "$tmp/swapped.s.out" ||
  bad "swapped: not said: $(cat "$tmp/swapped.s.out")"

# the GPS stops at a third of the drive
cp -r "$tmp/est" "$tmp/short"
python3 - "$tmp/short/gps.nmea" <<'PY'
import sys
p = sys.argv[1]
l = open(p).read().splitlines(True)
open(p, "w").writelines(l[: len(l) // 3])
PY
both gps_short "$tmp/short"

# the GGA lines (elevation) stamped 8 s behind the RMC lines around them: each channel in order,
# but the log's elevation lags its speed by more than the elevation's staleness limit, so the
# stream must read that much further ahead
cp -r "$tmp/est" "$tmp/lag"
python3 - "$tmp/lag/gps.nmea" <<'PY'
import sys
p = sys.argv[1]
out = []
for l in open(p).read().splitlines(True):
    if "GGA" in l:
        t, rest = l.split(")", 1)
        l = "(%.6f)%s" % (float(t[1:]) - 8.0, rest)
    out.append(l)
open(p, "w").writelines(out)
PY
both gga_late "$tmp/lag"
grep -q "read whole" "$tmp/gga_late.s.out" && bad "gga_late: not streamed"

# one stray frame of motion 40 min before the drive (a car pushed out of the garage, then
# charged): the correlation's window, begun at that frame, holds no motion and is begun again
# at the drive, whose offset (+2.5 s, synth's truth) is found
cp -r "$tmp/est" "$tmp/stray"
python3 - "$tmp/stray/can.log" <<'PY'
import sys
p = sys.argv[1]
l = open(p).read().splitlines(True)
def rpm(x): # NETGAIN_STATUS (0x18FF10EF): MotorRPM in bytes 4-5, little endian
    d = x.split()[2].split("#")[1]
    return int(d[10:12] + d[8:10], 16)
moving = next(x for x in l if x.split()[2].startswith("18FF10EF#") and rpm(x) > 1000)
t0 = float(l[0].split()[0][1:-1])
open(p, "w").writelines(["(%.6f) %s" % (t0 - 2400.0, moving.split(" ", 1)[1])] + l)
PY
both stray_motion "$tmp/stray"
grep -q "GPS clock offset +2.50 s (estimated" "$tmp/stray_motion.s.out" ||
  bad "stray_motion: $(grep offset "$tmp/stray_motion.s.out")"

# a GPS log of 20 s, the car still standing: nothing to correlate, said in words (no
# "correlation nan"), and the GPS left on its own clock
cp -r "$tmp/est" "$tmp/brief"
head -n 200 "$tmp/est/gps.nmea" > "$tmp/brief/gps.nmea"
both gps_brief "$tmp/brief"
grep -q "GPS clock offset not applied: the rpm and the GPS show too little motion together" \
  "$tmp/gps_brief.s.out" || bad "gps_brief: $(grep -i offset "$tmp/gps_brief.s.out")"
grep "GPS clock offset" "$tmp/gps_brief.s.out" | grep -q nan && bad "gps_brief: a NaN correlation printed"

finish
