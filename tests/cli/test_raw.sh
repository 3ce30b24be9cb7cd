#!/usr/bin/env bash
# test_raw (issue 22): raw frames in the archive's blocks come back exactly. For every capture
# the project holds (the ICSim capture, the Kelly log whose times go back, the corpus' grammar
# and NUL cases, the sample drive, a cantools fixture) and a fuzzed log (make_fuzzlog.py:
# every frame kind, 20 interfaces, times back and gaps), `ingest --raw` then
# `export --format candump` gives back every line that is a candump -l frame, byte for byte
# (the lines are picked by a regular expression of candump's grammar written here); python-can
# (Debian's, an independent reader) reads the same frames from both files. Then: --from, --to
# and --id choose what a selection written here from the input chooses; a recording's
# can.log.zst (made by zstd, the reference tool) stores the same; decode --db prints what
# decode of the file prints; an archive of schema 4 with frames as rows (made here from the
# schema files by python's sqlite3) is read, upgraded with a message, and keeps them readable
# beside new blocks; a damaged block is refused with its session and time.
# Usage: test_raw.sh BUILD_DIR SOURCE_DIR
. "$(dirname "$0")/lib.sh"
src=$2
need zstd
py=
for p in python3 /usr/bin/python3; do
  "$p" -c "import can" 2>/dev/null && { py=$p; break; }
done
[ -n "$py" ] || skip "python3-can is not installed (.ci/deps installs it)"

# the candump -l lines of FILE (what a candump -l writer writes), each with its line end
frames_of() {
  "$py" - "$1" <<'PY'
import re, sys
rx = re.compile(rb"^\(\d+\.(\d{6}|\d{9})\) +[^ \x00]{1,16} ([0-9A-F]{3}|[0-9A-F]{8})"
                rb"(#R\d?|#[0-9A-F]{0,16}(_[9A-F])?|##[0-9A-F]([0-9A-F]{2}){0,64})( [RT])?$")
for line in open(sys.argv[1], "rb").read().split(b"\n"):
    # a payload written with '.' between its bytes (canplayer reads it; candump never writes
    # it) comes back without them
    head, _, tail = line.partition(b"#")
    line = head + (b"#" + tail.replace(b".", b"") if _ else b"")
    if rx.match(line):
        sys.stdout.buffer.write(line + b"\n")
PY
}

# the frames python-can reads from A and from B are the same (its reader knows no "_X" DLC:
# such lines are left out of both)
same_frames() {
  "$py" - "$1" "$2" <<'PY'
import sys, tempfile, can
def read(p):
    keep = [l for l in open(p) if "_" not in l.split(" ")[-1] and "_" not in l]
    t = tempfile.NamedTemporaryFile("w", suffix=".log", delete=False)
    t.writelines(keep); t.close()
    return [(m.timestamp, m.channel, m.arbitration_id, m.is_extended_id, m.is_remote_frame,
             m.is_error_frame, m.is_fd, m.bitrate_switch, m.error_state_indicator, m.dlc,
             bytes(m.data)) for m in can.CanutilsLogReader(t.name)]
a, b = read(sys.argv[1]), read(sys.argv[2])
if a != b:
    i = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    sys.exit("python-can: %d frames against %d; first difference at %d: %s / %s" %
             (len(a), len(b), i, a[i] if i < len(a) else None, b[i] if i < len(b) else None))
print(len(a))
PY
}

