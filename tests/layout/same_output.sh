#!/usr/bin/env bash
# same_output.sh OLD_BUILD NEW_BUILD: a refactor changes no output. Run by hand before and after
# moving code (the house issues): both builds ingest the bundled sample drive and a synthetic
# 1 h drive, plainly and with --raw, and analyse three drives with `residual --json`; every
# table of every archive (less the writer's pid) and every JSON must have the same md5.
# Prints one line per comparison; exits 1 on the first difference kept (all are printed).
set -u
old=$1/evtelem new=$2/evtelem
src=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
bad=0

"$old" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 \
  --seed 42 --duration 3600 --bundle "$tmp/hour" >/dev/null || exit 1
cp -r "$src/data/sample/beetle-drive" "$tmp/sample"

dump() { # dump DB: every table, ordered by all its columns, the writer column blanked
  local db=$1 t
  for t in $(sqlite3 "$db" "SELECT name FROM sqlite_master WHERE type='table' ORDER BY name"); do
    echo "== $t"
    if [ "$t" = sessions ]; then
      sqlite3 "$db" "UPDATE sessions SET writer = NULL" 2>/dev/null
    fi
    n=$(sqlite3 "$db" "SELECT count(*) FROM pragma_table_info('$t')")
    sqlite3 -header "$db" "SELECT * FROM \"$t\" ORDER BY $(seq -s, 1 "$n")"
  done | md5sum | cut -d' ' -f1
}

same() { # same WHAT A B
  if [ "$2" = "$3" ]; then echo "same  $1 ($2)"; else echo "DIFF  $1 ($2 vs $3)"; bad=1; fi
}

for b in sample hour; do
  for mode in plain raw; do
    flags=(--no-progress); [ $mode = raw ] && flags+=(--raw)
    for w in old new; do
      bin=$old; [ $w = new ] && bin=$new
      "$bin" ingest "$tmp/$b" --db "$tmp/$b-$mode-$w.db" "${flags[@]}" >"$tmp/$b-$mode-$w.out" 2>&1 ||
        { echo "ingest $b $mode ($w) failed:"; cat "$tmp/$b-$mode-$w.out"; exit 1; }
    done
    same "ingest $b $mode: tables" "$(dump "$tmp/$b-$mode-old.db")" "$(dump "$tmp/$b-$mode-new.db")"
    same "ingest $b $mode: summary" "$(sed "s#$tmp/$b-$mode-old.db##g" "$tmp/$b-$mode-old.out" | md5sum)" \
      "$(sed "s#$tmp/$b-$mode-new.db##g" "$tmp/$b-$mode-new.out" | md5sum)"
  done
done

residual() { # residual BIN ARGS...: the JSON
  "$@" --json 2>/dev/null | md5sum | cut -d' ' -f1
}
same "residual --db sample" "$(residual "$old" residual --db "$tmp/sample-plain-old.db" --session 1)" \
  "$(residual "$new" residual --db "$tmp/sample-plain-old.db" --session 1)"
same "residual --comparison gmc" \
  "$(residual "$old" residual --vehicle gmc-jimmy --comparison "$src/data/sample/gmc-heater-drive.txt")" \
  "$(residual "$new" residual --vehicle gmc-jimmy --comparison "$src/data/sample/gmc-heater-drive.txt")"
gecr=("$src"/tests/data/gecr/drives/*.csv)
gargs=()
for f in "${gecr[@]:0:4}"; do gargs+=(--drive "$f"); done
same "residual --drive gecr x4" \
  "$(residual "$old" residual --vehicle "$src/data/vehicles/tesla-model3.ini" "${gargs[@]}")" \
  "$(residual "$new" residual --vehicle "$src/data/vehicles/tesla-model3.ini" "${gargs[@]}")"
for fmt in csv comparison gpx; do
  same "export $fmt" "$("$old" export --db "$tmp/sample-plain-old.db" --session 1 --format $fmt | md5sum)" \
    "$("$new" export --db "$tmp/sample-plain-old.db" --session 1 --format $fmt | md5sum)"
done
sheets() { # sheets BIN: the workbook's sheets (its creation time left out)
  rm -rf "$tmp/x" && mkdir "$tmp/x"
  "$1" export --db "$tmp/sample-plain-old.db" --session 1 --format xlsx -o "$tmp/x/w.xlsx" &&
    (cd "$tmp/x" && unzip -qo w.xlsx && cat xl/worksheets/*.xml xl/sharedStrings.xml | md5sum)
}
same "export xlsx" "$(sheets "$old")" "$(sheets "$new")"
same "no such session" "$("$old" residual --db "$tmp/sample-plain-old.db" --session 9 2>&1 | md5sum)" \
  "$("$new" residual --db "$tmp/sample-plain-old.db" --session 9 2>&1 | md5sum)"
exit $bad
