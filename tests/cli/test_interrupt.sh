#!/usr/bin/env bash
# test_interrupt: real signals against the real binary (issue 15, item 3). A 3 h generated
# bundle is ingested again and again and stopped at a random point by SIGINT, SIGTERM or
# SIGKILL (seed printed). The point is one the ingest has reached, not a time: the test waits
# until the archive holds that many of the session's rows, then sends the signal (issue 23:
# random delays let an unpaced ingest, under a second on an idle machine, end before its
# signal). The ingest is paced (--speed 1000: at least 10.8 s for the drive), so that after
# the point it still has seconds of work left: the signal always lands inside the session.
# After SIGINT/SIGTERM the ingest exits 128 + the signal and its
# session is 'interrupted' with its true extent; after kill -9 the next ingest closes the open
# session the same way. Checked in SQL against the rows themselves: the extent is the first
# and last sample's time (never start 0), the summary's samples and duration are the rows'.
# Then retention under a quota deletes the oldest sessions, interrupted ones among them, by age.
# Usage: test_interrupt.sh PATH/TO/evtelem [SEED]
. "$(dirname "$0")/lib.sh"
seed=${2:-$(( $(date +%s) % 100000 ))}
need python3
echo "test_interrupt: seed $seed"
RANDOM=$seed
db=$tmp/a.db
dur=10800
"$bin" synth --vehicle vw-beetle --seed "$seed" --duration $dur --bundle "$tmp/b" > /dev/null ||
  { echo "FAIL: synth"; exit 1; }

# check.py STATE ID: session ID has state STATE and agrees with its rows
cat > "$tmp/check.py" <<'PY'
import json, sqlite3, sys
def s_dur(summ):
    return json.loads(summ).get("duration_s") if summ else None
db, want, sid = sys.argv[1], sys.argv[2], int(sys.argv[3])
c = sqlite3.connect(db)
row = c.execute("SELECT state, start_mono_ns, end_mono_ns, summary FROM sessions WHERE id = ?",
                (sid,)).fetchone()
if not row:
    print(f"FAIL: session {sid} is missing"); sys.exit(1)
state, t0, t1, summ = row
n, r0, r1 = c.execute("SELECT count(*), min(mono_ns), max(mono_ns) FROM samples WHERE session = ?",
                      (sid,)).fetchone()
errs = []
if state != want:
    errs.append(f"state {state}, not {want}")
if n > 0 and (t0, t1) != (r0, r1):
    errs.append(f"extent {t0}..{t1}, its rows {r0}..{r1}")
if t1 is None or (n > 0 and t0 == 0):  # (no rows at all: an empty extent, duration 0)
    errs.append(f"extent {t0}..{t1}")
if n == 0 and (t1 != t0 or s_dur(summ) != 0):
    errs.append(f"no rows, extent {t0}..{t1}")
s = json.loads(summ) if summ else {}
if s.get("samples") != n:
    errs.append(f"summary samples {s.get('samples')}, rows {n}")
if n > 0 and abs(s.get("duration_s", -1) - (r1 - r0) / 1e9) > 0.06:
    errs.append(f"summary duration {s.get('duration_s')}, rows {(r1 - r0) / 1e9}")
if n > 1 and abs((r1 - r0) / 1e9 * 10 + 1 - n) > 1:  # no hole: 10 Hz from first to last
    errs.append(f"{n} rows over {(r1 - r0) / 1e9} s")
if c.execute("PRAGMA integrity_check").fetchone()[0] != "ok":
    errs.append("integrity_check")
for e in errs:
    print(f"FAIL: session {sid}: {e}")
print(f"  session {sid}: {state}, {n} samples")
sys.exit(1 if errs else 0)
PY

# reach.py DB SID TARGET PID: waits until a session after SID holds TARGET rows (0), or PID
# has ended (1: it never got there), reading the archive as any reader does
cat > "$tmp/reach.py" <<'PY'
import os, sqlite3, sys, time
db, sid, target, pid = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
def alive():
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
t0 = time.monotonic()
while time.monotonic() - t0 < 240:
    n = 0
    try:
        c = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)
        row = c.execute("SELECT max(id) FROM sessions").fetchone()
        if row[0] and row[0] > sid:
            n = c.execute("SELECT count(*) FROM samples WHERE session = ?", (row[0],)).fetchone()[0]
        c.close()
    except sqlite3.Error:
        pass  # not created yet, or busy
    if n >= target:
        print(f"  reached: session {row[0]} holds {n} rows (point {target})")
        sys.exit(0)
    if not alive():
        print(f"  the ingest ended before its session held {target} rows ({n})")
        sys.exit(1)
    time.sleep(0.02)
print(f"  not reached in 240 s: {n} rows")
sys.exit(1)
PY

