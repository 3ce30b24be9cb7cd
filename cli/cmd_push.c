/* cmd_push: `evtelem push`, a car's archive at full rate into the central archive. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "commands.h"
#include "opts.h"
#include "pgarchive.h"
#include "pgpush.h"

struct push_args {
    struct push_opts o;
    int64_t chunk_rows;
    int no_progress;
};

static int vehicle_id(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    if (!v[0] || strpbrk(v, "/+#"))
        return opt_refuse(c, o, v, "one MQTT topic level");
    ((struct push_args *)args)->o.vehicle_id = v;
    return 0;
}

#define A struct push_args
static const struct opt opts[] = {
    {"db", 0, OPT_PATH(A, o.db_path), "FILE", "the car's archive (evtelemd, evtelem ingest)"},
    {"pg", 0, OPT_STR(A, o.conninfo), "CONNINFO",
     "libpq's \"host=H port=P dbname=D user=U\" or a postgresql:// URI; across a network with "
     "sslmode=verify-full sslrootcert=CA_FILE (the server's certificate checked), and the "
     "password in a file (passfile=FILE or ~/.pgpass, mode 0600), never in CONNINFO (a "
     "warning says so)"},
    {"session", 0, OPT_INT(A, o.session), "N", "only this session", .min = 1, .max = INT64_MAX,
     .why = "a session id", .def = "every session"},
    {"vehicle-id", 0, OPT_FN(vehicle_id), "ID",
     "the vehicle id in the central archive: the car's MQTT vehicle id, the level after the "
     "topic root's evtelem/", .def = "car, the MQTT default of evtelem ingest and evtelemd"},
    {"chunk", 0, OPT_INT(A, chunk_rows), "ROWS", "rows per transaction", .min = 1,
     .max = 1000000, .unit = "rows", .def = "5000"},
    {"no-progress", 0, OPT_FLAG(A, no_progress), NULL,
     "no progress line (none is drawn unless stderr is a terminal)"},
};
#undef A

const struct opt_cmd cmd_push_opts = {
    "push", opts, OPT_N(opts),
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
"    A car pushes across networks nobody in the team controls: give CONNINFO\n"
"    sslmode=verify-full and the CA of the server's certificate (sslrootcert=FILE), and keep\n"
"    the password in a file (passfile=FILE), e.g. \"host=central.example dbname=fleet\n"
"    user=fleet sslmode=verify-full sslrootcert=/etc/evtelem/pg-ca.crt\n"
"    passfile=/etc/evtelem/pgpass\". A password in CONNINFO, or a server on another\n"
"    computer without sslmode verify-full or verify-ca, is warned about on stderr.\n"
"\n",
"EXIT STATUS\n"
"    0 every session complete in the central archive, 1 a failure (each said on stderr;\n"
"    run it again to go on), 2 usage.\n",
    NULL};

int cmd_push(int argc, char **argv)
{
    struct push_args a = {.chunk_rows = 5000};
    struct push_opts o;
    struct push_stats s;
    char err[640];
    int rc, first;

    if ((rc = opts_parse(&cmd_push_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    o = a.o;
    o.chunk_rows = (long)a.chunk_rows;
    o.progress = !a.no_progress;
    if (first < argc || !o.db_path || !o.conninfo) {
        fprintf(stderr, "evtelem push: %s\nTry 'evtelem push --help'.\n",
                first < argc ? "unexpected arguments" : !o.db_path ? "--db is required"
                                                                    : "--pg is required");
        return 2;
    }
    if ((rc = pga_conninfo_check(o.conninfo, err, sizeof(err))) != 0) {
        fprintf(stderr, "evtelem push: --pg: %s%s\n", rc > 0 ? "warning: " : "", err);
        if (rc < 0)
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
