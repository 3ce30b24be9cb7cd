# lib.sh: real servers for the fleet tests and benchmarks, started privately in a temporary
# folder: PostgreSQL (initdb + pg_ctl, as the postgres user when run as root) and mosquittos on
# free loopback ports (as root mosquitto drops to the mosquitto user, so each broker's
# persistence folder belongs to that user). Sourced by tests/fleet/*.sh and bench/fleet*.sh.
# The caller sets $tmp (made with mktemp -d) and traps fleet_cleanup on EXIT.

fleet_pids=()

# Exits 77 (skip, loudly) unless the servers and clients are installed (.ci/deps installs them).
fleet_need_tools() {
  local missing=""
  for t in mosquitto mosquitto_sub mosquitto_pub psql python3; do
    command -v "$t" >/dev/null || missing="$missing $t"
  done
  pg_bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
  [ -x "$pg_bin/initdb" ] && [ -x "$pg_bin/pg_ctl" ] || missing="$missing initdb/pg_ctl(postgresql)"
  if [ -n "$missing" ]; then
    echo "SKIP (loud): missing$missing; .ci/deps installs postgresql, mosquitto, mosquitto-clients" >&2
    exit 77
  fi
}

# free_ports N: N free loopback ports, one a line (one python start: they are slow on a busy
# machine); free_port: one
free_ports() {
  python3 -c 'import socket, sys
ss = [socket.socket() for _ in range(int(sys.argv[1]))]
for s in ss: s.bind(("127.0.0.1", 0))
print("\n".join(str(s.getsockname()[1]) for s in ss))' "$1"
}
free_port() { free_ports 1; }

# as_pg CMD...: runs a PostgreSQL server program as the postgres user when we are root
as_pg() {
  if [ "$(id -u)" -eq 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

# pg_start: a new cluster in $tmp/pg on a free port; sets pg_port and conninfo (database evt)
pg_start() {
  pg_port=$(free_port)
  mkdir -p "$tmp/pg"
  chmod 755 "$tmp"
  [ "$(id -u)" -eq 0 ] && chown postgres "$tmp/pg"
  as_pg "$pg_bin/initdb" -D "$tmp/pg/data" -A trust -U evt >"$tmp/pg/initdb.log" 2>&1 ||
    { cat "$tmp/pg/initdb.log"; return 1; }
  pg_up || return 1
  psql -q -h 127.0.0.1 -p "$pg_port" -U evt -d postgres -c "CREATE DATABASE evt" || return 1
  conninfo="host=127.0.0.1 port=$pg_port dbname=evt user=evt"
}

pg_up() {
  as_pg "$pg_bin/pg_ctl" -D "$tmp/pg/data" -l "$tmp/pg/server.log" -w -t 60 \
    -o "-p $pg_port -k $tmp/pg -c listen_addresses=127.0.0.1" start >/dev/null
}

pg_down() {
  as_pg "$pg_bin/pg_ctl" -D "$tmp/pg/data" -m fast -w -t 60 stop >/dev/null
}

# sql QUERY: one value (or rows, tab-separated) from the test database
sql() {
  psql -X -q -t -A -F $'\t' -h 127.0.0.1 -p "$pg_port" -U evt -d evt -c "$1"
}

# broker_dir NAME: a persistence folder the broker can write (after dropping to mosquitto)
broker_dir() {
  mkdir -p "$tmp/$1"
  chmod 755 "$tmp"
  if [ "$(id -u)" -eq 0 ] && id mosquitto >/dev/null 2>&1; then chown mosquitto "$tmp/$1"; fi
  echo "$tmp/$1"
}

# broker_start NAME CONF: starts mosquitto -c CONF, its pid in $tmp/NAME.pid, log $tmp/NAME.log
broker_start() {
  mosquitto -c "$2" >>"$tmp/$1.log" 2>&1 &
  echo $! >"$tmp/$1.pid"
  fleet_pids+=($!)
}

# broker_stop NAME: SIGTERM (mosquitto saves its persistence file) and wait
broker_stop() {
  local pid
  pid=$(cat "$tmp/$1.pid" 2>/dev/null) || return 0
  kill "$pid" 2>/dev/null
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
  kill -9 "$pid" 2>/dev/null
}

# wait_port PORT: until something listens there (10 s at most)
wait_port() {
  for _ in $(seq 100); do
    (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null && return 0
    sleep 0.1
  done
  return 1
}

# central_start: the shipped central broker configuration (systemd/evtelem-central.conf) on
# free loopback ports; sets cport (MQTT), wport (websockets), cdir (persistence)
central_start() {
  { read -r cport; read -r wport; } < <(free_ports 2)
  cdir=$(broker_dir central)
  sed -e "s/^listener 1883\$/listener $cport 127.0.0.1/" -e "s/^listener 9001\$/listener $wport 127.0.0.1/" \
    "$src/systemd/evtelem-central.conf" >"$tmp/central.conf"
  echo "persistence_location $cdir/" >>"$tmp/central.conf"
  broker_start central "$tmp/central.conf"
  wait_port "$cport" || { echo "the central broker did not start:"; cat "$tmp/central.log"; return 1; }
}

# car_broker NAME PORT VEHICLE_ID: a car's broker with the shipped bridge configuration
# (systemd/evtelem-bridge.conf) to the central broker on cport
car_broker() {
  local d
  d=$(broker_dir "$1")
  { echo "listener $2 127.0.0.1"; echo "allow_anonymous true"; echo "persistence_location $d/"
    sed -e "s/CENTRAL_HOST:1883/127.0.0.1:$cport/" -e "s/CAR_ID/$3/g" "$src/systemd/evtelem-bridge.conf"
  } >"$tmp/$1.conf"
  broker_start "$1" "$tmp/$1.conf"
}

# add_error_frames CAN_LOG...: two CAN error frames (bus off 100 s in, restarted 300 s in) put
# into each candump log in time order; evtelem ingest makes them events
add_error_frames() {
  python3 - "$@" <<'PY'
import sys
for p in sys.argv[1:]:
    lines = open(p).read().splitlines()
    t0 = float(lines[0].split()[0].strip("()"))
    ev = [(t0 + 100.0005, "can0 20000040#0000000000000000"), (t0 + 300.0005, "can0 20000100#0000000000000000")]
    out = []
    for l in lines:
        t = float(l.split()[0].strip("()"))
        while ev and ev[0][0] < t:
            out.append("(%.6f) %s" % ev.pop(0))
        out.append(l)
    open(p, "w").write("\n".join(out) + "\n")
PY
}

fleet_cleanup() {
  for p in "${fleet_pids[@]}"; do kill "$p" 2>/dev/null; done
  sleep 0.3
  for p in "${fleet_pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  [ -n "${pg_port:-}" ] && [ -d "$tmp/pg/data" ] && as_pg "$pg_bin/pg_ctl" -D "$tmp/pg/data" -m immediate stop >/dev/null 2>&1
  rm -rf "$tmp"
}
