#!/usr/bin/env bash
# evtelemd on this host, without CAN (the host kernel has none: the CAN source must keep
# retrying, not fail): GPS from a real gpsd on a pty and wind on a pty, both fed by
# `evtelem replay`, MQTT to a private broker. Runs in the plain and the ASan/UBSan builds, so
# the loop, the gpsd and serial sources and SIGHUP run under the sanitizers (the UML tests use
# the plain build). Checks: READY=1 on a notify socket, a session with GPS and wind rows and
# snapshots, SIGHUP reloads, a configuration error names file:line, SIGTERM exits 0, and the
# recorded bundle ([record] dir) ingests again to the same drive.
# Usage: test_daemon_host.sh BUILD_DIR SOURCE_DIR
set -u
build=$(cd "$1" && pwd)
src=$(cd "$2" && pwd)
for t in mosquitto mosquitto_sub gpsd; do
  command -v $t >/dev/null || { echo "SKIP (loud): $t not installed (.ci/deps installs it)" >&2; exit 77; }
done
tmp=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for f in daemon.log gpsd.log replay.txt; do echo "--- $f" >&2; tail -15 "$tmp/$f" >&2; done; exit 1; }
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
mport=$(free_port); gport=$(free_port)

printf 'listener %s 127.0.0.1\nallow_anonymous true\n' "$mport" >"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 & pids+=($!)
sleep 0.3
mosquitto_sub -h 127.0.0.1 -p "$mport" -t 'evtelem/#' -v >"$tmp/mqtt.txt" 2>&1 & pids+=($!)
cat >"$tmp/d.conf" <<CONF
[daemon]
database = $tmp/live.db
vehicle_id = host
[can]
interfaces = vcan0
[gpsd]
host = 127.0.0.1
port = $gport
[serial]
path = $tmp/wind
[mqtt]
host = 127.0.0.1
port = $mport
[record]
dir = $tmp/rec
[set]
battery.pack = calb-100
battery.series = 44
CONF
"$build/evtelemd" -n -c "$tmp/d.conf" >/dev/null || fail "-n rejects a good configuration"
printf '[daemon]\nvehicle = vw-beetle\ngrid = 10\n' >"$tmp/bad.conf"
out=$("$build/evtelemd" -n -c "$tmp/bad.conf" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | grep -q "bad.conf:3: \[daemon\] grid: unknown key" || fail "bad key: rc $rc, $out"
# [obd]: each mistake named with its line
badobd() { # badobd EXPECTED LINES...
  local want=$1; shift; printf '%s\n' "$@" >"$tmp/obd.conf"
  out=$("$build/evtelemd" -n -c "$tmp/obd.conf" 2>&1); rc=$?
  [ $rc -eq 1 ] && echo "$out" | grep -qF "$want" || fail "[obd] check: want '$want', rc $rc: $out"; }
badobd "obd.conf:4: [obd] mode = poll needs pids" '[can]' 'interfaces = can0' '[obd]' 'mode = poll'
badobd "obd.conf:4: [obd] interface: 'can1' is not one of [can] interfaces" '[can]' 'interfaces = can0' '[obd]' 'mode = passive' 'interface = can1'
badobd "obd.conf:4: [obd] pids: PID 00: not one evtelem decodes" '[can]' 'interfaces = can0' '[obd]' 'pids = 00:1'
badobd "obd.conf:4: [obd] pids: '0C': no rate" '[can]' 'interfaces = can0' '[obd]' 'pids = 0C'
badobd "obd.conf:4: [obd] mode: off, poll or passive" '[can]' 'interfaces = can0' '[obd]' 'mode = active'
printf '[can]\ninterfaces = can0 can1\n[obd]\nmode = poll\ninterface = can1\npids = 0C:10 0D:5\n[gpsd]\nenabled = no\n' >"$tmp/obd.conf"
"$build/evtelemd" -n -c "$tmp/obd.conf" >/dev/null || fail "a good [obd] rejected"

"$build/evtelem" replay "$src/data/sample/beetle-drive" --gps-pty "$tmp/gps" --wind-pty "$tmp/wind" \
  --gps-offset 2.5 --start-delay 2 >"$tmp/replay.txt" 2>&1 & rp=$!; pids+=($rp)
sleep 0.5
gpsd -N -n -S "$gport" "$tmp/gps" >"$tmp/gpsd.log" 2>&1 & pids+=($!)
# a notify socket, to see READY=1 as systemd would
python3 - "$tmp/notify" >"$tmp/notify.txt" 2>&1 <<'PY' & pids+=($!)
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM); s.bind(sys.argv[1])
while True:
    print(s.recv(4096).decode().replace("\n", " "), flush=True)
