#!/usr/bin/env bash
# test_report: `evtelem report` and `evtelem sim --report` on the command line: usage errors
# (exit 2), bad input (exit 1, a message naming what was wrong), a report written whole or not
# at all (an existing file is kept on failure), and the data a report carries (its JSON parsed
# by Python, the session's rows bounded by --max-points). The pages themselves are drawn in
# tests/browser/report.mjs. Usage: test_report.sh PATH/TO/evtelem SRC_DIR
. "$(dirname "$0")/lib.sh"
src=$2

# (report opens the archive before it looks for the template: sim reaches it with no archive)
if ! "$bin" sim --vehicle vw-beetle --cycle udds --report "$tmp/probe.html" 2>&1 | grep -q "built without"; then
  have_report=1
else
  have_report=0
  echo "SKIP (loud): this evtelem was built without node_modules: only the usage checks run" >&2
fi

expect 0 "SYNOPSIS" -- "$bin" report --help
expect 0 "report" -- "$bin" --help
expect 2 "--db is required" -- "$bin" report --session 1 -o "$tmp/x.html"
expect 2 "--session is required" -- "$bin" report --db "$tmp/d.db" -o "$tmp/x.html"
expect 2 "-o FILE.html is required" -- "$bin" report --db "$tmp/d.db" --session 1
expect 2 "--session 'abc'" -- "$bin" report --db "$tmp/d.db" --session abc -o "$tmp/x.html"
expect 2 "--session '0'" -- "$bin" report --db "$tmp/d.db" --session 0 -o "$tmp/x.html"
expect 2 "--max-points '5'" -- "$bin" report --db "$tmp/d.db" --session 1 -o "$tmp/x.html" --max-points 5
expect 2 "unknown option" -- "$bin" report --db "$tmp/d.db" --session 1 -o "$tmp/x.html" --bogus
expect 0 "--report FILE.html" -- "$bin" sim --help

if [ "$have_report" = 1 ]; then
  "$bin" ingest "$src/data/sample/beetle-drive" --db "$tmp/d.db" --no-progress >/dev/null 2>&1 ||
    bad "ingest of the sample drive failed"
  expect 1 "no-such.db" -- "$bin" report --db "$tmp/no-such.db" --session 1 -o "$tmp/x.html"
  [ ! -e "$tmp/x.html" ] && [ ! -e "$tmp/x.html.tmp" ] && ok || bad "a failed report left a file"
  echo "not a database" >"$tmp/text.db"
  expect 1 "not an evtelem archive" -- "$bin" report --db "$tmp/text.db" --session 1 -o "$tmp/x.html"
  echo keep >"$tmp/keep.html"
  expect 1 "no session 99" -- "$bin" report --db "$tmp/d.db" --session 99 -o "$tmp/keep.html"
  [ "$(cat "$tmp/keep.html")" = keep ] && ok || bad "a failed report overwrote an existing file"
  expect 1 "/no/such/dir" -- "$bin" report --db "$tmp/d.db" --session 1 -o /no/such/dir/r.html
  expect 1 "/no/such/dir" -- "$bin" sim --vehicle vw-beetle --cycle udds --report /no/such/dir/s.html
  expect 1 "no-such.ini" -- "$bin" report --db "$tmp/d.db" --session 1 -o "$tmp/x.html" --vehicle no-such.ini
  # a session without samples: its rows deleted with Python's sqlite3
  cp "$tmp/d.db" "$tmp/empty.db"
  python3 -c 'import sqlite3,sys; c=sqlite3.connect(sys.argv[1]); c.execute("delete from samples"); c.commit()' "$tmp/empty.db"
  expect 1 "session 1 has no samples" -- "$bin" report --db "$tmp/empty.db" --session 1 -o "$tmp/x.html"

  expect 0 "12001 rows" -- "$bin" report --db "$tmp/d.db" --session 1 -o "$tmp/r.html" --max-points 1000
  expect 0 "" -- "$bin" sim --vehicle gmc-jimmy --cycle nycc --cycles 2 --report "$tmp/s.html"
  # the data: one JSON object in place of the template's marker; --max-points bounds the rows
  python3 - "$tmp/r.html" "$tmp/s.html" "$tmp/d.db" <<'PY' && ok || bad "the reports' data"
