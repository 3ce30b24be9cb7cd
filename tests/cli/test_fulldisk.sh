#!/usr/bin/env bash
# test_fulldisk: `evtelem ingest` on a small filesystem of its own (a 64 MiB tmpfs in a private
# mount namespace), filled several times over by drives of varied length: every new session
# must be stored whole (its rows: 10 Hz x its duration, by hand; every other one with --raw,
# its frames: its log's lines), the sessions retention left must be whole too, and
# integrity_check must pass after every ingest (issue 15, item 1; issue 22).
# Usage: test_fulldisk.sh PATH/TO/evtelem [SEED]
. "$(dirname "$0")/lib.sh"
seed=${2:-$(( $(date +%s) % 100000 ))}
if [ "${EVTELEM_IN_NS:-}" != 1 ]; then
  [ "$(id -u)" = 0 ] || skip "needs root (a private tmpfs)"
  need unshare python3
  rmdir "$tmp" # the run in the namespace makes its own (exec skips the EXIT trap)
  EVTELEM_IN_NS=1 exec unshare -m --propagation private "$0" "$bin" "$seed"
  skip "unshare -m failed"
fi
on_exit='umount "$tmp/disk" 2>/dev/null'
mkdir "$tmp/disk"
mount -t tmpfs -o size=64m tmpfs "$tmp/disk" || skip "cannot mount a 64 MiB tmpfs"
echo "test_fulldisk: seed $seed"

# drives of 5 min to 2 h (a 2 h drive is ~19 MB in the archive: three fill the disk); the
# first four are the issue's (four 2 h drives, then a 5 min one)
durations="7200 7200 7200 7200 300"
RANDOM=$seed
for k in $(seq 1 12); do durations="$durations $(( (RANDOM % 24 + 1) * 300 ))"; done
echo "test_fulldisk: drives (s): $durations"

k=0
for d in $durations; do
  k=$((k + 1))
  "$bin" synth --vehicle vw-beetle --seed $((seed + k)) --duration "$d" --bundle "$tmp/b$k" \
    > /dev/null 2>&1 || { bad "synth $k"; continue; }
  # every other drive with its raw frames (blocks, issue 22): they must be whole as well
  raw=() nframes=0
  [ $((k % 2)) = 1 ] && { raw=(--raw); nframes=$(grep -c '^(' "$tmp/b$k/can.log"); }
  timeout 120 "$bin" ingest "$tmp/b$k" --db "$tmp/disk/a.db" --no-progress "${raw[@]}" > "$tmp/out" 2> "$tmp/err"
  rc=$?
  rm -rf "$tmp/b$k"
  [ $rc = 0 ] || bad "ingest $k ($d s): exit $rc: $(cat "$tmp/err")"
  # the new session: 10 Hz over d seconds (the grid's first and last points: d x 10 + 1)
  python3 - "$tmp/disk/a.db" "$d" "$k" "$nframes" "$tmp/frames.txt" <<'PY' || bad "ingest $k ($d s): see above"
import json, sqlite3, sys
db, d, k, nframes, ledger = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), sys.argv[5]
c = sqlite3.connect(db)
ok = True
def fail(msg):
    global ok
    ok = False
    print(f"FAIL: ingest {k} ({d} s): {msg}")
ic = c.execute("PRAGMA integrity_check").fetchone()[0]
if ic != "ok":
    fail(f"integrity_check: {ic}")
cols = [r[1] for r in c.execute("PRAGMA table_info(sessions)")]
state = "state" in cols
sid, summ = c.execute("SELECT id, summary FROM sessions ORDER BY id DESC LIMIT 1").fetchone()
n = c.execute("SELECT count(*) FROM samples WHERE session = ?", (sid,)).fetchone()[0]
if abs(n - (10 * d + 1)) > 1:
    fail(f"session {sid} holds {n} samples, not {10 * d + 1}")
# the raw frames: the new session's are its log's, and each session left keeps all of its own
with open(ledger, "a") as f:
    f.write(f"{sid} {nframes}\n")
want = dict(map(int, l.split()) for l in open(ledger))
for s_id, in c.execute("SELECT id FROM sessions"):
    have = c.execute("SELECT coalesce(sum(frames), 0) FROM frame_blocks WHERE session = ?",
                     (s_id,)).fetchone()[0]
    if have != want.get(s_id, 0):
        fail(f"session {s_id} holds {have} raw frames, not {want.get(s_id, 0)}")
orphans = c.execute("SELECT count(*) FROM frame_blocks WHERE session NOT IN (SELECT id FROM sessions)").fetchone()[0]
if orphans:
    fail(f"{orphans} blocks of deleted sessions left")
