#!/usr/bin/env bash
# demo.sh: the README's main job. Starts a private mosquitto with the car's broker
# configuration (systemd/evtelem-mosquitto.conf: a TCP listener for the publisher and a
# read-only websockets listener that serves the dashboard from build/dashboard/) on free
# loopback ports, its own config and folder, nothing system-wide; prints the dashboard's URL;
# ingests a recorded drive into an archive while publishing to that broker (at 20 times the
# recorded speed, so that the page shows the drive go by), shows what a subscriber received,
# and stops the broker.
# Usage: replay/demo.sh [--watch] [--speed X] [BUNDLE [DB]]
#   (defaults: data/sample/beetle-drive, /tmp/evtelem-sample.db)
#   --watch    play the drive at its real speed and keep the broker up afterwards, until
#              Ctrl-C: open the printed URL and watch the drive
#   --speed X  replay at X times the recorded speed (default 20; --watch: 1)
# EVTELEM_BUILD names the build folder (default build).
set -eu
cd "$(dirname "$0")/.."
watch=0 speed=
while [ $# -gt 0 ]; do
  case $1 in
    --watch) watch=1; shift ;;
    --speed) [ $# -ge 2 ] || { echo "demo: --speed needs a value" >&2; exit 2; }; speed=$2; shift 2 ;;
    -h|--help) sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "demo: unknown option $1 (try --help)" >&2; exit 2 ;;
    *) break ;;
  esac
done
bundle=${1:-data/sample/beetle-drive}
db=${2:-/tmp/evtelem-sample.db}
[ -n "$speed" ] || { [ $watch = 1 ] && speed=1 || speed=20; }
build=${EVTELEM_BUILD:-build}
bin=$build/evtelem
[ -x "$bin" ] || { echo "demo: $bin is missing; build first (see README.md)" >&2; exit 1; }
command -v mosquitto >/dev/null && command -v mosquitto_sub >/dev/null ||
  { echo "demo: mosquitto and mosquitto-clients are needed (bash .ci/deps installs them)" >&2; exit 1; }

tmp=$(mktemp -d)
broker= sub=
cleanup() {
  [ -n "$sub" ] && kill "$sub" 2>/dev/null
  [ -n "$broker" ] && kill "$broker" 2>/dev/null
  rm -rf "$tmp"
}
trap cleanup EXIT
trap 'echo; echo "demo: stopped"; exit 0' INT TERM
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }
port=$(free_port)
ws=$(free_port)
while [ "$ws" = "$port" ]; do ws=$(free_port); done
page=$(cd "$build" && pwd)/dashboard
if [ -f "$page/index.html" ]; then
  # the shipped configuration with this run's ports and paths, both listeners on loopback
  sed -e "s|^listener 1883 127.0.0.1$|listener $port 127.0.0.1|" -e "s|^listener 9001$|listener $ws 127.0.0.1|" \
      -e "s|^http_dir .*|http_dir $page|" -e "s|^acl_file .*|acl_file $PWD/systemd/evtelem-dashboard.acl|" \
      systemd/evtelem-mosquitto.conf >"$tmp/m.conf"
  grep -q "^listener $ws " "$tmp/m.conf" || { echo "demo: systemd/evtelem-mosquitto.conf has no websockets listener" >&2; exit 1; }
else
  echo "demo: NO DASHBOARD: $page was not built (node_modules was missing when CMake ran;" \
       "bash .ci/deps runs npm ci, then configure again); the broker has no websockets listener" >&2
  printf 'listener %s 127.0.0.1\nallow_anonymous true\n' "$port" >"$tmp/m.conf"
  ws=
fi
# as root, mosquitto would drop to the mosquitto user, who may not read this checkout's page
printf 'persistence false\nuser %s\n' "$(id -un)" >>"$tmp/m.conf"
mosquitto -c "$tmp/m.conf" >"$tmp/broker.log" 2>&1 &
broker=$!
for _ in 1 2 3 4 5 6 7 8 9 10; do # until the broker listens
  rc=0; mosquitto_sub -h 127.0.0.1 -p "$port" -t x -W 1 -C 1 >/dev/null 2>&1 || rc=$?
  [ "$rc" -eq 27 ] || [ "$rc" -eq 0 ] && break # 27: timed out waiting, i.e. connected
  sleep 0.2
done
kill -0 "$broker" 2>/dev/null || { echo "demo: mosquitto did not start:" >&2; cat "$tmp/broker.log" >&2; exit 1; }
mosquitto_sub -h 127.0.0.1 -p "$port" -q 1 -t 'evtelem/demo/#' -v >"$tmp/sub.txt" 2>/dev/null &
sub=$!
sleep 0.3
echo "demo: private broker on 127.0.0.1:$port; archive $db"
if [ -n "$ws" ]; then
  echo "demo: the dashboard: http://127.0.0.1:$ws/  (open it now: the drive plays at ${speed}x)"
  [ $watch = 1 ] || echo "demo: 'replay/demo.sh --watch' plays it at real time and keeps the broker up"
fi
rm -f "$db" "$db-wal" "$db-shm"
"$bin" ingest "$bundle" --db "$db" --mqtt "127.0.0.1:$port" --vehicle-id demo --ha-discovery --speed "$speed"
sleep 1
kill "$sub" 2>/dev/null; wait "$sub" 2>/dev/null || true; sub=
echo "demo: a subscriber received $(grep -c '^evtelem/demo/snapshot ' "$tmp/sub.txt") snapshots," \
  "$(grep -c '^evtelem/demo/health ' "$tmp/sub.txt") health messages and" \
  "$(grep -c '^evtelem/demo/session/.*/summary ' "$tmp/sub.txt") session summary; the last snapshot:"
grep '^evtelem/demo/snapshot ' "$tmp/sub.txt" | tail -1 | cut -d' ' -f2-
"$bin" sessions --db "$db"
# what the residual loop finds in the drive (the report's finding, docs/residual.md): the
# error above is the declared model's; the loop names what the profile lacks
if "$bin" residual --db "$db" --session 1 --json >"$tmp/finding.json" 2>"$tmp/finding.err"; then
  python3 - "$tmp/finding.json" "$bin residual --db $db --session 1" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
pct = lambda m: "-" if m is None or m.get("energy_error_pct") is None else "%+.1f %%" % m["energy_error_pct"]
eff = r.get("effects") or []
if eff:
    said = ", ".join("%s %+.3g %s (+- %.2g)" % (e["effect"], e["value"], e["unit"], e["plus_minus"] or 0)
                     + (" or %s" % e["ambiguous_with"] if e.get("ambiguous_with") else "") for e in eff)
    print("demo: the loop's finding: the drive has what the profile lacks: %s;" % said)
else:
    print("demo: the loop's finding: none (%s);" % (r.get("reason") or "no effect improves the held-out error"))
print("      held-out energy error %s -> %s (%s; details: %s)"
      % (pct(r.get("before")), pct(r.get("after")), r.get("evaluation"), sys.argv[2]))
PY
else
  echo "demo: the residual loop did not run: $(head -c 300 "$tmp/finding.err")"
fi
echo "demo: the session as a report: $bin report --db $db --session 1 -o report.html"
if [ $watch = 1 ] && [ -n "$ws" ]; then
  echo "demo: the drive is over; the dashboard stays at http://127.0.0.1:$ws/ until Ctrl-C"
  wait "$broker"
fi
