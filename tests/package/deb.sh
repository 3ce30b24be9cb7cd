#!/usr/bin/env bash
# The .deb (CPack) of this build: it must hold the binaries (evtelem-fleet too), the unit, the
# configuration as a conffile, the fleet's broker configurations and the central ACL (a
# conffile), the DBC, the docs and the man pages, and depend on the shared libraries the binaries link;
# with the dashboard built, also the page and its scripts, and the broker snippet for
# mosquitto's conf.d (a conffile) whose http_dir is the packaged page.
# Usage: deb.sh BUILD_DIR. Skips (77) without cpack or dpkg-deb.
set -u
build=$(cd "$1" && pwd)
command -v cpack >/dev/null && command -v dpkg-deb >/dev/null && command -v dpkg-shlibdeps >/dev/null ||
  { echo "SKIP (loud): cpack, dpkg-deb or dpkg-shlibdeps missing" >&2; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$tmp" >"$tmp/cpack.log" 2>&1) ||
  { cat "$tmp/cpack.log"; exit 1; }
deb=$(ls "$tmp"/*.deb 2>/dev/null | head -1)
[ -n "$deb" ] || { echo "no .deb made"; cat "$tmp/cpack.log"; exit 1; }
dpkg-deb -c "$deb" >"$tmp/files.txt"
dpkg-deb -I "$deb" >"$tmp/info.txt"
bad=0
for f in bin/evtelem sbin/evtelemd lib/systemd/system/evtelemd.service evtelem/evtelemd.conf \
         share/evtelem/dbc/netgain.dbc share/doc/evtelem/daemon.md share/man/man1/evtelem.1 \
         share/man/man5/evtelemd.conf.5 share/man/man8/evtelemd.8 sbin/evtelem-fleet \
         mosquitto/conf.d/evtelem-central.conf.example mosquitto/conf.d/evtelem-bridge.conf.example \
         mosquitto/conf.d/evtelem-central.acl; do
  grep -q "$f\$" "$tmp/files.txt" || { echo "missing from the package: $f"; bad=1; }
done
for d in libmosquitto libgps libsqlite3 libgsl; do
  grep -q "Depends:.*$d" "$tmp/info.txt" || { echo "not in Depends: $d"; bad=1; }
done
dpkg-deb -e "$deb" "$tmp/ctl"
grep -q "evtelem/evtelemd.conf" "$tmp/ctl/conffiles" 2>/dev/null || { echo "the configuration is not a conffile"; bad=1; }
grep -q "mosquitto/conf.d/evtelem-central.acl" "$tmp/ctl/conffiles" 2>/dev/null || { echo "the central ACL is not a conffile"; bad=1; }
if [ -f "$build/dashboard/index.html" ]; then
  for f in share/evtelem/dashboard/index.html share/evtelem/dashboard/app.js \
           share/evtelem/dashboard/evcharts.js share/evtelem/dashboard/style.css \
           share/evtelem/dashboard/vendor/mqtt.min.js share/evtelem/dashboard/vendor/uPlot.iife.min.js \
           share/evtelem/dashboard/vendor/leaflet.js share/evtelem/dashboard/vendor/leaflet.LICENSE \
           mosquitto/conf.d/evtelem-mosquitto.conf mosquitto/conf.d/evtelem-dashboard.acl; do
    grep -q "$f\$" "$tmp/files.txt" || { echo "missing from the package: $f"; bad=1; }
  done
  grep -q "mosquitto/conf.d/evtelem-mosquitto.conf" "$tmp/ctl/conffiles" ||
    { echo "the broker snippet is not a conffile"; bad=1; }
  dpkg-deb -x "$deb" "$tmp/root"
  conf=$(find "$tmp/root" -name evtelem-mosquitto.conf | head -1)
  dir=$(sed -n 's/^http_dir //p' "$conf")
  acl=$(sed -n 's/^acl_file //p' "$conf")
  [ -f "$tmp/root$dir/index.html" ] || { echo "the snippet's http_dir $dir is not the packaged page"; bad=1; }
  [ -f "$tmp/root$acl" ] || { echo "the snippet's acl_file $acl is not in the package"; bad=1; }
else
  echo "SKIP (loud): no dashboard in this build (node_modules missing): its files not checked" >&2
fi
[ $bad -eq 0 ] || { cat "$tmp/info.txt"; exit 1; }
echo "package ok: $(basename "$deb"), $(wc -l <"$tmp/files.txt") entries"
