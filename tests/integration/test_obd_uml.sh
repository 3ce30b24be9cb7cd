#!/usr/bin/env bash
# The OBD-II poller on a real kernel (User-Mode Linux, vcan0) against a simulated ECU
# (obd_ecu.py: answers mode 01 PIDs 0C and 0D from 0x7E8 with values that are a known function
# of its clock, and logs every request it sees). The daemon polls 0C at 10 Hz and 0D at 5 Hz,
# no GPS (so 0D feeds the speed channel), and records its inputs. Checked:
#   the rates: requests per second while the ECU answers, within 10 % of 10 and 5;
#   backoff: the ECU silent for 20 s (ignition off) gets under 30 requests (about 13 by hand:
#     each miss doubles the PID's interval), and the full rate is back within 15 s of it answering;
#   yielding: after another tester's request (cansend 7DF#02010C) nothing is sent for 5 s;
#   values: 97 % of archived motor_rpm within 3 rpm of the ECU's 800 + 20 t (the rest are held
#     after its last answer), speed_mps its (t mod 100) km/h within 1.5 km/h (97 %); events obd_silent, obd_answering, obd_yield stored;
#   the recording, ingested offline, decodes to the same rpm rows (passive decoding);
#   [record] compress and frames: the recording is can.log.zst (read by zstd, the reference
#     tool), and the session's frames in the archive (evtelem export --format candump) are
#     the recording's frames of the session's span, each once, in order; and replay --db puts
#     those frames on the bus again, in order, at 20 times their pace (candump records them);
#   passive mode: with another tester asking 40 times, the ECU sees exactly 40 requests (the
#     daemon sent none) and the archive still has the values.
# Usage: test_obd_uml.sh BUILD_DIR TESTS_DIR. Exit 77 (skip, loudly) only where UML cannot run.
set -u
build=$(cd "$1" && pwd)
here=$(cd "$2" && pwd)
bin=$build/evtelem
daemon=$build/evtelemd
skip() { echo "SKIP (loud): $*" >&2; exit 77; }
command -v linux.uml >/dev/null || skip "linux.uml not installed (apt-get install user-mode-linux)"
mods=$(ls -d /usr/lib/uml/modules/*/kernel 2>/dev/null | head -1)
[ -n "$mods" ] && [ -f "$mods/drivers/net/can/vcan.ko" ] || skip "the UML kernel has no vcan module"
for t in insmod cansend candump zstd python3; do command -v $t >/dev/null || skip "$t not installed"; done

work=$(mktemp -d /tmp/evtelem-obd.XXXXXX)
trap '[ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; for f in guest.log daemon.log; do [ -f "$work/$f" ] && { echo "--- $f" >&2; tail -25 "$work/$f" >&2; }; done; exit 1; }

conf() { # conf DB MODE [extra lines]
  cat <<CONF
[daemon]
database = $1
vehicle_id = jimmy
[can]
interfaces = vcan0
[obd]
mode = $2
pids = 0C:10 0D:5
[gpsd]
enabled = no
CONF
}
{ conf "$work/poll.db" poll; printf '[record]\ndir = %s\ncompress = yes\nframes = yes\n' "$work/rec"; } >"$work/poll.conf"
conf "$work/passive.db" passive >"$work/passive.conf"
mkdir -p "$work/rec"

cat >"$work/guest.sh" <<GUEST
#!/bin/bash
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
exec >"$work/guest.log" 2>&1
: >"$work/guest.started" # the host tells a UML that never started from a guest that failed
mount -t proc proc /proc; mount -t sysfs sys /sys
mount -t tmpfs tmpfs /run
M=$mods
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  insmod \$M/\$m || echo "insmod \$m failed"
done
ip link set lo up
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "NO VCAN"
mark() { read -r up _ </proc/uptime; echo "\$1 \$up" >>"$work/marks.txt"; }
# the ECU: silent from 20 s to 40 s after its start
python3 $here/integration/obd_ecu.py vcan0 --log "$work/ecu.txt" --silent 20:40 --duration 170 & ep=\$!
while ! grep -q start "$work/ecu.txt" 2>/dev/null; do sleep 0.1; done
$daemon -c "$work/poll.conf" -v >>"$work/daemon.log" 2>&1 & dp=\$!
sleep 62
mark foreign; cansend vcan0 7DF#02010C
sleep 13
kill -TERM \$dp; wait \$dp; echo "poll exit \$?" >>"$work/daemon.rc"
# passive: another tester asks, the daemon only listens
$daemon -c "$work/passive.conf" -v >>"$work/daemon-passive.log" 2>&1 & dp=\$!
sleep 3
mark passive
for i in \$(seq 40); do cansend vcan0 7DF#02010C; sleep 0.25; done
sleep 1
mark passiveend
kill -TERM \$dp; wait \$dp; echo "passive exit \$?" >>"$work/daemon.rc"
kill \$ep
# replay --db: the poll session's archived frames back onto the bus, 20 times as fast
candump -L vcan0 >"$work/replayed.log" & cp=\$!
sleep 0.5
$bin replay --db "$work/poll.db" --session 1 --can vcan0 --speed 20 >"$work/replay.txt" 2>&1
echo "replay exit \$?" >>"$work/daemon.rc"
sleep 0.5
kill \$cp
echo done >"$work/guest.done"
poweroff -f
GUEST
chmod +x "$work/guest.sh"

timeout 600 linux.uml mem=512M root=/dev/root rootfstype=hostfs rootflags=/ rw \
  init="$work/guest.sh" con=null con0=fd:0,fd:1 </dev/null >"$work/console.txt" 2>&1
[ -f "$work/guest.done" ] || {
  # a skip only when the guest's init never ran and the kernel did not even boot; a guest
  # that started (even one that wrote nothing) and did not finish is a failure
  [ -f "$work/guest.started" ] || grep -q "Linux version\|Kernel panic\|as init process" "$work/console.txt" ||
    skip "UML did not start: $(tail -3 "$work/console.txt")"
  [ -f "$work/guest.started" ] || fail "UML booted but did not run the guest: $(tail -5 "$work/console.txt")"
  fail "the guest did not finish"; }
grep -q "NO VCAN\|insmod .* failed" "$work/guest.log" && fail "vcan could not be set up in UML"
grep -q "poll exit 0" "$work/daemon.rc" && grep -q "passive exit 0" "$work/daemon.rc" ||
  fail "evtelemd did not stop cleanly: $(cat "$work/daemon.rc")"

rec=$(ls -d "$work"/rec/*/ 2>/dev/null | head -1)
[ -n "$rec" ] || fail "no recording"
"$bin" ingest "$rec" --db "$work/offline.db" --no-progress >"$work/offline.txt" 2>&1 ||
  fail "offline ingest of the recording: $(cat "$work/offline.txt")"
