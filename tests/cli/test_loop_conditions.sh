#!/usr/bin/env bash
# test_loop_conditions: issue 21 through the binary. The car's properties apart from the day's
# conditions (a wind per drive, a climate load by temperature), the physical bounds, the
# prediction intervals and their coverage, SOC-only drives on one yardstick, a logger's own
# column names. Every drive comes from tests/cli/make_drive.py, a simulation written in Python
# (not evtelem's model) that adds the conditions itself: the expectations are its truth.
# Usage: test_loop_conditions.sh PATH/TO/evtelem TESTDATA_DIR
. "$(dirname "$0")/lib.sh"
data=$2
here=$(cd "$(dirname "$0")" && pwd)
mk="python3 $here/make_drive.py"
car=$data/loop_car.ini
# check FILE PYTHON-EXPRESSION WHAT: the expression over d (the JSON) is true
check() {
  python3 - "$1" "$2" <<'PY' || { bad "$3: $(head -c 900 "$1")"; return; }
import json, sys
d = json.load(open(sys.argv[1]))
eff = {e['effect']: e for e in d['effects']}
sys.exit(0 if eval(sys.argv[2]) else 1)
PY
  ok
}
# no_conditions INI WHAT: a written profile carries no wind, no climate, nothing of a day
no_conditions() {
  if grep -qiE '^\[environment\]|wind|climate' "$1"; then bad "$2: a condition in $(cat "$1")"; else ok; fi
}

# Issue 21's case: four drives of one car with an undeclared 180 kg, each on a day with its own
# wind along the travel (+5, -4, +2, -6 m/s). Pooled, the car's mass is named (within 20 %),
# the winds are each drive's (scope drive: the days' spread about their mean, -0.75 m/s, each
# within 1.5 m/s), and the profile written carries the mass and no wind
args=()
for spec in "71 5" "72 -4" "73 2" "74 -6"; do
  set -- $spec
  $mk "$tmp/w$1.csv" --seed "$1" --mass 180 --wind "$2"
  args+=(--drive "$tmp/w$1.csv")
done
"$bin" residual --vehicle "$car" "${args[@]}" --json --apply "$tmp/w.ini" >"$tmp/w.json" 2>/dev/null
check "$tmp/w.json" "abs(eff['mass']['value'] - 180) < 36 and eff['mass']['scope'] == 'vehicle' and eff['headwind']['scope'] == 'drive' and eff['headwind'].get('per_drive') and all(abs(x['headwind_mps'] - (w + 0.75)) < 1.5 for x, w in zip(d['drives'], (5, -4, 2, -6)))" "mass under the days' winds"
grep -q '^payload_kg = 1[5-9][0-9]' "$tmp/w.ini" && ok || bad "the mass not applied: $(cat "$tmp/w.ini")"
no_conditions "$tmp/w.ini" "the days' winds"
# ... and 120 kg under stronger winds (+8, -7, +6, -8 m/s), which a drive predicted with its
# wind left in would hide: the held-out drives and the guard rails judge the car's mass after
# each day's own wind
args=()
for spec in "71 8" "72 -7" "73 6" "74 -8"; do
  set -- $spec
  $mk "$tmp/s$1.csv" --seed "$1" --mass 120 --wind "$2"
  args+=(--drive "$tmp/s$1.csv")
done
"$bin" residual --vehicle "$car" "${args[@]}" --json >"$tmp/s.json" 2>/dev/null
check "$tmp/s.json" "'mass' in eff and abs(eff['mass']['value'] - 120) < 30 and eff['headwind']['scope'] == 'drive'" "mass under strong winds"

# A climate load by temperature: six days from -5 to 35 degC, the climate system drawing
# 0.1 kW per kelvin of |21 degC - air| (heating below, cooling above), each day with its own
# wind. Pooled, the climate is named within 15 % (scope drive), each drive's load is its
# temperature's (within 15 %), and --apply writes no condition
args=()
for spec in "81 -5 2" "82 2 -3" "83 8 1" "84 15 -1" "85 28 3" "86 35 -2"; do
  set -- $spec
  $mk "$tmp/c$1.csv" --seed "$1" --air-temp "$2" --wind "$3" --climate 0.1
  args+=(--drive "$tmp/c$1.csv")
