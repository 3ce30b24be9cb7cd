/* cmd_collect: `evtelem collect`, the fleet's live stream into the central archive. */
#include <signal.h>
#include <stdio.h>
#include <string.h>

#include "args.h"
#include "collect.h"
#include "commands.h"
#include "opts.h"
#include "pgarchive.h"

struct collect_args {
    struct collect_opts o;
    char host[256];
    const char *password_file;
    char password[1024];       /* from password_file */
    int64_t session_expiry_s, batch_max, flush_ms;
};

static int mqtt(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct collect_args *a = args;
    if (args_host_port(c->name, o->name, v, a->host, sizeof(a->host), &a->o.port) != 0)
        return -1;
    a->o.host = a->host;
    return 0;
}

static int topic_root(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    if (!v[0] || strpbrk(v, "+#"))
        return opt_refuse(c, o, v, "a topic without wildcards");
    ((struct collect_args *)args)->o.root = v;
    return 0;
}

#define A struct collect_args
static const struct opt opts[] = {
    {"mqtt", 0, OPT_FN(mqtt), "HOST:PORT", "the central broker (port 1883 if omitted)"},
    {"pg", 0, OPT_STR(A, o.conninfo), "CONNINFO",
     "the archive: libpq's \"host=H port=P dbname=D user=U\" or a postgresql:// URI; across a "
     "network with sslmode=verify-full sslrootcert=CA_FILE, and the password in a file "
     "(passfile=FILE or ~/.pgpass, mode 0600), never in CONNINFO (a warning says so)"},
    {"topic-root", 0, OPT_FN(topic_root), "R", "the level above the vehicle ids",
     .def = "evtelem: the cars' default root evtelem/<vehicle id>"},
    {"client-id", 0, OPT_STR(A, o.client_id), "ID",
     "the broker keeps the session under this id; two collectors need two ids",
     .def = "evtelem-collect"},
    {"mqtt-user", 0, OPT_STR(A, o.username), "U",
     "the broker's user name (evtelem-collect on the fleet's central broker), with "
     "--mqtt-password-file"},
    {"mqtt-password", 0, OPT_STR(A, o.password), "P",
     "its password on the command line, which the process list shows to every user of the "
     "computer: --mqtt-password-file instead"},
    {"mqtt-password-file", 0, OPT_PATH(A, password_file), "F",
     "its password: the first line of F, a file that only its owner may read (mode 0600)"},
    {"mqtt-cafile", 0, OPT_PATH(A, o.cafile), "F",
     "TLS to the broker (port 8883 on the fleet's central broker): its certificate must come "
     "from the CA in F and name HOST"},
    {"mqtt-certfile", 0, OPT_PATH(A, o.certfile), "F",
     "a client certificate for TLS (PEM), for a broker that requires one; with --mqtt-keyfile "
     "and --mqtt-cafile"},
    {"mqtt-keyfile", 0, OPT_PATH(A, o.keyfile), "F",
     "the client certificate's private key (PEM, without a passphrase; mode 0600)"},
    {"session-expiry", 0, OPT_INT(A, session_expiry_s), "S",
     "how long the broker keeps the session while the collector is away", .min = 0,
     .max = 4294967295LL, .unit = "s", .def = "604800, a week"},
    {"batch", 0, OPT_INT(A, batch_max), "N",
     "messages per transaction at most; the broker may send twice as many unacknowledged, so "
     "that the next batch is on its way while one commits", .min = 1, .max = 65535,
     .def = "1000"},
    {"flush-ms", 0, OPT_INT(A, flush_ms), "MS",
     "a batch commits at most this long after its first message", .min = 1, .max = 60000,
     .unit = "ms", .def = "200"},
};
#undef A

