#!/usr/bin/env bash
# test_tls: who the shipped fleet configurations let in (issue 24), against real servers: the
# central broker (systemd/evtelem-central.conf and its ACL) and the cars' bridges
# (evtelem-bridge.conf) as `evtelem-fleet` fills them in, with certificates made by openssl
# for this run only; evtelem collect over TLS with its password from a file; PostgreSQL over
# TLS with a password that only TLS may carry. Nothing edited but host names, ports, paths and
# credentials. The checks:
#  - a client without credentials reads nothing and writes nothing: refused on the loopback,
#    the TLS and the websockets-over-TLS listeners; plain MQTT on the TLS port refused; a
#    wrong password refused;
#  - a car writes only as itself: car A publishing into car B's topics (directly, and through
#    a bridge configured to forward them) is refused and nothing of it reaches the central
#    archive or a subscriber; car A writes nothing outside evtelem/carA/# and reads nothing;
#  - the dashboard and the collector's users publish nothing (not even under their own
#    names); the dashboard reads every car over TLS and over wss;
#  - evtelem collect reads every car (one of them with a client certificate through a
#    listener that requires one), with no password in its command line;
#  - a bridge with a wrong CA is refused, and so is evtelem collect with one;
#  - a car removed (evtelem-fleet remove-car, SIGHUP) is shut out at once;
#  - evtelem push and collect reach PostgreSQL over TLS (verify-full, a passfile); plain
#    text and a wrong CA refused.
# About 60 s. Usage: test_tls.sh PATH/TO/evtelem SOURCE_DIR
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
fleet_init || exit 1
pg_tls || { echo "FAIL: PostgreSQL over TLS"; exit 1; }

# cars A and B with passwords, C with a client certificate too, through a listener that
# requires one (the shipped TLS listener with its `#require_certificate true` line enabled)
rport=$(free_port)
central_extra=$(sed -n '/^listener 8883$/,/^$/p' "$src/systemd/evtelem-central.conf" |
  sed -e "s/^listener 8883\$/listener $rport 127.0.0.1/" -e 's/^#require_certificate true$/require_certificate true/')
echo "$central_extra" | grep -qx "require_certificate true" || bad "the shipped TLS listener has no '#require_certificate true' line"
car_enrol carA && car_enrol carB && car_enrol carC --client-cert --central "127.0.0.1:$rport" || exit 1
# what evtelem-fleet made, and what it refuses
modes=$(cd "$fleet_dir" && stat -c '%n %a' ca.key evtelem-collect.password central.key passwd "$tmp/car-carC/carC.key" \
  "$tmp/car-carA/evtelem-bridge.conf" | tr '\n' ' ')
want="ca.key 600 evtelem-collect.password 600 central.key 640 passwd 640 $tmp/car-carC/carC.key 640 $tmp/car-carA/evtelem-bridge.conf 640 "
[ "$modes" = "$want" ] && ok "evtelem-fleet's files: private keys and passwords 0600, or 0640 group mosquitto where the broker reads them" ||
  bad "file modes: $modes"
openssl verify -CAfile "$ca" "$fleet_dir/central.crt" "$tmp/car-carC/carC.crt" >/dev/null 2>&1 &&
  openssl x509 -in "$fleet_dir/central.crt" -noout -ext subjectAltName | grep -q "IP Address:127.0.0.1, DNS:localhost" &&
  ok "the central certificate (127.0.0.1, localhost) and car C's verify against the fleet's CA" || bad "the certificates"
for bad_id in "car/1" "car+" "evtelem-collect" "evtelem-x" ""; do
  if "$src/systemd/evtelem-fleet" add-car --dir "$fleet_dir" --out "$tmp/refused" "$bad_id" >"$tmp/refused.txt" 2>&1; then
    bad "add-car '$bad_id' was not refused"
  else
    ok "add-car '$bad_id' refused: $(tail -1 "$tmp/refused.txt")"
  fi
