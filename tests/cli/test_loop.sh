#!/usr/bin/env bash
# test_loop: `evtelem residual` on drive tables, several drives and archive sessions, end to
# end through the binary (issue 13). Drives come from tests/cli/make_drive.py, a simulation
# of tests/data/loop_car.ini written in Python, not evtelem's model.
# Usage: test_loop.sh PATH/TO/evtelem TESTDATA_DIR
. "$(dirname "$0")/lib.sh"
data=$2
here=$(cd "$(dirname "$0")" && pwd)
mk="python3 $here/make_drive.py"
car=$data/loop_car.ini
# check FILE PYTHON-EXPRESSION: the expression over d (the JSON) is true
check() {
  python3 - "$1" "$2" <<'PY' || { bad "$3: $(head -c 600 "$1")"; return; }
import json, sys
d = json.load(open(sys.argv[1]))
sys.exit(0 if eval(sys.argv[2]) else 1)
PY
  ok
}

# Two effects at once from a logger in km/h with columns outside the vocabulary: both named,
# the unknown columns listed once, and --apply writes both
$mk "$tmp/two.csv" --seed 3 --accessory 2 --mass 200 --kmh --extra
"$bin" residual --vehicle "$car" --drive "$tmp/two.csv" --json --apply "$tmp/two.ini" >"$tmp/two.json" 2>"$tmp/two.err"
check "$tmp/two.json" "{e['effect']: e['value'] for e in d['effects']}.keys() >= {'accessory', 'mass'} and abs([e for e in d['effects'] if e['effect']=='accessory'][0]['value'] - 2) < 0.4 and abs([e for e in d['effects'] if e['effect']=='mass'][0]['value'] - 200) < 50 and abs(d['after']['energy_error_pct']) < 1.5" "two effects"
[ "$(grep -c 'ignored columns: date, comment' "$tmp/two.err")" = 1 ] && ok || bad "unknown columns not listed once: $(cat "$tmp/two.err")"
grep -q '^total_w = ' "$tmp/two.ini" && grep -q '^payload_kg = ' "$tmp/two.ini" && ok || bad "--apply did not write both effects: $(cat "$tmp/two.ini")"
# ... and the calibrated profile predicts another drive of the same car
$mk "$tmp/two_b.csv" --seed 31 --accessory 2 --mass 200
"$bin" residual --vehicle "$tmp/two.ini" --drive "$tmp/two_b.csv" --json >"$tmp/two_b.json" 2>/dev/null
check "$tmp/two_b.json" "abs(d['drives'][0]['before']['energy_error_pct']) < 2.0" "the applied profile on the next drive"

# km/h and m/s are the same drive
$mk "$tmp/kmh.csv" --seed 7 --accessory 1 --kmh
$mk "$tmp/mps.csv" --seed 7 --accessory 1
"$bin" residual --vehicle "$car" --drive "$tmp/kmh.csv" --json >"$tmp/kmh.json" 2>/dev/null
"$bin" residual --vehicle "$car" --drive "$tmp/mps.csv" --json >"$tmp/mps.json" 2>/dev/null
python3 -c "import json,sys; a=json.load(open('$tmp/kmh.json')); b=json.load(open('$tmp/mps.json')); sys.exit(0 if abs(a['before']['energy_error_pct']-b['before']['energy_error_pct']) < 0.05 else 1)" && ok || bad "speed_kmh read differently from speed_mps"

# A heater that comes on at 700 s, in irregular rows with two gaps
$mk "$tmp/heat.csv" --seed 5 --heater 3 --heater-on 700 --irregular --gaps
"$bin" residual --vehicle "$car" --drive "$tmp/heat.csv" --json >"$tmp/heat.json" 2>"$tmp/heat.err"
check "$tmp/heat.json" "any(e['effect']=='accessory' and abs(e.get('from_s', -1e9) - 700) <= 15 and 'to_s' not in e and abs(e['value'] - 3) < 0.45 for e in d['effects'])" "switching heater"
grep -q "in gaps, left out" "$tmp/heat.err" && ok || bad "gaps not reported: $(cat "$tmp/heat.err")"

