/* cmd_push: `evtelem push`, a car's archive at full rate into the central archive. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "pgpush.h"

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelem push - upload a car's archived sessions at full rate to the central archive\n"
"\n"
"SYNOPSIS\n"
"    evtelem push --db FILE --pg CONNINFO [--session N] [--vehicle-id ID] [--chunk ROWS]\n"
"                 [--no-progress]\n"
"\n"
"DESCRIPTION\n"
"    Copies every aligned sample of the archive's sessions (the grid rate, 10 Hz by default,\n"
"    with the model's outputs beside each; not just the 1 Hz snapshots the live stream\n"
"    carries) into evtelem_samples of the central PostgreSQL archive, and each session's\n"
"    description, profile and summary into evtelem_sessions. The schema is created or\n"
"    migrated first. The archive is opened read-only: evtelemd may keep running.\n"
"\n"
"    Idempotent and resumable: each row's identity is (vehicle id, session, its position in\n"
"    the session), rows go in chunks of one transaction each, in order, and a later run\n"
"    starts after what the central archive already holds, so a car that was offline for a\n"
"    day back-fills with one command, an interrupted push goes on where it stopped, and a\n"
"    second push of the same sessions sends nothing. A session whose first row differs from\n"
"    the central archive's row of the same vehicle and session (another archive under the\n"
"    same vehicle id, e.g. a new car.db whose ids restart at 1) is refused.\n"
"\n"
"OPTIONS\n"
"    --db FILE          the car's archive (evtelemd, evtelem ingest)\n"
"    --pg CONNINFO      libpq's \"host=H port=P dbname=D user=U\" or a postgresql:// URI\n"
"    --session N        only this session (default: every session)\n"
"    --vehicle-id ID    the vehicle id in the central archive: the car's MQTT vehicle id,\n"
"                       the level after the topic root's evtelem/ (default car, the MQTT\n"
"                       default of evtelem ingest and evtelemd)\n"
"    --chunk ROWS       rows per transaction (default 5000)\n"
"    --no-progress      no progress line (none is drawn unless stderr is a terminal)\n"
"\n"
"EXIT STATUS\n"
"    0 every session complete in the central archive, 1 a failure (each said on stderr;\n"
"    run it again to go on), 2 usage.\n",
        f);
}

int cmd_push(int argc, char **argv)
{
    static const struct option opts[] = {
        {"db", required_argument, NULL, 'd'},         {"pg", required_argument, NULL, 'g'},
        {"session", required_argument, NULL, 's'},    {"vehicle-id", required_argument, NULL, 'i'},
        {"chunk", required_argument, NULL, 'c'},      {"no-progress", no_argument, NULL, 'n'},
        {"help", no_argument, NULL, 'h'},             {NULL, 0, NULL, 0}};
    struct push_opts o = {.chunk_rows = 5000, .progress = 1};
    struct push_stats s;
    char err[640], *end;
    long long v;
    int c, rc;

    optind = 1;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'd': o.db_path = optarg; break;
        case 'g': o.conninfo = optarg; break;
        case 'i':
            if (!optarg[0] || strpbrk(optarg, "/+#")) {
                fprintf(stderr, "evtelem push: --vehicle-id '%s': one MQTT topic level\n", optarg);
                return 2;
            }
            o.vehicle_id = optarg;
            break;
        case 's': case 'c':
            v = strtoll(optarg, &end, 10);
            if (end == optarg || *end || v < 1 || (c == 'c' && v > 1000000)) {
                fprintf(stderr, "evtelem push: --%s '%s': %s\n", c == 's' ? "session" : "chunk",
                        optarg, c == 's' ? "a session id" : "1 to 1000000 rows");
                return 2;
            }
            if (c == 's')
                o.session = v;
            else
                o.chunk_rows = (long)v;
            break;
        case 'n': o.progress = 0; break;
        case 'h': usage(stdout); return 0;
        default:
            fprintf(stderr, "evtelem push: %s: unknown option or missing value\n"
                            "Try 'evtelem push --help'.\n", argv[optind - 1]);
            return 2;
        }
    }
    if (optind < argc || !o.db_path || !o.conninfo) {
        fprintf(stderr, "evtelem push: %s\nTry 'evtelem push --help'.\n",
                optind < argc ? "unexpected arguments" : !o.db_path ? "--db is required"
                                                                    : "--pg is required");
        return 2;
    }
    if (access(o.db_path, R_OK) != 0) {
        fprintf(stderr, "evtelem push: %s: not a readable file\n", o.db_path);
        return 1;
    }
    o.progress = o.progress && isatty(2);
    rc = push_run(&o, &s, stdout, err, sizeof(err));
    if (rc < 0) {
        fprintf(stderr, "evtelem push: %s\n", err);
        return 1;
    }
    printf("push: %ld sessions, %ld rows sent; the central archive holds %ld of the car's %ld "
           "rows%s\n", s.sessions, s.rows_sent, s.rows_central, s.rows_car,
           s.sessions_failed ? " of the sessions that went through" : "");
    return rc == 0 ? 0 : 1;
}