# roundtrip NAME LOG: ingest --raw of a bundle holding LOG as its can.log, exported back
roundtrip() {
  local name=$1 log=$2 n
  mkdir -p "$tmp/$name"
  cp "$log" "$tmp/$name/can.log"
  "$bin" ingest "$tmp/$name" --db "$tmp/$name.db" --raw --no-progress > "$tmp/$name.out" 2>&1 ||
    { bad "$name: ingest --raw: $(tail -3 "$tmp/$name.out")"; return; }
  "$bin" export --db "$tmp/$name.db" --session 1 --format candump -o "$tmp/$name.back" 2> "$tmp/err" ||
    { bad "$name: export: $(cat "$tmp/err")"; return; }
  frames_of "$log" > "$tmp/$name.want"
  n=$(wc -l < "$tmp/$name.want")
  [ "$n" -gt 0 ] || { bad "$name: no frame lines in the capture"; return; }
  if cmp -s "$tmp/$name.want" "$tmp/$name.back"; then
    ok
    echo "$name: $n frames back byte for byte"
  else
    bad "$name: export differs from the capture's $n frame lines: $(diff "$tmp/$name.want" "$tmp/$name.back" | head -4)"
  fi
  same_frames "$tmp/$name.want" "$tmp/$name.back" > "$tmp/pc" 2>&1 && ok ||
    bad "$name: $(tail -2 "$tmp/pc")"
}

"$py" "$src/tests/cli/make_fuzzlog.py" "$tmp/fuzz.log" 22 20000
roundtrip fuzz "$tmp/fuzz.log"
roundtrip icsim "$src/tests/decoders/data/candump/icsim-sample-can.log"
roundtrip kelly "$src/tests/fuzz/corpus/candump/kelly.log"
roundtrip grammar "$src/tests/fuzz/corpus/candump/grammar.log"
roundtrip icsimhead "$src/tests/fuzz/corpus/candump/icsim_head.log"
roundtrip cantools "$src/tests/decoders/data/golden/cantools_decode_cli/test_decode_log_format.input.txt"
roundtrip sample "$src/data/sample/beetle-drive/can.log"
# the NUL bytes' case: no frame line in it is a frame (a NUL in an interface's name)
mkdir -p "$tmp/nul" && cp "$src/tests/fuzz/corpus/candump/regress_nul_iface.log" "$tmp/nul/can.log"
"$bin" ingest "$tmp/nul" --db "$tmp/nul.db" --raw --no-progress > /dev/null 2>&1
"$bin" export --db "$tmp/nul.db" --session 1 --format candump > "$tmp/nul.back" 2>/dev/null
[ ! -s "$tmp/nul.back" ] && ok || bad "nul: frames with a NUL in the interface came back: $(od -c "$tmp/nul.back" | head -2)"

# the fuzzed log is more than one block (4,096 frames or 2 s) and more than 16 interfaces
"$py" - "$tmp/fuzz.db" <<'PY' && ok || bad "fuzz: the blocks are not what the bounds make"
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
n, most, span, wide = c.execute("SELECT count(*), max(frames), max(last_ns - first_ns), "
                                "max(length(ifaces) - length(replace(ifaces, ',', '')) + 1) "
                                "FROM frame_blocks").fetchone()
print("fuzz: %d blocks, at most %d frames, %.2f s, %d interfaces" % (n, most, span / 1e9, wide))
assert n >= 5 and most <= 4096 and span <= 2.0e9 + 5e6 and wide <= 16, (n, most, span, wide)
PY

