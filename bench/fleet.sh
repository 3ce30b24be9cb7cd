#!/usr/bin/env bash
# bench/fleet.sh: the central archive's collector against private servers (the shipped central
# broker configuration with its users and ACL, the collector on its loopback listener as
# evtelem-collect, PostgreSQL 15 with its default settings, fsync on), in one run:
#  1. throughput: N snapshot-shaped messages queued in the broker for a session, drained by
#     evtelem collect into PostgreSQL (idempotent, partitioned, acknowledged after commit),
#     beside the naive baseline `mosquitto_sub | psql \copy` draining the same N into a plain
#     table (no identity, no partitions, acknowledged on receipt);
#  2. a database outage: PostgreSQL stopped while M messages arrive; the broker's memory for
#     them, and the time to store them all once it is back;
#  3. the fleet one collector holds: K cars at 1 Hz and at 10 Hz for 20 s each, K growing,
#     held when the collector's backlog at the end of the run is under a second of traffic and
#     everything is stored.
# Everything (broker, PostgreSQL, load generator, collector) shares this machine's two cores.
# Prints figures and ratios; never fails on time. About 8 minutes.
# Usage: bench/fleet.sh [BUILD_DIR] [N] [M]
set -uo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
n=${2:-100000}
m=${3:-200000}
bin=$build/evtelem
load=$build/bench/bench_fleet_load
src=$PWD
. tests/fleet/lib.sh
fleet_need_tools
[ -x "$load" ] || { echo "build $load first"; exit 1; }
tmp=$(mktemp -d)
trap fleet_cleanup EXIT
now() { date +%s.%N; }
pg_start || exit 1
fleet_init || exit 1
# the load generator publishes for many vehicles from one connection: a user of its own that
# may write every car's topics (the shipped ACL gives a car only its own); the collector and
# the baseline read on the loopback listener, in plain text as a collector beside the broker does
central_user bench-load "topic readwrite evtelem/#"
export FLEET_LOAD_USER=bench-load FLEET_LOAD_PASSWORD_FILE=$tmp/bench-load.password
central_start || exit 1
bpid=$(cat "$tmp/central.pid")
rss_mb() { awk '/VmRSS/ {printf "%.1f", $2 / 1024}' "/proc/$1/status"; }
collect() { # collect CLIENT_ID: a collector in the background, its pid in cpid
  "$bin" collect --mqtt "127.0.0.1:$cport" --mqtt-user evtelem-collect \
    --mqtt-password-file "$fleet_dir/evtelem-collect.password" --pg "$conninfo" --client-id "$1" \
    >>"$tmp/collect.out" 2>>"$tmp/collect.log" &
  cpid=$!
  fleet_pids+=($cpid)
}
stored() { sql "SELECT count(*) FROM evtelem_snapshots WHERE session = $1"; }
wait_stored() { # wait_stored SESSION COUNT TIMEOUT_S: seconds until stored, or -1
  local t0 t
  t0=$(now)
  while :; do
    [ "$(stored "$1")" -ge "$2" ] && { awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }'; return; }
    t=$(awk -v a="$t0" -v b="$(now)" 'BEGIN { print (b - a > '"$3"') }')
    [ "$t" = 1 ] && { echo -1; return; }
    sleep 0.1
  done
}

echo "== 1. throughput: $n messages of 100 vehicles queued, then drained into PostgreSQL"
collect bench-1
sleep 2
kill "$cpid"; wait "$cpid" 2>/dev/null
mq_local bench-load mosquitto_sub -q 1 -c -i bench-base -t 'evtelem/+/snapshot' -W 1 >/dev/null 2>&1
sql "CREATE TABLE bench_copy (topic text, data jsonb)" >/dev/null
rss0=$(rss_mb "$bpid")
"$load" 127.0.0.1 "$cport" 100 1 --count "$n"
rss1=$(rss_mb "$bpid")
echo "the broker holds them twice (two sessions): RSS $rss0 -> $rss1 MB"
collect bench-1
c_s=$(wait_stored 1 "$n" 600)
kill "$cpid"; wait "$cpid" 2>/dev/null
t0=$(now)
mq_local bench-load mosquitto_sub -q 1 -c -i bench-base -t 'evtelem/+/snapshot' -F '%t\t%p' -C "$n" |
  psql -X -q -h 127.0.0.1 -p "$pg_port" -U evt -d evt -c "\\copy bench_copy FROM STDIN"
