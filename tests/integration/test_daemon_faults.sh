#!/usr/bin/env bash
# evtelemd's error paths on this host, each a defect that once went unsaid:
#   a broker that refuses the connection (a private mosquitto with a password file, the daemon
#     with a wrong password): the refusal is logged with the broker's reason, once, and the
#     daemon keeps running and retrying; with the right password it connects (status online,
#     then offline at the stop);
#   a source the loop cannot watch ([serial] path a regular file: open() works, epoll_ctl
#     refuses it with EPERM): reported, not counted as open (no source_open event), retried;
#   a topic root that is not UTF-8: `evtelemd -n` names the file, line and key.
# Runs in the plain and the ASan/UBSan builds (about 15 s).
# Usage: test_daemon_faults.sh BUILD_DIR
set -u
build=$(cd "$1" && pwd)
for t in mosquitto mosquitto_sub mosquitto_passwd python3; do
  command -v $t >/dev/null || { echo "SKIP (loud): $t not installed (.ci/deps installs it)" >&2; exit 77; }
done
tmp=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for f in broker.log d1.log d2.log; do [ -f "$tmp/$f" ] && { echo "--- $f" >&2; tail -15 "$tmp/$f" >&2; }; done; exit 1; }
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')

mosquitto_passwd -b -c "$tmp/passwd" car right-secret 2>/dev/null || fail "mosquitto_passwd"
chmod 600 "$tmp/passwd"
printf 'listener %s 127.0.0.1\nallow_anonymous false\npassword_file %s\nuser %s\n' "$port" "$tmp/passwd" "$(id -un)" >"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 & pids+=($!)
for i in $(seq 50); do python3 -c "import socket; socket.create_connection(('127.0.0.1', $port))" 2>/dev/null && break; sleep 0.1; done
mosquitto_sub -h 127.0.0.1 -p "$port" -u car -P right-secret -t 'evtelem/#' -v >"$tmp/mqtt.txt" 2>&1 & pids+=($!)

: >"$tmp/not-a-tty" # a regular file: open() succeeds, epoll refuses it
conf() { # conf DB PASSWORD
  cat <<CONF
[daemon]
database = $1
vehicle_id = faults
[gpsd]
enabled = no
[serial]
path = $tmp/not-a-tty
[mqtt]
host = 127.0.0.1
port = $port
username = car
password = $2
CONF
}
conf "$tmp/a.db" wrong-secret >"$tmp/d1.conf"
conf "$tmp/b.db" right-secret >"$tmp/d2.conf"

# 1. refused: 1 s, 2 s, 4 s between the dials (3 or 4 in 6 s), the refusal said once
"$build/evtelemd" -c "$tmp/d1.conf" >"$tmp/d1.log" 2>&1 & dp=$!; pids+=($dp)
sleep 6
kill -0 $dp 2>/dev/null || fail "evtelemd died while the broker refused it"
kill -TERM $dp; wait $dp; rc=$?
[ $rc -eq 0 ] || fail "evtelemd exit $rc after refusals"
n=$(grep -c "refused the connection: Connection Refused: not authorised" "$tmp/d1.log")
[ "$n" -eq 1 ] || fail "the refusal was said $n times, want once: $(grep mqtt "$tmp/d1.log")"
grep -q "127.0.0.1:$port: the broker refused" "$tmp/d1.log" || fail "the refusal does not name the broker"
dials=$(grep -c "not authorised" "$tmp/broker.log")
[ "$dials" -ge 3 ] && [ "$dials" -le 4 ] || fail "$dials dials in 6 s (backoff 1, 2, 4 s wants 3 or 4)"
grep -q "connected to" "$tmp/d1.log" && fail "a refused client says it connected"

# 2. the serial source the loop cannot watch
grep -q "serial:$tmp/not-a-tty: cannot be watched (epoll_ctl: Operation not permitted) (retrying)" "$tmp/d1.log" ||
  fail "the unwatchable source was not reported"
python3 - "$tmp/a.db" <<'PY' || fail "the unwatchable source was counted as open"
import sqlite3, sys
n = sqlite3.connect(sys.argv[1]).execute(
    "SELECT count(*) FROM events WHERE name = 'source_open' AND detail LIKE '%serial%'").fetchone()[0]
print("source_open events of the serial source:", n)
sys.exit(n != 0)
PY
grep -q "serial:.*: 0 frames, 0 decoded, 0 errors, 0 drops, 0 reopens" "$tmp/d1.log" ||
  fail "the serial source's counts at exit say it opened"

# 3. the right password: connected, online, then offline
"$build/evtelemd" -c "$tmp/d2.conf" >"$tmp/d2.log" 2>&1 & dp=$!; pids+=($dp)
for i in $(seq 50); do grep -q "connected to" "$tmp/d2.log" && break; sleep 0.1; done
grep -q "mqtt: connected to 127.0.0.1:$port" "$tmp/d2.log" || fail "no connection with the right password"
kill -TERM $dp; wait $dp; rc=$?
[ $rc -eq 0 ] || fail "evtelemd exit $rc"
sleep 0.5
grep -q "^evtelem/faults/status online" "$tmp/mqtt.txt" && grep -q "^evtelem/faults/status offline" "$tmp/mqtt.txt" ||
  fail "status online/offline not seen: $(cat "$tmp/mqtt.txt")"

# 4. a topic root libmosquitto could never publish under
printf '[mqtt]\nhost = 127.0.0.1\ntopic_root = car/\xff\n' >"$tmp/bad.conf"
out=$("$build/evtelemd" -n -c "$tmp/bad.conf" 2>&1); rc=$?
[ $rc -eq 1 ] && echo "$out" | LC_ALL=C grep -q "bad.conf:3: \[mqtt\] topic_root: " &&
  echo "$out" | LC_ALL=C grep -q "Malformed UTF-8" || fail "bad topic root: rc $rc, $out"
echo "daemon faults: ok (refused once in $dials dials, the unwatchable source reported, the bad root named)"