# --from, --to, --id: the frames a selection written here picks from the input
sel() { # sel NAME FROM TO IDS(comma list or "")
  local name=$1 from=$2 to=$3 ids=$4 args=()
  [ -n "$ids" ] && args=(--id "$ids")
  "$bin" export --db "$tmp/$name.db" --session 1 --format candump --from "$from" --to "$to" \
    "${args[@]}" > "$tmp/sel.got" 2> "$tmp/err" || { bad "$name: export $from-$to: $(cat "$tmp/err")"; return; }
  "$py" - "$tmp/$name.want" "$tmp/$name.db" "$from" "$to" "$ids" > "$tmp/sel.want" <<'PY'
import sqlite3, sys
want, db, lo, hi, ids = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
start = sqlite3.connect(db).execute("SELECT start_mono_ns FROM sessions WHERE id = 1").fetchone()[0]
keep = {int(x, 16) | (0x80000000 if len(x) == 8 else 0) for x in ids.split(",")} if ids else None
for line in open(want):
    stamp, rest = line[1:].split(")", 1)
    s, f = stamp.split(".")
    t_ns = int(s) * 10**9 + int(f) * (1000 if len(f) == 6 else 1)
    ident = rest.split()[1].split("#")[0]
    key = int(ident, 16) | (0x80000000 if len(ident) == 8 else 0)
    if start + round(lo * 1e9) <= t_ns <= start + round(hi * 1e9) and (keep is None or key in keep):
        sys.stdout.write(line)
PY
  if [ -s "$tmp/sel.want" ] && cmp -s "$tmp/sel.want" "$tmp/sel.got"; then ok
  else bad "$name: --from $from --to $to ${ids:+--id $ids}: $(wc -l < "$tmp/sel.got") lines, want $(wc -l < "$tmp/sel.want")"; fi
}
sel icsim 1 2 ""
sel icsim 0.5 2.5 "244,1A4"
sel icsim 0 10 "095"
sel fuzz 3 9 ""
ext=$(grep -o ' [0-9A-F]\{8\}#' "$tmp/fuzz.want" | grep -v ' 2' | head -1 | tr -d ' #')
sel fuzz -100 1000 "$ext"
sel kelly -1 1000 "0CF11E05"
# an 8-digit id below 800 is a 29-bit one (candump writes those with 8 digits): --id 000007DF
# picks the extended frames, not the 11-bit 7DF's beside them, and --id 7DF the others
printf '(1700000000.000000) can0 7DF#0201\n(1700000000.100000) can0 000007DF#0202\n(1700000000.200000) can0 7DF#0203\n(1700000000.300000) can0 000007DF#0204\n' > "$tmp/low.log"
roundtrip low "$tmp/low.log"
sel low -1 1000 "000007DF"
sel low -1 1000 "7DF"
# bounds that fall exactly on frames' times: both ends are in (the 100th and 3000th frames)
edges=$("$py" - "$tmp/icsim.want" "$tmp/icsim.db" <<'PY'
import sqlite3, sys
start = sqlite3.connect(sys.argv[2]).execute("SELECT start_mono_ns FROM sessions WHERE id = 1").fetchone()[0]
ts = [l[1:].split(")")[0] for l in open(sys.argv[1])]
ns = lambda s: int(s.split(".")[0]) * 10**9 + int(s.split(".")[1]) * 1000
print("%.9f %.9f" % ((ns(ts[99]) - start) / 1e9, (ns(ts[2999]) - start) / 1e9))
PY
)
# shellcheck disable=SC2086
sel icsim $edges ""
expect 2 "hex" -- "$bin" export --db "$tmp/icsim.db" --session 1 --format candump --id 12G
expect 2 "" -- "$bin" export --db "$tmp/icsim.db" --session 1 --format csv --id 123

