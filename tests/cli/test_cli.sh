#!/usr/bin/env bash
# test_cli: the evtelem binary's contract: exit codes, JSON keys, and error messages that name
# the file and line. Usage: test_cli.sh PATH/TO/evtelem TESTDATA_DIR
. "$(dirname "$0")/lib.sh"

expect 0 "SYNOPSIS" -- "$bin" sim --help
expect 0 "Commands:" -- "$bin" --help
expect 2 "unknown command" -- "$bin" frobnicate
expect 2 "--vehicle is required" -- "$bin" sim --cycle udds
expect 2 "exactly one of --cycle and --route" -- "$bin" sim --vehicle vw-beetle
expect 2 "unknown option" -- "$bin" sim --vehicle vw-beetle --cycle udds --bogus
expect 2 "not both" -- "$bin" sim --vehicle vw-beetle --cycle udds --cycles 2 --soc-limit 20
expect 2 "--cycles '0'" -- "$bin" sim --vehicle vw-beetle --cycle udds --cycles 0
expect 1 "unknown cycle 'udss'" -- "$bin" sim --vehicle vw-beetle --cycle udss
# a preset by its whole name only, and the list of them said from its first (issue 23)
expect 1 "unknown cycle 'ud' (cycles: [a-z]" -- "$bin" sim --vehicle vw-beetle --cycle ud
expect 1 "vw: No such file or directory (and no such preset: [a-z]" -- "$bin" sim --vehicle vw --cycle udds
expect 1 "no-such.ini" -- "$bin" sim --vehicle no-such.ini --cycle udds
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle vw-beetle --cycle udds
expect 0 "Vehicle Performance Results" -- "$bin" sim --vehicle gmc-jimmy --cycle nycc

# JSON: every contract key, numbers or null
for v in vw-beetle gmc-jimmy "$2/profile_complete.ini"; do
  if "$bin" sim --vehicle "$v" --cycle udds --json >"$tmp/j.json" 2>"$tmp/err" &&
     python3 - "$tmp/j.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
route = ["range_mi", "cycles_complete", "ending_soc_pct", "energy_kwh", "accessory_kwh",
         "charge_time_h", "wh_per_mi"]
perf = ["top_speed_mph", "t_0_30_s", "t_0_50_s", "t_30_40_s", "t_0_70_s", "max_grade_pct",
        "t_0_30_grade4_s", "t_0_30_grade6_s"]
for k in route:
    assert isinstance(d["route"][k], (int, float)), k
for k in perf:
    assert d["performance"][k] is None or isinstance(d["performance"][k], (int, float)), k
assert abs(d["route"]["cycles_complete"] - 1) < 1e-9
assert d["route"]["energy_kwh"] > 0
PY
  then ok; else bad "json for $v: $(cat "$tmp/err")"; fi
done

# --soc-limit ends at the limit
"$bin" sim --vehicle vw-beetle --cycle udds --soc-limit 30 --json >"$tmp/s.json" &&
python3 -c "import json,sys; d=json.load(open('$tmp/s.json'))['route']; sys.exit(0 if 29 < d['ending_soc_pct'] <= 30 and d['cycles_complete'] > 1 else 1)" && ok || bad "soc-limit"

# Bad profiles and routes: file:line and the key or column
printf '[vehicle]\npreset = vw-beetle\ncd = fast\n' >"$tmp/bad.ini"
expect 1 "bad.ini:3: \[vehicle\] cd: 'fast' is not a number" -- "$bin" sim --vehicle "$tmp/bad.ini" --cycle udds
printf 'speed_mph,elevation_m\n0,300\n10,300\nten,301\n' >"$tmp/bad.csv"
expect 1 "bad.csv:4: speed 'ten' is not a number" -- "$bin" sim --vehicle vw-beetle --route "$tmp/bad.csv"
printf '0 300\n5\n' >"$tmp/short.csv"
expect 1 "short.csv:2: needs speed" -- "$bin" sim --vehicle vw-beetle --route "$tmp/short.csv"
printf '' >"$tmp/empty.csv"
expect 1 "needs at least 2" -- "$bin" sim --vehicle vw-beetle --route "$tmp/empty.csv"
head -c 2000 /dev/urandom >"$tmp/noise.csv"
expect 1 "noise.csv" -- "$bin" sim --vehicle vw-beetle --route "$tmp/noise.csv"
expect 1 "--set vehicle.cd=x" -- "$bin" sim --vehicle vw-beetle --cycle udds --set vehicle.cd=x