done
"$src/systemd/evtelem-fleet" add-car --dir "$fleet_dir" --out "$tmp/refused" carA >"$tmp/refused.txt" 2>&1 &&
  bad "carA enrolled twice" || ok "a car enrolled twice refused: $(tail -1 "$tmp/refused.txt")"
[ "$(cut -d: -f1 "$fleet_dir/passwd" | sort | tr '\n' ' ')" = "carA carB carC evtelem-collect evtelem-dashboard " ] &&
  ok "the central password file holds the two service users and the three cars, nothing refused" ||
  bad "passwd users: $(cut -d: -f1 "$fleet_dir/passwd" | tr '\n' ' ')"
central_start || exit 1
mapfile -t ports < <(free_ports 6)
# car A's broker as a car has it: Debian's main file including conf.d/ with the shipped
# evtelem-mosquitto.conf (evtelemd's listener, the dashboard's read-only websockets listener;
# ports, page folder and ACL path moved) and the bridge configuration evtelem-fleet wrote
mkdir -p "$tmp/brokerA.d" "$tmp/page"
echo "<!doctype html><title>evtelem</title>" >"$tmp/page/index.html"
sed -e "s/^listener 1883 127.0.0.1\$/listener ${ports[0]} 127.0.0.1/" -e "s/^listener 9001\$/listener ${ports[5]} 127.0.0.1/" \
  -e "s#^http_dir .*#http_dir $tmp/page#" -e "s#^acl_file .*#acl_file $src/systemd/evtelem-dashboard.acl#" \
  "$src/systemd/evtelem-mosquitto.conf" >"$tmp/brokerA.d/evtelem-mosquitto.conf"
grep -q "^listener ${ports[5]} 127.0.0.1" "$tmp/brokerA.d/evtelem-mosquitto.conf" || bad "evtelem-mosquitto.conf's listeners moved"
cp -p "$tmp/car-carA/evtelem-bridge.conf" "$tmp/brokerA.d/"
printf 'persistence_location %s/\ninclude_dir %s\n' "$(broker_dir brokerA)" "$tmp/brokerA.d" >"$tmp/brokerA.conf"
broker_start brokerA "$tmp/brokerA.conf"
car_broker brokerB "${ports[1]}" carB
car_broker brokerC "${ports[2]}" carC
for p in "${ports[@]:0:3}"; do
  wait_port "$p" || { echo "FAIL: a car's broker on port $p: $(tail -n 3 "$tmp"/broker[ABC].log)"; exit 1; }
done

# the dashboard's subscriber (it must see every car, and none of what is refused below)
mq_as evtelem-dashboard mosquitto_sub -V 5 -v -t 'evtelem/#' -t '$SYS/broker/connection/+/state' \
  >"$tmp/dash.txt" 2>"$tmp/dash.err" &
fleet_pids+=($!)
collector() { # collector NAME ARGS...: evtelem collect into the central archive as user fleet
  local n=$1
  shift
  "$bin" collect --pg "$pg_fleet" --flush-ms 100 "$@" >>"$tmp/$n.out" 2>>"$tmp/$n.log" &
  eval "${n}_pid=$!"
  fleet_pids+=($!)
}
collector collect "${collect_mqtt[@]}"

# --- without credentials: nothing in, nothing out
anon_pub() { mosquitto_pub -h 127.0.0.1 -V 5 -q 1 -t evtelem/carA/snapshot -m '{"anonymous": 1}' "$@" 2>&1; }
out=$(anon_pub -p "$cport"); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -qi "not authori[sz]ed" &&
  ok "anonymous publish on the loopback listener refused ($(echo "$out" | head -1))" || bad "anonymous on loopback: rc $rc: $out"
out=$(anon_pub -p "$tport" --cafile "$ca"); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -qi "not authori[sz]ed" &&
  ok "anonymous publish over TLS refused" || bad "anonymous over TLS: rc $rc: $out"