done
"$bin" residual --vehicle "$car" "${args[@]}" --json --apply "$tmp/c.ini" >"$tmp/c.json" 2>/dev/null
check "$tmp/c.json" "abs(eff['climate']['value'] - 0.1) < 0.015 and eff['climate']['scope'] == 'drive' and all(abs(x['climate_kw'] - 0.1 * abs(21 - t)) < 0.15 * 0.1 * abs(21 - t) for x, t in zip(d['drives'], (-5, 2, 8, 15, 28, 35)))" "climate by temperature"
[ -f "$tmp/c.ini" ] && no_conditions "$tmp/c.ini" "the climate load" || ok
# ... the same with the cabin's temperature logged (28 degC) and the climate switched off
# after 1200 s on two of the days (climate_on): the load follows |cabin - air| while on
args=()
for spec in "91 -3 1e12" "92 5 1200" "93 12 1e12" "94 33 1200"; do
  set -- $spec
  $mk "$tmp/k$1.csv" --seed "$1" --air-temp "$2" --climate 0.1 --cabin-temp 28 --climate-off-from "$3"
  args+=(--drive "$tmp/k$1.csv")
done
"$bin" residual --vehicle "$car" "${args[@]}" --json >"$tmp/k.json" 2>/dev/null
check "$tmp/k.json" "abs(eff['climate']['value'] - 0.1) < 0.015" "climate with the cabin logged and switched off"
# ... and on one day alone (one temperature) the climate cannot be told from an accessory
$mk "$tmp/one.csv" --seed 88 --air-temp 0 --climate 0.1
"$bin" residual --vehicle "$car" --drive "$tmp/one.csv" --json >"$tmp/one.json" 2>/dev/null
check "$tmp/one.json" "d['identified'] is not None and (d['identified']['effect'] == 'accessory' or d['identified']['ambiguous_with'] == 'accessory')" "one day's climate is an accessory's look-alike"

# A force beyond its bound: the car's 150 N of rolling declared as 75 N (+ 2 N/(m/s)): the
# fit wants some 70 % more than declared; rolling is not named, its candidate says which bound
$mk "$tmp/r.csv" --seed 33
"$bin" residual --vehicle "$car" --set roadload.a_n=75 --drive "$tmp/r.csv" --json >"$tmp/r.json" 2>/dev/null
check "$tmp/r.json" "'rolling' not in eff and [c for c in d['candidates'] if c['effect'] == 'rolling'][0]['bound'] is not None and '40 %' in [c for c in d['candidates'] if c['effect'] == 'rolling'][0]['bound']" "rolling beyond its bound"

# Intervals: 50 seeded days (winds -4..4 m/s, -5..35 degC, 20-40 min), a car with 150 kg and
# a climate load the profile does not declare. Pooled, each drive predicted from the other 49
# with its 80 % interval from their held-out errors: between 70 % and 90 % of the 50 lie
# inside. The profile written carries the interval a car-only prediction held
# ([calibration]); 20 new days predicted with it lie inside as often (65 % to 95 %)
python3 - "$tmp" <<'PY' >"$tmp/days.txt"
import random, sys
r = random.Random(2021)
for i in range(70):
    print(i, 300 + i, round(r.uniform(-4, 4), 2), round(r.uniform(-5, 35), 1), r.choice([1200, 1800, 2400]))
PY
args=()
while read -r i seed w t dur; do
  $mk "$tmp/d$i.csv" --seed "$seed" --wind "$w" --air-temp "$t" --climate 0.08 --mass 150 --duration "$dur" &
  [ $((i % 2)) = 1 ] && wait
  [ "$i" -lt 50 ] && args+=(--drive "$tmp/d$i.csv")
done <"$tmp/days.txt"
wait
"$bin" residual --vehicle "$car" "${args[@]}" --json --apply "$tmp/cal.ini" >"$tmp/d.json" 2>/dev/null
check "$tmp/d.json" "35 <= sum(abs(x['after']['energy_error_pct']) <= x['after']['energy_interval_pct'] for x in d['drives']) <= 45 and d['interval']['level'] == 0.8 and all(x['energy_interval_pct'] == x['after']['energy_interval_pct'] and x['interval_level'] == 0.8 for x in d['drives'])" "interval coverage on 50 drives"
grep -q '^energy_interval_pct = ' "$tmp/cal.ini" && grep -q '^interval_level = 0.8' "$tmp/cal.ini" && ok || bad "no [calibration]: $(cat "$tmp/cal.ini")"
no_conditions "$tmp/cal.ini" "the calibration"
in=0
for i in $(seq 50 69); do
  "$bin" residual --vehicle "$tmp/cal.ini" --drive "$tmp/d$i.csv" --json >"$tmp/p.json" 2>/dev/null
  python3 -c "import json,sys; x=json.load(open('$tmp/p.json'))['drives'][0]['before']; sys.exit(0 if abs(x['energy_error_pct']) <= x['energy_interval_pct'] else 1)" && in=$((in + 1))