# A route file in the thesis's comparison format (tabs, 8 columns) and the time series
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle vw-beetle --route "$2/comparison_sample.txt" --timeseries "$tmp/ts.csv"
lines=$(wc -l <"$tmp/ts.csv")
rows=$(grep -vc '^#' "$2/comparison_sample.txt")
if [ "$lines" -eq "$rows" ]; then ok; else bad "timeseries has $lines lines for $rows rows"; fi
expect 1 "write failed\|/dev/full" -- "$bin" sim --vehicle vw-beetle --cycle udds --timeseries /dev/full
# The time series against the route it drove (issue 23): a route of 121 rows (speed up to 30
# mph and back, flat), twice: 240 steps, t_s 1..240, cycle 1 for the first 120 and 2 after,
# step k aiming at the route's row (k mod 120) + 1 (row 0 is where it starts), the car on it,
# its one gear gear 1 (the column counts gears from 1, as the thesis's tool does)
python3 -c '
for i in range(121):
    print(f"{min(i, 120 - i, 60) * 0.5:.1f}\t300")' > "$tmp/ramp.txt"
"$bin" sim --vehicle vw-beetle --route "$tmp/ramp.txt" --cycles 2 --timeseries "$tmp/ts2.csv" > /dev/null &&
python3 - "$tmp/ramp.txt" "$tmp/ts2.csv" <<'PY' && ok || bad "the time series against its route"
import csv, sys
route = [float(l.split()[0]) for l in open(sys.argv[1])]
rows = list(csv.DictReader(open(sys.argv[2])))
assert len(rows) == 240, len(rows)
for k, r in enumerate(rows):
    assert float(r["t_s"]) == k + 1, (k, r["t_s"])
    assert int(r["cycle"]) == 1 + k // 120, (k, r["cycle"])
    want = route[k % 120 + 1]
    assert abs(float(r["speed_target_mph"]) - want) < 1e-9, (k, r["speed_target_mph"], want)
    assert abs(float(r["speed_mph"]) - want) < 0.002, (k, r["speed_mph"], want)
    assert r["gear"] == "1", (k, r["gear"])
PY


# The residual loop end to end: synth writes a drive with a hidden effect, residual finds it
expect 0 "" -- "$bin" synth --vehicle gmc-jimmy --effect mass=300 --seed 11 --duration 2400 -o "$tmp/mass.txt"
expect 0 "" -- "$bin" synth --vehicle gmc-jimmy --seed 12 --duration 2400 -o "$tmp/clean.txt"
if "$bin" residual --vehicle gmc-jimmy --comparison "$tmp/mass.txt" --json --apply "$tmp/applied.ini" --plot "$tmp/r.svg" >"$tmp/r.json" 2>"$tmp/err" &&
   python3 - "$tmp/r.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
assert set(["identified", "before", "after", "evaluation", "candidates"]) <= set(d)
i = d["identified"]
assert i["effect"] == "mass" and i["unit"] == "kg" and abs(i["value"] - 300) < 75, i
for k in ("energy_error_pct", "power_rmse_kw"):
    assert isinstance(d["before"][k], float) and isinstance(d["after"][k], float)
assert abs(d["after"]["energy_error_pct"]) <= max(abs(d["before"]["energy_error_pct"]) / 3, 1.0)
names = [c["effect"] for c in d["candidates"]]
assert names == ["accessory", "mass", "headwind", "rolling", "drag_area", "drivetrain", "regen", "capacity"], names
for c in d["candidates"]:
    for k in ("value", "unit", "heldout_energy_error_pct", "heldout_power_rmse_kw"):
        assert k in c, k