# SQL: the extension's raw_frames() gives the lines export gives, and each frame's columns
# as python reads them from the line (the fuzzed log: every kind of frame). A sanitizer
# build's extension needs its runtime loaded first into the (uninstrumented) python;
# python's own allocations at exit are not ours, so leak checking is off there.
ext_env=()
asan_rt=$(ldd "$build/pipeline/evtelem_rawsql.so" 2>/dev/null | awk '/libasan/ {print $3}')
ubsan_rt=$(ldd "$build/pipeline/evtelem_rawsql.so" 2>/dev/null | awk '/libubsan/ {print $3}')
if [ -n "$asan_rt$ubsan_rt" ]; then
  ext_env=(env "LD_PRELOAD=$asan_rt${ubsan_rt:+ $ubsan_rt}" "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
fi
"${ext_env[@]}" "$py" - "$build/pipeline/evtelem_rawsql.so" "$tmp/fuzz.db" "$tmp/fuzz.want" 2> "$tmp/sql.err" <<'PY' && ok || bad "raw_frames(): $(tail -1 "$tmp/sql.err")"
import sqlite3, sys
ext, db, want = sys.argv[1:]
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
c.enable_load_extension(True)
c.load_extension(ext[:-3])
lines = [l.rstrip("\n") for l in open(want)]
got = [r[0] for r in c.execute("SELECT line FROM raw_frames(1)")]
assert got == lines, "raw_frames(1) is not the log (%d rows, %d lines)" % (len(got), len(lines))
start = c.execute("SELECT start_mono_ns FROM sessions WHERE id = 1").fetchone()[0]
for (t_ns, t_s, iface, ident, ext_, rtr, fd, brs, esi, err, n, data, line) in c.execute(
        "SELECT t_ns, t_s, iface, id, extended, rtr, fd, brs, esi, error, len, data, line "
        "FROM raw_frames(1, 2.5, 60)"):
    stamp, rest = line[1:].split(")", 1)
    s, f = stamp.split(".")
    parts = rest.split()
    idtxt, payload = parts[1].split("#", 1)
    assert t_ns == int(s) * 10**9 + int(f) * (1000 if len(f) == 6 else 1) and iface == parts[0]
    assert abs(t_s - (t_ns - start) / 1e9) < 1e-6 and 2.5 - 1e-9 <= t_s <= 60 + 1e-9
    assert ext_ == (len(idtxt) == 8) and err == (ext_ and int(idtxt, 16) >> 29 == 1)
    assert ident == int(idtxt, 16) & (0x1FFFFFFF if not err else 0x1FFFFFFF)
    if payload.startswith("#"):
        assert fd and brs == int(payload[1], 16) & 1 and esi == int(payload[1], 16) >> 1
        assert data == bytes.fromhex(payload[2:]) and n == len(data)
    elif payload.startswith("R"):
        assert rtr and data == b"" and n == (int(payload[1]) if len(payload) > 1 else 0)
    else:
        assert not fd and not rtr and data == bytes.fromhex(payload.split("_")[0]) and n == len(data)
one = next(l.split()[2].split("#")[0] for l in lines if len(l.split()[2].split("#")[0]) == 8
           and not l.split()[2].startswith("2"))
picked = [r[0] for r in c.execute("SELECT line FROM raw_frames(1, NULL, NULL, ?)", (one,))]
assert picked and picked == [l for l in lines if l.split()[2].split("#")[0] == one], one
for bad, msg in (("raw_frames(9)", "no session 9"), ("raw_frames(1, 0, 1, 'XYZ')", "IDS"),
                 ("raw_frames", "give the session"), ("raw_frames(1, 'soon')", "FROM_S")):
    try:
        c.execute("SELECT * FROM " + bad).fetchall()
        sys.exit(bad + ": no error")
    except sqlite3.Error as e:
        assert msg in str(e), (bad, str(e))
print("raw_frames(): %d frames as the log, columns as their lines say" % len(got))
PY

# a compressed recording: can.log.zst, written by zstd, stores the same frames
mkdir -p "$tmp/zst"
zstd -q -19 "$tmp/fuzz.log" -o "$tmp/zst/can.log.zst"
"$bin" ingest "$tmp/zst" --db "$tmp/zst.db" --raw --no-progress > /dev/null 2> "$tmp/err" ||
  bad "ingest of can.log.zst: $(cat "$tmp/err")"
"$bin" export --db "$tmp/zst.db" --session 1 --format candump | cmp -s - "$tmp/fuzz.want" && ok ||
  bad "can.log.zst: the archive's frames are not the log's"

# decode from the archive prints what decode of the file prints
dbc=$src/decoders/dbc/netgain.dbc
"$bin" decode --dbc "$dbc" --json "$src/data/sample/beetle-drive/can.log" > "$tmp/dec.file"
"$bin" decode --dbc "$dbc" --json --db "$tmp/sample.db" --session 1 > "$tmp/dec.db" 2> "$tmp/err" ||
  bad "decode --db: $(cat "$tmp/err")"
[ -s "$tmp/dec.file" ] && cmp -s "$tmp/dec.file" "$tmp/dec.db" && ok ||
  bad "decode --db differs from decode of the file: $(diff "$tmp/dec.file" "$tmp/dec.db" | head -3)"
zstd -q "$src/data/sample/beetle-drive/can.log" -o "$tmp/can.log.zst"
"$bin" decode --dbc "$dbc" --json "$tmp/can.log.zst" | cmp -s - "$tmp/dec.file" && ok ||
  bad "decode of a .zst log differs from decode of the log"
expect 1 "session 9" -- "$bin" decode --dbc "$dbc" --db "$tmp/sample.db" --session 9
expect 2 "" -- "$bin" decode --dbc "$dbc" --db "$tmp/sample.db"

# an archive of schema 4 whose frames are rows (as builds before schema 5 stored them): read
# as it is, then upgraded by an ingest, which says so, and still read beside new blocks
"$py" - "$src/schema" "$tmp/old.db" "$tmp/icsimhead.want" <<'PY'
import glob, sqlite3, sys
schema, db, log = sys.argv[1:]
c = sqlite3.connect(db)
for f in sorted(glob.glob(schema + "/00[1-4]_*.sql")):
    c.executescript(open(f).read())
c.execute("PRAGMA user_version = 4")
c.execute("INSERT INTO sessions (id, vehicle, source, start_mono_ns, end_mono_ns, summary, "
          "state) VALUES (1, 'vw-beetle', 'old build', 0, 1, '{}', 'complete')")
for line in open(log):
    stamp, iface, frame = line.split()[:3]
    s, f = stamp.strip("()").split(".")
    ident, data = frame.split("#", 1)
    can_id = int(ident, 16) | (0x80000000 if len(ident) == 8 else 0)
    flags, payload = 0, bytes.fromhex(data) if data and data[0] != "R" else b""
    if data.startswith("R"):
        flags |= 1
    c.execute("INSERT INTO frames VALUES (1, ?, ?, ?, ?, ?)",
              (int(s) * 10**9 + int(f) * 1000, iface, can_id, flags, payload))
c.commit()
PY
"$bin" export --db "$tmp/old.db" --session 1 --format candump | cmp -s - "$tmp/icsimhead.want" && ok ||
  bad "schema 4: the frames' rows are not read back as the log"
cp "$src/tests/decoders/data/candump/icsim-sample-can.log" "$tmp/icsim/can.log"
"$bin" ingest "$tmp/icsim" --db "$tmp/old.db" --raw --no-progress > /dev/null 2> "$tmp/err" ||
  bad "ingest into a schema 4 archive: $(cat "$tmp/err")"
grep -q "upgraded from schema 4 to 5: its 60 raw frames stored one per row" "$tmp/err" && ok ||
  bad "the upgrade was not said: $(cat "$tmp/err")"
"$bin" export --db "$tmp/old.db" --session 1 --format candump | cmp -s - "$tmp/icsimhead.want" && ok ||
  bad "after the upgrade the old rows are not read back"
"$bin" export --db "$tmp/old.db" --session 2 --format candump | cmp -s - "$tmp/icsim.want" && ok ||
  bad "after the upgrade the new session's blocks are not read back"

# a damaged block: refused with the file, its session and its time, nothing written after
"$py" - "$tmp/icsim.db" <<'PY'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
rowid, data = c.execute("SELECT rowid, data FROM frame_blocks ORDER BY rowid LIMIT 1").fetchone()
d = bytearray(data); d[len(d) // 2] ^= 0x55
c.execute("UPDATE frame_blocks SET data = ? WHERE rowid = ?", (bytes(d), rowid)); c.commit()
PY
expect 1 "session 1: the frame block at [0-9]* ns is damaged" -- \
  "$bin" export --db "$tmp/icsim.db" --session 1 --format candump
grep -qF "$tmp/icsim.db" "$tmp/err" && ok || bad "the damaged block's message names no file: $(cat "$tmp/err")"
"$py" - "$tmp/icsim.db" <<'PY'
import sqlite3, sys
c = sqlite3.connect(sys.argv[1])
c.execute("UPDATE frame_blocks SET frames = frames + 1 WHERE rowid = (SELECT max(rowid) FROM frame_blocks)")
c.commit()
PY
expect 1 "its row's count, times or ids are not its frames'" -- \
  "$bin" export --db "$tmp/icsim.db" --session 1 --format candump --from 3 --to 10

finish
