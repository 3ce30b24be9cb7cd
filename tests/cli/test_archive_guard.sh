#!/usr/bin/env bash
# test_archive_guard (issue 15 item 5): an archive is only ever one of ours. Files made here
# with python3's sqlite3 module (not our code): another application's database (a `users`
# table), one with a newer schema (user_version 99), a text file, a FIFO, and a copy of a real
# archive with bytes overwritten at the samples table's root page. ingest, sessions, export,
# residual, report and evtelemd refuse each with exit 1 and a message naming the file, and the
# refused file keeps every byte and its mtime, with no -wal or -shm beside it (before the fix,
# ingest added our tables beside `users` and switched the file to WAL; a corrupt archive was
# ingested into with exit 0; sessions stopped silently at a read error).
# Usage: test_archive_guard.sh BUILD_DIR SOURCE_DIR
. "$(dirname "$0")/lib.sh"
src=$2
dp=
on_exit='[ -n "$dp" ] && kill -9 "$dp" 2>/dev/null'
need python3
bundle=$src/data/sample/beetle-drive

python3 - "$tmp" <<'PY'
import sqlite3, sys
d = sys.argv[1]
c = sqlite3.connect(f"{d}/foreign.db")
c.execute("CREATE TABLE users (id INTEGER PRIMARY KEY, name TEXT)")
c.execute("INSERT INTO users VALUES (1, 'ada')")
c.commit(); c.close()
# the same in WAL mode: a reader would leave -wal and -shm beside it
c = sqlite3.connect(f"{d}/foreignwal.db")
c.execute("PRAGMA journal_mode = WAL")
c.execute("CREATE TABLE users (id INTEGER PRIMARY KEY, name TEXT)")
c.commit(); c.close()
# ours in every table name, but from a future release
c = sqlite3.connect(f"{d}/newer.db")
c.execute("CREATE TABLE sessions (id INTEGER PRIMARY KEY)")
c.execute("PRAGMA user_version = 99")
c.commit(); c.close()
# no tables of ours at all, but a schema version: still not an archive
c = sqlite3.connect(f"{d}/versioned.db")
c.execute("CREATE TABLE orders (id INTEGER)")
c.execute("PRAGMA user_version = 1")
c.commit(); c.close()
PY
printf 'hello, not a database\n%.0s' $(seq 20) > "$tmp/text.db"
mkfifo "$tmp/fifo.db"

# a real archive, then a copy damaged at the samples table's root page (found with sqlite3)
"$bin" ingest "$bundle" --db "$tmp/good.db" --no-progress > /dev/null 2> "$tmp/err" ||
  bad "ingest into a new archive: $(cat "$tmp/err")"
"$bin" ingest "$bundle" --db "$tmp/misordered.db" --no-progress --raw > /dev/null 2> "$tmp/err" ||
  bad "ingest --raw into a new archive: $(cat "$tmp/err")"
python3 - "$tmp" <<'PY'
import shutil, sqlite3, sys
d = sys.argv[1]
shutil.copy(f"{d}/good.db", f"{d}/corrupt.db")
c = sqlite3.connect(f"file:{d}/good.db?mode=ro", uri=True)
page = c.execute("PRAGMA page_size").fetchone()[0]
root = c.execute("SELECT rootpage FROM sqlite_schema WHERE name = 'samples'").fetchone()[0]
c.close()
with open(f"{d}/corrupt.db", "r+b") as f:
    f.seek((root - 1) * page)
    f.write(b"\xff" * 64)
# and one damaged at the sessions table's root page: what evtelemd checks at its start
shutil.copy(f"{d}/good.db", f"{d}/corruptsessions.db")
c = sqlite3.connect(f"file:{d}/good.db?mode=ro", uri=True)
root = c.execute("SELECT rootpage FROM sqlite_schema WHERE name = 'sessions'").fetchone()[0]
c.close()
with open(f"{d}/corruptsessions.db", "r+b") as f:
    f.seek((root - 1) * page)
    f.write(b"\xff" * 64)