import json, re, sqlite3, sys
def data(path):
    html = open(path, encoding="utf-8").read()
    assert "@EVTELEM_REPORT_DATA@" not in html, "marker left in " + path
    m = re.search(r'<script type="application/json" id="evtelem-report-data">(.*?)</script>', html, re.S)
    return json.loads(m.group(1))
r, s = data(sys.argv[1]), data(sys.argv[2])
assert r["kind"] == "session" and s["kind"] == "sim"
n = len(r["cols"]["t_s"])
assert 900 <= n <= 1000, n                      # 12001 rows, every 13th
assert all(len(v) == n for v in r["cols"].values())
assert any("every 13th" in x for x in r["notes"]), r["notes"]
assert r["summary"]["samples"] == 12001 and abs(r["summary"]["distance_km"] - 17.73) < 0.01
t = r["cols"]["t_s"]
assert t[0] == 0 and abs(t[1] - 1.3) < 1e-9     # 13 rows of 0.1 s
# the speed in km/h and the distance in km, from the archive's own rows (issue 23): every 13th
# row's speed_mps x 3.6, and the trapezoids of speed over time up to it (the drive has no hole)
rows = sqlite3.connect(sys.argv[3]).execute(
    "SELECT mono_ns, speed_mps FROM samples WHERE session = 1 ORDER BY mono_ns").fetchall()
dist, d = [0.0], 0.0
for (t0, v0), (t1, v1) in zip(rows, rows[1:]):
    d += 0.5 * (v0 + v1) * (t1 - t0) / 1e9 / 1000.0
    dist.append(d)
assert r["units"]["speed"] == "km/h" and r["units"]["distance"] == "km", r["units"]
for k, (sp, km) in enumerate(zip(r["cols"]["speed"], r["cols"]["dist"])):
    want = rows[13 * k][1] * 3.6
    assert abs(sp - want) <= 1e-4 * max(1.0, want), (k, sp, want)
    assert abs(km - dist[13 * k]) <= 1e-5 * max(1.0, dist[13 * k]), (k, km, dist[13 * k])
assert max(r["cols"]["speed"]) > 50, max(r["cols"]["speed"])  # a drive, not a walk
rows = {x[2]: x[1] for x in s["tables"][0]["rows"]}
assert rows["route.cycles_complete"] == 2, rows
ts = s["cols"]["t_s"]                           # every 1 s step of both cycles kept
assert ts == [float(i + 1) for i in range(len(ts))] and len(ts) > 1000, ts[:3]
assert len(s["pie"]) == 4 and all(p["kwh"] >= 0 for p in s["pie"])
PY
  # the sim report against the route it drove (issue 23): 121 rows up to 30 mph and back,
  # twice; step k aims at the route's row (k mod 120) + 1 (row 0 is the start), in mph as the
  # report's units say, the car on it, in its one gear, gear 1
  python3 -c '
for i in range(121):
    print(f"{min(i, 120 - i, 60) * 0.5:.1f}\t300")' > "$tmp/ramp.txt"
  expect 0 "" -- "$bin" sim --vehicle vw-beetle --route "$tmp/ramp.txt" --cycles 2 --report "$tmp/ramp.html"
  python3 - "$tmp/ramp.txt" "$tmp/ramp.html" <<'PY' && ok || bad "the sim report against its route"
import json, re, sys
route = [float(l.split()[0]) for l in open(sys.argv[1])]
html = open(sys.argv[2], encoding="utf-8").read()
r = json.loads(re.search(r'<script type="application/json" id="evtelem-report-data">(.*?)</script>', html, re.S).group(1))
c = r["cols"]
assert r["units"]["speed"] == "mph", r["units"]
assert len(c["t_s"]) == 240, len(c["t_s"])
for k in range(240):
    want = route[k % 120 + 1]
    assert abs(c["speed_target"][k] - want) < 1e-9, (k, c["speed_target"][k], want)
    assert abs(c["speed"][k] - want) < 0.002, (k, c["speed"][k], want)
    assert c["gear"][k] == 1, (k, c["gear"][k])
PY
fi
finish