out=$(mosquitto_sub -h 127.0.0.1 -p "$tport" --cafile "$ca" -t '#' -W 3 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -qi "not authori[sz]ed" &&
  ok "anonymous subscriber over TLS refused" || bad "anonymous subscriber: rc $rc: $out"
out=$(mosquitto_sub -h 127.0.0.1 -p "$cport" -t '#' -W 3 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -qi "not authori[sz]ed" &&
  ok "anonymous subscriber on loopback refused" || bad "anonymous subscriber on loopback: rc $rc: $out"
out=$(python3 "$src/tests/fleet/wss_client.py" 127.0.0.1 "$wport" "$ca" 'evtelem/#' 2>&1)
[ "$out" = "connack: 5" ] && ok "anonymous websockets-over-TLS client refused (CONNACK 5)" || bad "anonymous wss: $out"
out=$(timeout 10 mosquitto_pub -h 127.0.0.1 -p "$tport" -t evtelem/carA/snapshot -m plain 2>&1); rc=$?
[ $rc -ne 0 ] && ok "plain MQTT on the TLS listener refused ($out)" || bad "plain text on the TLS port: rc $rc"
(umask 077 && printf 'wrong-password\n' >"$tmp/wrong.password")
client_as carA-wrong "$tmp/wrong.password"
sed -i 's/^-u carA-wrong$/-u carA/' "$tmp/clients/carA-wrong/mosquitto_pub"
out=$(mq_as carA-wrong mosquitto_pub -V 5 -t evtelem/carA/snapshot -m x 2>&1); rc=$?
[ $rc -ne 0 ] && echo "$out" | grep -qi "not authori\|bad user name or password" &&
  ok "car A's user with a wrong password refused" || bad "wrong password: rc $rc: $out"

# --- the drives: each car's messages through its bridge over TLS
for c in A B C; do
  "$bin" synth --vehicle vw-beetle --seed "$((RANDOM % 1000 + 1))" --duration 300 --bundle "$tmp/b$c" >/dev/null ||
    { echo "FAIL: synth"; exit 1; }
done
i=0
for c in A B C; do
  "$bin" ingest "$tmp/b$c" --db "$tmp/car$c.db" --mqtt "127.0.0.1:${ports[$i]}" --vehicle-id "car$c" \
    --speed 20 --no-progress >"$tmp/ingest$c.txt" 2>&1 &
  eval "ingest$c=$!"
  i=$((i + 1))
done

# --- car A forging car B while they drive: refused, directly and through a bridge
forged='{"ts": 1800000000, "session": 99, "seq": 0, "speed_mps": 99, "forged": "by carA"}'
out=$(mq_as carA mosquitto_pub -V 5 -q 1 -t evtelem/carB/snapshot -m "$forged" 2>&1)
echo "$out" | grep -q "Not authorized" && ok "car A publishing into evtelem/carB/ refused (PUBACK: $out)" ||
  bad "car A into car B's topic: $out"
out=$(mq_as carA mosquitto_pub -V 5 -q 1 -t evtelem/carB/status -r -m forged 2>&1)
echo "$out" | grep -q "Not authorized" && ok "car A setting car B's retained status refused" || bad "car A retained into car B: $out"
out=$(mq_as carA mosquitto_pub -V 5 -q 1 -t '$SYS/broker/connection/evtelem-bridge-carB/state' -r -m 0 2>&1)
echo "$out" | grep -q "Not authorized" && ok "car A setting car B's bridge state refused" || bad "car A into car B's bridge state: $out"
out=$(mq_as carA mosquitto_pub -V 5 -q 1 -t fleet/other -m x 2>&1)
echo "$out" | grep -q "Not authorized" && ok "car A publishing outside evtelem/carA/ refused" || bad "car A outside its topics: $out"
# a bridge on car A's broker configured to forward every car's topics, as car A
sed -e 's/^topic evtelem\/carA\/# out 1$/topic evtelem\/# out 1/' -e 's/^remote_clientid evtelem-bridge-carA$/remote_clientid evtelem-bridge-carA-rogue/' \
  "$tmp/car-carA/evtelem-bridge.conf" >"$tmp/rogue-bridge.conf"
grep -qx "topic evtelem/# out 1" "$tmp/rogue-bridge.conf" || bad "the rogue bridge's topic line"
d=$(broker_dir rogue)
(umask 077; { echo "listener ${ports[3]} 127.0.0.1"; echo "allow_anonymous true"; echo "persistence_location $d/"
  cat "$tmp/rogue-bridge.conf"; } >"$tmp/rogue.conf")
broker_start rogue "$tmp/rogue.conf"
wait_port "${ports[3]}" || bad "the rogue broker"
for _ in $(seq 100); do grep -q "as evtelem-bridge-carA-rogue" "$tmp/central.log" && break; sleep 0.1; done
forged2='{"ts": 1800000001, "session": 99, "seq": 1, "speed_mps": 98, "forged": "through a bridge"}'
mosquitto_pub -h 127.0.0.1 -p "${ports[3]}" -q 1 -t evtelem/carB/snapshot -m "$forged2"
mosquitto_pub -h 127.0.0.1 -p "${ports[3]}" -q 1 -t evtelem/carB/event/forged -m "$forged2"
mosquitto_pub -h 127.0.0.1 -p "${ports[3]}" -q 1 -t evtelem/carA/rogue-proof -m "from the rogue bridge"
# car A reads nothing (car B's retained status is there by now)
out=$(mq_as carA mosquitto_sub -V 5 -v -t 'evtelem/#' -t '$SYS/#' -W 3 2>&1)
[ -z "$(echo "$out" | grep -v "^Timed out")" ] && ok "car A reads nothing on the central broker" || bad "car A read: $out"

# --- the service users write nothing
for u in evtelem-dashboard evtelem-collect; do
  for t in evtelem/carA/snapshot "evtelem/$u/snapshot" "\$SYS/broker/connection/evtelem-bridge-$u/state"; do
    out=$(mq_as "$u" mosquitto_pub -V 5 -q 1 -t "$t" -m "$forged" 2>&1)
    echo "$out" | grep -q "Not authorized" && ok "$u publishing to $t refused" || bad "$u into $t: $out"
  done
done

# --- a car with the wrong CA: its bridge refuses the central broker's certificate
car_enrol carW || exit 1
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -keyout "$tmp/other-ca.key" \
  -out "$tmp/other-ca.crt" -days 2 -subj "/CN=not the fleet CA" 2>/dev/null || bad "the other CA"
cp "$tmp/other-ca.crt" "$tmp/car-carW/ca.crt"
car_broker brokerW "${ports[4]}" carW
wait_port "${ports[4]}" || bad "car W's broker"
for _ in $(seq 100); do grep -q "certificate verify failed" "$tmp/brokerW.log" && break; sleep 0.1; done
grep -q "certificate verify failed" "$tmp/brokerW.log" && ! grep -q "as evtelem-bridge-carW" "$tmp/central.log" &&
  ok "a bridge with a wrong CA refuses the central broker ($(grep -m1 -o "OpenSSL Error.*" "$tmp/brokerW.log"))" ||
  bad "the wrong CA: $(tail -3 "$tmp/brokerW.log")"
"$bin" synth --vehicle vw-beetle --seed 77 --duration 60 --bundle "$tmp/bW" >/dev/null &&
  "$bin" ingest "$tmp/bW" --db "$tmp/carW.db" --mqtt "127.0.0.1:${ports[4]}" --vehicle-id carW --speed 20 \
    --no-progress >"$tmp/ingestW.txt" 2>&1 || bad "car W's ingest"

# --- collect over TLS with a client certificate (the listener that requires one), and the
# same without a certificate and with a wrong CA: refused, said with the reason
openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$tmp/collect.key" 2>/dev/null &&
  openssl req -new -key "$tmp/collect.key" -subj /CN=evtelem-collect -out "$tmp/collect.csr" &&
  printf 'extendedKeyUsage = clientAuth\n' >"$tmp/client.ext" &&
  openssl x509 -req -in "$tmp/collect.csr" -CA "$ca" -CAkey "$fleet_dir/ca.key" -set_serial 0x1234 -days 2 \
    -extfile "$tmp/client.ext" -out "$tmp/collect.crt" 2>/dev/null || bad "the collector's client certificate"
chmod 600 "$tmp/collect.key"
cauth=(--mqtt-user evtelem-collect --mqtt-password-file "$fleet_dir/evtelem-collect.password")
collector certok --mqtt "127.0.0.1:$rport" --mqtt-cafile "$ca" --mqtt-certfile "$tmp/collect.crt" \
  --mqtt-keyfile "$tmp/collect.key" "${cauth[@]}" --client-id collect-cert
collector nocert --mqtt "127.0.0.1:$rport" --mqtt-cafile "$ca" "${cauth[@]}" --client-id collect-nocert
collector wrongca --mqtt "127.0.0.1:$tport" --mqtt-cafile "$tmp/other-ca.crt" "${cauth[@]}" --client-id collect-wrongca
# the same password in a file an editor wrote with CRLF line ends: the password is the first
# line without its line end, the CR too (issue 23)
tr -d '\r\n' <"$fleet_dir/evtelem-collect.password" | sed 's/$/\r/' >"$tmp/crlf.password"
chmod 600 "$tmp/crlf.password"
collector crlf "${collect_mqtt[@]:0:4}" --mqtt-user evtelem-collect --mqtt-password-file "$tmp/crlf.password" \
  --client-id collect-crlf
for _ in $(seq 100); do
  grep -q "connected to" "$tmp/certok.log" && grep -q "cannot reach" "$tmp/nocert.log" &&
    grep -q "cannot reach" "$tmp/wrongca.log" && grep -q "connected to\|refused" "$tmp/crlf.log" && break
  sleep 0.1
done
grep -q "connected to 127.0.0.1:$tport as collect-crlf" "$tmp/crlf.log" &&
  ok "a CRLF password file read without its CR" || bad "a CRLF password file: $(cat "$tmp/crlf.log")"
grep -q "connected to 127.0.0.1:$rport as collect-cert" "$tmp/certok.log" &&
  ok "collect with a client certificate let in where one is required" || bad "collect with a certificate: $(cat "$tmp/certok.log")"
# (what the collector can say varies: OpenSSL's "alert certificate required" when it reads the
# server's alert, or only that the connection ended, by the timing of the server's close)
grep -q "cannot reach the broker 127.0.0.1:$rport: " "$tmp/nocert.log" && ! grep -q "connected to" "$tmp/nocert.log" &&
  ok "collect without a client certificate refused there: $(grep -m1 "cannot reach" "$tmp/nocert.log")" ||
  bad "collect without a certificate: $(cat "$tmp/nocert.log")"
grep -q "certificate verify failed" "$tmp/wrongca.log" && ! grep -q "connected to" "$tmp/wrongca.log" &&
  ok "collect with a wrong CA refuses the broker: $(grep -m1 "cannot reach" "$tmp/wrongca.log")" ||
  bad "collect with a wrong CA: $(cat "$tmp/wrongca.log")"
[ "$(grep -c "cannot reach" "$tmp/wrongca.log")" -eq 1 ] && ok "the refusal said once, not at each retry" ||
  bad "the refusal said $(grep -c "cannot reach" "$tmp/wrongca.log") times"
for n in certok nocert wrongca crlf; do eval "kill \$${n}_pid"; done
# (compared in the shell: the password goes into no command's arguments here either)
read -r pw <"$fleet_dir/evtelem-collect.password"
cmdline=$(tr '\0' ' ' <"/proc/$collect_pid/cmdline")
[[ $cmdline == *"$pw"* ]] && bad "the collector's password is in its command line" ||
  ok "the collector's password is not in its command line (${cmdline:0:70}...)"
unset pw

# --- every car's drive in the central archive, nothing forged
for c in A B C; do eval "wait \$ingest$c" || bad "ingest of car $c: $(tail -3 "$tmp/ingest$c.txt")"; done
for _ in $(seq 100); do
  [ "$(sql "SELECT count(*) FROM evtelem_sessions WHERE summary IS NOT NULL")" -ge 3 ] && break
  sleep 0.2
done
sleep 1
python3 - "$tmp" <<PY || fail=1
import math, sqlite3, subprocess, sys
tmp = sys.argv[1]
def sql(q):
    return subprocess.run(["psql", "-X", "-q", "-t", "-A", "-F", "\t", "-h", "127.0.0.1", "-p", "$pg_port", "-U", "evt",
                           "-d", "evt", "-c", q], capture_output=True, text=True, check=True).stdout.split("\n")[:-1]
ok = True
def check(cond, what):
    global ok
    print(("ok: " if cond else "FAIL: ") + what)
    ok = ok and cond
got = {}
for l in sql("SELECT vehicle_id, count(*) FROM evtelem_snapshots GROUP BY 1"):
    v, n = l.split("\t")
    got[v] = int(n)
summ = set(sql("SELECT vehicle_id FROM evtelem_sessions WHERE summary IS NOT NULL"))
want = {}
for c in "ABC":
    rows = sqlite3.connect(f"{tmp}/car{c}.db").execute("SELECT count(*) FROM samples WHERE session = 1").fetchone()[0]
    want["car" + c] = math.ceil(rows / 10)
check(got == want and summ == set(want), f"collect read every car: snapshots {got} (the cars' archives imply {want}), summaries of {sorted(summ)}")
forged = sql("SELECT vehicle_id, session FROM evtelem_snapshots WHERE session = 99 OR data ? 'forged' "
             "UNION ALL SELECT vehicle_id, session FROM evtelem_events WHERE session = 99 OR name = 'forged' "
             "UNION ALL SELECT topic, 0 FROM evtelem_rejected")
check(not forged, "nothing forged reached the central archive (session 99, 'forged', rejects: %s)" % (forged or "none"))
check("carW" not in got, "nothing of the car with the wrong CA reached the central archive")
ssl = sql("SELECT DISTINCT s.ssl FROM pg_stat_ssl s JOIN pg_stat_activity a USING (pid) WHERE a.usename = 'fleet'")
check(ssl == ["t"], f"the collector's PostgreSQL connection is TLS (pg_stat_ssl: {ssl})")
sys.exit(0 if ok else 1)
PY
kill "$(cat "$tmp/rogue.pid")" 2>/dev/null
grep -q "forged\|anonymous\|plain" "$tmp/dash.txt" && bad "the dashboard saw a refused message: $(grep "forged\|anonymous\|plain" "$tmp/dash.txt" | head -3)" ||
  ok "no subscriber saw a refused message (the dashboard's $(wc -l <"$tmp/dash.txt") deliveries)"
grep -q "^evtelem/carA/rogue-proof from the rogue bridge$" "$tmp/dash.txt" &&
  ok "the rogue bridge was connected (its car A message arrived): only car B's topics were refused" ||
  bad "the rogue bridge never delivered car A's own message"
for c in A B C; do
  grep -q "^evtelem/car$c/snapshot {" "$tmp/dash.txt" && grep -qx "\$SYS/broker/connection/evtelem-bridge-car$c/state 1" "$tmp/dash.txt" ||
    { bad "the dashboard did not see car $c (or its bridge's state)"; continue; }
  ok "the dashboard read car $c's snapshots and its bridge's state over TLS"
done
[ "$(grep -c "evtelem-bridge-carW" "$tmp/dash.txt")" -eq 0 ] || bad "car W's bridge state reached the central broker"
out=$(python3 "$src/tests/fleet/wss_client.py" localhost "$wport" "$ca" --user evtelem-dashboard \
  --password-file "$fleet_dir/evtelem-dashboard.password" 'evtelem/carB/status' 2>&1)
[ "$out" = "$(printf 'connack: 0\nmessage: evtelem/carB/status offline')" ] &&
  ok "the dashboard user over websockets over TLS reads car B's retained status (not the forged one)" ||
  bad "dashboard over wss: $out"

out=$(python3 "$src/tests/fleet/wss_client.py" --plain 127.0.0.1 "${ports[5]}" - 'evtelem/carA/status' 2>&1)
[ "$out" = "$(printf 'connack: 0\nmessage: evtelem/carA/status offline')" ] &&
  ok "car A's own dashboard listener (evtelem-mosquitto.conf beside the bridge) still lets a browser read, anonymously" ||
  bad "car A's dashboard listener: $out; $(tail -3 "$tmp/brokerA.log")"

# --- a car removed: shut out at once
"$src/systemd/evtelem-fleet" remove-car --dir "$fleet_dir" carB >>"$tmp/fleet.log" 2>&1 || bad "remove-car"
kill -HUP "$(cat "$tmp/central.pid")"
for _ in $(seq 100); do grep -q "Connection Refused: Not authorized" "$tmp/brokerB.log" && break; sleep 0.1; done
out=$(mq_as carB mosquitto_pub -V 5 -t evtelem/carB/snapshot -m x 2>&1)
grep -q "Connection Refused: Not authorized" "$tmp/brokerB.log" && echo "$out" | grep -qi "not authori" &&
  ok "car B removed: its bridge is refused, and so is its password ($(echo "$out" | head -1))" || bad "removed car B: $out; $(tail -2 "$tmp/brokerB.log")"

# --- PostgreSQL over TLS: push with verify-full and a passfile; plain text and a wrong CA refused
"$bin" push --db "$tmp/carA.db" --pg "$pg_fleet" --vehicle-id carA --no-progress >"$tmp/push.txt" 2>&1 &&
  grep -q "the central archive holds \([0-9]*\) of the car's \1 rows" "$tmp/push.txt" && ! grep -q warning "$tmp/push.txt" &&
  ok "push over TLS (verify-full, passfile): $(tail -1 "$tmp/push.txt")" || bad "push over TLS: $(cat "$tmp/push.txt")"
pg_plain="host=127.0.0.1 port=$pg_port dbname=evt user=fleet sslmode=disable passfile=$tmp/pgpass"
"$bin" push --db "$tmp/carA.db" --pg "$pg_plain" --vehicle-id carA >"$tmp/push2.txt" 2>&1
grep -q "pg_hba.conf rejects connection .*no encryption" "$tmp/push2.txt" &&
  ok "push in plain text refused by the server ($(grep -o 'pg_hba.conf rejects.*no encryption' "$tmp/push2.txt" | head -1))" ||
  bad "push with sslmode=disable: $(cat "$tmp/push2.txt")"
pg_wrongca="host=127.0.0.1 port=$pg_port dbname=evt user=fleet sslmode=verify-full sslrootcert=$tmp/other-ca.crt passfile=$tmp/pgpass"
"$bin" push --db "$tmp/carA.db" --pg "$pg_wrongca" --vehicle-id carA >"$tmp/push3.txt" 2>&1
grep -q "certificate verify failed" "$tmp/push3.txt" && ok "push with a wrong CA refuses the server" ||
  bad "push with a wrong CA: $(cat "$tmp/push3.txt")"

[ $fail -eq 0 ] || { echo "--- collector log"; cat "$tmp/collect.log"; echo "--- central log"; tail -20 "$tmp/central.log"; }
echo "fleet tls: $([ $fail -eq 0 ] && echo "1 passed, 0 failed" || echo "0 passed, 1 failed")"
exit $fail
