#!/usr/bin/env bash
# The live path on a real kernel (issue 5): inside User-Mode Linux (the host kernel has no CAN;
# see docs/daemon.md), vcan0, a mosquitto broker, a real gpsd reading a pty, evtelemd, and
# `evtelem replay` of a generated bundle (with a hidden heater the live residual loop must
# name). The archive evtelemd writes must match an offline `evtelem ingest` of the same bundle:
# one session, the same distance and energy, the same aligned speed, power and model power row
# by row within the timing tolerance of a live system (the GPS's points interpolated, not held).
# Usage: test_live_uml.sh BUILD_DIR. Exit 77 (skip, said loudly) only where UML cannot start.
set -u
build=$(cd "$1" && pwd)
bin=$build/evtelem
daemon=$build/evtelemd
skip() { echo "SKIP (loud): $*" >&2; exit 77; }
command -v linux.uml >/dev/null || skip "linux.uml not installed (apt-get install user-mode-linux)"
mods=$(ls -d /usr/lib/uml/modules/*/kernel 2>/dev/null | head -1)
[ -n "$mods" ] && [ -f "$mods/drivers/net/can/vcan.ko" ] || skip "the UML kernel has no vcan module"
for t in insmod mosquitto gpsd; do command -v $t >/dev/null || skip "$t not installed"; done

work=$(mktemp -d /tmp/evtelem-uml.XXXXXX)
trap '[ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; [ -f "$work/guest.log" ] && tail -30 "$work/guest.log" >&2; exit 1; }

# A 200 s drive (CAN 10 Hz, GPS 5 Hz, wind 1 Hz; the GPS logger's clock +2.5 s off) with an
# undeclared 3 kW heater, which the daemon's live residual loop must name (model/effect; the
# loop's guard rails need that much on so short a drive: a 1.5 kW one takes ~20 min, the sample's)
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 11 \
  --duration 200 --effect accessory=3 --bundle "$work/bundle" >/dev/null 2>&1 || fail "synth"
"$bin" ingest "$work/bundle" --db "$work/offline.db" --no-progress >"$work/offline.txt" 2>&1 ||
  fail "offline ingest: $(cat "$work/offline.txt")"
off=$(sed -n 's/.*GPS clock offset \([-+0-9.]*\) s.*/\1/p' "$work/offline.txt")
[ -n "$off" ] || fail "no offset in the offline summary"

cat >"$work/evtelemd.conf" <<CONF
[daemon]
database = $work/live.db
vehicle = vw-beetle
vehicle_id = beetle
[session]
stop_after_s = 5
[can]
interfaces = vcan0
[gpsd]
host = 127.0.0.1
port = 2947
[serial]
path = $work/wind
baud = 4800
[mqtt]
host = 127.0.0.1
port = 1883
[residual]
interval_s = 185
min_session_s = 120
[set]
battery.pack = calb-100
battery.series = 44
CONF
"$daemon" -n -c "$work/evtelemd.conf" >/dev/null || fail "evtelemd -n rejects the configuration"

cat >"$work/guest.sh" <<GUEST
#!/bin/sh
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
exec >"$work/guest.log" 2>&1
: >"$work/guest.started" # the host tells a UML that never started from a guest that failed
mount -t proc proc /proc; mount -t sysfs sys /sys
mkdir -p /dev/pts; mount -t devpts devpts /dev/pts
mount -t tmpfs tmpfs /run; mount -t tmpfs tmpfs /var/run 2>/dev/null
M=$mods
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  insmod \$M/\$m || echo "insmod \$m failed"
done
ip link set lo up
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "NO VCAN"
mosquitto -p 1883 >"$work/mosquitto.log" 2>&1 &
# mosquitto_sub does not retry its first connection: wait until the broker takes a client
for i in \$(seq 100); do mosquitto_pub -h 127.0.0.1 -p 1883 -t evtelem-probe -n 2>/dev/null && break; sleep 0.1; done
mosquitto_sub -h 127.0.0.1 -p 1883 -t 'evtelem/#' -v >"$work/mqtt.txt" 2>&1 &
$bin replay "$work/bundle" --can vcan0 --gps-pty "$work/gps" --wind-pty "$work/wind" \
  --gps-offset $off --start-delay 4 >"$work/replay.txt" 2>&1 &
rp=\$!
# gpsd opens the pty once: wait until the replayer has made it (its start is slow in UML)
for i in \$(seq 100); do [ -e "$work/gps" ] && break; sleep 0.1; done
gpsd -N -n -S 2947 "$work/gps" >"$work/gpsd.log" 2>&1 &
gp=\$!
$daemon -c "$work/evtelemd.conf" -v >"$work/daemon.log" 2>&1 &
dp=\$!
wait \$rp
sleep 8    # the session closes after 5 s without activity
kill -TERM \$dp; wait \$dp; echo "daemon exit \$?" >"$work/daemon.rc"
kill \$gp; sleep 0.3; kill %2 2>/dev/null; kill %1 2>/dev/null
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
grep -q "NO VCAN\|failed" "$work/guest.log" && fail "vcan could not be set up in UML"
grep -q "daemon exit 0" "$work/daemon.rc" || fail "evtelemd did not stop cleanly: $(tail "$work/daemon.log")"

python3 - "$work" <<'PY' || fail "the live archive does not match the offline ingest (daemon log: $(tail -5 "$work/daemon.log"))"
import sqlite3, sys, json, bisect
w = sys.argv[1]
live, off = sqlite3.connect(w + "/live.db"), sqlite3.connect(w + "/offline.db")
ls = live.execute("SELECT id, end_mono_ns, summary, boot_id, source FROM sessions").fetchall()
assert len(ls) == 1 and ls[0][1] is not None, ("live sessions", ls)
assert ls[0][3] and ls[0][4] == "live", ls
sl, so = json.loads(ls[0][2]), json.loads(off.execute("SELECT summary FROM sessions").fetchone()[0])
print("live", sl); print("offline", so)
for k, tol in (("distance_km", 0.02), ("energy_measured_kwh", 0.03), ("energy_model_kwh", 0.03)):
    assert abs(sl[k] - so[k]) <= tol * abs(so[k]), (k, sl[k], so[k])
def rows(db):
    return db.execute("SELECT s.mono_ns / 1e9, s.speed_mps, s.power_kw, m.power_kw FROM samples s "
                      "JOIN model m USING (session, mono_ns) ORDER BY s.mono_ns").fetchall()
rl, ro = rows(live), rows(off)
assert abs(len(rl) - len(ro)) <= 0.03 * len(ro), (len(rl), len(ro))
# the two timelines differ by a constant: find it from the first time the car moves
def t_move(r): return next(x[0] for x in r if x[1] is not None and x[1] > 2.0)
dt = t_move(rl) - t_move(ro)
to = [x[0] for x in ro]
n = bad_v = bad_p = 0
for t, v, p, mp in rl:
    i = bisect.bisect_left(to, t - dt - 0.05)
    if i >= len(ro) or abs(ro[i][0] - (t - dt)) > 0.051 or v is None or ro[i][1] is None:
        continue
    n += 1
    bad_v += abs(v - ro[i][1]) > 1.0          # m/s: timing of a live system within ~0.2 s
    if p is not None and ro[i][2] is not None:
        bad_p += abs(p - ro[i][2]) > max(3.0, 0.25 * abs(ro[i][2]))
print("rows live %d offline %d compared %d, speed off %d, power off %d" % (len(rl), len(ro), n, bad_v, bad_p))
assert n >= 0.9 * len(ro) and bad_v <= 0.05 * n and bad_p <= 0.05 * n
# the model row by row: a point between two GPS fixes is interpolated as offline, not held (a
# held 5 Hz fix on the 10 Hz grid made the speed a staircase, 803 of 1556 moving rows equal to
# the one before against offline's 50, and the model's power alternate, median row difference
# 0.99 kW, energy +6 %; interpolated: 50 rows, 0.015 kW, +0.15 %)
dm = sorted(abs(mp - ro[i][3]) for t, v, p, mp in rl
            for i in [bisect.bisect_left(to, t - dt - 0.05)]
            if i < len(ro) and abs(ro[i][0] - (t - dt)) <= 0.051 and mp is not None and ro[i][3] is not None)
def stairs(r):
    return sum(1 for a, b in zip(r, r[1:]) if a[1] is not None and b[1] is not None and b[1] > 1.0 and a[1] == b[1])
print("model power, live minus offline row by row: median %.3f kW, p90 %.3f kW; speed equal to the "
      "row before while moving: live %d, offline %d; model energy live %.4f offline %.4f kWh (%+.2f %%)"
      % (dm[len(dm) // 2], dm[int(0.9 * len(dm))], stairs(rl), stairs(ro), sl["energy_model_kwh"],
         so["energy_model_kwh"], 100.0 * (sl["energy_model_kwh"] / so["energy_model_kwh"] - 1.0)))
assert dm[len(dm) // 2] < 0.3, "the model's power is not offline's row by row (held GPS fixes?)"
assert stairs(rl) <= stairs(ro) + 0.05 * len(ro), "the live speed is a staircase (held GPS fixes)"
# every source arrived: GPS through gpsd (position, trusted UTC), wind through the pty
full = live.execute("SELECT count(lat), count(utc_s), count(wind_u_mps), count(pack_v), count(*) "
                    "FROM samples").fetchone()
print("live rows with position %d, utc %d, wind %d, pack voltage %d of %d" % full)
assert min(full[:4]) >= 0.9 * full[4], full
# MQTT: a snapshot a second, the summary, status online then offline (retained, the last word)
msgs = open(w + "/mqtt.txt").read().splitlines()
snaps = [m for m in msgs if m.startswith("evtelem/beetle/snapshot ")]
assert len(snaps) >= 0.95 * len(rl) / 10, len(snaps)
js = json.loads(snaps[len(snaps) // 2].split(" ", 1)[1])
assert js["session"] == 1 and js["speed_mps"] is not None and js["lat"] is not None, js
assert any(m.startswith("evtelem/beetle/session/1/summary ") for m in msgs)
st = [m.split(" ", 1)[1] for m in msgs if m.startswith("evtelem/beetle/status ")]
assert st and st[0] == "online" and st[-1] == "offline", st
print("mqtt: %d snapshots, status %s" % (len(snaps), st))
# the live residual loop found the hidden heater: named as the accessory within 0.75 kW, or,
# where 3 minutes of drive cannot tell a constant load from a rolling force, the effect it
# names is reported ambiguous with the accessory (model/loop.h); either way the prediction of
# the held-out part improves, and the JSON has the loop's keys
eff = [json.loads(m.split(" ", 1)[1]) for m in msgs if m.startswith("evtelem/beetle/model/effect ")]
print("model/effect:", eff)
assert eff, "no model/effect"
e = eff[-1]
assert (e["effect"] == "accessory" and abs(e["value"] - 3.0) < 0.75) or \
       (e["effect"] is not None and e["ambiguous_with"] == "accessory"), e
assert e["after"]["power_rmse_kw"] < e["before"]["power_rmse_kw"], e
assert abs(e["after"]["energy_error_pct"]) < abs(e["before"]["energy_error_pct"]), e
assert [x["effect"] for x in e["effects"]][:1] == [e["effect"]], e
ev = live.execute("SELECT count(*) FROM events WHERE name = 'effect'").fetchone()[0]
assert ev >= 1, ev
PY
echo "live UML test: ok ($(grep -c ' ' "$work/mqtt.txt") MQTT messages; $(tail -1 "$work/replay.txt"))"
