#!/usr/bin/env bash
# test_realdata: the loop on a real car (tests/data/gecr: a Tesla Model 3's road drives and
# chassis-dyno tests, MIT, MOTIVES Lab). Expectations are the data's own (its README's
# energies) and the issue's: a calibration predicts what it did not see better than the
# published figures. Usage: test_realdata.sh PATH/TO/evtelem TESTDATA_DIR
. "$(dirname "$0")/lib.sh"
g=$2/gecr

# The drive table reads the real files as the source measured them: the battery energy of each
# file within 0.5 % of the README's 20 Hz integral
"$bin" residual --vehicle tesla-model3 --drive "$g/drives/031.csv" --drive "$g/drives/007.csv" \
  --drive "$g/drives/021.csv" --json-extended >"$tmp/road.json" 2>"$tmp/road.err" || bad "road: $(cat "$tmp/road.err")"
python3 - "$tmp/road.json" <<'PY' && ok || bad "road energies: $(head -c 800 "$tmp/road.json")"
import json, sys
d = json.load(open(sys.argv[1]))
want = {'031': 0.838, '007': 1.143, '021': 1.754}
for x in d['drives']:
    n = x['source'].split('/')[-1][:3]
    assert abs(x['energy_measured_kwh'] - want[n]) <= 0.005 * want[n], (n, x['energy_measured_kwh'])
PY
# three drives: each predicted from a fit on the other two; whatever property of the car is
# named, the drives' energies are predicted better on average than by the published figures
# (the guard rail); a wind is each drive's own (scope drive), never one for every day
python3 - "$tmp/road.json" <<'PY' && ok || bad "road calibration: $(head -c 800 "$tmp/road.json")"
import json, sys
d = json.load(open(sys.argv[1]))
assert d['evaluation'].startswith('leave one drive out')
mean = lambda k: sum(abs(x[k]['energy_error_pct']) for x in d['drives']) / len(d['drives'])
car = [e for e in d['effects'] if e['scope'] == 'vehicle']
if car:
    assert mean('after') < mean('before'), (mean('before'), mean('after'))
else:
    assert d['identified'] is None or d['identified']['scope'] == 'drive', d['identified']
    assert abs(mean('after') - mean('before')) < 1e-9
for e in d['effects']:
    assert e['scope'] == ('drive' if e['effect'] in ('headwind', 'climate') else 'vehicle'), e
    if e['effect'] == 'headwind':
        assert e.get('per_drive') and all(abs(x['headwind_mps']) <= 20 for x in d['drives']), e
# each drive's prediction has its interval from the two others' held-out errors (Student's t
# on their RMS, t(0.9, 2 dof) = 1.886 from the tables, widened by sqrt(1 + 1/2): too few for a
# conformal 80 %), and so has a profile calibrated on the three
for i, x in enumerate(d['drives']):
    o = [y['after']['energy_error_pct'] for j, y in enumerate(d['drives']) if j != i]
    want = 1.886 * (sum(e * e for e in o) / 2) ** 0.5 * (1.5) ** 0.5
    assert abs(x['energy_interval_pct'] - want) < 1e-3 * want, (x['energy_interval_pct'], want)
assert d['calibration'] and d['calibration']['drives'] == 3 and d['interval']['level'] == 0.8
PY

# The dyno: the 12 V branch on its own channel, the road load set by the dyno. The two
# constant-speed tests calibrate the drive unit (an efficiency and a constant loss beyond the
# measured 12 V load); the calibration then predicts UDDS, which it never saw, better than the
# published figures with the assumed efficiencies do
"$bin" residual --vehicle tesla-model3 --drive "$g/dyno/CS020_1.csv" --drive "$g/dyno/CS110_1.csv" \
  --effects drivetrain,accessory --apply "$tmp/dyno.ini" --json >"$tmp/cs.json" 2>"$tmp/cs.err" || bad "dyno: $(cat "$tmp/cs.err")"
grep -q '^extra_w = ' "$tmp/dyno.ini" && grep -q '^efficiency = ' "$tmp/dyno.ini" && ok || bad "dyno --apply: $(cat "$tmp/dyno.ini")"
"$bin" residual --vehicle tesla-model3 --drive "$g/dyno/UDDS_1.csv" --json >"$tmp/u0.json" 2>/dev/null
"$bin" residual --vehicle "$tmp/dyno.ini" --drive "$g/dyno/UDDS_1.csv" --json >"$tmp/u1.json" 2>/dev/null
python3 - "$tmp/cs.json" "$tmp/u0.json" "$tmp/u1.json" <<'PY' && ok || bad "dyno calibration: $(cat "$tmp/cs.json" | head -c 600)"
import json, sys
cs, u0, u1 = (json.load(open(f)) for f in sys.argv[1:4])
eff = {e['effect']: e['value'] for e in cs['effects']}
# a drive unit better than the assumed 0.9 x 0.97, and a loss that is a load, not a source
assert eff.get('drivetrain', 1.0) > 1.0 and eff.get('accessory', 0.0) > 0.0, eff
b = u0['drives'][0]['before']['energy_error_pct']; a = u1['drives'][0]['before']['energy_error_pct']
assert abs(a) < abs(b), (b, a)
PY

finish
