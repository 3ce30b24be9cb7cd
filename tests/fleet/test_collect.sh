#!/usr/bin/env bash
# test_collect: one car through the shipped bridge configuration to the shipped central broker
# configuration (TLS, the car's own user, the ACL: tests/fleet/lib.sh), evtelem collect over
# TLS as evtelem-collect into a private PostgreSQL, and evtelem push (about 60 s).
#  - seq: every message of the session (snapshots, events, the summary) numbered 0..N once,
#    the summary last, as the independent subscriber and the car's archive count them;
#  - exactly once across a kill -9 of the collector in the middle of a batch (a table lock
#    holds its transaction open: the messages were read, not committed, not acknowledged);
#  - the stored snapshots are the car's rows (values compared with its SQLite archive);
#  - bad input kept in evtelem_rejected with the reason, a duplicate dropped;
#  - push: the full-rate rows exactly (every value, compared as text), a second push sends
#    nothing, an interrupted push resumes, another archive under the same id is refused;
#  - evtelem residual --pg gives the report of --db, also as a role that may only SELECT (it
#    opens read-only: nothing created, nothing migrated); the schema version is kept and a newer
#    one refused.
# Usage: test_collect.sh PATH/TO/evtelem SOURCE_DIR
set -u
bin=$1
src=$2
. "$src/tests/fleet/lib.sh"
fleet_need_tools
tmp=$(mktemp -d)
trap fleet_cleanup EXIT
fail=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }

pg_start || { echo "FAIL: PostgreSQL did not start"; cat "$tmp/pg/server.log"; exit 1; }
# a backend whose client is gone aborts its query (and its transaction) within 100 ms, so the
# killed collector's batch is rolled back, as if its computer had died, instead of being
# committed by its orphaned backend once the lock goes: then only the broker's redelivery can
# bring those messages back, which is what the test is about
sql "ALTER DATABASE evt SET client_connection_check_interval = '100ms'" >/dev/null

# the central broker and the car's, with the shipped configurations
fleet_init || exit 1
car_enrol c1 || exit 1
central_start || exit 1
port=$(free_port)
car_broker car "$port" c1
wait_port "$port" || { echo "FAIL: the car's broker"; cat "$tmp/car.log"; exit 1; }

collector() {
  "$bin" collect "${collect_mqtt[@]}" --pg "$conninfo" --flush-ms 100 >>"$tmp/collect.out" 2>>"$tmp/collect.log" &
  collect_pid=$!
  fleet_pids+=($collect_pid)
}
collector
mq_as evtelem-dashboard mosquitto_sub -q 1 -c -i test-indep -v -t 'evtelem/+/snapshot' \
  -t 'evtelem/+/event/+' -t 'evtelem/+/session/+/summary' >"$tmp/indep.txt" 2>/dev/null &
fleet_pids+=($!)

# a 10-minute drive with two error frames (events) in its CAN log
"$bin" synth --vehicle vw-beetle --seed 5 --duration 600 --bundle "$tmp/b" >/dev/null || { echo "FAIL: synth"; exit 1; }
add_error_frames "$tmp/b/can.log"
sleep 1
"$bin" ingest "$tmp/b" --db "$tmp/car.db" --mqtt "127.0.0.1:$port" --vehicle-id c1 --speed 20 \
  --no-progress >"$tmp/ingest.txt" 2>&1 &
ingest=$!

# 8 s in: hold the snapshot table; the collector's next batch waits inside its transaction
sleep 8
psql -X -q -h 127.0.0.1 -p "$pg_port" -U evt -d evt \
  -c "BEGIN; LOCK TABLE evtelem_snapshots IN ACCESS EXCLUSIVE MODE; SELECT pg_sleep(6); COMMIT;" \
  >/dev/null 2>&1 &
lockp=$!
waiting=0
for _ in $(seq 40); do
  waiting=$(sql "SELECT count(*) FROM pg_stat_activity WHERE wait_event_type = 'Lock' AND query LIKE 'INSERT INTO evtelem_snapshots%'")
  [ "$waiting" -ge 1 ] && break
  sleep 0.1