sid=0
killed=0
set -m # job control: a background job's SIGINT is not ignored (evtelem keeps an ignored one)
for round in $(seq 1 9); do
  case $((RANDOM % 3)) in 0) sig=INT ;; 1) sig=TERM ;; *) sig=KILL ;; esac
  # a point between 0.2 and 6 s of the paced ingest (of 10.8): 2,000 to 60,000 of 108,001 rows
  point=$(( 2000 + (RANDOM * 32768 + RANDOM) % 58001 ))
  "$bin" ingest "$tmp/b" --db "$db" --no-progress --force --speed 1000 > "$tmp/out" 2> "$tmp/err" &
  pid=$!
  python3 "$tmp/reach.py" "$db" $sid $point $pid || bad "round $round: $(cat "$tmp/err")"
  kill -s $sig $pid 2> /dev/null
  wait $pid
  rc=$?
  echo "round $round: SIG$sig at row $point: exit $rc"
  sid=$((sid + 1))
  if [ $killed = 1 ]; then
    # the session the kill -9 left open: closed by this ingest as interrupted
    grep -q "left open by a run that was killed closed as interrupted" "$tmp/err" ||
      bad "round $round: no word of the session left open: $(cat "$tmp/err")"
    python3 "$tmp/check.py" "$db" interrupted $((sid - 1)) || bad "round $round: session $((sid - 1))"
  fi
  killed=0
  case $sig in
    INT|TERM)
      want=$([ $sig = INT ] && echo 130 || echo 143)
      [ $rc = "$want" ] || bad "round $round: SIG$sig: exit $rc, not $want: $(cat "$tmp/err")"
      grep -q "interrupted by SIG$sig: session $sid closed as interrupted" "$tmp/err" ||
        bad "round $round: stderr: $(cat "$tmp/err")"
      python3 "$tmp/check.py" "$db" interrupted $sid || bad "round $round"
      # it stops after the batch it is writing: the rows it held at the point, and not all
      python3 - "$db" $sid $point <<'PY' || bad "round $round: the rows kept"
import sqlite3, sys
n = sqlite3.connect(sys.argv[1]).execute("SELECT count(*) FROM samples WHERE session = ?",
                                         (int(sys.argv[2]),)).fetchone()[0]
assert int(sys.argv[3]) <= n < 108001, (n, sys.argv[3])
PY
      ;;
    KILL)
      [ $rc = 137 ] || bad "round $round: kill -9: exit $rc"
      "$bin" sessions --db "$db" | tail -1 | awk -F'\t' '$3 == "open"' | grep -q . ||
        bad "round $round: not open"
      killed=1 ;;
  esac
done

# a whole ingest: it closes what the last kill left, and is complete itself
"$bin" ingest "$tmp/b" --db "$db" --no-progress --force > "$tmp/out" 2> "$tmp/err" || bad "final: $(cat "$tmp/err")"
sid=$((sid + 1))
[ $killed = 1 ] && { python3 "$tmp/check.py" "$db" interrupted $((sid - 1)) || bad "final: $((sid - 1))"; }
python3 "$tmp/check.py" "$db" complete $sid || bad "final ingest"
"$bin" sessions --db "$db" > "$tmp/list"
cat "$tmp/list"
[ "$(awk -F'\t' '$3 == "open"' "$tmp/list" | wc -l)" = 0 ] || bad "a session is still open"
awk -F'\t' '$3 ~ / s interrupted$/' "$tmp/list" | grep -q . || bad "sessions shows no interrupted one"
"$bin" sessions --db "$db" --json | python3 -c "
import json, sys
s = json.load(sys.stdin)
assert len(s) == $sid, len(s)
assert s[-1]['state'] == 'complete' and abs(s[-1]['samples'] - ($dur * 10 + 1)) <= 1, s[-1]
assert all(x['state'] in ('complete', 'interrupted') for x in s), s
" || bad "sessions --json"

# export and residual warn on an interrupted session (stderr), and still work
first_int=$(python3 -c "import sqlite3; print(sqlite3.connect('$db').execute(\"SELECT min(id) FROM sessions WHERE state = 'interrupted' AND id IN (SELECT session FROM samples)\").fetchone()[0] or '')")
if [ -n "$first_int" ]; then
  "$bin" export --db "$db" --session "$first_int" --format csv -o "$tmp/x.csv" 2> "$tmp/err" > /dev/null ||
    bad "export of interrupted session $first_int: $(cat "$tmp/err")"
  grep -q "session $first_int is interrupted" "$tmp/err" || bad "export did not warn: $(cat "$tmp/err")"
  "$bin" residual --db "$db" --session "$first_int" > /dev/null 2> "$tmp/err"
  grep -q "session $first_int is interrupted" "$tmp/err" || bad "residual did not warn: $(cat "$tmp/err")"
fi

# retention by age under a quota: a short drive into a 20 MB cap deletes the oldest sessions,
# interrupted or not, first; the ones left are the newest, in a row
"$bin" synth --vehicle vw-beetle --seed $((seed + 1)) --duration 600 --bundle "$tmp/s" > /dev/null
"$bin" ingest "$tmp/s" --db "$db" --quota-mb 20 --no-progress > /dev/null 2> "$tmp/err" ||
  bad "quota ingest: $(cat "$tmp/err")"
sid=$((sid + 1))
python3 - "$db" "$sid" <<'PY' || bad "retention by age"
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
ids = [r[0] for r in c.execute("SELECT id FROM sessions ORDER BY id")]
last = int(sys.argv[2])
print(f"  after the quota: sessions {ids}")
assert ids and ids[-1] == last and ids == list(range(ids[0], last + 1)), ids
assert ids[0] > 1, "nothing was deleted"
assert c.execute("SELECT count(*) FROM samples WHERE session NOT IN (SELECT id FROM sessions)").fetchone()[0] == 0
PY
finish "(seed $seed)"