PY
then ok; else bad "residual json: $(cat "$tmp/err")"; fi
grep -q "<svg" "$tmp/r.svg" && ok || bad "residual plot"
# what the plot shows (issue 23), from the drive and the report, not from the plot's code: the
# time axis in minutes, 10 s means of a 2400 s drive from 5/60 to 2395/60 min; the held-out
# line upright where the evaluation says the fit ends (sample n_fit of 2400 s); and the
# residual the hidden 300 kg leaves (the model below the measurement: before's energy error
# negative) plotted above the zero line on average, as a y axis that points up shows it
python3 - "$tmp/r.svg" "$tmp/r.json" <<'PY' && ok || bad "what the residual plot shows"
import json, re, sys
svg = open(sys.argv[1]).read()
rep = json.load(open(sys.argv[2]))
frame = [tuple(map(float, m)) for m in re.findall(r"<rect x='([\d.]+)' y='([\d.]+)' width='([\d.]+)' height='([\d.]+)'", svg)]
x0, y0, w, h = frame[0]
ticks = [float(v) for v in re.findall(r"<text x='[\d.]+' y='%.1f' font-size='11'[^>]*>([-\d.e+]+)</text>" % (y0 + h + 16), svg)]
assert abs(ticks[0] - 5 / 60) < 1e-3 and abs(ticks[1] - 2395 / 60) < 0.06, ticks
n_fit = int(re.search(r"first (\d+) samples", rep["evaluation"]).group(1))
lines = re.findall(r"<line x1='([\d.-]+)' x2='([\d.-]+)' y1='[\d.-]+' y2='[\d.-]+' stroke='#c33'", svg)
xa, xb = map(float, lines[0])
want = x0 + (n_fit / 60 - 5 / 60) / (2390 / 60) * w
assert abs(xa - want) < 0.2 and abs(xb - want) < 0.2, (xa, xb, want)
assert rep["before"]["energy_error_pct"] < 0, rep["before"]
zero = float(re.search(r"<line x1='%.1f' x2='[\d.]+' y1='([\d.]+)' y2='[\d.]+' stroke='#bbb'" % x0, svg).group(1))
grey = re.search(r"<polyline fill='none' stroke='#999'[^>]* points='([^']*)'", svg).group(1).split()
ys = [float(p.split(",")[1]) for p in grey]
assert sum(ys) / len(ys) < zero, (sum(ys) / len(ys), zero)
PY
grep -q "^payload_kg = " "$tmp/applied.ini" && ok || bad "apply wrote no payload"
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle "$tmp/applied.ini" --cycle udds
"$bin" residual --vehicle gmc-jimmy --comparison "$tmp/clean.txt" --json >"$tmp/c.json" &&
python3 -c "import json,sys; d=json.load(open('$tmp/c.json')); sys.exit(0 if d['identified'] is None and d['after']==d['before'] else 1)" && ok || bad "clean drive not none"
expect 0 "Identified:" -- "$bin" residual --vehicle gmc-jimmy --comparison "$tmp/mass.txt"
expect 1 "not a comparison file" -- "$bin" residual --vehicle gmc-jimmy --comparison "$2/../../data/cycles/udds.csv"
expect 1 "is not a number" -- "$bin" residual --vehicle gmc-jimmy --comparison "$2/profile_complete.ini"
expect 1 "needs at least 120" -- "$bin" residual --vehicle gmc-jimmy --comparison "$2/comparison_sample.txt"
expect 2 "needs --session" -- "$bin" residual --vehicle gmc-jimmy --db x.db
expect 2 "exactly one of --comparison" -- "$bin" residual --vehicle gmc-jimmy
expect 2 "unknown effect" -- "$bin" synth --vehicle gmc-jimmy --effect warp=3
expect 2 "out of range" -- "$bin" synth --vehicle gmc-jimmy --effect regen=3
expect 0 "SYNOPSIS" -- "$bin" residual --help

# Calibration: the battery fit on the Nissan Leaf discharges, the coastdown fit on simple runs
"$bin" fit battery --capacity-ah 33.1 --json "$2"/battery/leaf_1c.csv "$2"/battery/leaf_2c.csv "$2"/battery/leaf_3c.csv >"$tmp/b.json" &&
python3 -c "import json,sys; d=json.load(open('$tmp/b.json')); sys.exit(0 if 1.0 < d['alpha'] < 1.1 and d['beta_fixed'] and 95 < d['cr0_pct'] < 120 else 1)" && ok || bad "fit battery"
python3 - "$tmp" <<'PY'
import math, sys
# two coastdowns of a 1500 kg car (Cd A 0.6 m^2, crr 0.012), at two pressures
for k, (m, p) in enumerate([(1500, 200), (1700, 300)]):
    with open(f"{sys.argv[1]}/coast{k}.txt", "w") as f:
        f.write(f"# mass_kg = {m}\n# tire_pressure_kpa = {p}\ntime_s speed_mps elevation_m\n")
        v, t = 27.0, 0.0
        while v > 10.0:
            f.write(f"{t:.1f} {v:.4f} 300\n")
            v -= (0.5 * 1.225 * 0.6 * v * v + 0.012 * m * 9.81) / m * 0.5
            t += 0.5