done
kill -9 "$collect_pid"
echo "collector killed -9 with ${waiting} batch waiting on the lock inside its transaction"
[ "$waiting" -ge 1 ] || bad "the collector's batch was not caught in its transaction"
wait "$lockp"
sleep 0.5
grep -q "connection to client lost" "$tmp/pg/server.log" &&
  ok "the killed collector's batch was rolled back: its messages are only in the broker's session" ||
  bad "the killed collector's transaction was not rolled back (server log: $(tail -3 "$tmp/pg/server.log"))"
collector
wait "$ingest" || bad "ingest exit $?"
# the broker was up throughout: every message it acknowledged has left the car's outbox
left=$(python3 -c "import sqlite3,sys; print(sqlite3.connect(sys.argv[1]).execute('SELECT count(*) FROM outbox').fetchone()[0])" "$tmp/car.db")
[ "$left" = 0 ] || bad "$left messages left in the outbox after the broker acknowledged them: $(grep mqtt: "$tmp/ingest.txt")"
# until the collector has the session's summary and nothing more arrives
for _ in $(seq 60); do
  n1=$(sql "SELECT count(*) FROM evtelem_snapshots")
  s1=$(sql "SELECT count(*) FROM evtelem_sessions WHERE summary IS NOT NULL")
  sleep 1
  n2=$(sql "SELECT count(*) FROM evtelem_snapshots")
  [ "$s1" -ge 1 ] && [ "$n1" = "$n2" ] && break
done
sleep 1

# independent expectations: the car's archive (SQLite) and a subscriber of our own
sql "SELECT 's', seq, data->>'mono_s', data->>'speed_mps' FROM evtelem_snapshots WHERE vehicle_id = 'c1'
     UNION ALL SELECT 'e', seq, name, '' FROM evtelem_events WHERE vehicle_id = 'c1'
     UNION ALL SELECT 'u', (summary->>'seq')::bigint, '', '' FROM evtelem_sessions WHERE vehicle_id = 'c1' AND summary IS NOT NULL" \
  >"$tmp/pg_msgs.txt"
python3 - "$tmp/car.db" "$tmp/indep.txt" "$tmp/pg_msgs.txt" <<'PY' || fail=1
import json, sqlite3, sys
db = sqlite3.connect(sys.argv[1])
rows = db.execute("SELECT mono_ns, speed_mps FROM samples WHERE session = 1 ORDER BY mono_ns").fetchall()
events = db.execute("SELECT name FROM events WHERE session = 1").fetchall()
snap_rows = rows[::10]            # one snapshot per second of the 10 Hz grid, the first row's first
speed = {round(ns / 1e9, 3): v for ns, v in rows}
pg = [l.rstrip("\n").split("\t") for l in open(sys.argv[3]) if l.strip()]
ok = True
def check(cond, what):
    global ok
    print(("ok: " if cond else "FAIL: ") + what)
    ok = ok and cond
snaps = [r for r in pg if r[0] == "s"]
evs = [r for r in pg if r[0] == "e"]
summ = [r for r in pg if r[0] == "u"]
check(len(snaps) == len(snap_rows), f"snapshots stored {len(snaps)}, the car's archive implies {len(snap_rows)} ({len(rows)} rows)")
check(len({r[2] for r in snaps}) == len(snaps), "each snapshot (its mono_s) stored once")
check(all(abs(float(r[3]) - speed[float(r[2])]) <= 1e-5 * max(1.0, abs(speed[float(r[2])])) for r in snaps),
      "every stored snapshot's speed is the car's row at its mono_s")
check(len(evs) == len(events) == 2, f"events stored {len(evs)}, in the car's archive {len(events)}")
seqs = sorted(int(r[1]) for r in pg)
check(len(summ) == 1 and int(summ[0][1]) == len(snaps) + len(evs) and seqs == list(range(len(seqs))),
      f"seq numbers 0..{seqs[-1] if seqs else '?'} once each across kinds, the summary last")
ind = set()
raw = 0
for l in open(sys.argv[2]):
    t, _, p = l.rstrip("\n").partition(" ")
    raw += 1
    ind.add((t.split("/")[2], json.loads(p).get("seq")))
