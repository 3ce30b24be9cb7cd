#!/usr/bin/env bash
# demo.sh: the README's main job. Starts a private mosquitto on a free loopback port (its own
# config and folder, nothing system-wide), ingests a recorded drive into an archive while
# publishing to that broker, shows what a subscriber received, and stops the broker.
# Usage: replay/demo.sh [BUNDLE [DB]]   (defaults: data/sample/beetle-drive, /tmp/evtelem-sample.db)
set -eu
cd "$(dirname "$0")/.."
bundle=${1:-data/sample/beetle-drive}
db=${2:-/tmp/evtelem-sample.db}
bin=./build/evtelem
[ -x "$bin" ] || { echo "demo: $bin is missing; build first (see README.md)" >&2; exit 1; }
command -v mosquitto >/dev/null && command -v mosquitto_sub >/dev/null ||
  { echo "demo: mosquitto and mosquitto-clients are needed (bash .ci/deps installs them)" >&2; exit 1; }

tmp=$(mktemp -d)
broker= sub=
cleanup() {
  [ -n "$sub" ] && kill "$sub" 2>/dev/null
  [ -n "$broker" ] && kill "$broker" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
printf 'listener %s 127.0.0.1\nallow_anonymous true\n' "$port" >"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 &
broker=$!
for _ in 1 2 3 4 5 6 7 8 9 10; do # until the broker listens
  rc=0; mosquitto_sub -h 127.0.0.1 -p "$port" -t x -W 1 -C 1 >/dev/null 2>&1 || rc=$?
  [ "$rc" -eq 27 ] || [ "$rc" -eq 0 ] && break # 27: timed out waiting, i.e. connected
  sleep 0.2
done
mosquitto_sub -h 127.0.0.1 -p "$port" -q 1 -t 'evtelem/demo/#' -v >"$tmp/sub.txt" 2>/dev/null &
sub=$!
sleep 0.3
echo "demo: private broker on 127.0.0.1:$port; archive $db"
rm -f "$db" "$db-wal" "$db-shm"
"$bin" ingest "$bundle" --db "$db" --mqtt "127.0.0.1:$port" --vehicle-id demo --ha-discovery
sleep 1
kill "$sub" 2>/dev/null; wait "$sub" 2>/dev/null || true; sub=
echo "demo: a subscriber received $(grep -c '^evtelem/demo/snapshot ' "$tmp/sub.txt") snapshots," \
  "$(grep -c '^evtelem/demo/health ' "$tmp/sub.txt") health messages and" \
  "$(grep -c '^evtelem/demo/session/.*/summary ' "$tmp/sub.txt") session summary; the last snapshot:"
grep '^evtelem/demo/snapshot ' "$tmp/sub.txt" | tail -1 | cut -d' ' -f2-
"$bin" sessions --db "$db"