PY
for i in $(seq 50); do [ -S "$tmp/notify" ] && break; sleep 0.1; done
NOTIFY_SOCKET=$tmp/notify "$build/evtelemd" -c "$tmp/d.conf" -v >"$tmp/daemon.log" 2>&1 & dp=$!
sleep 12
kill -HUP $dp
sleep 10
kill -TERM $dp; wait $dp; drc=$?
kill $rp 2>/dev/null
[ $drc -eq 0 ] || fail "evtelemd exit $drc"
grep -q "READY=1" "$tmp/notify.txt" || fail "no READY=1: [$(cat "$tmp/notify.txt")]"
grep -q "STOPPING=1" "$tmp/notify.txt" || fail "no STOPPING=1"
grep -q "SIGHUP: 3 sources" "$tmp/daemon.log" || fail "SIGHUP did not rebuild the sources"
grep -q "can:vcan0: .*retrying" "$tmp/daemon.log" || fail "the CAN source did not say it retries"
python3 - "$tmp" <<'PY' || fail "archive or MQTT"
import json, sqlite3, sys
t = sys.argv[1]
db = sqlite3.connect(t + "/live.db")
s = db.execute("SELECT id, end_mono_ns, source, boot_id FROM sessions").fetchall()
assert len(s) == 1 and s[0][1] is not None and s[0][2] == "live" and s[0][3], s
n, lat, wind = db.execute("SELECT count(*), count(lat), count(wind_u_mps) FROM samples").fetchone()
print("rows %d, with position %d, with wind %d" % (n, lat, wind))
assert n > 150 and lat > 0.8 * n and wind > 0.8 * n, (n, lat, wind)
msgs = open(t + "/mqtt.txt").read().splitlines()
snaps = [json.loads(m.split(" ", 1)[1]) for m in msgs if m.startswith("evtelem/host/snapshot ")]
assert len(snaps) >= n // 10 - 1 and all(x["session"] == 1 for x in snaps), len(snaps)
assert any(m.startswith("evtelem/host/health ") for m in msgs)
assert msgs and [m for m in msgs if m.startswith("evtelem/host/status ")][-1].endswith("offline")
PY
# the recording is a bundle: ingested again offline it gives the live session's drive
rec=$(ls -d "$tmp"/rec/*/ 2>/dev/null | head -1)
[ -n "$rec" ] && [ -s "$rec/gps.nmea" ] && [ -s "$rec/wind.nmea" ] && [ -f "$rec/bundle.ini" ] ||
  fail "no recording in $tmp/rec"
"$build/evtelem" ingest "$rec" --db "$tmp/rec.db" --split --no-progress >"$tmp/rec.txt" 2>&1 ||
  fail "the recording does not ingest: $(cat "$tmp/rec.txt")"
python3 - "$tmp" <<'PY' || fail "the recording's drive differs from the live one: $(cat "$tmp/rec.txt")"
import json, sqlite3, sys
t = sys.argv[1]
live = json.loads(sqlite3.connect(t + "/live.db").execute("SELECT summary FROM sessions").fetchone()[0])
rec = [json.loads(r[0]) for r in sqlite3.connect(t + "/rec.db").execute("SELECT summary FROM sessions")]
print("live distance %.3f km; recording re-ingested: %s" % (live["distance_km"], [r["distance_km"] for r in rec]))
assert len(rec) == 1 and abs(rec[0]["distance_km"] - live["distance_km"]) <= 0.03 * live["distance_km"] + 0.005
PY
echo "daemon on the host: ok"
