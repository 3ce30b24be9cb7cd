#!/usr/bin/env bash
# The faults a car produces, on a real kernel (User-Mode Linux), against a running evtelemd fed
# by `evtelem replay` (CAN on vcan0, GPS through a real gpsd on a pty) and a fake anemometer on
# a pty (wind_pty.py). In order, with the daemon running throughout unless said:
#   error frames on vcan0 (bus-off stored as an event, the daemon goes on);
#   ip link set down / up, and ip link del / add (CAN frames decoded again within 2 s);
#   gpsd killed and restarted (the gpsd source reconnects, fixes come back);
#   the serial pty closed and created again (the serial source reopens, wind comes back);
#   the clock stepped by -1 h and then +10 years (clock_step events; aligned rows unchanged);
#   the broker stopped for 60 s (nothing lost at QoS 1: every snapshot of the session arrives);
#   kill -9 of the daemon and a restart (integrity_check ok, the orphan session closed, no
#   duplicate rows);
#   a burst with cangen -g 0 on a quiet bus (frames received + drops reported == sent, exactly).
# Usage: test_faults_uml.sh BUILD_DIR TESTS_DIR. Exit 77 (skip, loudly) only where UML cannot run.
set -u
build=$(cd "$1" && pwd)
here=$(cd "$2" && pwd)
bin=$build/evtelem
daemon=$build/evtelemd
skip() { echo "SKIP (loud): $*" >&2; exit 77; }
command -v linux.uml >/dev/null || skip "linux.uml not installed (apt-get install user-mode-linux)"
mods=$(ls -d /usr/lib/uml/modules/*/kernel 2>/dev/null | head -1)
[ -n "$mods" ] && [ -f "$mods/drivers/net/can/vcan.ko" ] || skip "the UML kernel has no vcan module"
for t in insmod mosquitto gpsd cangen cansend; do command -v $t >/dev/null || skip "$t not installed"; done

work=$(mktemp -d /tmp/evtelem-faults.XXXXXX)
trap '[ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; for f in guest.log daemon.log; do [ -f "$work/$f" ] && { echo "--- $f" >&2; tail -25 "$work/$f" >&2; }; done; exit 1; }

"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 9 \
  --duration 300 --gps-offset 0 --bundle "$work/bundle" >/dev/null 2>&1 || fail "synth"

cat >"$work/evtelemd.conf" <<CONF
[daemon]
database = $work/live.db
vehicle_id = beetle
[session]
stop_after_s = 600
[can]
interfaces = vcan0
[gpsd]
host = 127.0.0.1
[serial]
path = $work/wind
[mqtt]
host = 127.0.0.1
[set]
battery.pack = calb-100
battery.series = 44
CONF
# The broker stays the user it was started as: dropped to "mosquitto" it cannot write
# persistence_location here and saves nothing (field notes), so the subscriber's session and its
# queued messages died with the broker, and the check of step 7 raced the subscriber's
# reconnect against the daemon's.
cat >"$work/mosquitto.conf" <<CONF
listener 1883 127.0.0.1
allow_anonymous true
persistence true
persistence_location $work/
autosave_interval 1
max_queued_messages 0
user $(id -un)
CONF

cat >"$work/guest.sh" <<GUEST
#!/bin/bash
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
exec >"$work/guest.log" 2>&1
: >"$work/guest.started" # the host tells a UML that never started from a guest that failed
mount -t proc proc /proc; mount -t sysfs sys /sys
mkdir -p /dev/pts; mount -t devpts devpts /dev/pts
mount -t tmpfs tmpfs /run
M=$mods
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  insmod \$M/\$m || echo "insmod \$m failed"
done
ip link set lo up
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "NO VCAN"
# marks on the daemon's clock without starting a process (python takes ~1 s to start in UML):
# /proc/uptime is CLOCK_BOOTTIME, equal to CLOCK_MONOTONIC here (nothing suspends), 10 ms steps
mark() { read -r up _ </proc/uptime; echo "\$1 \$up" >>"$work/marks.txt"; }
start_daemon() { $daemon -c "$work/evtelemd.conf" -v >>"$work/daemon.log" 2>&1 & dp=\$!; }
mosquitto -c "$work/mosquitto.conf" >>"$work/mosquitto.log" 2>&1 & bp=\$!
# mosquitto_sub does not retry its first connection: wait until the broker takes a client (a
# C client starts fast in UML, python takes ~1 s; the wait is marked)
mark brokerwait
for i in \$(seq 100); do mosquitto_pub -h 127.0.0.1 -p 1883 -t evtelem-probe -n 2>/dev/null && break; sleep 0.1; done
mark broker
mosquitto_sub -h 127.0.0.1 -c -i evtelem-faults -q 1 -t 'evtelem/#' -v >"$work/mqtt.txt" 2>&1 &
$bin replay "$work/bundle" --can vcan0 --gps-pty "$work/gps" --start-delay 3 >"$work/replay.txt" 2>&1 & rp=\$!
python3 $here/integration/wind_pty.py "$work/wind" & wp=\$!
# gpsd opens the pty once: wait until the replayer has made it (its start is slow in UML)
for i in \$(seq 100); do [ -e "$work/gps" ] && break; sleep 0.1; done
gpsd -N -n -S 2947 "$work/gps" >>"$work/gpsd.log" 2>&1 & gp=\$!
start_daemon
sleep 10
# 1. error frames: bus-off, then a controller problem
mark errframes
cansend vcan0 20000040#0000000000000000; cansend vcan0 20000004#0004000000000000
sleep 2
# 2. link down and up: the same socket works again
ip link set vcan0 down; sleep 1; mark up; ip link set vcan0 up
sleep 3
# 3. the interface removed and added again: a new socket, by name
mark del; ip link del dev vcan0; sleep 1; mark readd; ip link add dev vcan0 type vcan; ip link set up vcan0
sleep 4
# 4. gpsd killed and restarted
mark gpsdkill; kill \$gp; wait \$gp; sleep 2; mark gpsd; gpsd -N -n -S 2947 "$work/gps" >>"$work/gpsd.log" 2>&1 & gp=\$!
sleep 8
# 5. the anemometer unplugged and plugged in again
mark serial; kill -USR1 \$wp
sleep 6
# 6. clock steps (CLOCK_REALTIME only; the rows run on CLOCK_MONOTONIC)
mark clock; date -s '-1 hour' >/dev/null; sleep 3; date -s '+10 years' >/dev/null; sleep 3; mark clockend
# 7. the broker away for 60 s
mark brokerdown; kill \$bp; wait \$bp; sleep 60; mosquitto -c "$work/mosquitto.conf" >>"$work/mosquitto.log" 2>&1 & bp=\$!; mark brokerup
sleep 12
# 8. the replay ends; kill -9 and a restart as systemd would
kill \$rp; wait \$rp; sleep 1
mark kill9; kill -9 \$dp; wait \$dp; start_daemon
sleep 4
# 9. a burst on the quiet bus, then one more frame (drop counts arrive with the next frame)
mark burst
cangen vcan0 -g 0 -n 20000 -e -I 18FF10EF -L 8 -D i >"$work/cangen.txt" 2>&1
echo "cangen exit \$?" >>"$work/cangen.txt"
sleep 0.5; cansend vcan0 18FF10EF#0000000000000000
sleep 21   # a health message (every 10 s) after the last frame
kill -TERM \$dp; wait \$dp; echo "daemon exit \$?" >"$work/daemon.rc"
sleep 1
kill \$wp \$gp; kill %2 2>/dev/null; sleep 0.5; kill \$bp
echo done >"$work/guest.done"
poweroff -f
GUEST
chmod +x "$work/guest.sh"
timeout 900 linux.uml mem=768M root=/dev/root rootfstype=hostfs rootflags=/ rw \
  init="$work/guest.sh" con=null con0=fd:0,fd:1 </dev/null >"$work/console.txt" 2>&1
[ -f "$work/guest.done" ] || {
  # a skip only when the guest's init never ran and the kernel did not even boot; a guest
  # that started (even one that wrote nothing) and did not finish is a failure
  [ -f "$work/guest.started" ] || grep -q "Linux version\|Kernel panic\|as init process" "$work/console.txt" ||
    skip "UML did not start: $(tail -3 "$work/console.txt")"
  [ -f "$work/guest.started" ] || fail "UML booted but did not run the guest: $(tail -5 "$work/console.txt")"
  fail "the guest did not finish"; }
grep -q "NO VCAN\|insmod .* failed" "$work/guest.log" && fail "vcan could not be set up in UML"
grep -q "daemon exit 0" "$work/daemon.rc" || fail "evtelemd did not stop cleanly"

python3 - "$work" <<'PY' || fail "a fault was not handled (see above)"
import json, sqlite3, sys
w = sys.argv[1]
marks = {}
for ln in open(w + "/marks.txt"):
    k, v = ln.split()
    marks[k] = float(v)
db = sqlite3.connect(w + "/live.db")
ok = True
def check(cond, what):
    global ok
    print(("ok   " if cond else "FAIL ") + what)
    ok &= bool(cond)
ev = db.execute("SELECT session, mono_ns / 1e9, name, detail FROM events ORDER BY mono_ns").fetchall()
def first(name, after, src=None):
    for s, t, n, d in ev:
        if n == name and t >= after and (src is None or (d and src in d)):
            return t
    return None
check(db.execute("PRAGMA integrity_check").fetchone()[0] == "ok", "integrity_check after kill -9")
# 1
t = first("bus_off", marks["errframes"])
check(t is not None, "bus-off error frame stored as an event")
check(first("controller_problem", marks["errframes"]) is not None, "controller problem stored")
# 2: after `up`, CAN frames are decoded again (can_up comes with the first frame) within 2 s
t = first("can_up", marks["up"])
check(t is not None and t - marks["up"] < 2.0, "link down/up: frames again after %.2f s" % ((t or 1e9) - marks["up"]))
# 3: ip link del/add: the source re-created by name within 2 s of the interface coming back.
# The interface is away for 1 s (sleep 1) plus the time ip takes; measured on the daemon's own
# clock from its source_lost event (the guest's shell marks disagree with it by ~0.1 s)
tl = first("source_lost", marks["up"], "can:vcan0")
t = first("source_open", (tl or 1e9), "can:vcan0")
# (the loss is seen up to 0.5 s late, by the index check, when no frame is in flight). `ip link
# del` itself can take over a second in a loaded UML, so the time away is measured between two
# marks (marks and events are not compared: they disagree by up to 0.4 s under load); the
# bound adds the backoff's 1 s cap and 1 s for the detection, `ip link add` and `up`.
away = marks["readd"] - marks["del"]
check(tl is not None and t is not None and 0.0 < t - tl < away + 2.0,
      "link del/add: lost, reopened %.2f s later (away %.2f s)" % ((t or 1e9) - (tl or 0), away))
# 4
t = first("source_open", marks["gpsd"], "gpsd")
# (lost after the kill: gpsd may take over a second to exit in a loaded UML)
check(first("source_lost", marks["gpsdkill"], "gpsd") is not None and t is not None,
      "gpsd restart: lost and reconnected (%.2f s after the restart)" % ((t or 1e9) - marks["gpsd"]))
n = db.execute("SELECT count(lat) FROM samples WHERE mono_ns > ? AND mono_ns < ?",
               (int((marks["gpsd"] + 4) * 1e9), int(marks["serial"] * 1e9))).fetchone()[0]
check(n > 20, "fixes after the gpsd restart (%d rows)" % n)
# 5
t = first("source_open", marks["serial"] + 0.5, "serial:")
check(first("source_lost", marks["serial"], "serial:") is not None and t is not None,
      "serial unplugged and reopened (%.2f s)" % ((t or 1e9) - marks["serial"]))
n = db.execute("SELECT count(wind_u_mps) FROM samples WHERE mono_ns > ? AND mono_ns < ?",
               (int((t or 1e9) * 1e9), int(marks["clock"] * 1e9))).fetchone()[0]
check(n > 10, "wind after the replug (%d rows)" % n)
# 6: two clock steps stored; the aligned rows keep their 0.1 s grid through them
steps = [json.loads(d)["step_s"] for s, t, n, d in ev if n == "clock_step" and t >= marks["clock"]]
check(len(steps) >= 2 and steps[0] < -3500 and steps[1] > 3.1e8, "clock steps stored: %s" % steps)
ts = [r[0] for r in db.execute("SELECT mono_ns FROM samples WHERE mono_ns BETWEEN ? AND ? ORDER BY mono_ns",
      (int((marks["clock"] - 2) * 1e9), int((marks["clockend"] + 2) * 1e9)))]
gaps = [b - a for a, b in zip(ts, ts[1:])]
check(len(ts) > 80 and all(g == 100000000 for g in gaps), "rows unchanged by the clock steps (%d rows, grid kept)" % len(ts))
# 7: every snapshot of the first session arrived, through a 60 s outage (and the kill -9: a
# snapshot committed but not yet acknowledged is sent by the restarted daemon). A snapshot goes
# with every 10th row of a session; mono_s names its row.
sess = db.execute("SELECT id, end_mono_ns, summary, state FROM sessions ORDER BY id").fetchall()
rows1 = [r[0] for r in db.execute("SELECT mono_ns FROM samples WHERE session = ? ORDER BY mono_ns",
                                  (sess[0][0],))]
want = {round(rows1[i] / 1e9, 3) for i in range(0, len(rows1), 10)}
got, n_msgs = set(), 0
for ln in open(w + "/mqtt.txt", errors="replace"):
    if ln.startswith("evtelem/beetle/snapshot "):
        j = json.loads(ln.split(" ", 1)[1])
        if j["session"] == sess[0][0]:
            got.add(j["mono_s"])
            n_msgs += 1
check(got == want, "broker away 60 s: %d of %d snapshots of session %d arrived (%d messages: at "
      "least once), none unknown" % (len(got & want), len(want), sess[0][0], n_msgs))
# 8: the session a kill -9 left open is closed by the next start at its last row, as
# interrupted (the burst after the restart lasts under the 3 s a session needs to start: no
# new session)
check(sess[0][1] == rows1[-1] and sess[0][3] == "interrupted" and "later start" in sess[0][2],
      "kill -9: the orphan session closed at its last row by the restart, as interrupted "
      "(%s, %s)" % (sess[0][3], sess[0][2][:120]))
check(db.execute("SELECT count(*) FROM outbox").fetchone()[0] == 0, "outbox empty at the end")
dup = db.execute("SELECT count(*) - count(DISTINCT session || ':' || mono_ns) FROM samples").fetchone()[0]
check(dup == 0, "no duplicate rows")
# 9: the last health message counts every frame of the burst: received + dropped == sent
health = [json.loads(l.split(" ", 1)[1]) for l in open(w + "/mqtt.txt", errors="replace")
          if l.startswith("evtelem/beetle/health ")]
h = health[-1]
cg = open(w + "/cangen.txt").read()
check("cangen exit 0" in cg, "cangen ran: " + cg.strip().replace("\n", " | ")[-80:])
got = h["can_frames"] + h["can_drops"]
check(got == 20001, "burst: %d received + %d dropped = %d of 20001 sent" % (h["can_frames"], h["can_drops"], got))
sys.exit(0 if ok else 1)
PY
echo "UML fault tests: ok"
