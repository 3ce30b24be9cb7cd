#!/usr/bin/env bash
# test_mqtt: a real mosquitto broker on a free loopback port, stopped for 30 s in the middle of
# a paced replay: every snapshot must arrive at QoS 1 (none lost), the archive must hold each
# aligned sample once, and the outbox must be empty at the end.
# Usage: test_mqtt.sh PATH/TO/evtelem SOURCE_DIR
set -u
bin=$1
src=$2
# a missing tool is a skip (77, which ctest reports as skipped), never a pass
for t in mosquitto mosquitto_sub python3; do
  if ! command -v $t >/dev/null; then
    echo "SKIPPED (loud) test_mqtt: $t is not installed (.ci/deps installs it)" >&2
    exit 77
  fi
done
tmp=$(mktemp -d)
broker=
sub=
hsub=
cleanup() {
  [ -n "$broker" ] && kill "$broker" 2>/dev/null
  [ -n "$sub" ] && kill "$sub" 2>/dev/null
  [ -n "$hsub" ] && kill "$hsub" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
cat >"$tmp/m.conf" <<CONF
listener $port 127.0.0.1
allow_anonymous true
persistence true
persistence_location $tmp/
max_queued_messages 0
CONF
start_broker() { mosquitto -c "$tmp/m.conf" >>"$tmp/broker.log" 2>&1 & broker=$!; sleep 0.5; }
start_broker
mosquitto_sub -h 127.0.0.1 -p "$port" -q 1 -c -i evtelem-test-sub -t 'evtelem/+/snapshot' >"$tmp/sub.txt" 2>/dev/null &
sub=$!
mosquitto_sub -h 127.0.0.1 -p "$port" -t 'evtelem/+/health' >"$tmp/health.txt" 2>/dev/null &
hsub=$!
sleep 0.5

"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 9 \
  --duration 600 --bundle "$tmp/b" >/dev/null || { echo "FAIL: synth"; exit 1; }
"$bin" ingest "$tmp/b" --db "$tmp/a.db" --mqtt "127.0.0.1:$port" --vehicle-id t --speed 10 \
  --no-progress >"$tmp/ingest.txt" 2>&1 &
ingest=$!
sleep 10
kill "$broker"; wait "$broker" 2>/dev/null; broker=
echo "broker stopped for 30 s"
sleep 30
start_broker
wait "$ingest"; rc=$?
sleep 3
kill "$sub"; wait "$sub" 2>/dev/null; sub=
kill "$hsub" 2>/dev/null; wait "$hsub" 2>/dev/null; hsub=
cat "$tmp/ingest.txt"
fail=0
[ "$rc" -eq 0 ] || { echo "FAIL: ingest exit $rc"; fail=1; }
python3 - "$tmp/sub.txt" "$tmp/a.db" <<'PY' || fail=1
import json, sqlite3, sys
ts = [json.loads(l)["ts"] for l in open(sys.argv[1]) if l.strip()]
uniq = sorted(set(ts))
db = sqlite3.connect(sys.argv[2])
samples = db.execute("SELECT count(*), count(DISTINCT mono_ns) FROM samples").fetchone()
outbox = db.execute("SELECT count(*) FROM outbox").fetchone()[0]
print(f"snapshots received {len(ts)}, distinct {len(uniq)}; archive samples {samples}; outbox {outbox}")
ok = len(uniq) == 601 and samples[0] == samples[1] == 6001 and outbox == 0
gaps = [b - a for a, b in zip(uniq, uniq[1:]) if b - a > 1.5]
if gaps: print("gaps:", gaps[:5])
print("mqtt outage:", "1 passed, 0 failed" if ok and not gaps else "0 passed, 1 failed")
sys.exit(0 if ok and not gaps else 1)
PY
# Home Assistant discovery: a second (fast) ingest with --ha-discovery; every retained config
# must name a state topic that holds a retained number and the status topic as availability.
"$bin" ingest "$tmp/b" --db "$tmp/ha.db" --mqtt "127.0.0.1:$port" --vehicle-id "ha car" \
  --ha-discovery --no-progress >/dev/null 2>&1 || { echo "FAIL: ingest --ha-discovery"; fail=1; }
mosquitto_sub -h 127.0.0.1 -p "$port" -t 'homeassistant/#' -t 'evtelem/ha car/#' -F '%t	%p' --retained-only \
  -W 2 >"$tmp/ha.txt" 2>/dev/null
python3 - "$tmp/ha.txt" <<'PY' || fail=1
import json, sys
ret = {}
for l in open(sys.argv[1]):
    t, _, v = l.rstrip("\n").partition("\t")
    ret[t] = v
cfg = {t: json.loads(v) for t, v in ret.items() if t.startswith("homeassistant/sensor/")}
ok = len(cfg) == 6 and ret.get("evtelem/ha car/status") == "offline"
for t, c in cfg.items():
    ok = ok and t.endswith("/config") and "evtelem_ha_car" in t and c["expire_after"] > 0
    ok = ok and c["availability_topic"] == "evtelem/ha car/status"
    try: float(ret[c["state_topic"]])
    except (KeyError, ValueError): ok = False; print("no retained value for", c["state_topic"])
print(f"discovery configs {len(cfg)}:", "1 passed, 0 failed" if ok else "0 passed, 1 failed")
sys.exit(0 if ok else 1)
PY
# health (QoS 0, every 10 s of data): what arrives outside the outage must be complete and
# agree with the bundle counted independently here (frames per second of the CAN log).
python3 - "$tmp/health.txt" "$tmp/b/can.log" <<'PY' || fail=1
import json, sys
msgs = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
t = [float(l.split()[0].strip("()")) for l in open(sys.argv[2]) if l.strip()]
rate = len(t) / 600.0
keys = {"ts", "session", "frames_per_s", "parse_errors", "drops", "outbox_backlog", "clock"}
ok = len(msgs) >= 20 and all(keys <= m.keys() for m in msgs)
ok = ok and all(abs(m["frames_per_s"] - rate) <= 0.01 * rate and m["parse_errors"] == 0
                and m["drops"] == 0 and m["clock"]["source"] == "gps" for m in msgs)
print(f"health messages {len(msgs)} (the outage eats about half), CAN rate {rate:.2f}/s:",
      "1 passed, 0 failed" if ok else "0 passed, 1 failed")
if not ok and msgs: print(msgs[0])
sys.exit(0 if ok else 1)
PY
exit $fail