PY
expect 0 "a_d = " -- "$bin" fit coastdown --vehicle gmc-jimmy "$tmp/coast0.txt" "$tmp/coast1.txt"
printf '# x\n0 20 300\n1 19 300\n1 18 300\n' >"$tmp/badrun.txt"
expect 1 "badrun.txt" -- "$bin" fit coastdown --vehicle gmc-jimmy "$tmp/badrun.txt"
expect 2 "" -- "$bin" fit
expect 0 "SYNOPSIS" -- "$bin" fit --help

# Review findings kept as tests: --apply carries --set; extra route columns need not be numbers;
# --json prints exactly the contract's keys: every key it had, and only the keys issue 21 adds
# (interval, calibration; scope; a candidate's bound; each drive's prediction intervals)
"$bin" residual --vehicle gmc-jimmy --set vehicle.passengers=3 --comparison "$tmp/mass.txt" --apply "$tmp/a2.ini" >/dev/null &&
grep -q "^passengers = 3" "$tmp/a2.ini" && ok || bad "apply without --set"
python3 -c "import json; d=json.load(open('$tmp/r.json')); assert set(d)=={'identified','reason','before','after','evaluation','candidates','effects','drives'} | {'interval','calibration'}; assert set(d['identified'])=={'effect','value','unit','ambiguous_with'} | {'scope'}; assert set(d['before'])=={'energy_error_pct','power_rmse_kw','soc_rmse_pct'}; assert all(set(c)=={'effect','value','unit','heldout_energy_error_pct','heldout_power_rmse_kw'} | {'scope','bound'} for c in d['candidates']); assert d['effects'][0]['effect']==d['identified']['effect'] and {'value','unit','plus_minus','scope'} <= set(d['effects'][0]); assert set(d['drives'][0])=={'source','samples','heldout','compared','before','after'} | {'energy_interval_pct','interval_level'}; assert set(d['drives'][0]['before'])=={'energy_error_pct','soc_rmse_pct','energy_interval_pct'}; assert set(d['interval'])=={'level','method'}" && ok || bad "residual --json keys not exact"
printf 'speed_mph,elevation_m,time,lat,lon,heading,sats,fix\n0,300,12:00:00,38.9,-95.2,0,7,3D\n10,300,12:00:01,38.9,-95.2,0,7,3D\n20,301,12:00:02,38.9,-95.2,0,7,3D\n' >"$tmp/gps.csv"
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle vw-beetle --route "$tmp/gps.csv"
expect 1 "not below the initial SOC" -- "$bin" sim --vehicle vw-beetle --cycle udds --soc-limit 99

# The pipeline: a synthetic bundle with a known GPS clock offset, ingested; the summary must
# recover what the generator used (distance, measured energy, offset), bad lines are counted
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 21 --duration 900 --gps-offset -4.2 --bundle "$tmp/bun" >/dev/null 2>&1 && ok || bad "synth --bundle"
printf 'garbage line\n(1700000000.5) can0 18FF10EF#0102\n' >>"$tmp/bun/can.log"
printf '(1700000100.0) $GPRMC,bad*00\n' >>"$tmp/bun/gps.nmea"
if "$bin" ingest "$tmp/bun" --db "$tmp/p.db" >"$tmp/ing.txt" 2>"$tmp/err"; then
  python3 - "$tmp/ing.txt" "$tmp/bun/bundle.ini" <<'PY' && ok || bad "ingest summary: $(cat "$tmp/ing.txt")"