# another program's file with our table names and a version we know, other columns (issue
# 20: it was switched to WAL and migrated before the error)
c = sqlite3.connect(f"{d}/lookalike.db")
for t in ("meta", "sessions", "frames", "lines", "signals", "samples", "model", "events",
          "outbox", "session_ids"):
    c.execute("CREATE TABLE %s (id INTEGER PRIMARY KEY, payload TEXT)" % t)
c.execute("PRAGMA user_version = 3")
c.commit(); c.close()
# only a sessions table and no version; a version and no sessions table (issue 23): each
# refused for what it lacks ("not an evtelem archive: it has tables but no schema version",
# "...: it has no sessions table"), not only because its tables differ from an archive's
c = sqlite3.connect(f"{d}/onlysessions.db")
c.execute("CREATE TABLE sessions (id INTEGER PRIMARY KEY, name TEXT)")
c.commit(); c.close()
c = sqlite3.connect(f"{d}/nosessions.db")
c.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) WITHOUT ROWID")
c.execute("PRAGMA user_version = 1")
c.commit(); c.close()
# a real archive whose index b-tree is out of order for its declaration (what quick_check
# does not see: our samples and model tables are index b-trees, WITHOUT ROWID)
c = sqlite3.connect(f"{d}/misordered.db")
c.execute("PRAGMA journal_mode = DELETE")
c.execute("PRAGMA writable_schema = ON")
c.execute("UPDATE sqlite_schema SET sql = 'CREATE INDEX frame_blocks_session_time ON "
          "frame_blocks(session, first_ns DESC, last_ns)' WHERE name = 'frame_blocks_session_time'")
c.commit(); c.close()
# the same for the samples table, itself an index b-tree (WITHOUT ROWID): what the readers
# check (they leave the raw frames' tables out, see below)
shutil.copy(f"{d}/good.db", f"{d}/missamples.db")
c = sqlite3.connect(f"{d}/missamples.db")
c.execute("PRAGMA journal_mode = DELETE")
c.execute("PRAGMA writable_schema = ON")
c.execute("UPDATE sqlite_schema SET sql = replace(sql, 'PRIMARY KEY (session, mono_ns)', "
          "'PRIMARY KEY (session, mono_ns DESC)') WHERE name = 'samples'")
assert c.total_changes == 1
c.commit(); c.close()
PY

stamp() { [ -p "$1" ] && echo fifo || { sha256sum < "$1"; stat -c %Y.%y "$1"; }; }
# run NAME WANT CMD...: exit 1, WANT and the file's name in stderr, the file unchanged
check() {
  local f=$1 want=$2; shift 2
  local before after rc
  before=$(stamp "$tmp/$f")
  timeout 20 "$@" > "$tmp/out" 2> "$tmp/err"; rc=$?
  after=$(stamp "$tmp/$f")
  [ $rc = 1 ] || bad "$f: $(basename "$1") $2: exit $rc, want 1 ($(head -c 300 "$tmp/err"))"
  grep -qF "$tmp/$f" "$tmp/err" || bad "$f: $(basename "$1") $2: the message names no file: $(cat "$tmp/err")"
  grep -qiF "$want" "$tmp/err" || bad "$f: $(basename "$1") $2: want '$want' in: $(cat "$tmp/err")"
  [ "$before" = "$after" ] || bad "$f: $(basename "$1") $2 changed the file"
  for x in -wal -shm -journal; do
    [ -e "$tmp/$f$x" ] && { bad "$f: $(basename "$1") $2 left $f$x"; rm -f "$tmp/$f$x"; }
  done
}

