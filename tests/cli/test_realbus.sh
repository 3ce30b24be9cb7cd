#!/usr/bin/env bash
# test_realbus (issue 19): true on a real car's own bus, and nothing that leaves the program
# is not JSON. A bundle shaped like a real EV's capture (tests/cli/make_realbus.py: 29-bit ids,
# Intel signals, wheel speed at 30 Hz, the BMS's SOC at 1 Hz that reads 0 until it wakes,
# inverter V and A at 20 Hz with the HV off between drives, frames of the wrong DLC, rpm frames
# past their declared range, no GPS) is ingested while publishing to a private mosquitto; its
# distance, energy and SOC are held against the generator's own integration of the frames;
# every message a subscriber receives, the stored summaries and `sessions --json` are parsed
# strictly (no NaN, no Infinity, UTF-8), also for sessions made to hold non-finite values and
# a name of invalid UTF-8 with escape sequences.
# Usage: test_realbus.sh BUILD_DIR SOURCE_DIR
. "$(dirname "$0")/lib.sh"
src=$2
need python3 mosquitto mosquitto_sub sqlite3

python3 "$src/tests/cli/make_realbus.py" "$tmp/bus" || { bad "the generator failed"; finish; }

# a private broker on a free loopback port, and a subscriber to everything
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
printf 'listener %s 127.0.0.1\nallow_anonymous true\npersistence false\nuser %s\n' "$port" \
  "$(id -un)" >"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 &
broker=$!
on_exit='kill $broker $sub 2>/dev/null'
sub=
for _ in $(seq 20); do
  rc=0; mosquitto_sub -h 127.0.0.1 -p "$port" -t x -W 1 -C 1 >/dev/null 2>&1 || rc=$?
  [ "$rc" -eq 27 ] && break
  sleep 0.2
done
# (-N: the payload alone, one per line; a payload holds no newline)
mosquitto_sub -h 127.0.0.1 -p "$port" -q 1 -t 'evtelem/#' -F '%t %p' >"$tmp/sub.txt" 2>&1 &
sub=$!
sleep 0.5

ingest() { # ingest BUNDLE DB [ARGS...]: with MQTT
  local b=$1 db=$2
  shift 2
  "$bin" ingest "$b" --db "$db" --mqtt "127.0.0.1:$port" --vehicle-id rb --no-progress "$@" \
    >"$tmp/ingest.out" 2>"$tmp/ingest.err"
}

ingest "$tmp/bus" "$tmp/bus.db" && ok || bad "ingest of the real-bus bundle: $(cat "$tmp/ingest.err")"
# the summary against the frames (the generator's integration), and against its own rows
python3 - "$tmp/bus.db" "$tmp/bus/expect.json" <<'PY' && ok || bad "real bus: the session is not what its bus said"
import json, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
want = json.load(open(sys.argv[2]))
s = json.loads(db.execute("SELECT summary FROM sessions WHERE id = 1").fetchone()[0])
err = []
def near(what, got, exp, rel):
    if got is None or abs(got - exp) > rel * abs(exp):
        err.append("%s %s, expected %.4f within %g %%" % (what, got, exp, 100 * rel))
near("energy_measured_kwh", s["energy_measured_kwh"], want["energy_kwh"], 0.02)
near("distance_km", s["distance_km"], want["distance_km"], 0.03)
for k in ("soc_start_pct", "soc_end_pct"):
    if s[k] != want["soc_pct"]:
        err.append("%s %s: not the BMS's %s" % (k, s[k], want["soc_pct"]))
for k, v in (("soc_source", "bus"), ("speed_source", "bus")):
    if s.get(k) != v:
        err.append("%s %r, expected %r" % (k, s.get(k), v))
if s["out_of_range"] != {"MOTOR.MotorRPM": want["rpm_out_of_range"]}:
    err.append("out_of_range %r, expected MotorRPM %d" % (s["out_of_range"], want["rpm_out_of_range"]))
if s["parse_errors"] != want["dlc_mismatch"]:
    err.append("parse_errors %s, expected the %d frames of the wrong length" % (s["parse_errors"], want["dlc_mismatch"]))
# the summary agrees with its own rows: distance by the trapezoid over the rows' speeds,
# energy the last row's running sum
rows = db.execute("SELECT mono_ns, speed_mps, energy_kwh, motor_rpm, soc_pct FROM samples WHERE session = 1 "
                  "ORDER BY mono_ns").fetchall()
