#!/usr/bin/env bash
# The folder rule: every quoted #include of a folder resolves to a header of that folder or of
# a folder below it (model, decoders < formats < pipeline, fleet < replay < cli, daemon; fleet
# only for cli), no folder holds more than 25 C files, and no C file in model/ is over 1,000
# lines. The build enforces the first through include paths; this also catches a relative
# include ("../cli/x.h") that the include path would not stop.
set -u
src=${1:-.}
cd "$src" || exit 1
declare -A below=(
  [model]="model"
  [decoders]="decoders"
  [formats]="formats model"
  [pipeline]="pipeline formats model decoders"
  [fleet]="fleet formats model"
  [replay]="replay pipeline formats model decoders"
  [cli]="cli fleet replay pipeline formats model decoders"
  [daemon]="daemon replay pipeline formats model decoders"
)
bad=0
for dir in "${!below[@]}"; do
  n=$(find "$dir" -maxdepth 1 -name '*.c' | wc -l)
  if [ "$n" -gt 25 ]; then echo "layout: $dir/ holds $n C files (at most 25)"; bad=1; fi
  for f in "$dir"/*.[ch]; do
    while IFS=: read -r line inc; do
      case "$inc" in */*) echo "$f:$line: #include \"$inc\": a path, not a header of an allowed folder"; bad=1; continue ;; esac
      ok=0
      for d in ${below[$dir]}; do [ -f "$d/$inc" ] && ok=1; done
      if [ $ok = 0 ]; then
        echo "$f:$line: #include \"$inc\" is not in ${below[$dir]// /, }"; bad=1
      fi
    done < <(grep -n '^[[:space:]]*#[[:space:]]*include[[:space:]]*"' "$f" | sed 's/^\([0-9]*\):.*"\(.*\)".*/\1:\2/')
  done
done
for f in model/*.c; do
  n=$(wc -l <"$f")
  if [ "$n" -gt 1000 ]; then echo "layout: $f has $n lines (at most 1,000 in model/)"; bad=1; fi
done
[ $bad = 0 ] && echo "layout: every include points down; no folder over 25 C files; no model/ file over 1,000 lines"
exit $bad