pgset = {({"s": "snapshot", "e": "event", "u": "session"}[r[0]], int(r[1])) for r in pg}
check(ind == pgset, f"the independent subscriber saw the same {len(ind)} messages ({raw} deliveries)")
sys.exit(0 if ok else 1)
PY
# what a dashboard on the central broker sees of the car: its retained status (forwarded with
# the retained flag) and the bridge's own state
mq_as evtelem-dashboard mosquitto_sub -v --retained-only -W 2 -t 'evtelem/c1/status' -t 'evtelem/c1/state/+' \
  -t '$SYS/broker/connection/evtelem-bridge-c1/state' >"$tmp/retained.txt" 2>/dev/null
grep -qx "evtelem/c1/status offline" "$tmp/retained.txt" && grep -q "^evtelem/c1/state/speed_mps [0-9.]*$" "$tmp/retained.txt" &&
  grep -qx '$SYS/broker/connection/evtelem-bridge-c1/state 1' "$tmp/retained.txt" &&
  ok "the central broker holds the car's retained status and values and its bridge's state" ||
  bad "retained on the central broker: $(cat "$tmp/retained.txt")"
grep -q "kept our session" "$tmp/collect.log" && ok "the restarted collector found its session" ||
  bad "the restarted collector did not resume its session"

# bad input and a duplicate, straight to the central broker from a car of its own (x1: the
# ACL lets it write evtelem/x1/# only)
car_enrol x1 || exit 1
pubc() { mq_as x1 mosquitto_pub -q 1 "$@"; }
pubc -t evtelem/x1/snapshot -m 'not json'
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000000, "session": 1}'
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000000.5, "session": 1, "seq": 7, "speed_mps": 3}'
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000000.5, "session": 1, "seq": 7, "speed_mps": 3}'
# valid JSON that jsonb refuses (a number beyond numeric's range): kept as a reject with the
# server's reason, and the collector goes on (it once retried the batch for ever: the reject
# had no topic, which evtelem_rejected requires)
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000001, "session": 1, "seq": 8, "x": 1e999999}'
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000001.5, "session": 1, "seq": 9, "speed_mps": 4}'
sleep 3
rej=$(sql "SELECT reason FROM evtelem_rejected ORDER BY id")
echo "$rej" | grep -q "payload byte 0: not a JSON object" && echo "$rej" | grep -q 'no "seq"' &&
  [ "$(echo "$rej" | wc -l)" -eq 3 ] && ok "three bad messages kept with their reasons" || bad "rejects: $rej"
[ "$(sql "SELECT topic FROM evtelem_rejected ORDER BY id DESC LIMIT 1")" = evtelem/x1/snapshot ] &&
  ok "a payload the server refused is kept with its topic" || bad "the server's reject: $rej"
[ "$(sql "SELECT convert_from(payload, 'UTF8') FROM evtelem_rejected ORDER BY id LIMIT 1")" = "not json" ] &&
  ok "a rejected payload is kept byte for byte" || bad "the rejected payload: $(sql "SELECT payload FROM evtelem_rejected ORDER BY id LIMIT 1")"
# identities that cannot be (issue 23): session 0 (ids start at 1), a seq that is not a whole
# count, a ts far before any clock, a summary whose session is not its topic's, session 0's
# summary; each kept with the reason the collector gives, none stored
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000002, "session": 0, "seq": 10, "speed_mps": 5}'
pubc -t evtelem/x1/snapshot -m '{"ts": 1800000002.5, "session": 1, "seq": 10.5, "speed_mps": 5}'
pubc -t evtelem/x1/snapshot -m '{"ts": -1e12, "session": 1, "seq": 11, "speed_mps": 5}'
pubc -t evtelem/x1/session/2/summary -m '{"ts": 1800000003, "session": 3, "seq": 12}'
pubc -t evtelem/x1/session/0/summary -m '{"ts": 1800000003, "seq": 13}'
sleep 3
rej=$(sql "SELECT reason FROM evtelem_rejected ORDER BY id OFFSET 3")
[ "$(echo "$rej" | wc -l)" -eq 5 ] && echo "$rej" | grep -qF '"session" 0: not a session id' &&
  echo "$rej" | grep -qF '"seq" 10.5: not a count' && echo "$rej" | grep -qF '"ts" -1000000000000: not epoch' &&
  echo "$rej" | grep -qF "the summary's \"session\" is not its topic's" &&
  echo "$rej" | grep -qF 'session/<id>/summary: not a session id' &&
  ok "session 0, a fractional seq, a ts out of range and two bad summaries kept as rejects" ||
  bad "rejects of bad identities: $rej"
