#!/usr/bin/env bash
# test_writers (issue 20): the archive under company. Against the real binaries:
#   - two ingests of one bundle started together store it once (into a new archive, where
#     the two first opens also race to create the schema, and into an existing one);
#   - two first ingests of different bundles into a new archive both store theirs;
#   - a second evtelemd with the same configuration is refused at start, naming the first;
#   - an ingest beside a running evtelemd is allowed and leaves the daemon's open session alone;
#   - an ingest that ran as pid 1 of its own PID namespace and was killed -9 leaves a session
#     that the next ingest closes as interrupted (kill(pid, 0) saw pid 1 alive for ever);
#   - stopped by SIGTERM while its broker is gone, an ingest exits at once (it took 50 s).
# Usage: test_writers.sh BUILD_DIR SOURCE_DIR [ROUNDS]
. "$(dirname "$0")/lib.sh"
src=$2
rounds=${3:-6}
need python3 sqlite3
dpids=()
on_exit='for p in "${dpids[@]}"; do kill -9 "$p" 2>/dev/null; done'

"$bin" synth --vehicle vw-beetle --seed 20 --duration 1200 --bundle "$tmp/b" >/dev/null ||
  { bad "synth"; finish; }
"$bin" synth --vehicle vw-beetle --seed 21 --duration 600 --bundle "$tmp/c" >/dev/null ||
  { bad "synth"; finish; }

# two at once, N rounds: exactly one complete session of the bundle, the other "already stored"
together() { # together DB BUNDLE1 BUNDLE2
  local db=$1
  "$bin" ingest "$2" --db "$db" --no-progress >"$tmp/o1" 2>"$tmp/e1" & local p1=$!
  "$bin" ingest "$3" --db "$db" --no-progress >"$tmp/o2" 2>"$tmp/e2" & local p2=$!
  wait $p1; r1=$?
  wait $p2; r2=$?
}
for r in $(seq "$rounds"); do
  rm -f "$tmp/new.db"*
  together "$tmp/new.db" "$tmp/b" "$tmp/b"
  n=$(sqlite3 "$tmp/new.db" "SELECT count(*) FROM sessions")
  c=$(sqlite3 "$tmp/new.db" "SELECT count(*) FROM sessions WHERE state = 'complete'")
  if [ "$r1$r2" = 00 ] && [ "$n" = 1 ] && [ "$c" = 1 ] && cat "$tmp/o1" "$tmp/o2" | grep -q "already stored completely"; then
    ok
  else
    bad "round $r, same bundle into a new archive: exits $r1 $r2, $n sessions ($c complete): $(cat "$tmp/e1" "$tmp/e2" | head -c 400)"
  fi
  rm -f "$tmp/two.db"*
  together "$tmp/two.db" "$tmp/b" "$tmp/c"
  n=$(sqlite3 "$tmp/two.db" "SELECT count(*) FROM sessions WHERE state = 'complete'")
  if [ "$r1$r2" = 00 ] && [ "$n" = 2 ]; then ok; else
    bad "round $r, two bundles into a new archive: exits $r1 $r2, $n complete: $(cat "$tmp/e1" "$tmp/e2" | head -c 400)"
  fi
done
# into an existing archive (it holds c): b stored once
together "$tmp/two.db" "$tmp/b" "$tmp/b"
n=$(sqlite3 "$tmp/two.db" "SELECT count(*) FROM sessions")
[ "$r1$r2" = 00 ] && [ "$n" = 2 ] && ok || bad "same bundle into an existing archive: exits $r1 $r2, $n sessions"
# --lock-wait 0 refuses at once, naming the other writer
"$bin" ingest "$tmp/b" --db "$tmp/lw.db" --no-progress --speed 50 >/dev/null 2>&1 & p1=$!
for _ in $(seq 100); do [ -s "$tmp/lw.db" ] && break; sleep 0.05; done
sleep 0.3
expect 1 "another evtelem ingest (pid $p1, on boot" -- "$bin" ingest "$tmp/c" --db "$tmp/lw.db" --no-progress --lock-wait 0
kill $p1 2>/dev/null; wait $p1 2>/dev/null

# evtelemd: a fake gpsd (gpsd's JSON, compact as libgps wants it) so that a session opens
gport=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
python3 - "$gport" >/dev/null 2>&1 <<'PY' & dpids+=($!)
import json, socket, sys, threading, time
srv = socket.socket(); srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
srv.bind(("127.0.0.1", int(sys.argv[1]))); srv.listen(4)
def serve(c):
    c.sendall(b'{"class":"VERSION","release":"3.22","rev":"t","proto_major":3,"proto_minor":14}\n')
    k = 0
    try:
        while True:
            tpv = {"class": "TPV", "mode": 3, "time": time.strftime("%Y-%m-%dT%H:%M:%S.000Z", time.gmtime()),
                   "lat": 38.9 + k * 1e-5, "lon": -95.2, "altMSL": 250.0, "speed": 10.0, "track": 90.0}
            c.sendall((json.dumps(tpv, separators=(",", ":")) + "\n").encode())
            k += 1
            time.sleep(0.2)
    except OSError:
        pass
