#!/usr/bin/env bash
# test_reingest: ingesting a bundle is idempotent (issue 15, item 4). A bundle stored completely
# is not stored again (exit 0, said so), also from another folder with the same files; --force
# stores it again; one changed byte makes it another bundle; an interrupted ingest (SIGTERM, and
# kill -9) is replaced by the complete one, its rows gone. Counts checked in SQL.
# Usage: test_reingest.sh PATH/TO/evtelem
. "$(dirname "$0")/lib.sh"
need python3
db=$tmp/a.db
q() { python3 -c "import sqlite3, sys; print(sqlite3.connect(sys.argv[1]).execute(sys.argv[2]).fetchone()[0])" "$db" "$1"; }
ing() { "$bin" ingest "$@" --db "$db" --no-progress > "$tmp/out" 2> "$tmp/err"; }

"$bin" synth --vehicle vw-beetle --seed 3 --duration 600 --bundle "$tmp/b" > /dev/null
ing "$tmp/b" || bad "first ingest: $(cat "$tmp/err")"
ing "$tmp/b"; rc=$?
[ $rc = 0 ] || bad "second ingest: exit $rc"
grep -q "already stored completely as session 1" "$tmp/out" || bad "second ingest said: $(cat "$tmp/out")"
[ "$(q 'SELECT count(*) FROM sessions')" = 1 ] || bad "a second session was stored"
[ "$(q 'SELECT count(*) FROM samples')" = 6001 ] || bad "rows: $(q 'SELECT count(*) FROM samples')"

cp -r "$tmp/b" "$tmp/same" # the same files elsewhere: the same bundle
ing "$tmp/same" && grep -q "already stored completely as session 1" "$tmp/out" || bad "copy: $(cat "$tmp/out")"

ing "$tmp/b" --force || bad "--force: $(cat "$tmp/err")"
[ "$(q 'SELECT count(*) FROM sessions')" = 2 ] || bad "--force did not store it again"

# one byte changed (a digit of a wind speed): another bundle
python3 - "$tmp/same/wind.nmea" <<'PY'
import sys
b = bytearray(open(sys.argv[1], "rb").read())
i = b.index(b",", 40) + 1
b[i] = ord("1") if b[i] != ord("1") else ord("2")
open(sys.argv[1], "wb").write(b)
PY
ing "$tmp/same" || bad "changed bundle: $(cat "$tmp/err")"
[ "$(q 'SELECT count(*) FROM sessions')" = 3 ] || bad "the changed bundle was not stored"

# interrupted, then stored whole: the interrupted session is replaced
"$bin" synth --vehicle vw-beetle --seed 4 --duration 7200 --bundle "$tmp/big" > /dev/null
for sig in TERM KILL; do
  set -m
  prev=$(q 'SELECT coalesce(max(id), 0) FROM sessions')
  "$bin" ingest "$tmp/big" --db "$db" --no-progress > /dev/null 2>&1 & pid=$!
  # as soon as its first rows are committed (a fixed sleep lost the race: the whole 2 h
  # bundle ingests in well under a second on a quiet machine)
  for _ in $(seq 1000); do
    [ "$(q "SELECT count(*) FROM samples WHERE session > $prev")" -gt 0 ] 2> /dev/null && break
    sleep 0.01
  done
  kill -s $sig $pid
  wait $pid 2> /dev/null
  set +m
  cut=$(q 'SELECT max(id) FROM sessions')
  n_cut=$(q "SELECT count(*) FROM samples WHERE session = $cut")
  [ "$n_cut" -gt 0 ] && [ "$n_cut" -lt 72001 ] || bad "SIG$sig: session $cut holds $n_cut samples"
  ing "$tmp/big" || bad "after SIG$sig: $(cat "$tmp/err")"
  grep -q "1 interrupted or truncated sessions of the same bundle replaced" "$tmp/out" ||
    bad "after SIG$sig: $(cat "$tmp/out")"
  [ "$(q "SELECT count(*) FROM sessions WHERE id = $cut")" = 0 ] || bad "SIG$sig: session $cut kept"
  [ "$(q "SELECT count(*) FROM samples WHERE session = $cut")" = 0 ] || bad "SIG$sig: its rows kept"
  new=$(q 'SELECT max(id) FROM sessions')
  n=$(q "SELECT count(*) FROM samples WHERE session = $new")
  [ "$(q "SELECT state FROM sessions WHERE id = $new")" = complete ] && [ $((n - 72001)) -le 1 ] &&
    [ $((72001 - n)) -le 1 ] || bad "SIG$sig: the whole one: $n samples"
  ing "$tmp/big" && grep -q "already stored completely as session $new" "$tmp/out" || bad "big again"
  python3 -c "import sqlite3,sys; c=sqlite3.connect(sys.argv[1]); c.execute('DELETE FROM model WHERE session=$new'); c.execute('DELETE FROM samples WHERE session=$new'); c.execute('DELETE FROM sessions WHERE id=$new'); c.commit()" "$db"
done
[ "$(q 'PRAGMA integrity_check')" = ok ] || bad "integrity_check"
finish
