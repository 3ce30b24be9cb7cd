# lib.sh: the preamble the shell tests of tests/cli share; each sources it first, as
#   . "$(dirname "$0")/lib.sh"
# It reads the test's first argument, the evtelem binary or the build folder holding it (the
# later arguments stay the test's: $2 ...), and gives:
#   bin, build    the binary and its folder, absolute (evtelemd lies beside evtelem)
#   name          the test's name (test_cli)
#   tmp           a private folder, removed at exit once the command in $on_exit has run
#   ok, bad WHY   count a check that passed, one that failed (said: "FAIL: WHY")
#   need TOOL...  skips the test (exit 77, said on stderr) unless every TOOL is installed
#   expect STATUS PATTERN -- CMD...
#                 runs CMD (its output in $tmp/out and $tmp/err): one check that it exits
#                 STATUS and, unless PATTERN is empty, that grep finds PATTERN in what it wrote
#   finish [NOTE] the summary line (NOTE added when a check failed); exit 0, or 1 on a failure
set -u
name=$(basename "$0" .sh)
if [ $# -lt 1 ]; then
  echo "usage: $0 EVTELEM|BUILD_DIR [ARGS...]" >&2
  exit 2
fi
if [ -d "$1" ]; then
  build=$(cd "$1" && pwd)
  bin=$build/evtelem
else
  build=$(cd "$(dirname "$1")" && pwd)
  bin=$build/$(basename "$1")
fi
tmp=$(mktemp -d)
on_exit=:
trap 'eval "$on_exit"; rm -rf "$tmp"' EXIT
pass=0 fails=0

ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }

skip() {
  echo "SKIPPED: $name: $*" >&2
  exit 77
}

need() {
  local t
  for t in "$@"; do
    command -v "$t" > /dev/null || skip "needs $t"
  done
}

expect() {
  local want=$1 pat=$2 rc
  shift 3
  "$@" > "$tmp/out" 2> "$tmp/err"
  rc=$?
  if [ "$rc" -ne "$want" ]; then
    bad "$* -> exit $rc, want $want: $(head -c 400 "$tmp/err")"
    return
  fi
  if [ -n "$pat" ] && ! grep -q -- "$pat" "$tmp/out" "$tmp/err"; then
    bad "$* -> no '$pat' in: $(head -c 400 "$tmp/out" "$tmp/err")"
    return
  fi
  ok
}

finish() {
  if [ "$fails" -eq 0 ]; then
    echo "$name: all$([ "$pass" -gt 0 ] && echo " $pass") passed"
    exit 0
  fi
  echo "$name: $fails failed$([ "$pass" -gt 0 ] && echo ", $pass passed")${1:+ $1}"
  exit 1
}
