#!/usr/bin/env bash
# test_record_full: evtelemd's recording on a filesystem that fills up (a private 256 KiB
# tmpfs): the last buffered data, written when the files are closed, fails, and that is
# reported with the file's name and errno (issue 15 item 10), plain and compressed ([record]
# compress: the zstd stream's end is what fails). Needs mount (root): without it the test
# skips loudly (exit 77).
# Usage: test_record_full.sh PATH/TO/test_record_full
set -u
prog=$1
tmp=$(mktemp -d)
mnt=$tmp/small
mkdir "$mnt"
cleanup() { mountpoint -q "$mnt" && umount "$mnt"; rm -rf "$tmp"; }
trap cleanup EXIT
if ! mount -t tmpfs -o size=256k,mode=0700 evtelem-test "$mnt" 2> "$tmp/mount.err"; then
  echo "SKIPPED: test_record_full needs a tmpfs mount (root): $(cat "$tmp/mount.err")" >&2
  exit 77
fi
for mode in plain zst; do
  rm -rf "${mnt:?}"/*
  if [ $mode = plain ]; then "$prog" "$mnt/rec" 2> "$tmp/err"; rc=$?; name=can.log
  else "$prog" "$mnt/rec" compress 2> "$tmp/err"; rc=$?; name=can.log.zst; fi
  cat "$tmp/err"
  [ $rc = 0 ] || { echo "FAIL: test_record_full ($mode) exit $rc"; exit 1; }
  want="$mnt/rec/run/$name: the last buffered data was not written: No space left on device"
  grep -qF "$want" "$tmp/err" || { echo "FAIL: want '$want' in the log"; exit 1; }
  echo "record on a full filesystem ($mode): ok"
done
