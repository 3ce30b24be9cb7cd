/* cmd_collect: `evtelem collect`, the fleet's live stream into the central archive. */
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "args.h"
#include "collect.h"
#include "commands.h"

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelem collect - store every car's MQTT stream in the central archive (PostgreSQL)\n"
"\n"
"SYNOPSIS\n"
"    evtelem collect --mqtt HOST:PORT --pg CONNINFO [--topic-root R] [--client-id ID]\n"
"                    [--mqtt-user U --mqtt-password P] [--mqtt-cafile F]\n"
"                    [--session-expiry S] [--batch N] [--flush-ms MS]\n"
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
"OPTIONS\n"
"    --mqtt HOST:PORT     the central broker (port 1883 if omitted)\n"
"    --pg CONNINFO        the archive: libpq's \"host=H port=P dbname=D user=U\" or a\n"
"                         postgresql:// URI (a password belongs in ~/.pgpass)\n"
"    --topic-root R       the level above the vehicle ids (default evtelem: the cars'\n"
"                         default root evtelem/<vehicle id>)\n"
"    --client-id ID       the broker keeps the session under this id (default\n"
"                         evtelem-collect); two collectors need two ids\n"
"    --mqtt-user U, --mqtt-password P, --mqtt-cafile F\n"
"                         broker credentials; TLS with F as the CA\n"
"    --session-expiry S   how long the broker keeps the session while the collector is away\n"
"                         (default 604800, a week)\n"
"    --batch N            messages per transaction at most (default 1000); the broker may\n"
"                         send twice as many unacknowledged, so that the next batch is on\n"
"                         its way while one commits\n"
"    --flush-ms MS        a batch commits at most this long after its first message\n"
"                         (default 200)\n"
"\n"
"SIGNALS\n"
"    SIGTERM, SIGINT  commit and acknowledge what was read, disconnect (the session stays)\n"
"\n"
"EXIT STATUS\n"
"    0 stopped by a signal, 1 the archive cannot be used (e.g. its schema is newer than this\n"
"    build), 2 usage. An unreachable broker or database is waited for, not an error.\n",
        f);
}

static volatile sig_atomic_t stop;

static void on_signal(int sig)
{
    (void)sig;
    stop = 1;
}

int cmd_collect(int argc, char **argv)
{
    static const struct option opts[] = {
        {"mqtt", required_argument, NULL, 'm'},       {"pg", required_argument, NULL, 'g'},
        {"topic-root", required_argument, NULL, 't'}, {"client-id", required_argument, NULL, 'i'},
        {"mqtt-user", required_argument, NULL, 'u'},  {"mqtt-password", required_argument, NULL, 'p'},
        {"mqtt-cafile", required_argument, NULL, 'c'},
        {"session-expiry", required_argument, NULL, 'e'},
        {"batch", required_argument, NULL, 'b'},      {"flush-ms", required_argument, NULL, 'f'},
        {"help", no_argument, NULL, 'h'},             {NULL, 0, NULL, 0}};
    struct collect_opts o = {.port = 1883, .root = "evtelem", .client_id = "evtelem-collect",
                             .keepalive_s = 30, .session_expiry_s = 604800, .batch_max = 1000,
                             .flush_ms = 200, .stats_s = 10, .stop = &stop};
    struct collect_stats s;
    struct sigaction sa;
    char host[256], err[640], *end;
    long long v; /* (a 32-bit long cannot hold the session expiry's 4294967295) */
    int c;

    optind = 1;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'm':
            if (args_host_port("collect", "mqtt", optarg, host, sizeof(host), &o.port) != 0)
                return 2;
            o.host = host;
            break;
        case 'g': o.conninfo = optarg; break;
        case 't':
            if (!optarg[0] || strpbrk(optarg, "+#")) {
                fprintf(stderr, "evtelem collect: --topic-root '%s': a topic without wildcards\n",
                        optarg);
                return 2;
            }
            o.root = optarg;
            break;
        case 'i': o.client_id = optarg; break;
        case 'u': o.username = optarg; break;
        case 'p': o.password = optarg; break;
        case 'c': o.cafile = optarg; break;
        case 'e': case 'b': case 'f':
            v = strtoll(optarg, &end, 10);
            if (end == optarg || *end || v < (c == 'e' ? 0 : 1) ||
                v > (c == 'e' ? 4294967295LL : c == 'b' ? 65535 : 60000)) {
                fprintf(stderr, "evtelem collect: --%s '%s': %s\n",
                        c == 'e' ? "session-expiry" : c == 'b' ? "batch" : "flush-ms", optarg,
                        c == 'e' ? "seconds, 0 to 4294967295" : c == 'b' ? "1 to 65535"
                                                                         : "1 to 60000 ms");
                return 2;
            }
            if (c == 'e')
                o.session_expiry_s = v;
            else if (c == 'b')
                o.batch_max = (int)v;
            else
                o.flush_ms = (int)v;
            break;
        case 'h': usage(stdout); return 0;
        default:
            fprintf(stderr, "evtelem collect: %s: unknown option or missing value\n"
                            "Try 'evtelem collect --help'.\n", argv[optind - 1]);
            return 2;
        }
    }
    if (optind < argc || !o.host || !o.conninfo) {
        fprintf(stderr, "evtelem collect: %s\nTry 'evtelem collect --help'.\n",
                optind < argc ? "unexpected arguments" : !o.host ? "--mqtt is required"
                                                                 : "--pg is required");
        return 2;
    }
    if (!o.username != !o.password) {
        fputs("evtelem collect: --mqtt-user and --mqtt-password go together\n", stderr);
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