import re, sys
out = open(sys.argv[1]).read(); ini = open(sys.argv[2]).read()
truth = dict(re.findall(r"(\w+) = ([-0-9.]+)", ini.split("truth:")[1].split("\n")[0]))
km = float(re.search(r"distance ([0-9.]+) km", out).group(1))
e = float(re.search(r"energy measured ([0-9.]+) kWh", out).group(1))
off = float(re.search(r"GPS clock offset ([-+0-9.]+) s", out).group(1))
assert abs(km - float(truth["distance_km"])) / float(truth["distance_km"]) < 0.01, (km, truth)
assert abs(e - float(truth["energy_kwh"])) / float(truth["energy_kwh"]) < 0.015, (e, truth)
assert abs(off - float(truth["gps_offset_s"])) < 0.15, (off, truth)
assert re.search(r"3 bad input lines skipped; the first: .*can.log:\d+: ", out), out
PY
else bad "ingest failed: $(cat "$tmp/err")"; fi
"$bin" sessions --db "$tmp/p.db" | grep -q "^1	" && ok || bad "sessions"
expect 1 "not a readable folder" -- "$bin" ingest "$tmp/nothere" --db "$tmp/p.db"
expect 2 "--db is required" -- "$bin" ingest "$tmp/bun"
printf '[bundle]\nvehicle = vw-beetle\ncolour = red\n' >"$tmp/bun/bundle.ini"
expect 1 "bundle.ini:3: \[bundle\] colour: unknown key" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db"
# Session names: bundle.ini's name=, and --name over it
printf '[bundle]\nname = from the ini\n' >"$tmp/bun/bundle.ini"
expect 0 "" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db" --no-progress
expect 0 "" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db" --no-progress --name "Lawrence loop" --force
"$bin" sessions --db "$tmp/p.db" >"$tmp/sess.txt"
grep -q "^2	.*	from the ini$" "$tmp/sess.txt" && grep -q "^3	.*	Lawrence loop$" "$tmp/sess.txt" &&
  [ "$(wc -l <"$tmp/sess.txt")" -eq 3 ] && ok || bad "session names: $(cat "$tmp/sess.txt")"
expect 2 "--name: 1 to 200 characters" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db" --name ""
expect 2 "--topic-root 'a/#'" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db" --mqtt localhost:1 --topic-root 'a/#'
expect 2 "--vehicle-id 'x\"y'" -- "$bin" ingest "$tmp/bun" --db "$tmp/p.db" --mqtt localhost:1 --vehicle-id 'x"y'

# --split: two drives 1600 s apart, the first with a 100 s hole (a stop shorter than the 300 s
# hysteresis), must give two sessions, each with its own drive's distance; the same bundle
# without --split is one session with the energy of both
for sd in 31 32; do
  "$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed $sd --duration 600 --bundle "$tmp/sp$sd" >/dev/null 2>&1 || bad "synth $sd"
done
mkdir -p "$tmp/two"
python3 - "$tmp/sp31" "$tmp/sp32" "$tmp/two" <<'PY'
import re, sys
a, b, out = sys.argv[1:4]
def shifted(path, fn):
    res = []
    for ln in open(path):
        m = re.match(r"\(([0-9.]+)\)(.*)", ln)
        if m:
            res.append("(%.6f)%s\n" % (fn(float(m.group(1))), m.group(2)))
    return res
for f in ("can.log", "gps.nmea", "wind.nmea"):
    la = shifted("%s/%s" % (a, f), lambda t: t + 100.0 if t > 1700000300.0 else t)
    lb = shifted("%s/%s" % (b, f), lambda t: t + 1600.0)
    open("%s/%s" % (out, f), "w").writelines(la + lb)
open("%s/bundle.ini" % out, "w").write("[set]\nbattery.pack = calb-100\nbattery.series = 44\n")
PY
if "$bin" ingest "$tmp/two" --db "$tmp/two.db" --split >"$tmp/two.txt" 2>"$tmp/err" &&
   "$bin" ingest "$tmp/two" --db "$tmp/one.db" >"$tmp/one.txt" 2>>"$tmp/err"; then
  python3 - "$tmp/two.txt" "$tmp/one.txt" "$tmp/sp31/bundle.ini" "$tmp/sp32/bundle.ini" "$tmp/two.db" <<'PY' && ok || bad "ingest --split: $(cat "$tmp/two.txt")"
import re, sys, sqlite3
two, one = open(sys.argv[1]).read(), open(sys.argv[2]).read()
truth = [dict(re.findall(r"(\w+) = ([-0-9.]+)", open(p).read().split("truth:")[1].split("\n")[0]))
         for p in sys.argv[3:5]]