grep -q "replay exit 0" "$work/daemon.rc" || fail "replay --db: $(cat "$work/replay.txt")"
[ -s "$rec/can.log.zst" ] && [ ! -e "$rec/can.log" ] || fail "[record] compress: no can.log.zst"
zstd -dcq "$rec/can.log.zst" >"$work/rec.log" || fail "zstd cannot read the recording"
"$bin" export --db "$work/poll.db" --session 1 --format candump -o "$work/archived.log" ||
  fail "the archive's frames do not export"
python3 - "$work" <<'PY' || fail "the archived frames are not the recording's"
import sys
w = sys.argv[1]
def frames(p):
    out = []
    for l in open(p):
        t, iface, fr = l.split()
        out.append((round(float(t.strip("()")) * 1e6), iface, fr.upper()))
    return out
rec, arc = frames(w + "/rec.log"), frames(w + "/archived.log")
lo, hi = arc[0][0], arc[-1][0]
span = [f for f in rec if lo <= f[0] <= hi]
print("recording: %d frames (%d in the session's span); archive: %d frames" %
      (len(rec), len(span), len(arc)))
assert len(arc) > 500, "too few frames archived"
assert arc == span, "first difference at %d" % next(
    (i for i, (a, b) in enumerate(zip(arc, span)) if a != b), min(len(arc), len(span)))
# replay --db put the same frames on the bus, in order, at 20 times their pace
rep = frames(w + "/replayed.log")
took, want = (rep[-1][0] - rep[0][0]) / 1e6, (hi - lo) / 1e6 / 20
print("replay --db: %d frames seen on vcan0 over %.2f s (the session's %.1f s / 20 = %.2f s)" %
      (len(rep), took, (hi - lo) / 1e6, want))
assert [f[2] for f in rep] == [f[2] for f in arc], "the replayed frames are not the archive's"
assert abs(took - want) < 0.1 * want + 0.2, "replayed over %.2f s, not %.2f" % (took, want)
PY

python3 - "$work" <<'PY' || fail "OBD-II poller checks"
import sqlite3, sys
w = sys.argv[1]
ecu, t0 = [], None
for line in open(w + "/ecu.txt"):
    p = line.split()
    if p[0] == "start":
        t0 = float(p[1])
    else:
        ecu.append((float(p[0]) - t0, p[1], int(p[2], 16)))
marks = {}
for line in open(w + "/marks.txt"):
    k, v = line.split()
    marks[k] = float(v) - t0
def count(lo, hi, pid=None):
    return sum(1 for t, i, p in ecu if lo <= t < hi and (pid is None or p == pid))
bad = []
r0c, r0d = count(5, 20, 0x0C) / 15.0, count(5, 20, 0x0D) / 15.0
print("rates while answering: 0C %.2f/s, 0D %.2f/s" % (r0c, r0d))
if abs(r0c - 10) > 1.0 or abs(r0d - 5) > 0.5:
    bad.append("rates %.2f and %.2f per second, not 10 and 5" % (r0c, r0d))