[ "$(sql "SELECT count(*) FROM evtelem_snapshots WHERE vehicle_id = 'x1'")" = 2 ] &&
  [ "$(sql "SELECT count(*) FROM evtelem_sessions WHERE vehicle_id = 'x1' AND session IN (0, 2, 3)")" = 0 ] &&
  ok "none of them stored" || bad "a bad identity was stored"
[ "$(sql "SELECT count(*) FROM evtelem_snapshots WHERE vehicle_id = 'x1'")" = 2 ] &&
  [ "$(sql "SELECT DISTINCT to_char(ts AT TIME ZONE 'UTC', 'YYYY-MM') FROM evtelem_snapshots WHERE vehicle_id = 'x1'")" = 2027-01 ] &&
  [ "$(sql "SELECT count(*) FROM pg_inherits WHERE inhparent = 'evtelem_snapshots'::regclass")" = 3 ] &&
  ok "a duplicate stored once, in its month's partition (made on demand)" || bad "duplicate or partition"

# push: full rate, exact, idempotent, resumable
"$bin" push --db "$tmp/car.db" --pg "$conninfo" --vehicle-id c1 --chunk 100 >"$tmp/push1.txt" 2>&1 &
pushp=$!
sleep 0.3
kill -9 $pushp 2>/dev/null
wait $pushp 2>/dev/null
part=$(sql "SELECT count(*) FROM evtelem_samples")
"$bin" push --db "$tmp/car.db" --pg "$conninfo" --vehicle-id c1 >"$tmp/push2.txt" 2>&1 || bad "push: $(cat "$tmp/push2.txt")"
"$bin" push --db "$tmp/car.db" --pg "$conninfo" --vehicle-id c1 >"$tmp/push3.txt" 2>&1 || bad "push again"
cat "$tmp/push2.txt"
sql "SELECT seq, mono_ns, utc_s, speed_mps, lat, lon, elevation_m, grade, pack_v, pack_a, power_kw, energy_kwh,
            soc_pct, motor_rpm, model_power_kw, model_soc_pct, soc_measured_current_pct, residual_kw
     FROM evtelem_samples WHERE vehicle_id = 'c1' AND session = 1 ORDER BY seq" >"$tmp/pg_rows.txt"
python3 - "$tmp/car.db" "$tmp/pg_rows.txt" "$part" "$tmp/push2.txt" "$tmp/push3.txt" <<'PY' || fail=1
import sqlite3, sys
db = sqlite3.connect(sys.argv[1])
car = db.execute("""SELECT s.mono_ns, s.utc_s, s.speed_mps, s.lat, s.lon, s.elevation_m, s.grade, s.pack_v,
       s.pack_a, s.power_kw, s.energy_kwh, s.soc_pct, s.motor_rpm, m.power_kw, m.soc_pct,
       m.soc_measured_current_pct, m.residual_kw FROM samples s LEFT JOIN model m
       ON m.session = s.session AND m.mono_ns = s.mono_ns WHERE s.session = 1 ORDER BY s.mono_ns""").fetchall()
# every field equal as a number (the push writes each double so that it reads back the same)
def same(w, g):
    if w is None: return g == ""
    return g != "" and float(g) == float(w)
got = [l.rstrip("\n").split("\t") for l in open(sys.argv[2])]
want = [[i] + list(row) for i, row in enumerate(car)]
diff = [(w, g) for w, g in zip(want, got) if len(w) != len(g) or not all(same(a, b) for a, b in zip(w, g))]
ok = len(want) == len(got) and not diff
print(("ok: " if ok else "FAIL: ") + f"push: {len(got)} rows in the central archive, the car has {len(want)}; "
      f"every value equal: {not diff}" + (f" (first difference: {diff[0]})" if diff else ""))