b_s=$(awk -v a="$t0" -v b="$(now)" 'BEGIN { printf "%.2f", b - a }')
b_n=$(sql "SELECT count(*) FROM bench_copy")
awk -v n="$n" -v c="$c_s" -v b="$b_s" -v bn="$b_n" 'BEGIN {
  printf "evtelem collect:            %8d rows in %6.2f s: %7.0f rows/s\n", n, c, n / c
  printf "mosquitto_sub | psql \\copy: %8d rows in %6.2f s: %7.0f rows/s\n", bn, b, bn / b
  printf "ratio collect / baseline: %.2f\n", (n / c) / (bn / b) }'

# forget part 1's sessions (a clean connection under their ids): they would queue the rest too
forget() { for id in "$@"; do mq_local bench-load mosquitto_sub -i "$id" -t x -W 1 >/dev/null 2>&1; done; }
forget bench-1 bench-base

echo "== 2. PostgreSQL stopped while $m messages arrive (one collector's session)"
# a fresh broker process: its memory then grows with these messages alone
broker_stop central
broker_start central "$tmp/central.conf"
wait_port "$cport" || exit 1
bpid=$(cat "$tmp/central.pid")
collect bench-2
sleep 2
pg_down
rss0=$(rss_mb "$bpid")
t0=$(now)
"$load" 127.0.0.1 "$cport" 50 2 --count "$m"
rss1=$(rss_mb "$bpid")
pg_up
o_s=$(wait_stored 2 "$m" 900)
got=$(stored 2)
dup=$(sql "SELECT count(*) - count(DISTINCT (vehicle_id, seq)) FROM evtelem_snapshots WHERE session = 2")
awk -v m="$m" -v r0="$rss0" -v r1="$rss1" -v o="$o_s" -v g="$got" -v d="$dup" 'BEGIN {
  per = (r1 - r0) * 1024 * 1024 / m
  printf "queued in the broker: RSS %.1f -> %.1f MB, %.0f bytes a message\n", r0, r1, per
  printf "after PostgreSQL came back: %d of %d stored (%d twice) in %.1f s: %.0f rows/s\n", g, m, d, o, g / o
  printf "50 cars at 1 Hz make 50 messages a second: these %d are a %.0f-minute outage; the shipped\n", m, m / 50 / 60
  printf "max_queued_messages 1000000 is %.1f hours of it in %.0f MB of broker memory, stored again in %.0f s\n", 1e6 / 50 / 3600, per * 1e6 / 1048576, 1e6 / (g / o) }'
kill "$cpid"; wait "$cpid" 2>/dev/null
forget bench-2

echo "== 3. the fleet one collector holds (20 s per step)"
collect bench-3
sleep 2
session=10
for hz in 1 10; do
  held=0
  for rate in 250 500 1000 2000 4000 8000; do
    k=$((rate / hz))
    session=$((session + 1))
    out=$("$load" 127.0.0.1 "$cport" "$k" "$session" "$hz" 20)
    sent=$(echo "$out" | awk '{print $2}')
    at_end=$(stored "$session")
    catch=$(wait_stored "$session" "$sent" 60)
    lag=$(awk -v s="$sent" -v e="$at_end" -v r="$rate" 'BEGIN { printf "%.1f", (s - e) / r }')
    ok=$(awk -v l="$lag" -v c="$catch" 'BEGIN { print (l < 1.0 && c >= 0) ? "held" : "not held" }')
    echo "$k cars at $hz Hz ($rate msg/s; load: $out): backlog at the end $lag s, all stored $catch s later: $ok"
    [ "$ok" = held ] && held=$k || break
  done
  echo "one collector holds $held cars at $hz Hz (the largest step held)"
done
kill "$cpid"; wait "$cpid" 2>/dev/null
tail -1 "$tmp/collect.out"
