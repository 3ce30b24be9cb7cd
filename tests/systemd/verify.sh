#!/usr/bin/env bash
# systemd-analyze verify on our units, with the paths pointed at this build (verify checks that
# the executables exist). Usage: verify.sh SRC_DIR BUILD_DIR. Skips (77) without systemd-analyze.
set -eu
src=$1 build=$(cd "$2" && pwd)
command -v systemd-analyze >/dev/null || { echo "SKIP (loud): no systemd-analyze" >&2; exit 77; }
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
sed -e "s|@CMAKE_INSTALL_FULL_SBINDIR@|$build|g" -e "s|@CMAKE_INSTALL_FULL_SYSCONFDIR@|/etc|g" \
    -e "s|@CMAKE_INSTALL_FULL_DOCDIR@|/usr/share/doc/evtelem|g" \
    "$src/systemd/evtelemd.service.in" >"$d/evtelemd.service"
cp "$src/systemd/evtelem-vcan.service" "$d/"
# verify exits 0 on unknown keys and bad values, printing them: any line naming our units fails
check() {
  local out
  out=$(SYSTEMD_LOG_LEVEL=notice systemd-analyze verify --man=no "$@" 2>&1) || { echo "$out"; return 1; }
  ! echo "$out" | grep -E "evtelem(d|-vcan)\.service"
}
check "$d/evtelemd.service" "$d/evtelem-vcan.service" || exit 1
# and the check itself must catch a bad unit
mkdir -p "$d/bad"
sed 's/^Type=notify/Type=notifyy/' "$d/evtelemd.service" >"$d/bad/evtelemd.service"
if check "$d/bad/evtelemd.service" >/dev/null; then echo "verify.sh missed a bad Type="; exit 1; fi
echo "systemd units verified"