done
[ "$in" -ge 13 ] && [ "$in" -le 19 ] && ok || bad "the calibrated profile's interval covers $in of 20 new drives"

# SOC-only drives on one yardstick: a pack that follows Peukert's law (k = 1.1), logged with
# SOC only. Clean, the model's SOC tracks the log and the energy error reads about 0 (it read
# -22 % when the model's battery energy met the linear SOC-implied energy); with an undeclared
# 2 kW load found, about 0 again
$mk "$tmp/s0.csv" --seed 12 --soc-only --peukert 1.1
$mk "$tmp/s2.csv" --seed 12 --soc-only --peukert 1.1 --accessory 2
"$bin" residual --vehicle "$car" --set battery.peukert_k=1.1 --drive "$tmp/s0.csv" --json >"$tmp/s0.json" 2>/dev/null
"$bin" residual --vehicle "$car" --set battery.peukert_k=1.1 --drive "$tmp/s2.csv" --json >"$tmp/s2.json" 2>/dev/null
check "$tmp/s0.json" "d['drives'][0]['compared'] == 'soc' and abs(d['drives'][0]['before']['energy_error_pct']) < 1.5" "a clean SOC-only drive"
check "$tmp/s2.json" "abs(eff['accessory']['value'] - 2) < 0.3 and abs(d['drives'][0]['after']['energy_error_pct']) < 1.5 and d['drives'][0]['before']['energy_error_pct'] < -8" "a corrected SOC-only drive"

# A logger's own column names: the accessories' draw logged in W as dcdc_lv_w and the
# ambient as ambient_c. Unmapped, the columns are ignored and the heater shows as an
# accessory; mapped (--columns, or the profile's [columns]), the measured draw explains it
$mk "$tmp/m.csv" --seed 21 --accessory 1.5 --air-temp 10 --aux-col dcdc_lv_w --rename air_temp_c=ambient_c
"$bin" residual --vehicle "$car" --drive "$tmp/m.csv" --json >"$tmp/m0.json" 2>"$tmp/m0.err"
grep -q 'ignored columns: .*dcdc_lv_w' "$tmp/m0.err" && ok || bad "unmapped columns not ignored: $(cat "$tmp/m0.err")"
check "$tmp/m0.json" "abs(eff['accessory']['value'] - 1.5) < 0.3" "the unmapped drive's accessory"
printf '# the logger of the test\naux_kw = dcdc_lv_w 0.001\nair_temp_c = ambient_c   # degC\n' >"$tmp/map.txt"
"$bin" residual --vehicle "$car" --columns "$tmp/map.txt" --drive "$tmp/m.csv" --json >"$tmp/m1.json" 2>"$tmp/m1.err"
grep -q 'ignored columns' "$tmp/m1.err" && bad "mapped columns still ignored: $(cat "$tmp/m1.err")" || ok
check "$tmp/m1.json" "'accessory' not in eff or abs(eff['accessory']['value']) < 0.2" "the mapped drive's measured accessories"
printf '[vehicle]\npreset = %s\n\n[columns]\naux_kw = dcdc_lv_w 0.001\nair_temp_c = ambient_c\n' "$car" >"$tmp/own.ini"
"$bin" residual --vehicle "$tmp/own.ini" --drive "$tmp/m.csv" --json >"$tmp/m2.json" 2>/dev/null
python3 -c "import json,sys; a=json.load(open('$tmp/m1.json')); b=json.load(open('$tmp/m2.json')); sys.exit(0 if a['drives'] == b['drives'] else 1)" && ok || bad "the profile's [columns] read differently from --columns"
printf 'aux_kw = dcdc_lv_w 0.001\n\ncabin_temperature = cabin_c\n' >"$tmp/bad.txt"
expect 1 "bad.txt:3: 'cabin_temperature' is not a column" -- "$bin" residual --vehicle "$car" --columns "$tmp/bad.txt" --drive "$tmp/m.csv"
printf 'aux_kw = dcdc_lv_w kilo\n' >"$tmp/bad2.txt"
expect 1 "bad2.txt:1: aux_kw: scale 'kilo'" -- "$bin" residual --vehicle "$car" --columns "$tmp/bad2.txt" --drive "$tmp/m.csv"
printf '[vehicle]\npreset = %s\n[columns]\naux_kw = dcdc_lv_w\nhvac = hvac_on\n' "$car" >"$tmp/badp.ini"
expect 1 "badp.ini:5: 'hvac' is not a column" -- "$bin" residual --vehicle "$tmp/badp.ini" --drive "$tmp/m.csv"

finish