# every session left: its summary's sample count is its rows', and it says it is complete
for sid, summ, st in c.execute("SELECT id, summary, %s FROM sessions" % ("state" if state else "NULL")):
    rows = c.execute("SELECT count(*) FROM samples WHERE session = ?", (sid,)).fetchone()[0]
    s = json.loads(summ) if summ else {}
    if s.get("samples") != rows:
        fail(f"session {sid}: summary says {s.get('samples')} samples, it holds {rows}")
    if state and st != "complete":  # not even "deleting": retention finishes a session it starts
        fail(f"session {sid}: state {st}")
used = c.execute("SELECT page_count * page_size FROM pragma_page_count, pragma_page_size").fetchone()[0]
print(f"  ingest {k}: {d} s, session {sid}, {n} samples, {nframes} raw frames; {c.execute('SELECT count(*) FROM sessions').fetchone()[0]} sessions, archive {used / 1048576:.1f} MiB")
sys.exit(0 if ok else 1)
PY
done
# --quota-mb below the file: the file cannot shrink, so retention frees pages inside it until
# the pages in use fit the quota; new drives are stored whole and the pages in use stay under it
for d in 7200 3600 7200; do
  k=$((k + 1))
  "$bin" synth --vehicle vw-beetle --seed $((seed + k)) --duration "$d" --bundle "$tmp/b$k" \
    > /dev/null 2>&1
  timeout 120 "$bin" ingest "$tmp/b$k" --db "$tmp/disk/a.db" --quota-mb 30 --no-progress \
    > /dev/null 2> "$tmp/err" || bad "quota ingest $k: $(cat "$tmp/err")"
  rm -rf "$tmp/b$k"
  python3 - "$tmp/disk/a.db" "$d" <<'PY' || bad "quota ingest $k ($d s)"
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
d = int(sys.argv[2])
sid, state = c.execute("SELECT id, state FROM sessions ORDER BY id DESC LIMIT 1").fetchone()
n = c.execute("SELECT count(*) FROM samples WHERE session = ?", (sid,)).fetchone()[0]
used = c.execute("SELECT (page_count - freelist_count) * page_size FROM pragma_page_count, "
                 "pragma_freelist_count, pragma_page_size").fetchone()[0]
print(f"  --quota-mb 30: session {sid} {state}, {n} samples; pages in use {used / 1048576:.1f} MiB")
assert state == "complete" and abs(n - (10 * d + 1)) <= 1, (state, n)
assert used <= 30 * 1048576, used
assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
PY
done
df -k "$tmp/disk" | tail -1

# item 2: a drive larger than the whole quota, with nothing to delete, is cut short: exit 1,
# state truncated, and its summary says what its rows say (it said 72000 samples, 7199.9 s)
"$bin" synth --vehicle vw-beetle --seed "$seed" --duration 7200 --bundle "$tmp/big" > /dev/null 2>&1
"$bin" ingest "$tmp/big" --db "$tmp/disk/t.db" --quota-mb 6 --no-progress > /dev/null 2> "$tmp/err"
rc=$?
[ $rc = 1 ] && grep -q "stored as truncated" "$tmp/err" || bad "truncated: exit $rc: $(cat "$tmp/err")"
python3 - "$tmp/disk/t.db" <<'PY' || bad "truncated session"
import json, sqlite3, sys
c = sqlite3.connect(sys.argv[1])
state, t0, t1, summ = c.execute("SELECT state, start_mono_ns, end_mono_ns, summary FROM sessions").fetchone()
n, r0, r1 = c.execute("SELECT count(*), min(mono_ns), max(mono_ns) FROM samples").fetchone()
s = json.loads(summ)
print(f"  truncated: {state}, {n} samples of 72001, summary {s['samples']} samples, {s['duration_s']} s")
assert state == "truncated", state
assert 0 < n < 72001 and s["samples"] == n, (n, s)
assert (t0, t1) == (r0, r1) and abs(s["duration_s"] - (r1 - r0) / 1e9) < 0.06, (t0, t1, r0, r1, s)
assert s["rows_lost"] > 0 and s["state"] == "truncated", s
assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
PY
"$bin" sessions --db "$tmp/disk/t.db" | awk -F'\t' '$3 ~ /^[0-9]+ s truncated$/' | grep -q . ||
  bad "sessions does not say truncated: $("$bin" sessions --db "$tmp/disk/t.db")"
[ $fails = 0 ] && echo "test_fulldisk: all $k ingests stored"
finish "(seed $seed)"