const struct opt_cmd cmd_collect_opts = {
    "collect", opts, OPT_N(opts),
"NAME\n"
"    evtelem collect - store every car's MQTT stream in the central archive (PostgreSQL)\n"
"\n"
"SYNOPSIS\n"
"    evtelem collect --mqtt HOST:PORT --pg CONNINFO [--topic-root R] [--client-id ID]\n"
"                    [--mqtt-user U --mqtt-password-file F] [--mqtt-cafile F\n"
"                    [--mqtt-certfile F --mqtt-keyfile F]] [--session-expiry S] [--batch N]\n"
"                    [--flush-ms MS]\n"
"\n"
"DESCRIPTION\n"
"    Subscribes at QoS 1 to every vehicle under the topic root of the central broker\n"
"    (R/+/snapshot, R/+/event/+, R/+/session/+/summary: what each car's bridge forwards) with\n"
"    a persistent MQTT v5 session, and writes the messages into PostgreSQL in batches, one\n"
"    transaction each: evtelem_snapshots, evtelem_events (partitioned by month) and\n"
"    evtelem_sessions (one row per drive, with its summary). The schema (schema/pg/) is\n"
"    created or migrated on start.\n"
"\n"
"    Every message is stored once by its identity (vehicle id from the topic, session and seq\n"
"    from its JSON): a second delivery of the same message is dropped by the insert. A\n"
"    message is acknowledged to the broker only after its batch has committed, so a kill -9\n"
"    loses nothing: what was not acknowledged comes again when the collector is back. While\n"
"    PostgreSQL is unreachable the collector stays disconnected from the broker, which keeps\n"
"    the messages for its session (up to the broker's max_queued_messages and\n"
"    max_queued_bytes, and for --session-expiry). A message that cannot be stored (not JSON,\n"
"    no seq) is kept in evtelem_rejected with the reason. See docs/fleet.md.\n"
"\n"
"    On the fleet's central broker (systemd/evtelem-central.conf) the collector logs in as\n"
"    evtelem-collect, which may read every car's topics and write nothing: from the same\n"
"    computer over the loopback listener (--mqtt localhost:1883), from another over TLS\n"
"    (--mqtt central.example:8883 --mqtt-cafile ca.crt). A broker that refuses the connection\n"
"    (a wrong password, a certificate that does not verify) is said once and tried again.\n"
"\n",
"SIGNALS\n"
"    SIGTERM, SIGINT  commit and acknowledge what was read, disconnect (the session stays)\n"
"\n"
"EXIT STATUS\n"
"    0 stopped by a signal, 1 the archive cannot be used (e.g. its schema is newer than this\n"
"    build) or a TLS file cannot be read, 2 usage (a password file that others may read too).\n"
"    An unreachable broker or database is waited for, not an error; so is a broker that\n"
"    refuses the connection.\n",
    NULL};

static volatile sig_atomic_t stop;

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

int cmd_collect(int argc, char **argv)
{
    struct collect_args a = {.o = {.port = 1883, .root = "evtelem", .client_id = "evtelem-collect",
                                   .keepalive_s = 30, .stats_s = 10, .stop = &stop},
                             .session_expiry_s = 604800, .batch_max = 1000, .flush_ms = 200};
    struct collect_opts o;
    struct collect_stats s;
    struct sigaction sa;
    char err[640];
    int rc, first;

    if ((rc = opts_parse(&cmd_collect_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    o = a.o;
    o.session_expiry_s = a.session_expiry_s;
    o.batch_max = (int)a.batch_max;
    o.flush_ms = (int)a.flush_ms;
    if (first < argc || !o.host || !o.conninfo) {
        fprintf(stderr, "evtelem collect: %s\nTry 'evtelem collect --help'.\n",
                first < argc ? "unexpected arguments" : !o.host ? "--mqtt is required"
                                                                : "--pg is required");
        return 2;
    }
    if (a.password_file && o.password) {
        fputs("evtelem collect: --mqtt-password and --mqtt-password-file: one of them\n", stderr);
        return 2;
    }
    if (a.password_file) {
        if (args_secret_file("collect", "mqtt-password-file", a.password_file, a.password,
                             sizeof(a.password)) != 0)
            return 2;
        o.password = a.password;
    }
    if (!o.username != !o.password) {
        fputs("evtelem collect: --mqtt-user and its password (--mqtt-password-file) go "
              "together\n", stderr);
        return 2;
    }
    if (!o.certfile != !o.keyfile || (o.certfile && !o.cafile)) {
        fputs("evtelem collect: --mqtt-certfile and --mqtt-keyfile go together, with "
              "--mqtt-cafile\n", stderr);
        return 2;
    }
    if ((rc = pga_conninfo_check(o.conninfo, err, sizeof(err))) != 0) {
        fprintf(stderr, "evtelem collect: --pg: %s%s\n", rc > 0 ? "warning: " : "", err);
        if (rc < 0)
            return 2;
    }
    o.receive_max = o.batch_max > 32767 ? 65535 : 2 * o.batch_max; /* the next batch waits in the socket */
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (collect_run(&o, &s, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem collect: %s\n", err);
        return 1;
    }
    printf("collect: %ld messages received, %ld stored, %ld duplicates dropped, %ld rejected, "
           "%ld broker connections, %ld database outages\n",
           s.received, s.stored, s.duplicates, s.rejected, s.mqtt_connects, s.pg_outages);
    return 0;
}
