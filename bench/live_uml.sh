#!/usr/bin/env bash
# bench/live_uml.sh: the live daemon on a real kernel (User-Mode Linux, vcan0), two figures:
#
# A. Sustained ingest rate with zero drops at the production receive buffer ([can] rcvbuf_kb
#    default, 1 MiB): the NetGain's two messages (both decoded) played by `evtelem replay` at
#    rising rates for 5 s each, a fresh daemon per rate; frames received and SO_RXQ_OVFL drops
#    from the daemon's own counts at its stop. The highest rate with every frame received and
#    no drop is reported beside the bus maximum (~7,700 frames/s of 8-byte 29-bit frames at
#    1 Mbit/s, ~8,000 in round numbers).
# B. End-to-end latency from a frame's kernel timestamp to the MQTT snapshot that includes it,
#    at 10 Hz alignment with a snapshot per row ([mqtt] snapshot_hz = 10): the controller's
#    status frame carries a ramp (pack voltage 100.0 V + 0.1 V per frame), so a snapshot's
#    pack_v says which frames it includes (the after-sample of an interpolation included);
#    each frame's latency is the arrival at a subscriber of the first snapshot including it
#    minus its kernel receive time (candump's SO_TIMESTAMP), both CLOCK_REALTIME in the guest.
#    Run CAN-only (rows go out when every configured channel has arrived), with a GPS through
#    gpsd at 5 Hz (a row waits for the fix after it, so that it is interpolated as offline:
#    up to 200 ms), and at the default snapshot rate (1 Hz: a snapshot includes the frames of
#    its second) CAN-only, with the GPS, and with the GPS and an anemometer at 1 Hz on a pty
#    (a row waits for the wind sample after it too: up to 1 s).
#
# UML is one slow virtual CPU shared by the sender, the kernel, the broker and the daemon:
# the figures are lower bounds for a Raspberry Pi 4, not its numbers. Prints figures; never
# fails on time. Usage: bench/live_uml.sh [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
src=$(pwd)
build=$(cd "${1:-build}" && pwd)
bin=$build/evtelem
daemon=$build/evtelemd
command -v linux.uml >/dev/null || { echo "linux.uml missing (apt-get install user-mode-linux)"; exit 1; }
mods=$(ls -d /usr/lib/uml/modules/*/kernel | head -1)
work=$(mktemp -d /tmp/evtelem-bench-live.XXXXXX)
trap '[ -n "${KEEP:-}" ] || rm -rf "$work"' EXIT

rates="1000 2000 4000 8000 16000 32000"
"$bin" synth --vehicle vw-beetle --set battery.pack=calb-100 --set battery.series=44 --seed 5 \
  --duration 120 --gps-offset 0 --bundle "$work/gpsb" >/dev/null 2>&1
python3 - "$work" "$rates" <<'PY'
import os, shutil, sys
w, rates = sys.argv[1], [int(r) for r in sys.argv[2].split()]
t0 = float(open(w + "/gpsb/can.log").readline().split()[0][1:-1])
def status(k):  # NETGAIN_STATUS: pack V 100.0 + 0.1 k, 50.0 A, 2000 rpm, 25 degC
    b = (1000 + k).to_bytes(2, "little") + (500).to_bytes(2, "little") + \
        (2000).to_bytes(2, "little") + bytes([65, 0])
    return "18FF10EF#" + b.hex().upper()
motor = "18FF11EF#000000000000" + "4100"  # NETGAIN_MOTOR: battery 25 degC
def bundle(name, lines):
    d = os.path.join(w, name)
    os.makedirs(d)
    shutil.copy(w + "/gpsb/bundle.ini", d)
    with open(d + "/can.log", "w") as f:
        f.writelines(lines)
for r in rates:  # A: the two messages alternating, r frames/s for 5 s
    n = 5 * r
    bundle("rate%d" % r, ["(%.6f) vcan0 %s\n" % (t0 + 1 + i / r, status(i // 2 % 60000) if i % 2 == 0 else motor)
                          for i in range(n)])
# B: 10 Hz, status then motor 1 ms later, for 100 s; the period is 100.1 ms so that the
# frames' phase against the daemon's grid sweeps one whole period (the latency depends on it);
# with the synthetic drive's GPS (its log on the same clock) for the second run
lines = []
for k in range(1000):
    t = t0 + 2 + k * 0.1001
    lines += ["(%.6f) vcan0 %s\n" % (t, status(k)), "(%.6f) vcan0 %s\n" % (t + 0.001, motor)]
bundle("lat", lines)
shutil.copy(w + "/gpsb/gps.nmea", w + "/lat/gps.nmea")
shutil.copy(w + "/gpsb/wind.nmea", w + "/lat/wind.nmea")
PY

conf() { # conf NAME GPSD(yes|no) SNAPSHOT_HZ MQTT_HOST [SERIAL_PATH]
  cat >"$work/$1.conf" <<CONF
[daemon]
database = $work/$1.db
vehicle_id = bench
[session]
start_after_s = 0
[can]
interfaces = vcan0
[gpsd]
enabled = $2
host = 127.0.0.1
[serial]
path = ${5:-}
[mqtt]
host = $4
snapshot_hz = $3
[set]
battery.pack = calb-100
battery.series = 44
CONF
}
conf rate no 1 ""
conf lat_can no 10 127.0.0.1
conf lat_gps yes 10 127.0.0.1
conf lat_can1 no 1 127.0.0.1
conf lat_gps1 yes 1 127.0.0.1
conf lat_wind1 yes 1 127.0.0.1 "$work/wind"
# the broker forwards to the subscriber without Nagle too (set_tcp_nodelay): the latency
# measured is then evtelemd's, not the test subscriber's link
printf 'listener 1883 127.0.0.1\nallow_anonymous true\nset_tcp_nodelay true\n' >"$work/mosquitto.conf"

cat >"$work/guest.sh" <<GUEST
#!/bin/bash
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
exec >"$work/guest.log" 2>&1
mount -t proc proc /proc; mount -t sysfs sys /sys
mkdir -p /dev/pts; mount -t devpts devpts /dev/pts; mount -t tmpfs tmpfs /run
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  insmod $mods/\$m
done
ip link set lo up
ip link add dev vcan0 type vcan && ip link set up vcan0
for r in $rates; do
  $daemon -c "$work/rate.conf" >"$work/rate\$r.log" 2>&1 & dp=\$!
  sleep 1.5
  $bin replay "$work/rate\$r" --can vcan0 >"$work/replay\$r.txt" 2>&1
  sleep 1.5
  kill -TERM \$dp; wait \$dp
done
# a burst as fast as cangen sends (then one frame: a drop count arrives with the next frame)
$daemon -c "$work/rate.conf" >"$work/burst.log" 2>&1 & dp=\$!
sleep 1.5
read -r t0 _ </proc/uptime
cangen vcan0 -g 0 -n 100000 -e -I 18FF10EF -L 8 -D i
read -r t1 _ </proc/uptime
echo "\$t0 \$t1" >"$work/burst.txt"
sleep 0.5; cansend vcan0 18FF10EF#0000000000000000; sleep 1
kill -TERM \$dp; wait \$dp
mosquitto -c "$work/mosquitto.conf" >"$work/mosquitto.log" 2>&1 & bp=\$!
sleep 0.5
for v in lat_can lat_gps lat_can1 lat_gps1 lat_wind1; do
  mosquitto_sub -h 127.0.0.1 -t 'evtelem/bench/snapshot' -F '%U %p' >"$work/\$v.snap" 2>&1 & sp=\$!
  candump -L vcan0,18FF10EF:1FFFFFFF >"$work/\$v.frames" 2>&1 & cp=\$!
  gp=
  case \$v in
  lat_gps*|lat_wind*)
    extra=
    [ \$v = lat_wind1 ] && extra="--wind-pty $work/wind"
    $bin replay "$work/lat" --can vcan0 --gps-pty "$work/gps" \$extra --start-delay 3 >"$work/replay_\$v.txt" 2>&1 & rp=\$!
    sleep 0.5; gpsd -N -n -S 2947 "$work/gps" >"$work/gpsd.log" 2>&1 & gp=\$! ;;
  *)
    $bin replay "$work/lat" --can vcan0 --start-delay 3 >"$work/replay_\$v.txt" 2>&1 & rp=\$! ;;
  esac
  $daemon -c "$work/\$v.conf" >"$work/\$v.log" 2>&1 & dp=\$!
  wait \$rp
  sleep 1
  kill -TERM \$dp; wait \$dp
  [ -n "\$gp" ] && kill \$gp
  kill \$sp \$cp
done
kill \$bp
echo done >"$work/guest.done"
poweroff -f
GUEST
chmod +x "$work/guest.sh"
echo "booting UML (about 3 min)..." >&2
timeout 1200 linux.uml mem=768M root=/dev/root rootfstype=hostfs rootflags=/ rw \
  init="$work/guest.sh" con=null con0=fd:0,fd:1 </dev/null >"$work/console.txt" 2>&1 || true
[ -f "$work/guest.done" ] || { echo "the guest did not finish:"; tail -20 "$work/guest.log"; exit 1; }

python3 - "$work" "$rates" <<'PY'
import json, re, sys
w, rates = sys.argv[1], [int(r) for r in sys.argv[2].split()]
print("A. sustained rate at the production receive buffer (1 MiB), UML, 5 s of log per rate")
print("   %8s %9s %10s %10s %8s %10s" % ("offered", "sent/s", "sent", "received", "drops", "zero-drop"))
best = 0.0
for r in rates:
    log = open("%s/rate%d.log" % (w, r)).read()
    m = re.search(r"can:vcan0: (\d+) frames, \d+ decoded, \d+ errors, (\d+) drops", log)
    rep = open("%s/replay%d.txt" % (w, r)).read()
    ms = re.search(r"replayed (\d+) CAN frames.* over ([\d.]+) s", rep)
    ns = re.search(r"(\d+) frames not sent", rep)
    sent = int(ms.group(1)) - (int(ns.group(1)) if ns else 0) if ms else 0
    got, drops = (int(m.group(1)), int(m.group(2))) if m else (0, -1)
    secs = float(ms.group(2)) if ms else float("nan")
    ok = drops == 0 and got == sent and sent == 5 * r
    if ok:
        best = max(best, sent / secs)
    print("   %8d %9.0f %10d %10d %8d %10s" % (r, sent / secs, sent, got, drops, "yes" if ok else "no"))
print("   highest zero-drop rate: %.0f frames/s sustained (the sender, one process on UML's one "
      "CPU, sends no faster); the bus maximum at 1 Mbit/s: ~7,700 (8-byte 29-bit frames, ~130 "
      "bits each), ratio %.2f" % (best, best / 7700.0))
b = open(w + "/burst.txt").read().split()
got = re.search(r"can:vcan0: (\d+) frames, \d+ decoded, \d+ errors, (\d+) drops", open(w + "/burst.log").read())
if got and len(b) >= 2:
    n, secs = 100000, float(b[1]) - float(b[0])
    print("   burst (cangen -g 0): %d frames in %.2f s = %.0f frames/s: received %s, drops %s, "
          "received + drops = %d" % (n, secs, n / secs, got.group(1), got.group(2),
                                       int(got.group(1)) + int(got.group(2))))

def latency(v):
    frames = []
    for line in open("%s/%s.frames" % (w, v)):
        m = re.match(r"\((\d+\.\d+)\) vcan0 18FF10EF#([0-9A-F]{4})", line)
        if m:
            raw = int(m.group(2)[2:4] + m.group(2)[0:2], 16)
            frames.append((raw - 1000, float(m.group(1))))
    snaps = []
    for line in open("%s/%s.snap" % (w, v)):
        t, _, js = line.partition(" ")
        try:
            o = json.loads(js)
        except ValueError:
            continue
        if o.get("pack_v") is None:
            continue
        k = (o["pack_v"] - 100.0) / 0.1
        snaps.append((float(t), int(-(-k // 1)) if k - int(k) > 1e-3 else int(round(k))))
    lat, j, best_idx = [], 0, -1
    snaps.sort()
    for k, tf in frames:
        while j < len(snaps) and snaps[j][1] < k:
            j += 1
        if j == len(snaps):
            break
        lat.append(snaps[j][0] - tf)
    lat = sorted(lat[20:-20])
    if not lat:
        return None
    q = lambda p: lat[min(len(lat) - 1, int(p * len(lat)))] * 1000.0
    return len(lat), q(0.5), q(0.99), lat[-1] * 1000.0, len(snaps)

print("B. frame kernel timestamp -> MQTT snapshot including it, 10 Hz rows")
for v, what in (("lat_can", "10/s, CAN only"), ("lat_gps", "10/s, CAN + GPS (gpsd)"),
                ("lat_can1", "1/s, CAN only"), ("lat_gps1", "1/s, CAN + GPS"),
                ("lat_wind1", "1/s, CAN + GPS + wind")):
    r = latency(v)
    if r is None:
        print("   %-24s no data" % what)
        continue
    n, p50, p99, mx, ns = r
    print("   %-24s %5d frames, %4d snapshots: p50 %6.1f ms  p99 %6.1f ms  max %6.1f ms"
          % (what, n, ns, p50, p99, mx))
PY