# ... and on a 3 h drive, on from 3010 s to 7070 s: past 512 blocks the scan runs on a grid of
# 256 boundaries (30 s here, 3000 and 3030 s, 7050 and 7080 s about them) and refines each end
# to the block, so the times are the exhaustive scan's, exactly (issue 20: the scan is linear
# in the drive's length)
$mk "$tmp/long.csv" --seed 9 --heater 2 --heater-on 3010 --heater-off 7070 --duration 10800
"$bin" residual --vehicle "$car" --drive "$tmp/long.csv" --json >"$tmp/long.json" 2>/dev/null
check "$tmp/long.json" "any(e['effect']=='accessory' and abs(e.get('from_s', -1e9) - 3010) < 5 and abs(e.get('to_s', -1e9) - 7070) < 5 and abs(e['value'] - 2) < 0.3 for e in d['effects'])" "switching heater on a 3 h drive"

# A SOC-only logger whose voltage, current and power columns are zeros (the issue's 17 trips):
# compared through the SOC, a correction that predicts, never a bound value
$mk "$tmp/zero.csv" --seed 4 --accessory 1.5 --zero-power
expect 0 "not measured" -- "$bin" residual --vehicle "$car" --drive "$tmp/zero.csv"
"$bin" residual --vehicle "$car" --drive "$tmp/zero.csv" --json >"$tmp/zero.json" 2>/dev/null
check "$tmp/zero.json" "d['drives'][0]['compared']=='soc' and d['identified'] is not None and abs(d['after']['energy_error_pct']) < abs(d['before']['energy_error_pct']) / 3 and d['after']['soc_rmse_pct'] < d['before']['soc_rmse_pct'] and all(abs(e['value']) < 25 for e in d['effects'] if e['effect']=='headwind')" "SOC-only, zero-filled columns"

# ... and with the SOC in whole percent (a cheap logger): still a correction that predicts
python3 - "$tmp/zero.csv" "$tmp/coarse.csv" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
i = rows[0].index('soc_pct')
for r in rows[1:]:
    r[i] = '%.0f' % float(r[i])
csv.writer(open(sys.argv[2], 'w')).writerows(rows)
PY
"$bin" residual --vehicle "$car" --drive "$tmp/coarse.csv" --json >"$tmp/coarse.json" 2>/dev/null
check "$tmp/coarse.json" "d['identified'] is not None and abs(d['drives'][0]['after']['energy_error_pct']) < abs(d['drives'][0]['before']['energy_error_pct']) / 3" "SOC in 1 % steps"

# Nothing measured to compare (zero power, a constant SOC): refused, saying what is missing
python3 - "$tmp/zero.csv" "$tmp/none.csv" <<'PY'
import csv, sys
rows = list(csv.reader(open(sys.argv[1])))
i = rows[0].index('soc_pct')
for r in rows[1:]:
    r[i] = '80.0'
csv.writer(open(sys.argv[2], 'w')).writerows(rows)
PY
expect 1 "nothing measured to compare" -- "$bin" residual --vehicle "$car" --drive "$tmp/none.csv"
grep -q "soc_pct" "$tmp/err" && ok || bad "the refusal does not say what is missing: $(cat "$tmp/err")"

# Refusals with file:line
printf 'time,velocity\n0,1\n' >"$tmp/nohead.csv"
expect 1 "nohead.csv:1: not a drive table" -- "$bin" residual --vehicle "$car" --drive "$tmp/nohead.csv"
printf 't_s,speed_kmh,power_kw\n0,10,1\n1,abc,1\n' >"$tmp/badcell.csv"
expect 1 "badcell.csv:3: speed_kmh 'abc' is not a number" -- "$bin" residual --vehicle "$car" --drive "$tmp/badcell.csv"
printf 't_s,speed_mps,power_kw\n0,1,1\n5,1,1\n4,1,1\n' >"$tmp/back.csv"
expect 1 "back.csv:4: time 4 is before" -- "$bin" residual --vehicle "$car" --drive "$tmp/back.csv"
expect 2 "--vehicle is required with --drive" -- "$bin" residual --drive "$tmp/two.csv"
expect 2 "--session needs --db" -- "$bin" residual --vehicle "$car" --drive "$tmp/two.csv" --session 2