d = sum(0.5 * (a[1] + b[1]) * (b[0] - a[0]) / 1e9 for a, b in zip(rows, rows[1:])
        if a[1] is not None and b[1] is not None) / 1000
near("distance from the rows", s["distance_km"], d, 0.001)
e = [r[2] for r in rows if r[2] is not None][-1]
near("energy from the rows", s["energy_measured_kwh"], e, 0.001)
if any(r[3] is not None and r[3] > 20000 for r in rows):
    err.append("an rpm past the DBC's range reached a row")
if any(r[4] == 0 for r in rows):
    err.append("the BMS's 0 before it woke reached a row")
if err:
    print("\n".join(err), "\nsummary:", s)
    sys.exit(1)
PY

# a GPS-only bundle whose receiver sends garbage (speed 1e14 knots, altitude 1e300 m): no
# current, no energy, no SOC: null in the summary, NULL in the rows; the garbage refused
mkdir -p "$tmp/gps"
python3 - "$tmp/gps/gps.nmea" <<'PY'
import sys
def nmea(body):
    c = 0
    for ch in body:
        c ^= ord(ch)
    return "$%s*%02X\n" % (body, c)
with open(sys.argv[1], "w") as f:
    for i in range(600):
        t = 1700000000 + i
        hh, mm, ss = (t // 3600) % 24, (t // 60) % 60, t % 60
        kn = "%.1f" % 20.0 if i % 50 else "100000000000000"
        lat = 3857.0 + i * 0.005
        f.write("(%d.000000) " % t + nmea("GPRMC,%02d%02d%02d.00,A,%.4f,N,09514.0000,W,%s,90.0,141123,,," % (hh, mm, ss, lat, kn)))
        alt = "250.0" if i % 70 else "1e300"
        f.write("(%d.000000) " % t + nmea("GPGGA,%02d%02d%02d.00,%.4f,N,09514.0000,W,1,08,1.0,%s,M,0.0,M,," % (hh, mm, ss, lat, alt)))
PY
printf '[bundle]\nvehicle = vw-beetle\n' >"$tmp/gps/bundle.ini"
ingest "$tmp/gps" "$tmp/gps.db" && ok || bad "ingest of a GPS-only bundle: $(cat "$tmp/ingest.err")"
grep -q "energy measured - kWh, predicted .* kWh, error - %" "$tmp/ingest.out" && ok ||
  bad "GPS only: the text summary should say '-' for what was not measured: $(cat "$tmp/ingest.out")"
python3 - "$tmp/gps.db" <<'PY' && ok || bad "GPS only: absent values are not absent"
import json, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
s = json.loads(db.execute("SELECT summary FROM sessions WHERE id = 1").fetchone()[0])
err = []
for k in ("energy_measured_kwh", "energy_error_pct", "soc_start_pct", "soc_end_pct", "soc_source"):
    if s[k] is not None:
        err.append("%s %r, expected null" % (k, s[k]))
if s["speed_source"] != "gps":
    err.append("speed_source %r" % s["speed_source"])
# 12 speeds of 1e14 knots reach the pipeline and are refused there; the 9 altitudes of 1e300 m
# the NMEA decoder already refuses as bad lines (file:line)
if s["out_of_range"] != {"speed_mps": 12} or s["parse_errors"] != 9:
    err.append("the receiver's garbage is not counted: %r, %r bad lines" % (s["out_of_range"], s["parse_errors"]))
n = db.execute("SELECT count(*) FROM samples WHERE energy_kwh IS NOT NULL OR power_kw IS NOT NULL "
               "OR soc_pct IS NOT NULL OR speed_mps > 150 OR elevation_m > 10000").fetchone()[0]
if n:
    err.append("%d rows hold a made-up energy, SOC or a garbage value" % n)
if err:
    print("\n".join(err), "\nsummary:", s)
    sys.exit(1)
PY

# a name of invalid UTF-8 with an escape sequence (an older build, or another writer, stored
# it): sessions --json is still JSON, the text listing carries no escape to the terminal
sqlite3 "$tmp/gps.db" "UPDATE sessions SET name = CAST(X'6E61C3FF6D651B5B324A0A6F6B' AS TEXT)"
"$bin" sessions --db "$tmp/gps.db" --json >"$tmp/sessions.json" 2>"$tmp/err" && ok || bad "sessions --json: $(cat "$tmp/err")"
"$bin" sessions --db "$tmp/gps.db" >"$tmp/sessions.txt" 2>"$tmp/err" && ok || bad "sessions: $(cat "$tmp/err")"
if grep -q $'\x1b' "$tmp/sessions.txt" || [ "$(wc -l <"$tmp/sessions.txt")" != 1 ]; then
  bad "sessions: an escape sequence or a newline of a name reached the terminal: $(od -c "$tmp/sessions.txt" | head -5)"
else
  ok
fi
# a bundle.ini name that is not UTF-8 is refused where it can be mended, with file:line
cp -r "$tmp/gps" "$tmp/badname"
printf '[bundle]\nvehicle = vw-beetle\nname = caf\xe9\n' >"$tmp/badname/bundle.ini"
expect 1 "bundle.ini:3: \[bundle\] name: byte 4 is not UTF-8" -- "$bin" ingest "$tmp/badname" --db "$tmp/n.db" --no-progress
expect 1 "the session name: byte 2 is a control character" -- "$bin" ingest "$tmp/gps" --db "$tmp/n.db" --no-progress --force --name $'a\x1bb'

# bundle.ini's dbc = /absolute/path is itself, not a path inside the bundle
cp -r "$tmp/bus" "$tmp/abs"
sed -i "s|^dbc = car.dbc|dbc = $tmp/bus/car.dbc|" "$tmp/abs/bundle.ini"
rm "$tmp/abs/car.dbc"
expect 0 "speed from the car's bus" -- "$bin" ingest "$tmp/abs" --db "$tmp/abs.db" --no-progress

# decode prints the garbage rpm as decoded (as cantools does) and names it out of range
"$bin" decode --dbc "$tmp/bus/car.dbc" --json "$tmp/bus/can.log" >"$tmp/decode.jsonl" 2>"$tmp/err" ||
  bad "decode: $(cat "$tmp/err")"
python3 - "$tmp/decode.jsonl" "$tmp/bus/expect.json" <<'PY' && ok || bad "decode --json: out_of_range"
import json, sys
want = json.load(open(sys.argv[2]))["rpm_out_of_range"]
n = 0
for line in open(sys.argv[1]):
    d = json.loads(line)
    if d.get("out_of_range"):
        assert d["out_of_range"] == ["MotorRPM"] and d["signals"]["MotorRPM"] == 65000, d
        n += 1
    elif d.get("message") == "MOTOR":
        assert d["signals"]["MotorRPM"] <= 20000, d
assert n == want, (n, want)
PY

# a drive table with a UTF-8 byte order mark before its header (spreadsheets write one)
printf '\xef\xbb\xbft_s,speed_mps,power_kw\n' >"$tmp/bom.csv"
python3 -c "
for i in range(900): print('%d,%.3f,%.3f' % (i, 10 + 5 * ((i // 60) % 2), 4.0 + 2 * ((i // 60) % 2)))" >>"$tmp/bom.csv"
expect 0 "" -- "$bin" residual --vehicle vw-beetle --drive "$tmp/bom.csv" --json
# a number that underflows to a denormal is a number
sed -i '5s/,4.000$/,4.9e-324/' "$tmp/bom.csv"
expect 0 "" -- "$bin" residual --vehicle vw-beetle --drive "$tmp/bom.csv" --json

sleep 1
kill "$sub" 2>/dev/null; wait "$sub" 2>/dev/null; sub=
# every message received is strict JSON (the retained plain values: numbers), and valid UTF-8
python3 - "$tmp/sub.txt" "$tmp/sessions.json" "$tmp/bus.db" "$tmp/gps.db" <<'PY' && ok || bad "not strict JSON"
import json, sqlite3, sys
def strict(text, what):
    def no(c):
        raise ValueError("%s: %s is not JSON" % (what, c))
    return json.loads(text, parse_constant=no)
n = 0
for raw in open(sys.argv[1], "rb"):
    line = raw.decode("utf-8")  # strict: a byte that is not UTF-8 fails
    topic, _, payload = line.rstrip("\n").partition(" ")
    if topic.endswith("/status") or topic.endswith("/session/current"):
        continue
    v = strict(payload, topic)
    if topic.split("/")[2] in ("state", "model") and not isinstance(v, (int, float)) and topic.split("/")[-1] != "effect":
        raise ValueError("%s: %r is not a number" % (topic, payload))
    n += 1
assert n > 2000, n
strict(open(sys.argv[2], "rb").read().decode("utf-8"), "sessions --json")
for db in sys.argv[3:]:
    for (s,) in sqlite3.connect(db).execute("SELECT summary FROM sessions"):
        strict(s, db + " summary")
print(n, "messages parsed")
PY
finish