assert "2 sessions found" in two, two
km = [float(x) for x in re.findall(r"distance ([0-9.]+) km", two)]
e2 = [float(x) for x in re.findall(r"energy measured ([0-9.]+) kWh", two)]
dur = [float(x) for x in re.findall(r"duration ([0-9.]+) s", two)]
for k, t in zip(km, truth):
    assert abs(k - float(t["distance_km"])) / float(t["distance_km"]) < 0.01, (km, truth)
assert abs(dur[0] - 700) < 5 and abs(dur[1] - 600) < 5, dur   # the hole stays in session 1
e1 = float(re.search(r"energy measured ([0-9.]+) kWh", one).group(1))
assert len(re.findall(r"^session ", one, re.M)) == 1 and abs(sum(e2) - e1) < 0.002 * e1, (e2, e1)
db = sqlite3.connect(sys.argv[5])
s = db.execute("SELECT id, start_mono_ns, end_mono_ns FROM sessions ORDER BY id").fetchall()
assert [x[0] for x in s] == [1, 2] and s[1][1] - s[0][2] > 800e9, s
n = db.execute("SELECT count(*) FROM samples WHERE mono_ns > ? AND mono_ns < ?", (s[0][2], s[1][1])).fetchone()[0]
assert n == 0, n     # nothing stored between the drives
for sid, a, b in s:
    m = db.execute("SELECT min(mono_ns), max(mono_ns), count(*) FROM samples WHERE session = ?", (sid,)).fetchone()
    assert m[0] == a and m[1] == b and m[2] == round((b - a) / 1e8) + 1, (sid, m, a, b)
PY
else bad "ingest --split failed: $(cat "$tmp/err")"; fi
expect 2 "go with --split" -- "$bin" ingest "$tmp/two" --db "$tmp/x.db" --stop-after 60
expect 2 "--stop-after '0'" -- "$bin" ingest "$tmp/two" --db "$tmp/x.db" --split --stop-after 0
expect 1 "--raw with --split" -- "$bin" ingest "$tmp/two" --db "$tmp/x.db" --split --raw

# Review finding kept as a test: a log on another clock (wind 13889 days off) is not used and
# said so, instead of a grid over 38 years of empty rows
mkdir -p "$tmp/offclock" && cp "$2/../../data/sample/beetle-drive/"* "$tmp/offclock/"
sed -i 's/^(17000/(5000/' "$tmp/offclock/wind.nmea"
expect 0 "wind.nmea: its times are 13889 days from the CAN log's: not used" -- "$bin" ingest "$tmp/offclock" --db "$tmp/offclock.db" --no-progress

# ... and an interface name with a quote in an error frame still gives valid JSON events
printf '(1700000100.000000) ca"n0 20000004#0004000000000000\n' >>"$tmp/offclock/can.log"
"$bin" ingest "$tmp/offclock" --db "$tmp/quote.db" --no-progress >/dev/null 2>&1 &&
python3 -c "import sqlite3,sys; d=sqlite3.connect('$tmp/quote.db'); r=d.execute(\"SELECT count(*), sum(json_valid(detail)) FROM events WHERE name = 'controller_problem'\").fetchone(); sys.exit(0 if r[0] == 1 and r[1] == 1 else 1)" && ok || bad "error frame event JSON with a quoted interface name"

# Export, and the residual loop closed through the archive: the sample drive's generator hid
# a 1.5 kW heater
sets="--set battery.pack=calb-100 --set battery.series=44 --set environment.wind_mps=3 --set environment.wind_angle_deg=150"
expect 0 "" -- "$bin" ingest "$2/../../data/sample/beetle-drive" --db "$tmp/s.db"
expect 0 "" -- "$bin" export --db "$tmp/s.db" --session 1 --format comparison -o "$tmp/s.txt"
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle vw-beetle $sets --route "$tmp/s.txt"
[ "$(grep -vc '^#' "$tmp/s.txt")" -ge 1200 ] && ok || bad "comparison export rows"
# the thesis's comparison rows (ch. 5 Figure 5): below the column names, 8 tab-separated
# numbers (speed mph, elevation, distance, SOC, voltage, current, power, energy)
awk -F'\t' '/^#/ {next} NF != 8 {bad = 1} !hdr++ {next} $1 !~ /^-?[0-9.]+$/ {bad = 1} END {exit bad}' \
  "$tmp/s.txt" && ok || bad "comparison export: not 8 tab-separated columns: $(grep -v '^#' "$tmp/s.txt" | head -2)"