silent = count(20.5, 40)
print("requests while the ECU was silent (19.5 s): %d (full rate: %d)" % (silent, 15 * 19.5))
if silent >= 30:
    bad.append("%d requests to a silent ECU: no backoff" % silent)
back = count(55, 60, 0x0C) / 5.0
print("0C rate 15-20 s after the ECU answers again: %.2f/s" % back)
if abs(back - 10) > 1.0:
    bad.append("the rate did not come back: %.2f/s" % back)
f = marks["foreign"]
# the foreign request itself is logged too (at about f); the daemon's next is 5 s later
quiet = count(f + 0.5, f + 4.8)
after = [t for t, i, p in ecu if t > f + 0.5 and t < marks.get("passive", 1e9)]
print("requests 0.5-4.8 s after another tester's: %d; the next at +%.2f s" %
      (quiet, (after[0] - f) if after else float("nan")))
if quiet != 0 or not after or not (4.8 <= after[0] - f <= 6.5):
    bad.append("no yield to the other tester")
db = sqlite3.connect(w + "/poll.db")
mono_off = None
# (0D's own column: speed_mps falls back to the rpm through the gearing where 0D is stale and
# 0C is not, as it should; seen on a loaded host right after the ECU answered again)
rows = db.execute("SELECT mono_ns, motor_rpm, bus_speed_mps FROM samples ORDER BY mono_ns").fetchall()
n_rpm = close = worst = worst_v = n_v = close_v = 0
for ns, rpm, v in rows:
    t = ns / 1e9 - t0
    if rpm is not None:
        n_rpm += 1
        e = abs(rpm - (800 + 20 * t))
        close += e <= 3.0
        worst = max(worst, e)
    # (speed is held up to 2 s after its last sample, the GPS's staleness: compared while
    # the ECU answers, i.e. where rpm is fresh)
    if v is not None and rpm is not None and t > 1:
        e = abs(v * 3.6 - (t % 100))
        n_v += 1
        close_v += e <= 1.5
        worst_v = max(worst_v, e)
print("archive: %d rows, %d with rpm, %d within 3 rpm of the ECU's; worst %.2f rpm "
      "(a value held after the last answer: 20 rpm/s); speed: %d of %d within 1.5 km/h, "
      "worst %.2f km/h" % (len(rows), n_rpm, close, worst, close_v, n_v, worst_v))
# rows after an ECU's last answer hold it while fresh (up to 0.6 s: 12 rpm here);
# speed is a staircase of whole km/h, interpolated between steps
if n_rpm < 0.7 * 10 * 55 or close < 0.97 * n_rpm or worst > 13.0 or \
        close_v < 0.97 * n_v or worst_v > 3.5:
    bad.append("archived values differ from the ECU's")
ev = {n for (n,) in db.execute("SELECT DISTINCT name FROM events")}
for e in ("obd_silent", "obd_answering", "obd_yield"):
    if e not in ev:
        bad.append("no %s event (have %s)" % (e, sorted(ev)))
off = sqlite3.connect(w + "/offline.db")
live_rpm = {ns: r for ns, r in db.execute("SELECT mono_ns, motor_rpm FROM samples WHERE motor_rpm IS NOT NULL")}
off_rpm = {ns: r for ns, r in off.execute("SELECT mono_ns, motor_rpm FROM samples WHERE motor_rpm IS NOT NULL")}
common = set(live_rpm) & set(off_rpm)
diff = max((abs(live_rpm[k] - off_rpm[k]) for k in common), default=1e9)
print("recording ingested offline: %d rpm rows (live %d), %d at the same times, worst difference %.3f" %
      (len(off_rpm), len(live_rpm), len(common), diff))
# live decides a row 50 ms after its time: one sample may be missing there (0.1 s: 2 rpm,
# plus the 0.25 rpm step of PID 0C: seen 2.20 and 2.27 at a session's first row and where the
# ECU came back, on a loaded host)
if len(common) < 0.95 * len(live_rpm) or diff > 2.5:
    bad.append("the recording does not decode to the live rows")
pa, pe = marks["passive"], marks["passiveend"]
seen = count(pa - 0.2, pe)
print("passive: the ECU saw %d requests while another tester sent 40" % seen)
if seen != 40:
    bad.append("passive mode: %d requests on the bus, 40 sent by the other tester" % seen)
pdb = sqlite3.connect(w + "/passive.db")
prpm = pdb.execute("SELECT count(*) FROM samples WHERE motor_rpm IS NOT NULL").fetchone()[0]
print("passive archive: %d rows with rpm" % prpm)
if prpm < 20:
    bad.append("passive mode decoded nothing")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
PY
echo "PASS: OBD-II poller in UML"
