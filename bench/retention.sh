#!/usr/bin/env bash
# bench/retention.sh: ingest rows/s on a full small filesystem (a 64 MiB tmpfs already holding
# three 2 h drives, so every ingest deletes the oldest sessions a step at a time as it goes)
# side by side with rows/s into an archive with room (a 512 MiB tmpfs), in one run,
# alternating, 3 times each; and the largest WAL seen while deleting (polled every 10 ms)
# against the reserve (4 MiB). Prints figures and ratios; never fails on time. Needs root
# (private tmpfs mounts). One bundle is stored again and again: --force (re-ingest is
# idempotent otherwise). Usage: bench/retention.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(realpath "${1:-build}/evtelem")
if [ "${EVTELEM_IN_NS:-}" != 1 ]; then
  [ "$(id -u)" = 0 ] || { echo "bench/retention.sh needs root (private tmpfs mounts)" >&2; exit 77; }
  EVTELEM_IN_NS=1 exec unshare -m --propagation private "$0" "$@"
fi
tmp=$(mktemp -d)
trap 'umount "$tmp/full" "$tmp/room" 2>/dev/null; rm -rf "$tmp"' EXIT
mkdir "$tmp/full" "$tmp/room"
mount -t tmpfs -o size=64m tmpfs "$tmp/full"
mount -t tmpfs -o size=512m tmpfs "$tmp/room"

"$bin" synth --vehicle vw-beetle --seed 42 --duration 7200 --bundle "$tmp/b" > /dev/null
for k in 1 2 3; do "$bin" ingest "$tmp/b" --db "$tmp/full/a.db" --no-progress --force > /dev/null; done

now() { date +%s.%N; }
rows() { # rows written by the newest session of archive $1: its samples and model rows
  python3 -c "import sqlite3, sys; c = sqlite3.connect(sys.argv[1]); s = c.execute('SELECT max(id) FROM sessions').fetchone()[0]; print(sum(c.execute(f'SELECT count(*) FROM {t} WHERE session = ?', (s,)).fetchone()[0] for t in ('samples', 'model')))" "$1"
}
walmax=0
ingest() { # ingest DB: the bundle into DB, its WAL polled meanwhile (both cases alike)
  "$bin" ingest "$tmp/b" --db "$1" --no-progress --force > /dev/null & pid=$!
  while kill -0 $pid 2> /dev/null; do
    w=$(stat -c %s "$1-wal" 2> /dev/null || echo 0)
    [ "$1" = "$tmp/full/a.db" ] && [ "$w" -gt $walmax ] && walmax=$w
    sleep 0.01
  done
  wait $pid
}
for k in 1 2 3; do
  # full: deleting as it goes
  t0=$(now)
  ingest "$tmp/full/a.db"
  t1=$(now)
  full_s[$k]=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
  full_rows=$(rows "$tmp/full/a.db")
  # room: a fresh archive each time
  rm -f "$tmp/room/a.db"*
  t0=$(now)
  ingest "$tmp/room/a.db"
  t1=$(now)
  room_s[$k]=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
  room_rows=$(rows "$tmp/room/a.db")
  printf 'run %d: full disk %.2f s (%d rows), with room %.2f s (%d rows)\n' $k \
    "${full_s[$k]}" "$full_rows" "${room_s[$k]}" "$room_rows"
done
left=$(python3 -c "import sqlite3, sys; print(sqlite3.connect(sys.argv[1]).execute('SELECT count(*), min(id), max(id) FROM sessions').fetchone())" "$tmp/full/a.db")
med() { printf '%s\n' "$@" | sort -g | sed -n 2p; }
f=$(med "${full_s[@]}") r=$(med "${room_s[@]}")
awk -v f="$f" -v r="$r" -v nf="$full_rows" -v nr="$room_rows" -v w="$walmax" -v left="$left" 'BEGIN {
  printf "median: full disk %.0f rows/s, with room %.0f rows/s: ratio %.2f\n", nf / f, nr / r, (nf / f) / (nr / r)
  printf "largest WAL seen while deleting: %.2f MiB (reserve 4 MiB); sessions left (count, min id, max id): %s\n", w / 1048576, left
}'
df -k "$tmp/full" | tail -1
