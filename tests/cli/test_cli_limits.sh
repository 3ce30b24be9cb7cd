#!/usr/bin/env bash
# test_cli_limits: options out of range are refused before anything is converted, and the
# coastdown fit's JSON names each coefficient with its own value (the text output's).
# Usage: test_cli_limits.sh PATH/TO/evtelem SOURCE_DIR
. "$(dirname "$0")/lib.sh"
src=$2
need python3

# --quota-mb: 1e13 MB or nan overflowed the int64 conversion (undefined behaviour)
for q in 1e13 nan inf -inf -1 0.5 0 1e9x ''; do
  "$bin" ingest "$src/data/sample/beetle-drive" --db "$tmp/q.db" --quota-mb "$q" --no-progress \
    > "$tmp/out" 2> "$tmp/err"
  rc=$?
  if [ $rc != 2 ] || ! grep -q -- "--quota-mb '$q': 1 to 1000000000 (MB)" "$tmp/err"; then
    bad "--quota-mb '$q': exit $rc, $(cat "$tmp/err")"
  fi
  [ -e "$tmp/q.db" ] && bad "--quota-mb '$q' created the archive"
done
"$bin" ingest "$src/data/sample/beetle-drive" --db "$tmp/q.db" --quota-mb 64 --no-progress \
  > "$tmp/out" 2> "$tmp/err" || bad "--quota-mb 64: $(cat "$tmp/err")"

# --mqtt HOST[:PORT], one parser for ingest and collect: an empty host, a port out of range or
# not digits is a usage error (exit 2) before anything is opened
for c in ingest collect; do
  for a in ':1883' 'localhost:0' 'localhost:65536' 'localhost:+1883' 'localhost: 1883' \
           'localhost:1883.5' 'localhost:'; do
    if [ $c = ingest ]; then
      "$bin" ingest "$src/data/sample/beetle-drive" --db "$tmp/m.db" --mqtt "$a" --no-progress \
        > "$tmp/out" 2> "$tmp/err"
    else
      "$bin" collect --mqtt "$a" --pg "host=/nonexistent" > "$tmp/out" 2> "$tmp/err"
    fi
    rc=$?
    if [ $rc != 2 ] || ! grep -q -- "evtelem $c: --mqtt '$a': " "$tmp/err"; then
      bad "$c --mqtt '$a': exit $rc, $(cat "$tmp/err")"
    fi
    [ -e "$tmp/m.db" ] && bad "$c --mqtt '$a' created the archive"
  done
done

# fit coastdown: two runs of a 1500/1700 kg car (Cd A 0.6 m^2, crr 0.012) at two pressures;
# the JSON coefficients by name against the text output's, to its 4-5 digits
python3 - "$tmp" <<'PY'
import sys
for k, (m, p) in enumerate([(1500, 200), (1700, 300)]):
    with open(f"{sys.argv[1]}/coast{k}.txt", "w") as f:
        f.write(f"# mass_kg = {m}\n# tire_pressure_kpa = {p}\ntime_s speed_mps elevation_m\n")
        v, t = 27.0, 0.0
        while v > 10.0:
            f.write(f"{t:.1f} {v:.4f} 300\n")
            v -= (0.5 * 1.225 * 0.6 * v * v + 0.012 * m * 9.81) / m * 0.5
            t += 0.5
PY
"$bin" fit coastdown --vehicle gmc-jimmy "$tmp/coast0.txt" "$tmp/coast1.txt" > "$tmp/fit.txt" &&
"$bin" fit coastdown --json --vehicle gmc-jimmy "$tmp/coast0.txt" "$tmp/coast1.txt" > "$tmp/fit.json" ||
  bad "fit coastdown: $(cat "$tmp/fit.txt")"
python3 - "$tmp/fit.txt" "$tmp/fit.json" <<'PY' || bad "fit coastdown: JSON and text disagree"
import json, re, sys
text = open(sys.argv[1]).read()
js = json.load(open(sys.argv[2]))
names = ["a_d", "b_d", "a_rr", "b_rr", "d_rr", "alpha", "beta"]
assert sorted(js["coefficients"]) == sorted(names), js["coefficients"]
for n in names:
    m = re.search(r"^%s = (\S+)\s+; \+- (\S+)" % n, text, re.M)
    t, s = float(m.group(1)), float(m.group(2))
    j, js_s = js["coefficients"][n], js["uncertainty"][n]
    if abs(j - t) > 1e-4 * max(abs(t), 1e-9) + 1e-12 or abs(js_s - s) > 0.05 * max(abs(s), 1e-12):
        sys.exit(f"{n}: JSON {j} +- {js_s}, text {t} +- {s}")
PY
finish