# Several drives: three or more are held out whole; one entry per drive; --apply writes mass
for s in 41 42 43; do $mk "$tmp/w$s.csv" --seed $s --mass 250; done
"$bin" residual --vehicle "$car" --drive "$tmp/w41.csv" --drive "$tmp/w42.csv" --drive "$tmp/w43.csv" --json --apply "$tmp/week.ini" >"$tmp/week.json" 2>/dev/null
check "$tmp/week.json" "len(d['drives'])==3 and all(x['heldout']==x['samples'] for x in d['drives']) and d['identified']['effect']=='mass' and abs(d['identified']['value']-250) < 50 and all(abs(x['after']['energy_error_pct']) < abs(x['before']['energy_error_pct']) for x in d['drives']) and d['evaluation'].startswith('leave one drive out')" "pooled drives"
grep -q '^payload_kg = 2' "$tmp/week.ini" && ok || bad "pooled --apply: $(cat "$tmp/week.ini")"
# two drives: the last 30 % of each
"$bin" residual --vehicle "$car" --drive "$tmp/w41.csv" --drive "$tmp/w42.csv" --json >"$tmp/two_d.json" 2>/dev/null
check "$tmp/two_d.json" "len(d['drives'])==2 and all(0 < x['heldout'] < x['samples'] for x in d['drives'])" "two drives split 70/30"

# sim --route takes a drive table
expect 0 "Route Simulation Results" -- "$bin" sim --vehicle "$car" --route "$tmp/two.csv"
# ... and warns with a count when the grade clamp is hit (a 50 % staircase at 1 m/s)
{ echo "speed_mph,elevation_m"; for i in $(seq 0 300); do echo "2.237,$((100 + i / 2))"; done; } >"$tmp/steep.txt"
expect 0 "300 of 300 steps hit the 35 % grade clamp" -- "$bin" sim --vehicle "$car" --route "$tmp/steep.txt"

# The archive: a session with a measured wind the profile does not declare. Read directly,
# the loop's whole-drive error is shadow mode's session error within 0.5 point, and nothing
# is named (the wind was measured)
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
  --set environment.wind_mps=6 --set environment.wind_angle_deg=170 --seed 5 --duration 1500 \
  --bundle "$tmp/wb" >/dev/null 2>&1
sed -i '/environment.wind/d' "$tmp/wb/bundle.ini"
"$bin" ingest "$tmp/wb" --db "$tmp/wb.db" --no-progress >/dev/null 2>&1
"$bin" residual --db "$tmp/wb.db" --session 1 --json >"$tmp/wb.json" 2>/dev/null
python3 - "$tmp/wb.db" "$tmp/wb.json" <<'PY' && ok || bad "archive path: $(head -c 600 "$tmp/wb.json")"
import json, sqlite3, sys
s = json.loads(sqlite3.connect(sys.argv[1]).execute("SELECT summary FROM sessions WHERE id = 1").fetchone()[0])
d = json.load(open(sys.argv[2]))
assert abs(d['drives'][0]['before']['energy_error_pct'] - s['energy_error_pct']) <= 0.5, (d['drives'], s)
assert abs(d['before']['energy_error_pct'] - s['energy_error_pct']) <= 2.0
assert d['identified'] is None or d['identified']['effect'] != 'headwind'
PY
# two sessions of one archive pool
"$bin" ingest "$tmp/wb" --db "$tmp/wb.db" --no-progress --force >/dev/null 2>&1
expect 0 "" -- "$bin" residual --db "$tmp/wb.db" --session 1 --session 2 --json
check "$tmp/out" "len(d['drives'])==2" "two sessions"

finish
