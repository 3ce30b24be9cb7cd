#!/usr/bin/env bash
# test_daemon_orphans: evtelemd's start closes the session a killed ingest left open (kill -9)
# as interrupted with its rows' extent, and leaves alone the open session of an ingest that is
# still running beside it (issue 15, item 3). Checked in SQL against the rows.
# Usage: test_daemon_orphans.sh BUILD_DIR
set -u
build=$(cd "$1" && pwd)
command -v python3 > /dev/null || { echo "SKIPPED: test_daemon_orphans needs python3" >&2; exit 77; }
tmp=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -9 "$p" 2> /dev/null; done; wait 2> /dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fails=0
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }
: > "$tmp/not-a-tty" # a source the loop refuses: the daemon runs on without data
printf '[daemon]\ndatabase = %s/a.db\nvehicle_id = t\n[gpsd]\nenabled = no\n[serial]\npath = %s\n' \
  "$tmp" "$tmp/not-a-tty" > "$tmp/d.conf"
"$build/evtelem" synth --vehicle vw-beetle --seed 2 --duration 7200 --bundle "$tmp/b" > /dev/null
set -m
daemon() { # runs evtelemd for 2 s
  "$build/evtelemd" -c "$tmp/d.conf" > "$tmp/d.log" 2>&1 & dp=$!; pids+=($dp)
  sleep 2
  kill -TERM $dp; wait $dp || bad "evtelemd exit $?: $(tail -5 "$tmp/d.log")"
}

# 1. an ingest killed with -9: its session stays open until the daemon starts
"$build/evtelem" ingest "$tmp/b" --db "$tmp/a.db" --no-progress > /dev/null 2>&1 & p=$!; pids+=($p)
# killed as soon as its first rows are committed (a fixed 1 s lost the race on a quiet
# machine: the whole 2 h bundle ingests in under a second)
for i in $(seq 1000); do
  [ "$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/a.db').execute('SELECT count(*) FROM samples').fetchone()[0])" 2> /dev/null)" -gt 0 ] 2> /dev/null && break
  sleep 0.01
done
kill -9 $p; wait $p 2> /dev/null
daemon
grep -q "1 sessions left open by an earlier run closed as interrupted" "$tmp/d.log" ||
  bad "the daemon did not say so: $(cat "$tmp/d.log")"
python3 - "$tmp/a.db" <<'PY' || bad "session 1"
import json, sqlite3, sys
c = sqlite3.connect(sys.argv[1])
state, t0, t1, summ = c.execute("SELECT state, start_mono_ns, end_mono_ns, summary FROM sessions WHERE id = 1").fetchone()
n, r0, r1 = c.execute("SELECT count(*), min(mono_ns), max(mono_ns) FROM samples WHERE session = 1").fetchone()
s = json.loads(summ)
print(f"  killed ingest: {state}, {n} samples, {t0}..{t1}, summary {s['samples']} samples {s['duration_s']} s")
assert state == "interrupted" and n > 0 and (t0, t1) == (r0, r1), (state, n, t0, t1, r0, r1)
assert s["samples"] == n and abs(s["duration_s"] - (r1 - r0) / 1e9) < 0.06, s
PY

# 2. an ingest running (paced, 200x) while the daemon starts: its session is left open
"$build/evtelem" ingest "$tmp/b" --db "$tmp/a.db" --no-progress --force --speed 200 \
  > /dev/null 2> "$tmp/i.err" & p=$!; pids+=($p)
for i in $(seq 50); do
  [ "$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/a.db').execute(\"SELECT count(*) FROM sessions WHERE state = 'open'\").fetchone()[0])")" = 1 ] && break
  sleep 0.1
done
daemon
grep -q "left open by an earlier run" "$tmp/d.log" && bad "the daemon closed a live ingest's session"
state=$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/a.db').execute('SELECT state FROM sessions WHERE id = 2').fetchone()[0])")
[ "$state" = open ] || bad "the running ingest's session is $state"
kill -TERM $p; wait $p; rc=$?
[ $rc = 143 ] || bad "the ingest: exit $rc: $(cat "$tmp/i.err")"
state=$(python3 -c "import sqlite3; print(sqlite3.connect('$tmp/a.db').execute('SELECT state FROM sessions WHERE id = 2').fetchone()[0])")
[ "$state" = interrupted ] || bad "after SIGTERM the ingest's session is $state"
[ $fails = 0 ] && echo "test_daemon_orphans: ok" || echo "test_daemon_orphans: $fails failures"
[ $fails = 0 ]
