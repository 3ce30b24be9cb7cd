#!/usr/bin/env bash
# evtelemd without a source (issue 15): `[gpsd] enabled = no` and no CAN or serial passed
# `evtelemd -n`, then spun at 100 % CPU in the pipeline (every channel absent, so every grid
# point was "decided") and ignored SIGTERM. Now -n and the start refuse it with the file and
# line, exit 1 and leave no archive behind; and a daemon whose sources provide no channel (a
# CAN interface with a signal map that maps nothing) idles: under 0.3 s of CPU in 3 s, and
# SIGTERM stops it with exit 0. About 5 s, no servers.
# Usage: test_daemon_nosource.sh BUILD_DIR
set -u
build=$(cd "$1" && pwd)
tmp=$(mktemp -d)
dp=
cleanup() { [ -n "$dp" ] && kill -9 "$dp" 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

printf '[daemon]\ndatabase = %s/none.db\nvehicle = vw-beetle\n\n[gpsd]\nenabled = no\n' "$tmp" \
  >"$tmp/none.conf"
want="none.conf:6: no source: [gpsd] enabled = no, and neither [can] interfaces nor [serial] path is set"
out=$(timeout 10 "$build/evtelemd" -n -c "$tmp/none.conf" 2>&1); rc=$?
[ $rc -eq 1 ] || fail "evtelemd -n on no source: exit $rc, want 1 ($out)"
echo "$out" | grep -qF "$want" || fail "evtelemd -n: want '$want', got: $out"
out=$(timeout 10 "$build/evtelemd" -c "$tmp/none.conf" 2>&1); rc=$?
[ $rc -eq 1 ] || fail "evtelemd on no source: exit $rc, want 1 (124: still running after 10 s) ($out)"
echo "$out" | grep -qF "$want" || fail "evtelemd: want '$want', got: $out"
[ ! -e "$tmp/none.db" ] || fail "the refused start created the archive"

# sources without channels: nothing to align, nothing to spin on
: >"$tmp/empty.map"
printf '[daemon]\ndatabase = %s/idle.db\n[can]\ninterfaces = evtnone0\nsignal_map = %s/empty.map\n[gpsd]\nenabled = no\n' \
  "$tmp" "$tmp" >"$tmp/idle.conf"
"$build/evtelemd" -n -c "$tmp/idle.conf" >/dev/null 2>&1 || fail "-n refuses a CAN source with an empty map"
"$build/evtelemd" -c "$tmp/idle.conf" >"$tmp/idle.log" 2>&1 & dp=$!
sleep 1
cpu() { awk '{print $14 + $15}' "/proc/$dp/stat"; } # utime + stime, clock ticks
c0=$(cpu) || fail "evtelemd died: $(cat "$tmp/idle.log")"
sleep 3
c1=$(cpu) || fail "evtelemd died: $(cat "$tmp/idle.log")"
hz=$(getconf CLK_TCK)
used=$(awk -v a="$c0" -v b="$c1" -v hz="$hz" 'BEGIN { printf "%.2f", (b - a) / hz }')
echo "idle daemon: ${used} s of CPU in 3 s"
awk -v u="$used" 'BEGIN { exit !(u < 0.3) }' || fail "evtelemd used ${used} s of CPU in 3 s with no channel to align"
kill -TERM $dp
for i in $(seq 50); do kill -0 $dp 2>/dev/null || break; sleep 0.1; done
kill -0 $dp 2>/dev/null && fail "evtelemd ignored SIGTERM for 5 s"
wait $dp; rc=$?; dp=
[ $rc -eq 0 ] || fail "evtelemd exit $rc after SIGTERM, want 0: $(tail -3 "$tmp/idle.log")"
echo "no-source daemon: ok"
