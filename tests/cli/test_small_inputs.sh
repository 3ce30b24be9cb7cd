#!/usr/bin/env bash
# test_small_inputs (issue 15 item 8): small input mistakes, each a clear error naming the file
# (and line) with a non-zero exit, against the real binaries. Before the fixes: a bundle.ini over
# 1 MiB or a directory was ignored (the run went on with the defaults), a bundle path of ~1050
# bytes lost gps.nmea and wind.nmea without a word, a FIFO can.log blocked forever, export -o
# replaced an existing file with partial output, `database =`, duplicate keys and port 1883.5
# were accepted, and bundle.ini [set] errors named no line.
# Usage: test_small_inputs.sh BUILD_DIR SOURCE_DIR
. "$(dirname "$0")/lib.sh"
src=$2
need python3
sample=$src/data/sample/beetle-drive

# refused WANT CMD...: exit 1 (not 0, not a hang: 124) and WANT in stderr
refused() {
  local want=$1; shift
  timeout 20 "$@" > "$tmp/out" 2> "$tmp/err"; local rc=$?
  [ $rc = 1 ] || bad "$*: exit $rc, want 1 ($(head -c 300 "$tmp/err"))"
  grep -qF -- "$want" "$tmp/err" || bad "$*: want '$want' in: $(head -c 400 "$tmp/err")"
}
bundle() { rm -rf "$tmp/$1"; cp -r "$sample" "$tmp/$1"; }

# bundle.ini over 1 MiB, and a directory named bundle.ini
bundle big
python3 -c "import sys; sys.stdout.write('# padding\n' * 110000)" >> "$tmp/big/bundle.ini"
refused "$tmp/big/bundle.ini: too big (over 1 MiB)" "$bin" ingest "$tmp/big" --db "$tmp/a.db" --no-progress
bundle dir
rm "$tmp/dir/bundle.ini"; mkdir "$tmp/dir/bundle.ini"
refused "$tmp/dir/bundle.ini: Is a directory" "$bin" ingest "$tmp/dir" --db "$tmp/a.db" --no-progress

# replay reads bundle.ini too (its clock offsets): the same errors, before any interface
refused "$tmp/big/bundle.ini: too big" "$bin" replay "$tmp/big" --can evtnone0
refused "$tmp/dir/bundle.ini: Is a directory" "$bin" replay "$tmp/dir" --can evtnone0

# a FIFO as can.log: refused at once, no writer needed
bundle fifo
rm "$tmp/fifo/can.log"; mkfifo "$tmp/fifo/can.log"
refused "$tmp/fifo/can.log: not a regular file" "$bin" ingest "$tmp/fifo" --db "$tmp/a.db" --no-progress

# bundle.ini [set] errors name the file and line; duplicate keys name both lines
bundle set
python3 - "$tmp/set/bundle.ini" <<'PY'
import sys
p = sys.argv[1]
lines = open(p).read().split("\n")
n = next(i for i, l in enumerate(lines) if l.startswith("battery.series")) + 1
lines[n - 1] = "battery.series = abc"
open(p, "w").write("\n".join(lines))
open(p + ".line", "w").write(str(n))
PY
n=$(cat "$tmp/set/bundle.ini.line")
refused "$tmp/set/bundle.ini:$n: [set] battery.series=abc" "$bin" ingest "$tmp/set" --db "$tmp/a.db" --no-progress
bundle dup
first=$(grep -n '^vehicle' "$tmp/dup/bundle.ini" | cut -d: -f1)
printf '[bundle]\nvehicle = gmc-jimmy\n' >> "$tmp/dup/bundle.ini"
again=$(wc -l < "$tmp/dup/bundle.ini")
refused "$tmp/dup/bundle.ini:$again: [bundle] vehicle given again (first on line $first)" \
  "$bin" ingest "$tmp/dup" --db "$tmp/a.db" --no-progress
bundle dupset
first=$(grep -n '^battery.series' "$tmp/dupset/bundle.ini" | cut -d: -f1)
printf '[set]\nbattery.series = 40\n' >> "$tmp/dupset/bundle.ini"
again=$(wc -l < "$tmp/dupset/bundle.ini")
refused "$tmp/dupset/bundle.ini:$again: [set] battery.series given again (first on line $first)" \
  "$bin" ingest "$tmp/dupset" --db "$tmp/a.db" --no-progress
[ -e "$tmp/a.db" ] && [ "$("$bin" sessions --db "$tmp/a.db" | wc -l)" != 0 ] &&
  bad "a refused bundle stored a session: $("$bin" sessions --db "$tmp/a.db")"