part = int(sys.argv[3])
print(f"ok: the killed push had stored {part} rows first" if 0 <= part <= len(want) else "FAIL: killed push")
second = open(sys.argv[4]).read()
resumed = f"{len(want) - part} rows sent" in second
print(("ok: " if resumed else "FAIL: ") + f"the next push sent the {len(want) - part} rows after them")
again = "0 rows sent" in open(sys.argv[5]).read()
print(("ok: " if again else "FAIL: ") + "a second push sent nothing")
sys.exit(0 if ok and resumed and again and 0 <= part <= len(want) else 1)
PY
"$bin" synth --vehicle vw-beetle --seed 6 --duration 200 --bundle "$tmp/b2" >/dev/null &&
  "$bin" ingest "$tmp/b2" --db "$tmp/other.db" --no-progress >/dev/null || bad "second archive"
if "$bin" push --db "$tmp/other.db" --pg "$conninfo" --vehicle-id c1 >"$tmp/push4.txt" 2>&1; then
  bad "another archive's session 1 was pushed onto c1's"
else
  grep -q "comes from another archive" "$tmp/push4.txt" && ok "another archive under the same vehicle id refused" ||
    bad "refusal message: $(cat "$tmp/push4.txt")"
fi

# residual from the central archive: the report of the car's archive
"$bin" residual --pg "$conninfo" --vehicle-id c1 --session 1 >"$tmp/res_pg.txt" 2>"$tmp/res_pg.err" || bad "residual --pg: $(cat "$tmp/res_pg.err")"
"$bin" residual --db "$tmp/car.db" --session 1 >"$tmp/res_db.txt" 2>"$tmp/res_db.err" || bad "residual --db"
if diff <(tail -n +2 "$tmp/res_pg.txt") <(tail -n +2 "$tmp/res_db.txt") >/dev/null && [ "$(wc -l <"$tmp/res_db.txt")" -gt 5 ]; then
  ok "residual --pg reports what --db does ($(wc -l <"$tmp/res_db.txt") lines)"
else
  bad "residual --pg differs from --db"; diff "$tmp/res_pg.txt" "$tmp/res_db.txt" | head
fi

# a reader's role: SELECT only, no temporary tables (residual --pg opened the archive through
# the writers' path, which creates a staging table, and failed for such a role)
sql "CREATE ROLE reader LOGIN; GRANT CONNECT ON DATABASE evt TO reader; GRANT USAGE ON SCHEMA public TO reader;
     GRANT SELECT ON ALL TABLES IN SCHEMA public TO reader; REVOKE TEMPORARY ON DATABASE evt FROM PUBLIC" >/dev/null ||
  bad "could not make the reader role"
"$bin" residual --pg "${conninfo/user=evt/user=reader}" --vehicle-id c1 --session 1 >"$tmp/res_ro.txt" 2>"$tmp/res_ro.err" ||
  bad "residual --pg as a read-only role: $(cat "$tmp/res_ro.err")"
diff <(tail -n +2 "$tmp/res_ro.txt") <(tail -n +2 "$tmp/res_db.txt") >/dev/null &&
  ok "residual --pg as a role that may only SELECT reports what --db does" ||
  bad "residual --pg as a reader differs from --db"

