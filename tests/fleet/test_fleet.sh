#!/usr/bin/env bash
# test_fleet: 50 cars, each with its own mosquitto bridged (the shipped configuration: TLS to
# the central broker, the car's own user from `evtelem-fleet add-car`, the central ACL) to one
# central broker, drive 10 minutes each (evtelem ingest --speed 4: 150 s) and publish a
# snapshot a second; evtelem collect (over TLS, as evtelem-collect) stores the stream in a
# private PostgreSQL. During the
# drives the central broker is restarted once, the collector killed -9 once and PostgreSQL
# stopped for 30 s once. Then, exactly: every snapshot, event and summary the cars' archives
# imply is stored once, with the values of the car's row, and an independent subscriber saw the
# same set; no bridge dropped a message; evtelem push of the same sessions back-fills every
# full-rate row, value for value. About 4 minutes.
# Usage: test_fleet.sh PATH/TO/evtelem SOURCE_DIR [CARS] [SPEED]
set -u
bin=$1
src=$2
cars=${3:-50}
speed=${4:-4}
. "$src/tests/fleet/lib.sh"
fleet_need_tools
tmp=$(mktemp -d)
trap fleet_cleanup EXIT
fail=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }
t0=$(date +%s)
el() { echo $(($(date +%s) - t0)); }

pg_start || { echo "FAIL: PostgreSQL did not start"; cat "$tmp/pg/server.log"; exit 1; }
fleet_init || exit 1

# the cars: a bundle (a different drive each; every fifth with two CAN error frames, which
# become events), the car enrolled (its user and bridge configuration), then the central
# broker, then each car's broker with the bridge
mapfile -t ports < <(free_ports "$cars")
for i in $(seq -w 1 "$cars"); do
  "$bin" synth --vehicle vw-beetle --seed "$((10#$i + 100))" --duration 600 --bundle "$tmp/b$i" >/dev/null ||
    { echo "FAIL: synth"; exit 1; }
  car_enrol "car$i" || exit 1
