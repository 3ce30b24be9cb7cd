#!/usr/bin/env bash
# evtelemd against a gpsd that sends garbage (issue 19): a server of gpsd's own JSON protocol
# (written here, in Python) answers libgps with TPV reports at 5 Hz, some of them with speed
# +-1e308, latitude 1e308 or -1000, altitude -1e6, track 9999, or a position without a fix
# (mode 1). Nothing of it may reach a row; each refusal is counted in the health topic
# (out_of_range: gpsd.mode, gpsd.latitude, gpsd.speed ...); every message and the session's
# summary are strict JSON. Runs in both builds (the gpsd source under the sanitizers).
# Usage: test_gpsd_garbage.sh BUILD_DIR
set -u
build=$(cd "$1" && pwd)
for t in mosquitto mosquitto_sub python3 sqlite3; do
  command -v $t >/dev/null || { echo "SKIP (loud): $t not installed (.ci/deps installs it)" >&2; exit 77; }
done
tmp=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for f in daemon.log gpsd.log; do echo "--- $f" >&2; tail -20 "$tmp/$f" >&2; done; exit 1; }
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
mport=$(free_port); gport=$(free_port)

printf 'listener %s 127.0.0.1\nallow_anonymous true\n' "$mport" >"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 & pids+=($!)
sleep 0.3
mosquitto_sub -h 127.0.0.1 -p "$mport" -t 'evtelem/#' -F '%t %p' >"$tmp/mqtt.txt" 2>&1 & pids+=($!)

# the fake gpsd: VERSION on connect, then a TPV every 0.2 s; every 7th one garbage, in turn
python3 - "$gport" >"$tmp/gpsd.log" 2>&1 <<'PY' & pids+=($!)
import json, socket, sys, time
srv = socket.socket()
srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
srv.bind(("127.0.0.1", int(sys.argv[1])))
srv.listen(1)
bad = [{"speed": 1e308}, {"lat": 1e308}, {"speed": -1e308}, {"lat": -1000.0},
       {"alt": -1e6, "altMSL": -1e6}, {"track": 9999.0}, {"mode": 1}]
while True:
    c, _ = srv.accept()
    c.sendall(b'{"class":"VERSION","release":"3.22","rev":"test","proto_major":3,"proto_minor":14}\n')
    c.setblocking(False)
    t0, k = time.time(), 0
    try:
        while True:
            try:
                c.recv(4096)
            except BlockingIOError:
                pass
            now = time.time()
            tpv = {"class": "TPV", "device": "/dev/fake", "mode": 3,
                   "time": time.strftime("%Y-%m-%dT%H:%M:%S.000Z", time.gmtime(now)),
                   "lat": 38.9 + k * 1e-5, "lon": -95.2, "alt": 250.0, "altMSL": 250.0,
                   "speed": 12.0, "track": 90.0}
            if k % 7 == 3:
                tpv.update(bad[(k // 7) % len(bad)])
            # (compact, as gpsd writes it: libgps's parser refuses spaces after the colons)
            c.sendall((json.dumps(tpv, separators=(",", ":")) + "\n").encode())
            print(json.dumps(tpv), flush=True)
            k += 1
            time.sleep(0.2)
    except (BrokenPipeError, ConnectionResetError):
        c.close()
PY
sleep 0.5
cat >"$tmp/d.conf" <<CONF
[daemon]
database = $tmp/live.db
vehicle_id = g
[can]
interfaces = evtnone0
[gpsd]
host = 127.0.0.1
port = $gport
[mqtt]
host = 127.0.0.1
port = $mport
CONF
"$build/evtelemd" -c "$tmp/d.conf" -v >"$tmp/daemon.log" 2>&1 & dp=$!; pids+=($dp)
# until a health message has counted every kind of garbage (the fake sends each within 10 s;
# health comes every 10 s): bounded, not a fixed sleep that a loaded machine outruns
for _ in $(seq 120); do
  if grep '/health ' "$tmp/mqtt.txt" 2>/dev/null | tail -1 | grep -q 'gpsd.altitude'; then
    break
  fi
  sleep 0.5
done
kill -TERM $dp
for _ in $(seq 50); do kill -0 $dp 2>/dev/null || break; sleep 0.1; done
kill -0 $dp 2>/dev/null && fail "evtelemd did not stop on SIGTERM"
sleep 0.5
[ -s "$tmp/live.db" ] || fail "no archive"

python3 - "$tmp/mqtt.txt" "$tmp/live.db" <<'PY' || fail "garbage reached the session, or a message is not JSON"
import json, sqlite3, sys
def strict(text, what):
    def no(c):
        raise ValueError("%s: %s is not JSON" % (what, c))
    return json.loads(text, parse_constant=no)
health = None
snapshots = 0
for raw in open(sys.argv[1], "rb"):
    topic, _, payload = raw.decode("utf-8").rstrip("\n").partition(" ")
    if topic.endswith("/status") or "/session/current" in topic:
        continue
    v = strict(payload, topic)
    if topic.endswith("/health"):
        health = v
    if topic.endswith("/snapshot"):
        snapshots += 1
        assert v["speed_mps"] is None or v["speed_mps"] <= 150, v
        assert v["lat"] is None or abs(v["lat"]) <= 90, v
assert health is not None, "no health message"
oor = health["out_of_range"]
for k in ("gpsd.latitude", "gpsd.speed", "gpsd.mode", "gpsd.track", "gpsd.altitude"):
    assert oor.get(k, 0) >= 1, ("%s not counted" % k, oor)
assert health["speed_source"] == "gps", health
assert snapshots >= 5, snapshots
db = sqlite3.connect(sys.argv[2])
n = db.execute("SELECT count(*) FROM samples").fetchone()[0]
assert n >= 50, n
bad = db.execute("SELECT count(*) FROM samples WHERE abs(lat) > 90 OR speed_mps > 150 OR "
                 "speed_mps < 0 OR elevation_m < -1000 OR heading_deg > 360").fetchone()[0]
assert bad == 0, "%d rows hold garbage" % bad
for (s,) in db.execute("SELECT summary FROM sessions WHERE summary IS NOT NULL"):
    strict(s, "summary")
print("ok: %d rows, %d snapshots, refused %s" % (n, snapshots, oor))
PY
echo "gpsd garbage: refused and counted, every message JSON"