# a hole in a session's rows (issue 23): the month a session began dropped, as docs/fleet.md
# says old months go (DROP TABLE evtelem_samples_YYYY_MM). The second archive's 200 s drive is
# moved (in its SQLite file) to begin 100 s before 2025-02-01 00:00 UTC (1738368000), so that
# its first 1000 rows land in January's partition; after the drop the central archive holds
# rows 1000.. of the session, not 0..; a push must send the session again and end with every
# row (an idempotent insert; resuming after the count left the hole and failed)
python3 - "$tmp/other.db" <<'PY' || bad "moving the second drive"
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
t0 = c.execute("SELECT min(mono_ns) FROM samples WHERE session = 1").fetchone()[0]
c.execute("UPDATE samples SET utc_s = 1738368000 - 100 + (mono_ns - ?) / 1e9 WHERE session = 1", (t0,))
c.commit()
PY
"$bin" push --db "$tmp/other.db" --pg "$conninfo" --vehicle-id h1 >"$tmp/push6.txt" 2>&1 || bad "push h1: $(cat "$tmp/push6.txt")"
parts=$(sql "SELECT tableoid::regclass, count(*) FROM evtelem_samples WHERE vehicle_id = 'h1' GROUP BY 1 ORDER BY 1")
[ "$(echo "$parts" | cut -f1 | tr '\n' ' ')" = "evtelem_samples_2025_01 evtelem_samples_2025_02 " ] &&
  [ "$(echo "$parts" | head -1 | cut -f2)" = 1000 ] && ok "the drive spans two months ($(echo $parts))" ||
  bad "partitions of h1: $parts"
sql "DROP TABLE evtelem_samples_2025_01" >/dev/null
[ "$(sql "SELECT min(seq) FROM evtelem_samples WHERE vehicle_id = 'h1'")" = 1000 ] ||
  bad "the drop left rows: $(sql "SELECT min(seq), count(*) FROM evtelem_samples WHERE vehicle_id = 'h1'")"
"$bin" push --db "$tmp/other.db" --pg "$conninfo" --vehicle-id h1 >"$tmp/push7.txt" 2>&1 ||
  bad "push into the hole: $(cat "$tmp/push7.txt")"
sql "SELECT seq, mono_ns, utc_s, speed_mps, power_kw FROM evtelem_samples WHERE vehicle_id = 'h1' AND session = 1 ORDER BY seq" >"$tmp/pg_h1.txt"
python3 - "$tmp/other.db" "$tmp/pg_h1.txt" <<'PY' || fail=1
import sqlite3, sys
car = sqlite3.connect(sys.argv[1]).execute(
    "SELECT mono_ns, utc_s, speed_mps, power_kw FROM samples WHERE session = 1 ORDER BY mono_ns").fetchall()
got = [l.rstrip("\n").split("\t") for l in open(sys.argv[2])]
same = lambda w, g: (g == "") if w is None else (g != "" and float(g) == float(w))
ok = len(got) == len(car) and all(int(g[0]) == i and all(same(w, x) for w, x in zip(row, g[1:]))
                                  for i, (row, g) in enumerate(zip(car, got)))
print(("ok: " if ok else "FAIL: ") + f"after the hole: {len(got)} rows of h1's session, the car has {len(car)}, seq 0.. each the car's row")
sys.exit(0 if ok else 1)
PY

# the schema's version, and a newer one refused
[ "$(sql "SELECT string_agg(version || ' ' || name, ',') FROM evtelem_schema_version")" = "1 001_init" ] &&
  ok "schema version 1 recorded once" || bad "schema versions: $(sql 'SELECT * FROM evtelem_schema_version')"
sql "INSERT INTO evtelem_schema_version VALUES (99, '099_future')" >/dev/null
if "$bin" push --db "$tmp/car.db" --pg "$conninfo" >"$tmp/push5.txt" 2>&1; then
  bad "a newer schema was not refused"
else
  grep -q "schema version 99, newer than this build's 1" "$tmp/push5.txt" && ok "a newer schema refused" ||
    bad "newer schema message: $(cat "$tmp/push5.txt")"
fi
"$bin" residual --pg "${conninfo/user=evt/user=reader}" --vehicle-id c1 --session 1 >/dev/null 2>"$tmp/res_ro.err" &&
  bad "residual --pg read a newer schema" ||
  { grep -q "schema version 99, newer than this build's 1" "$tmp/res_ro.err" && ok "a reader refuses a newer schema" ||
    bad "a reader's newer schema message: $(cat "$tmp/res_ro.err")"; }

[ $fail -eq 0 ] || { echo "--- collector log"; cat "$tmp/collect.log"; echo "--- ingest"; cat "$tmp/ingest.txt"; }
echo "fleet collect: $([ $fail -eq 0 ] && echo "1 passed, 0 failed" || echo "0 passed, 1 failed")"
exit $fail
