# lib.sh: real servers for the fleet tests and benchmarks, started privately in a temporary
# folder: PostgreSQL (initdb + pg_ctl, as the postgres user when run as root) and mosquittos on
# free loopback ports (as root mosquitto drops to the mosquitto user, so each broker's
# persistence folder belongs to that user), the central broker and the cars' bridges with the
# shipped configurations: TLS, a user per car, the ACL (issue 24). The fleet's certificates and
# users are made for each run by the shipped helper, systemd/evtelem-fleet (openssl and
# mosquitto_passwd); no password is ever on a command line: clients read theirs from files.
# Sourced by tests/fleet/*.sh and bench/fleet*.sh. The caller sets $tmp (made with mktemp -d)
# and traps fleet_cleanup on EXIT; fleet_init comes before central_start and car_broker.

fleet_pids=()

# Exits 77 (skip, loudly) unless the servers and clients are installed (.ci/deps installs them).
fleet_need_tools() {
  local missing=""
  for t in mosquitto mosquitto_sub mosquitto_pub mosquitto_passwd openssl psql python3; do
    command -v "$t" >/dev/null || missing="$missing $t"
  done
  pg_bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
  [ -x "$pg_bin/initdb" ] && [ -x "$pg_bin/pg_ctl" ] || missing="$missing initdb/pg_ctl(postgresql)"
  if [ -n "$missing" ]; then
    echo "SKIP (loud): missing$missing; .ci/deps installs postgresql, mosquitto, mosquitto-clients, openssl" >&2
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

# pg_tls: PostgreSQL as a central archive across a network has it (after pg_start and
# fleet_init): TLS with a server certificate for 127.0.0.1 from the fleet's CA (made here by
# openssl), a user fleet (the database's owner) with a password that only TLS may carry
# (hostssl scram-sha-256; hostnossl rejected), its password in a passfile (0600). Sets
# pg_fleet: the conninfo of a car or a collector on another computer.
pg_tls() {
  local d=$tmp/pg pw
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$d/server.key" 2>/dev/null &&
    openssl req -new -key "$d/server.key" -subj /CN=127.0.0.1 -out "$d/server.csr" &&
    printf 'subjectAltName = IP:127.0.0.1\nextendedKeyUsage = serverAuth\n' >"$d/server.ext" &&
    openssl x509 -req -in "$d/server.csr" -CA "$ca" -CAkey "$fleet_dir/ca.key" -set_serial "0x$(openssl rand -hex 16)" \
      -days 2 -extfile "$d/server.ext" -out "$d/server.crt" 2>/dev/null || { echo "the server certificate"; return 1; }
  chmod 600 "$d/server.key"
  [ "$(id -u)" -eq 0 ] && chown postgres "$d/server.key" "$d/server.crt"
  (umask 077 && openssl rand -hex 20 >"$tmp/pg-fleet.password")
  read -r pw <"$tmp/pg-fleet.password"
  (umask 077 && printf '127.0.0.1:%s:*:fleet:%s\n' "$pg_port" "$pw" >"$tmp/pgpass")
  # (the password through psql's stdin, never its command line)
  psql -X -q -h 127.0.0.1 -p "$pg_port" -U evt -d postgres -v ON_ERROR_STOP=1 >/dev/null <<SQL || return 1
CREATE ROLE fleet LOGIN PASSWORD '$pw';
ALTER DATABASE evt OWNER TO fleet;
ALTER SYSTEM SET ssl = on;
ALTER SYSTEM SET ssl_cert_file = '$d/server.crt';
ALTER SYSTEM SET ssl_key_file = '$d/server.key';
SQL
  printf '%s\n' "local all all trust" "hostssl all fleet 127.0.0.1/32 scram-sha-256" \
    "hostnossl all fleet 127.0.0.1/32 reject" "host all evt 127.0.0.1/32 trust" >"$d/data/pg_hba.conf"
  sql "SELECT pg_reload_conf()" >/dev/null
  for _ in $(seq 50); do
    [ "$(sql "SHOW ssl")" = on ] && break
    sleep 0.1
  done
  [ "$(sql "SHOW ssl")" = on ] || { echo "PostgreSQL did not turn TLS on"; tail -5 "$d/server.log"; return 1; }
  pg_fleet="host=127.0.0.1 port=$pg_port dbname=evt user=fleet sslmode=verify-full sslrootcert=$ca passfile=$tmp/pgpass"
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

# fleet_init: the fleet's credentials in $tmp/fleet, made by the shipped helper
# (`evtelem-fleet init`: the CA, the central broker's certificate for 127.0.0.1 and localhost,
# the users evtelem-collect and evtelem-dashboard with their password files); picks the central
# broker's ports: cport (plain, loopback), tport (TLS), wport (websockets over TLS). Sets
# fleet_dir, ca and collect_mqtt (evtelem collect's options: TLS as evtelem-collect).
fleet_init() {
  { read -r cport; read -r tport; read -r wport; } < <(free_ports 3)
  chmod 755 "$tmp"
  fleet_dir=$tmp/fleet
  "$src/systemd/evtelem-fleet" init --dir "$fleet_dir" --host 127.0.0.1 --host localhost \
    >"$tmp/fleet.log" 2>&1 || { echo "evtelem-fleet init failed:"; cat "$tmp/fleet.log"; return 1; }
  ca=$fleet_dir/ca.crt
  collect_mqtt=(--mqtt "127.0.0.1:$tport" --mqtt-cafile "$ca" --mqtt-user evtelem-collect
                --mqtt-password-file "$fleet_dir/evtelem-collect.password")
  client_as evtelem-collect "$fleet_dir/evtelem-collect.password"
  client_as evtelem-dashboard "$fleet_dir/evtelem-dashboard.password"
}

# client_as USER PASSWORD_FILE: mosquitto_sub's and mosquitto_pub's options as USER (the user,
# its password, for TLS the fleet's CA) in $tmp/clients/USER (TLS) and USER.local (the plain
# loopback listener), files of mode 0600 the clients read through XDG_CONFIG_HOME: the
# password is in no command line
client_as() {
  local d=$tmp/clients/$1 pw
  read -r pw <"$2"
  mkdir -p "$d" "$d.local"
  (umask 077
   printf -- '-u %s\n-P %s\n--cafile %s\n' "$1" "$pw" "$ca" >"$d/mosquitto_sub"
   printf -- '-u %s\n-P %s\n' "$1" "$pw" >"$d.local/mosquitto_sub")
  cp -p "$d/mosquitto_sub" "$d/mosquitto_pub"
  cp -p "$d.local/mosquitto_sub" "$d.local/mosquitto_pub"
}

# mq_as USER mosquitto_sub|mosquitto_pub ARGS...: the client as USER (client_as) on the central
# broker's TLS listener; mq_local the same on its plain loopback listener
mq_as() {
  local u=$1 c=$2
  shift 2
  XDG_CONFIG_HOME=$tmp/clients/$u "$c" -h 127.0.0.1 -p "$tport" "$@"
}
mq_local() {
  local u=$1 c=$2
  shift 2
  XDG_CONFIG_HOME=$tmp/clients/$u.local "$c" -h 127.0.0.1 -p "$cport" "$@"
}

# mq_keep USER OUT ERR mosquitto_sub ARGS...: mq_as in the background, started again whenever
# it exits, as a dashboard reconnects: libmosquitto's loop_forever (mosquitto_sub's) gives up
# for good on a TLS error, which a broker's restart can be. With -c and -i the session keeps
# what comes meanwhile. Each new start is a line "restarted" in ERR. Its pid in fleet_pids.
mq_keep() {
  local u=$1 out=$2 err=$3
  shift 3
  ( child=
    trap 'kill $child 2>/dev/null; exit 0' TERM
    while :; do
      mq_as "$u" "$@" >>"$out" 2>>"$err" &
      child=$!
      wait "$child"
      echo "restarted" >>"$err"
      sleep 0.2
    done ) &
  fleet_pids+=($!)
}

# central_user NAME ACL_LINE...: one more user of the central broker (a benchmark's load
# generator), with a new password in $tmp/NAME.password and its ACL lines; before central_start
central_user() {
  local name=$1 t
  shift
  t=$(mktemp "$fleet_dir/.user.XXXXXX")
  (umask 077 && openssl rand -hex 20 >"$tmp/$name.password")
  { printf '%s:' "$name"; cat "$tmp/$name.password"; } >"$t"
  mosquitto_passwd -U "$t" && cat "$t" >>"$fleet_dir/passwd"
  rm -f "$t"
  { echo "user $name"; printf '%s\n' "$@"; } >>"$tmp/central.acl.extra"
  client_as "$name" "$tmp/$name.password"
}

# central_start: the shipped central broker configuration (systemd/evtelem-central.conf) and
# ACL (evtelem-central.acl) with the fleet's files from fleet_init, its listeners moved to
# cport, tport and wport on loopback and nothing else changed; $central_extra (lines of the
# same form, a listener of its own moved to its port) is appended first when set. Sets cdir.
central_start() {
  cdir=$(broker_dir central)
  cat "$src/systemd/evtelem-central.acl" "$tmp/central.acl.extra" >"$tmp/central.acl" 2>/dev/null
  { cat "$src/systemd/evtelem-central.conf"; [ -n "${central_extra:-}" ] && printf '%s\n' "$central_extra"; } |
    sed -e "s/^listener 1883 127.0.0.1\$/listener $cport 127.0.0.1/" -e "s/^listener 8883\$/listener $tport 127.0.0.1/" \
      -e "s/^listener 9443\$/listener $wport 127.0.0.1/" -e "s#/etc/mosquitto/evtelem/#$fleet_dir/#" \
      -e "s#/etc/mosquitto/conf.d/evtelem-central.acl#$tmp/central.acl#" >"$tmp/central.conf"
  if grep -qE '^listener [0-9]+$|^[^#]*/etc/' "$tmp/central.conf"; then
    echo "the shipped central configuration has a listener or a path this test does not move:"
    grep -nE '^listener [0-9]+$|^[^#]*/etc/' "$tmp/central.conf"
    return 1
  fi
  echo "persistence_location $cdir/" >>"$tmp/central.conf"
  broker_start central "$tmp/central.conf"
  # (mosquitto opens every listener before it runs: the plain one is enough to wait for, and
  # a TCP probe of a TLS listener is an OpenSSL error in its log)
  wait_port "$cport" || { echo "the central broker did not start:"; cat "$tmp/central.log"; return 1; }
}

# car_enrol VEHICLE_ID [ARGS...]: the car enrolled by the shipped helper (`evtelem-fleet
# add-car`, ARGS such as --client-cert added): its user in the central password file, its
# bridge configuration (the shipped one, filled in) and certificates in $tmp/car-ID, which is
# also the car's certificate folder; its password, for tests that publish as the car, in
# $tmp/car-ID/password (0600) and mq_as ID. A central broker already running reads its
# password file again (SIGHUP, as `systemctl reload mosquitto`): until the car can log in.
car_enrol() {
  local id=$1 pid
  shift
  "$src/systemd/evtelem-fleet" add-car --dir "$fleet_dir" --central "127.0.0.1:$tport" \
    --car-dir "$tmp/car-$id" --out "$tmp/car-$id" "$@" "$id" >>"$tmp/fleet.log" 2>&1 ||
    { echo "evtelem-fleet add-car $id failed:"; tail -3 "$tmp/fleet.log"; return 1; }
  (umask 077 && sed -n 's/^remote_password //p' "$tmp/car-$id/evtelem-bridge.conf" >"$tmp/car-$id/password")
  client_as "$id" "$tmp/car-$id/password"
  pid=$(cat "$tmp/central.pid" 2>/dev/null) && kill -0 "$pid" 2>/dev/null || return 0
  kill -HUP "$pid"
  for _ in $(seq 100); do
    mq_as "$id" mosquitto_sub -E -t "evtelem/$id/enrolled" 2>/dev/null && return 0
    sleep 0.1
  done
  echo "the central broker does not let the new car $id in"
  return 1
}

# car_broker NAME PORT VEHICLE_ID: a car's broker (anonymous on loopback, as evtelemd's
# evtelem-mosquitto.conf has it) with the enrolled car's bridge configuration to the central
# broker's TLS listener; enrols the car first if it is not
car_broker() {
  local d
  [ -f "$tmp/car-$3/evtelem-bridge.conf" ] || car_enrol "$3" || return 1
  d=$(broker_dir "$1")
  (umask 077  # (the car's password is in it)
   { echo "listener $2 127.0.0.1"; echo "allow_anonymous true"; echo "persistence_location $d/"
     cat "$tmp/car-$3/evtelem-bridge.conf"
   } >"$tmp/$1.conf")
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