"$bin" export --db "$tmp/s.db" --session 1 --format gpx | grep -q "<trkpt lat=\"38.97" && ok || bad "gpx export"
"$bin" export --db "$tmp/s.db" --session 1 --format csv | head -1 | grep -q "^mono_ns,utc_s,speed_mps" && ok || bad "csv export"
expect 0 "" -- "$bin" export --db "$tmp/s.db" --session 1 --format xlsx -o "$tmp/s.xlsx"
python3 -c "import zipfile,sys; z=zipfile.ZipFile('$tmp/s.xlsx'); n=z.namelist(); sys.exit(0 if 'xl/worksheets/sheet2.xml' in n else 1)" && ok || bad "xlsx export"
expect 1 "no session 9" -- "$bin" export --db "$tmp/s.db" --session 9 --format csv
expect 2 "csv, xlsx, comparison, gpx or candump" -- "$bin" export --db "$tmp/s.db" --session 1 --format pdf
"$bin" residual --vehicle vw-beetle $sets --db "$tmp/s.db" --session 1 --json >"$tmp/sr.json" &&
python3 -c "import json,sys; d=json.load(open('$tmp/sr.json')); i=d['identified']; sys.exit(0 if i and i['effect']=='accessory' and abs(i['value']-1.5)<0.375 and abs(d['after']['energy_error_pct'])<=max(abs(d['before']['energy_error_pct'])/3,1) else 1)" && ok || bad "residual --db: $(cat "$tmp/sr.json")"

# The session remembers its vehicle: bundle.ini's [set] overrides (schema 2), so residual --db
# needs no --vehicle and finds the same heater as with the overrides given by hand
"$bin" residual --db "$tmp/s.db" --session 1 --json >"$tmp/sr2.json" &&
python3 -c "import json,sys; a=json.load(open('$tmp/sr.json')); b=json.load(open('$tmp/sr2.json')); sys.exit(0 if a['identified']==b['identified'] and a['before']==b['before'] else 1)" && ok || bad "residual --db without --vehicle: $(cat "$tmp/sr2.json")"
"$bin" residual --vehicle vw-beetle --db "$tmp/s.db" --session 1 --json >"$tmp/sr3.json" &&
python3 -c "import json,sys; a=json.load(open('$tmp/sr.json')); b=json.load(open('$tmp/sr3.json')); sys.exit(0 if a['before']==b['before'] else 1)" && ok || bad "residual --db with the session's own --vehicle"
expect 2 "--vehicle is required with --comparison" -- "$bin" residual --comparison "$2/comparison_sample.txt"

# Review findings kept as tests: a corrupt future time stamp, NUL bytes and an untrusted offset
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 22 --duration 900 --bundle "$tmp/adv" >/dev/null 2>&1
python3 - "$tmp/adv/can.log" <<'PY'
import sys
p = sys.argv[1]; lines = open(p, "rb").read().split(b"\n")
lines.insert(5000, b"(1800000000.000000) can0 18FF10EF#DB05000000004B00")
lines.insert(7000, b"\0" * 100)
open(p, "wb").write(b"\n".join(lines))
PY
if "$bin" ingest "$tmp/adv" --db "$tmp/adv.db" >"$tmp/adv.txt" 2>&1; then
  python3 - "$tmp/adv.txt" "$tmp/adv/bundle.ini" <<'PY' && ok || bad "adversarial ingest: $(cat "$tmp/adv.txt")"
import re, sys
out = open(sys.argv[1]).read(); ini = open(sys.argv[2]).read()
truth = float(re.search(r"energy_kwh = ([0-9.]+)", ini).group(1))
e = float(re.search(r"energy measured ([0-9.]+) kWh", out).group(1))
assert abs(e - truth) / truth < 0.02, (e, truth)
assert "1 samples a day or more away dropped" in out or "samples a day or more away dropped" in out, out
assert re.search(r"can.log:\d+: NUL bytes", out) or "bad input lines" in out, out
PY
else bad "adversarial ingest failed: $(cat "$tmp/adv.txt")"; fi
expect 1 "no session 7" -- "$bin" export --db "$tmp/adv.db" --session 7 --format csv -o "$tmp/none.csv"
[ ! -e "$tmp/none.csv" ] && ok || bad "export created a file for a missing session"

