#!/usr/bin/env bash
# The man pages: they format without warnings, and they keep up with the code: every key of
# daemon/dconf.c's table (a line `{"section", "key", K_...`) is in evtelemd.conf(5) under its
# section and in docs/evtelemd.conf.md,
# every evtelem command in evtelem(1) and every option of its table (`evtelem --list-options`:
# "CMD --opt" lines from cli/opts.h's tables) under OPTIONS, in the command's .SS block; every
# command but replay (replay/ parses its own) has a table; every evtelemd option in evtelemd(8).
# Usage: check.sh SOURCE_DIR BUILD_DIR. Skips (77) without groff.
set -u
src=$(cd "$1" && pwd)
build=$(cd "$2" && pwd)
man=$src/docs/man
command -v groff >/dev/null || { echo "SKIP (loud): groff not installed" >&2; exit 77; }
bad=0
for p in "$man"/evtelem.1 "$man"/evtelemd.conf.5 "$man"/evtelemd.8; do
  w=$(groff -man -Tutf8 -ww -z "$p" 2>&1)
  [ -z "$w" ] || { echo "$p: groff warns: $w"; bad=1; }
done
keys=$(sed -n 's/^ *{"\([a-z]*\)", "\([a-z_]*\)", K_[A-Z]*,.*/\1 \2/p' "$src/daemon/dconf.c")
[ "$(echo "$keys" | wc -l)" -ge 38 ] || { echo "could not read the keys from dconf.c's table"; exit 1; }
while read -r sec key; do
  block=$(awk -v s=".SH [$sec]" '$0 == s {on = 1; next} /^\.SH / {on = 0} on' "$man/evtelemd.conf.5")
  echo "$block" | grep -qw -- "$key" || { echo "evtelemd.conf(5): [$sec] $key missing"; bad=1; }
  grep -q "^| $sec | .*\`$key\`" "$src/docs/evtelemd.conf.md" ||
    { echo "docs/evtelemd.conf.md: [$sec] $key missing"; bad=1; }
done <<<"$keys"
commands=$("$build/evtelem" --help | awk '/^Commands:/ {on = 1; next} on && /^  [a-z]/ {print $1}')
for c in $commands; do
  grep -q "^\.B $c\$" "$man/evtelem.1" || { echo "evtelem(1): command $c missing"; bad=1; }
done
options=$("$build/evtelem" --list-options)
[ "$(echo "$options" | wc -l)" -ge 80 ] ||
  { echo "could not read the option tables (evtelem --list-options)"; exit 1; }
for c in $commands; do
  [ "$c" = replay ] && continue
  echo "$options" | grep -q "^$c " ||
    { echo "evtelem $c: no option table in evtelem --list-options"; bad=1; }
done
# the .SS block of a command in plain words: \- as -, no font changes
ss_block() {
  awk -v s=".SS $1" '$0 == s {on = 1; next} /^\.S[SH] / {on = 0} on' "$man/evtelem.1" |
    sed -e 's/\\-/-/g' -e 's/\\f[BIRP]//g'
}
while read -r line; do
  opt=${line##* } cmd=${line% *}
  ss_block "$cmd" | grep -qE -- "(^|[^a-z-])$opt([^a-z-]|\$)" ||
    { echo "evtelem(1): $cmd $opt missing under OPTIONS, .SS $cmd"; bad=1; }
done <<<"$options"
for o in config check verbose help; do
  "$build/evtelemd" --help | grep -q -- "--$o" || { echo "evtelemd --help: --$o missing"; bad=1; }
  grep -q -- "\\\\-\\\\-$o" "$man/evtelemd.8" || { echo "evtelemd(8): --$o missing"; bad=1; }
done
[ $bad -eq 0 ] &&
  echo "man pages ok: $(echo "$keys" | wc -l) configuration keys, $(echo "$options" | wc -l) options"
exit $bad