for f in foreign.db:"not an evtelem archive" foreignwal.db:"not an evtelem archive" versioned.db:"not an evtelem archive" \
         newer.db:"newer than this build" text.db:"not an SQLite database" \
         fifo.db:"not a regular file" corrupt.db:"damaged" lookalike.db:"not an evtelem archive" \
         onlysessions.db:"no schema version" nosessions.db:"no sessions table" \
         missamples.db:"damaged" misordered.db:"damaged"; do
  name=${f%%:*} want=${f#*:}
  check "$name" "$want" "$bin" ingest "$bundle" --db "$tmp/$name" --no-progress
  check "$name" "$want" "$bin" ingest "$bundle" --db "$tmp/$name" --no-progress --raw
  [ "$name" = misordered.db ] && continue # (below)
  check "$name" "$want" "$bin" sessions --db "$tmp/$name"
  check "$name" "$want" "$bin" export --db "$tmp/$name" --session 1 --format csv
  check "$name" "$want" "$bin" residual --db "$tmp/$name" --session 1
  check "$name" "$want" "$bin" export --db "$tmp/$name" --session 1 --format candump
done
# Readers check every table but the raw frames' (a season of raw bus is most of the file: a
# whole check would cost every export its reading), so a reader of misordered.db, whose only
# damage is the frame blocks' index, works; and a range of its frames still comes whole (the
# index finds the session's blocks, their times are compared one by one): 30 s of the
# NetGain's 20 frames a second, counted here from the bundle's own log
for c in "sessions --db $tmp/misordered.db" "export --db $tmp/misordered.db --session 1 --format csv"; do
  # shellcheck disable=SC2086
  "$bin" $c > /dev/null 2> "$tmp/err" || bad "misordered.db: $c: $(cat "$tmp/err")"
done
"$bin" export --db "$tmp/misordered.db" --session 1 --format candump --from 100 --to 130 \
  > "$tmp/range.log" 2> "$tmp/err" || bad "misordered.db: export candump: $(cat "$tmp/err")"
want=$(python3 - "$bundle/can.log" "$tmp/misordered.db" <<'PY'
import sqlite3, sys
t0 = sqlite3.connect(f"file:{sys.argv[2]}?mode=ro", uri=True).execute(
    "SELECT start_mono_ns FROM sessions WHERE id = 1").fetchone()[0] / 1e9
ts = [float(l.split()[0].strip("()")) for l in open(sys.argv[1]) if l.startswith("(")]
print(sum(1 for t in ts if t0 + 100 <= t <= t0 + 130 + 1e-9))
PY
)
[ "$(wc -l < "$tmp/range.log")" = "$want" ] && [ "$want" -gt 500 ] ||
  bad "misordered.db: 100-130 s gave $(wc -l < "$tmp/range.log") frames, the log has $want"
grep -q "users" <(python3 -c "import sqlite3,sys; print([r[0] for r in sqlite3.connect('$tmp/foreign.db').execute('select name from sqlite_schema')])") ||
  bad "foreign.db lost its users table"
python3 -c "import sqlite3,sys; sys.exit(len(sqlite3.connect('$tmp/foreign.db').execute('select * from sqlite_schema').fetchall()) != 1)" ||
  bad "foreign.db has tables beside users"

# evtelemd opens through the same store_open: it refuses the foreign file at the start
: > "$tmp/empty.map"
printf '[daemon]\ndatabase = %s/foreign.db\n[can]\ninterfaces = evtnone0\nsignal_map = %s/empty.map\n[gpsd]\nenabled = no\n' \
  "$tmp" "$tmp" > "$tmp/d.conf"
check foreign.db "not an evtelem archive" "$build/evtelemd" -c "$tmp/d.conf"
# and a damaged sessions table (evtelemd checks that table alone at its start: a whole check
# reads every page, minutes for a multi-GB archive on an SD card, past systemd's start timeout)
sed "s|foreign.db|corruptsessions.db|" "$tmp/d.conf" > "$tmp/d2.conf"
check corruptsessions.db "damaged" "$build/evtelemd" -c "$tmp/d2.conf"
check corruptsessions.db "damaged" "$bin" sessions --db "$tmp/corruptsessions.db"

# the good archive still works, and a new empty file is a new archive
"$bin" sessions --db "$tmp/good.db" > "$tmp/out" 2> "$tmp/err" || bad "sessions on good.db: $(cat "$tmp/err")"
[ "$(wc -l < "$tmp/out")" = 1 ] || bad "sessions on good.db: $(cat "$tmp/out")"
: > "$tmp/empty.db"
"$bin" ingest "$bundle" --db "$tmp/empty.db" --no-progress > /dev/null 2> "$tmp/err" ||
  bad "ingest into an empty file: $(cat "$tmp/err")"

finish