done
central_start || exit 1
for i in $(seq -w 1 "$cars"); do
  p=${ports[$((10#$i - 1))]}
  echo "$p" >"$tmp/port$i"
  car_broker "car$i" "$p" "car$i"
done
add_error_frames $(for i in $(seq -w 5 5 "$cars"); do echo "$tmp/b$i/can.log"; done)
for i in $(seq -w 1 "$cars"); do wait_port "$(cat "$tmp/port$i")" || { echo "FAIL: car broker $i"; exit 1; }; done
echo "$(el) s: PostgreSQL, the central broker and $cars car brokers up"

collector() {
  "$bin" collect "${collect_mqtt[@]}" --pg "$conninfo" >>"$tmp/collect.out" 2>>"$tmp/collect.log" &
  collect_pid=$!
  fleet_pids+=($collect_pid)
}
collector
mq_keep evtelem-dashboard "$tmp/indep.txt" "$tmp/indep.err" mosquitto_sub -q 1 -c -i fleet-indep -v \
  -t 'evtelem/+/snapshot' -t 'evtelem/+/event/+' -t 'evtelem/+/session/+/summary'
sleep 2

ingests=()
for i in $(seq -w 1 "$cars"); do
  "$bin" ingest "$tmp/b$i" --db "$tmp/car$i.db" --mqtt "127.0.0.1:$(cat "$tmp/port$i")" \
    --vehicle-id "car$i" --speed "$speed" --no-progress >"$tmp/ingest$i.txt" 2>&1 &
  ingests+=($!)
done
ts=$(date +%s)
at() { while [ $(($(date +%s) - ts)) -lt "$1" ]; do sleep 0.2; done; }
drive_s=$((600 / speed))

at $((drive_s * 16 / 100))
broker_stop central
broker_start central "$tmp/central.conf"
wait_port "$cport" && echo "$(el) s: the central broker restarted" || bad "the central broker did not come back"
at $((drive_s * 33 / 100))
kill -9 "$collect_pid"
echo "$(el) s: the collector killed -9"
sleep 3
collector
at $((drive_s * 50 / 100))
pg_down && echo "$(el) s: PostgreSQL stopped" || bad "pg_ctl stop"
sleep 30
pg_up && echo "$(el) s: PostgreSQL started again after 30 s" || bad "pg_ctl start"

for k in "${!ingests[@]}"; do wait "${ingests[$k]}" || bad "ingest of car $((k + 1)): exit $?"; done
echo "$(el) s: every car has driven and emptied its outbox"
expect_sessions=$cars
for _ in $(seq 120); do
  n1=$(sql "SELECT count(*) FROM evtelem_snapshots")
  s1=$(sql "SELECT count(*) FROM evtelem_sessions WHERE summary IS NOT NULL")
  [ "$s1" -ge "$expect_sessions" ] && sleep 2 && [ "$(sql "SELECT count(*) FROM evtelem_snapshots")" = "$n1" ] && break
  sleep 1
done
sleep 2
echo "$(el) s: the central archive is complete or has stopped growing"

sql "SELECT vehicle_id, 's', seq, data->>'mono_s', data->>'speed_mps' FROM evtelem_snapshots
     UNION ALL SELECT vehicle_id, 'e', seq, name, '' FROM evtelem_events
     UNION ALL SELECT vehicle_id, 'u', (summary->>'seq')::bigint, '', '' FROM evtelem_sessions WHERE summary IS NOT NULL" \
  >"$tmp/pg_msgs.txt"
python3 - "$tmp" "$cars" <<'PY' || fail=1
import json, math, sqlite3, sys, collections
tmp, cars = sys.argv[1], int(sys.argv[2])
ok = True
def check(cond, what):
    global ok
    print(("ok: " if cond else "FAIL: ") + what)
    ok = ok and cond
pg = collections.defaultdict(list)
for l in open(f"{tmp}/pg_msgs.txt"):
    v, k, seq, a, b = l.rstrip("\n").split("\t")
    pg[v].append((k, int(seq), a, b))
tot = collections.Counter()
bad_cars = []
for i in range(1, cars + 1):
    vid = f"car{i:0{len(str(cars))}d}"
    db = sqlite3.connect(f"{tmp}/car{i:0{len(str(cars))}d}.db")
    rows = db.execute("SELECT mono_ns, speed_mps FROM samples WHERE session = 1 ORDER BY mono_ns").fetchall()
    nev = db.execute("SELECT count(*) FROM events WHERE session = 1").fetchone()[0]
    want_snap = math.ceil(len(rows) / 10)   # a snapshot at every tenth row of the 10 Hz grid, the first included
    speed = {round(ns / 1e9, 3): v for ns, v in rows}
    m = pg[vid]
    snaps = [x for x in m if x[0] == "s"]
    evs = [x for x in m if x[0] == "e"]
    summ = [x for x in m if x[0] == "u"]
    seqs = sorted(x[1] for x in m)
    good = (len(snaps) == want_snap and len({x[2] for x in snaps}) == len(snaps) and len(evs) == nev
            and len(summ) == 1 and summ[0][1] == want_snap + nev and seqs == list(range(want_snap + nev + 1))
            and all(float(x[2]) in speed and abs(float(x[3]) - speed[float(x[2])]) <= 1e-5 * max(1, abs(speed[float(x[2])])) for x in snaps))
    if not good:
        bad_cars.append(f"{vid}: {len(snaps)}/{want_snap} snapshots, {len(evs)}/{nev} events, {len(summ)} summaries")
    tot["car_snap"] += want_snap; tot["car_ev"] += nev; tot["pg_snap"] += len(snaps); tot["pg_ev"] += len(evs)
    tot["pg_sum"] += len(summ); tot["rows"] += len(rows)
extra = set(pg) - {f"car{i:0{len(str(cars))}d}" for i in range(1, cars + 1)}
check(not bad_cars and not extra,
      f"{cars} cars: the cars' archives imply {tot['car_snap']} snapshots, {tot['car_ev']} events, {cars} summaries; "
      f"the central archive holds {tot['pg_snap']}, {tot['pg_ev']}, {tot['pg_sum']}, each once, seq 0..N per session, "
      f"values the cars' rows" + (f"; first bad: {bad_cars[:3]}" if bad_cars else "") + (f"; unknown vehicles {extra}" if extra else ""))
ind, raw = set(), 0
for l in open(f"{tmp}/indep.txt"):
    t, _, p = l.rstrip("\n").partition(" ")
    raw += 1
    ind.add((t.split("/")[1], t.split("/")[2], json.loads(p)["seq"]))
pgset = {(v, {"s": "snapshot", "e": "event", "u": "session"}[k], s) for v, xs in pg.items() for k, s, _, _ in xs}
restarts = sum(1 for l in open(f"{tmp}/indep.err") if l.strip() == "restarted")
check(ind == pgset, f"the independent subscriber (the dashboard's user, over TLS; started again {restarts} times): {raw} deliveries, "
      f"{len(ind)} distinct messages, the same set as the central archive's {len(pgset)}")
open(f"{tmp}/rows_total", "w").write(str(tot["rows"]))
sys.exit(0 if ok else 1)
PY
if grep -l "being dropped" "$tmp"/car*.log "$tmp/central.log" >/dev/null 2>&1; then
  bad "a broker dropped messages: $(grep -l "being dropped" "$tmp"/car*.log "$tmp/central.log" | head -3)"
else
  ok "no broker dropped a message (\"Outgoing messages are being dropped\" in no log)"
fi
# every car's bridge logged in over TLS as that car, and nobody was refused
users=$(grep -c "New client connected .* as evtelem-bridge-\(car[0-9]*\) (p5, c0, k30, u'\1')" "$tmp/central.log")
refused=$(grep -c "not authorised\|alert\|verify failed" "$tmp/central.log")
logged=$(sed -n "s/.* as evtelem-bridge-\(car[0-9]*\) (p5, c0, k30, u'\1').*/\1/p" "$tmp/central.log" | sort -u | wc -l)
[ "$logged" -eq "$cars" ] && [ "$refused" -eq 0 ] &&
  ok "all $cars bridges logged in over TLS, each as its own car's user ($users logins, the central broker's restart included); none refused" ||
  bad "bridges logged in as their cars: $logged of $cars; refusals or failed handshakes in the central log: $refused ($(grep -m3 "not authorised\|alert\|verify failed" "$tmp/central.log"))"
[ -s "$cdir/mosquitto.db" ] && grep -q "kept our session" "$tmp/collect.log" &&
  ok "the central broker saved its persistence file ($(stat -c %s "$cdir/mosquitto.db") bytes) and kept the collector's session" ||
  bad "the central broker's persistence: $(ls -la "$cdir")"
echo "collector: $(grep -c "database\|postgresql" "$tmp/collect.log") log lines about the database; $(tail -1 "$tmp/collect.log")"

# push: the same sessions at full rate, four at a time
ls "$tmp"/car*.db | sed 's/.*car\([0-9]*\)\.db/\1/' |
  xargs -P 4 -I{} sh -c "'$bin' push --db '$tmp/car{}.db' --pg '$conninfo' --vehicle-id car{} --no-progress >'$tmp/push{}.txt' 2>&1 || echo 'push {} failed' >>'$tmp/push_failed'"
[ -e "$tmp/push_failed" ] && bad "$(cat "$tmp/push_failed"): $(grep -h 'push: .*session' "$tmp"/push[0-9]*.txt | head -3)"
sql "SELECT vehicle_id, seq, mono_ns, speed_mps, pack_a, soc_measured_current_pct FROM evtelem_samples" >"$tmp/pg_rows.txt"
python3 - "$tmp" "$cars" <<'PY' || fail=1
import sqlite3, sys, collections
tmp, cars = sys.argv[1], int(sys.argv[2])
w = len(str(cars))
got = collections.defaultdict(dict)
for l in open(f"{tmp}/pg_rows.txt"):
    v, seq, *vals = l.rstrip("\n").split("\t")
    got[v][int(seq)] = vals
same = lambda a, b: (a is None and b == "") or (a is not None and b != "" and float(b) == float(a))
n_car = n_pg = 0
bad = []
for i in range(1, cars + 1):
    vid = f"car{i:0{w}d}"
    rows = sqlite3.connect(f"{tmp}/car{i:0{w}d}.db").execute(
        "SELECT s.mono_ns, s.speed_mps, s.pack_a, m.soc_measured_current_pct FROM samples s LEFT JOIN model m "
        "ON m.session = s.session AND m.mono_ns = s.mono_ns WHERE s.session = 1 ORDER BY s.mono_ns").fetchall()
    n_car += len(rows)
    n_pg += len(got[vid])
    if len(got[vid]) != len(rows) or any(not all(same(a, b) for a, b in zip(r, got[vid].get(k, []))) or k not in got[vid]
                                         for k, r in enumerate(rows)):
        bad.append(vid)
ok = not bad and n_car == n_pg
print(("ok: " if ok else "FAIL: ") + f"push: the cars' archives hold {n_car} full-rate rows, the central archive {n_pg}, "
      f"value for value" + (f"; wrong: {bad[:5]}" if bad else ""))
sys.exit(0 if ok else 1)
PY
echo "wall time $(el) s"
[ $fail -eq 0 ] || { echo "--- collector log"; tail -30 "$tmp/collect.log"; }
echo "fleet: $([ $fail -eq 0 ] && echo "1 passed, 0 failed" || echo "0 passed, 1 failed")"
exit $fail