# The fleet's secrets (issue 24): a password only from a file that only its owner may read,
# TLS files checked at the start, a password or an unchecked server in --pg warned about
printf 's3cret\n' >"$tmp/pw"
chmod 644 "$tmp/pw"
expect 2 "'$tmp/pw': mode 0644 lets other users at the password: chmod 600 it" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp/pw"
chmod 640 "$tmp/pw"
expect 2 "mode 0640" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp/pw"
: >"$tmp/pw0"
chmod 600 "$tmp/pw0"
expect 2 "no password on its first line" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp/pw0"
head -c 2000 /dev/zero | tr '\0' x >"$tmp/pwlong"
chmod 600 "$tmp/pwlong"
expect 2 "longer than 1023 bytes" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp/pwlong"
expect 2 "No such file" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp/nope"
expect 2 "not a file" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u --mqtt-password-file "$tmp"
chmod 600 "$tmp/pw"
expect 2 "one of them" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u \
  --mqtt-password-file "$tmp/pw" --mqtt-password x
expect 2 "go together" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-password-file "$tmp/pw"
expect 2 "go together" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-user u
expect 2 "--mqtt-certfile and --mqtt-keyfile go together, with --mqtt-cafile" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-certfile "$tmp/pw"
expect 2 "go together, with --mqtt-cafile" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-certfile "$tmp/pw" --mqtt-keyfile "$tmp/pw"
expect 1 "TLS: $tmp/nope.crt: No such file" -- "$bin" collect --mqtt localhost --pg "host=localhost" --mqtt-cafile "$tmp/nope.crt"
expect 2 "missing \"=\" after \"dbname\"" -- "$bin" collect --mqtt localhost --pg "host=localhost dbname"
# a topic level the fleet's ids and roots cannot hold (issue 23): '#' in collect's root, a
# vehicle id of two levels for push; and the options that go together
expect 2 "--topic-root 'evtelem/#': a topic without wildcards" -- \
  "$bin" collect --mqtt localhost --pg "host=localhost" --topic-root 'evtelem/#'
expect 2 "--vehicle-id 'a/b': one MQTT topic level" -- "$bin" push --db "$tmp/none.db" --pg "host=localhost" --vehicle-id a/b
expect 2 "--pg is required" -- "$bin" push --db "$tmp/none.db"
expect 2 "go together, instead of --db" -- "$bin" residual --vehicle-id c --session 1 --db "$tmp/none.db"
# (the password below is no one's: what is tested is that a password in --pg is warned about)
expect 1 "warning: a password in the connection string is in the process list" -- \
  "$bin" push --db "$tmp/none.db" --pg "host=localhost password=not-a-real-one"
expect 1 "warning: the server central.example is reached with sslmode prefer" -- \
  "$bin" push --db "$tmp/none.db" --pg "host=central.example dbname=fleet"
expect 1 "sslmode require, which encrypts but checks no certificate" -- \
  "$bin" push --db "$tmp/none.db" --pg "postgresql://central.example/fleet?sslmode=require"
expect 1 "server central.example is reached" -- "$bin" push --db "$tmp/none.db" --pg "host=localhost,central.example"
PGHOST=central.example expect 1 "server central.example is reached" -- "$bin" push --db "$tmp/none.db" --pg "dbname=fleet"
for ci in "host=central.example sslmode=verify-full sslrootcert=ca.crt" "host=/run/postgresql" "host=127.0.0.1 port=5" "dbname=fleet"; do
  "$bin" push --db "$tmp/none.db" --pg "$ci" >"$tmp/out" 2>&1
  grep -q "warning" "$tmp/out" && bad "push --pg '$ci' warned: $(cat "$tmp/out")" || ok
done
PGSSLMODE=verify-ca "$bin" push --db "$tmp/none.db" --pg "host=central.example" >"$tmp/out" 2>&1
grep -q "warning" "$tmp/out" && bad "PGSSLMODE=verify-ca still warned" || ok
expect 2 "evtelem residual: --pg: missing" -- "$bin" residual --pg "host" --vehicle-id c --session 1

finish