while True:
    c, _ = srv.accept()
    threading.Thread(target=serve, args=(c,), daemon=True).start()
PY
disown $! # (no job notice when the exit kills it)
printf '[daemon]\ndatabase = %s/live.db\n[can]\ninterfaces = evtnone0\n[gpsd]\nhost = 127.0.0.1\nport = %s\n[mqtt]\nenabled = no\n' \
  "$tmp" "$gport" >"$tmp/d.conf"
grep -q '^enabled' "$tmp/d.conf" && ! "$build/evtelemd" -n -c "$tmp/d.conf" >/dev/null 2>&1 &&
  sed -i '/^\[mqtt\]/,$d' "$tmp/d.conf" # (a build whose [mqtt] has no enabled key: no section)
"$build/evtelemd" -c "$tmp/d.conf" >"$tmp/d1.log" 2>&1 & d1=$!; dpids+=($d1)
for _ in $(seq 100); do
  [ "$(sqlite3 "$tmp/live.db" "SELECT count(*) FROM sessions WHERE state = 'open'" 2>/dev/null)" = 1 ] && break
  sleep 0.1
done
[ "$(sqlite3 "$tmp/live.db" "SELECT count(*) FROM sessions WHERE state = 'open'")" = 1 ] && ok ||
  bad "evtelemd opened no session: $(tail -5 "$tmp/d1.log")"
# the same configuration again: refused at once, naming the first
timeout 20 "$build/evtelemd" -c "$tmp/d.conf" >"$tmp/d2.log" 2>&1; rc=$?
[ $rc = 1 ] && grep -q "another evtelem daemon (pid $d1, on boot" "$tmp/d2.log" && ok ||
  bad "a second evtelemd: exit $rc: $(tail -3 "$tmp/d2.log")"
kill -0 $d1 2>/dev/null && ok || bad "the first evtelemd stopped when the second started"
# an ingest beside it: allowed; the daemon's open session is not an orphan
expect 0 "session 2" -- "$bin" ingest "$tmp/c" --db "$tmp/live.db" --no-progress
[ "$(sqlite3 "$tmp/live.db" "SELECT state FROM sessions WHERE id = 1")" = open ] && ok ||
  bad "the ingest closed the running daemon's session: $(sqlite3 "$tmp/live.db" "SELECT id, state, writer FROM sessions")"
kill -TERM $d1; wait $d1
[ "$(sqlite3 "$tmp/live.db" "SELECT state FROM sessions WHERE id = 1")" != open ] && ok ||
  bad "the daemon left its session open at its stop"

# pid 1 of a PID namespace, killed -9 mid-ingest: the next ingest closes its session
if [ "$(id -u)" = 0 ] && unshare --pid --fork --mount-proc true 2>/dev/null; then
  unshare --pid --fork --mount-proc "$bin" ingest "$tmp/b" --db "$tmp/ns.db" --no-progress --speed 20 \
    >/dev/null 2>&1 & up=$!
  for _ in $(seq 100); do
    [ "$(sqlite3 "$tmp/ns.db" "SELECT count(*) FROM samples" 2>/dev/null || echo 0)" -gt 100 ] && break
    sleep 0.1
  done
  w=$(sqlite3 "$tmp/ns.db" "SELECT writer FROM sessions WHERE state = 'open'")
  case "$w" in "ingest "*" 1 "*) ok ;; *) bad "the namespaced ingest's writer is '$w', not pid 1's" ;; esac
  pkill -9 -P $up 2>/dev/null; kill -9 $up 2>/dev/null; wait $up 2>/dev/null
  sleep 0.2
  expect 0 "1 sessions left open by a run that was killed closed as interrupted" -- \
    "$bin" ingest "$tmp/c" --db "$tmp/ns.db" --no-progress
  [ "$(sqlite3 "$tmp/ns.db" "SELECT state FROM sessions WHERE id = 1")" = interrupted ] && ok ||
    bad "the killed pid 1's session: $(sqlite3 "$tmp/ns.db" "SELECT id, state, writer FROM sessions")"
else
  echo "test_writers: no PID namespace here (needs root and unshare): that part skipped" >&2
fi

# SIGTERM with the broker gone: exits promptly, its messages left in the outbox
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$bin" ingest "$tmp/b" --db "$tmp/gone.db" --no-progress --speed 20 --mqtt "127.0.0.1:$port" \
  >/dev/null 2>"$tmp/gone.err" & gp=$!
for _ in $(seq 100); do
  [ "$(sqlite3 "$tmp/gone.db" "SELECT count(*) FROM samples" 2>/dev/null || echo 0)" -gt 50 ] && break
  sleep 0.1
done
t0=$(date +%s.%N)
kill -TERM $gp; wait $gp; rc=$?
dt=$(python3 -c "import sys; print(round($(date +%s.%N) - $t0, 1))")
python3 -c "import sys; sys.exit(0 if $dt < 5 else 1)" && [ $rc = 143 ] && ok ||
  bad "ingest after SIGTERM with its broker gone: exit $rc after $dt s: $(tail -2 "$tmp/gone.err")"

finish