# a bundle path of 1050 bytes keeps every log (the GPS fixes and wind samples of a short path's
# run); one so long that bundle.ini's path passes PATH_MAX (4096) is an error
deep() { # deep LEN: a folder path of exactly LEN bytes under $tmp
  local p=$tmp/L seg
  seg=$(printf 'd%.0s' $(seq 200))
  while [ $((${#p} + 201)) -lt "$1" ]; do p=$p/$seg; done
  p=$p/$(printf 'e%.0s' $(seq $(($1 - ${#p} - 1))))
  mkdir -p "$p" && echo "$p"
}
"$bin" ingest "$sample" --db "$tmp/short.db" --no-progress > "$tmp/short.out" 2>&1 ||
  bad "ingest of the sample: $(cat "$tmp/short.out")"
p=$(deep 1050)
[ ${#p} = 1050 ] || bad "deep 1050 made ${#p} bytes"
cp "$sample"/* "$p"/
"$bin" ingest "$p" --db "$tmp/long.db" --no-progress > "$tmp/long.out" 2>&1 ||
  bad "ingest of a 1050-byte bundle path: $(tail -2 "$tmp/long.out")"
want=$(grep -o '[0-9]* GPS fixes, [0-9]* wind samples' "$tmp/short.out")
[ -n "$want" ] && grep -qF "$want" "$tmp/long.out" ||
  bad "a 1050-byte bundle path: want '$want', got: $(grep inputs "$tmp/long.out")"
p=$(deep 4088)
cp "$sample"/* "$p"/ 2> /dev/null
refused "longer than the system's limit" "$bin" ingest "$p" --db "$tmp/b.db" --no-progress

# export -o: a failure part way (the file size limit, 64 KiB; the CSV is megabytes) leaves the
# existing file as it was and no temporary file; a success replaces it
echo "precious" > "$tmp/out.csv"
(trap '' XFSZ; ulimit -f 64; "$bin" export --db "$tmp/short.db" --session 1 --format csv \
   -o "$tmp/out.csv") 2> "$tmp/err"; rc=$?
[ $rc = 1 ] || bad "export over the size limit: exit $rc, want 1"
grep -qF "$tmp/out.csv: write failed" "$tmp/err" || bad "export over the size limit: $(cat "$tmp/err")"
[ "$(cat "$tmp/out.csv")" = precious ] || bad "a failed export -o replaced the file ($(wc -c < "$tmp/out.csv") bytes)"
ls "$tmp" | grep -q 'out.csv.tmp' && bad "a failed export left $(ls "$tmp" | grep out.csv.tmp)"
"$bin" export --db "$tmp/short.db" --session 1 --format csv -o "$tmp/out.csv" 2> "$tmp/err" ||
  bad "export -o: $(cat "$tmp/err")"
[ "$(head -c 8 "$tmp/out.csv")" = "mono_ns," ] || bad "export -o did not replace the file"
"$bin" export --db "$tmp/short.db" --session 1 --format gpx -o /dev/null 2> "$tmp/err" ||
  bad "export -o /dev/null (written directly, not renamed over): $(cat "$tmp/err")"
[ -c /dev/null ] || bad "export -o /dev/null replaced the device"

# evtelemd.conf: empty database, duplicate keys, fractional ports
conf() { printf '[daemon]\ndatabase = %s/d.db\n[can]\ninterfaces = vcan0\n%b' "$tmp" "$1" > "$tmp/d.conf"; }
printf '[daemon]\ndatabase =\n[can]\ninterfaces = vcan0\n' > "$tmp/d.conf"
refused "$tmp/d.conf:2: [daemon] database: empty" "$build/evtelemd" -n -c "$tmp/d.conf"
conf '[mqtt]\nhost = localhost\nport = 1883.5\n'
refused "$tmp/d.conf:7: [mqtt] port: '1883.5' is not a whole number" "$build/evtelemd" -n -c "$tmp/d.conf"
conf '[gpsd]\nport = 2947.5\n'
refused "$tmp/d.conf:6: [gpsd] port: '2947.5' is not a whole number" "$build/evtelemd" -n -c "$tmp/d.conf"
conf '[can]\nrcvbuf_kb = 512\ninterfaces = vcan1\n'
refused "$tmp/d.conf:7: [can] interfaces: given again (first on line 4)" "$build/evtelemd" -n -c "$tmp/d.conf"
conf '[set]\nbattery.series = 40\nbattery.series = 44\n'
refused "$tmp/d.conf:7: [set] battery.series: given again (first on line 6)" "$build/evtelemd" -n -c "$tmp/d.conf"
conf '[mqtt]\nhost = localhost\nport = 1884\n'
"$build/evtelemd" -n -c "$tmp/d.conf" > "$tmp/out" 2>&1 || bad "a good evtelemd.conf: $(cat "$tmp/out")"
python3 -c "import sys; sys.stdout.write('[daemon]\n' + '# pad\n' * 200000)" > "$tmp/big.conf"
refused "$tmp/big.conf: too big (over 1 MiB)" "$build/evtelemd" -n -c "$tmp/big.conf"

finish
