/* cmd_ingest: `evtelem ingest` (a recorded bundle into the archive) and `evtelem sessions`. */
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <sqlite3.h>

#include "archive.h"
#include "args.h"
#include "commands.h"
#include "pipeline.h"
#include "ingest.h"
#include "opts.h"
#include "output.h"
#include "publish.h"
#include "store.h"

struct ingest_args {
    struct ingest_opts io;
    struct publish_opts po;
    struct store_opts so;
    char host[256];
    double quota_mb;      /* 0: none */
    double start_after_s; /* below 0: not given */
    double lock_wait_s;   /* for another ingest writing the archive */
    int no_progress;
};

/* Another ingest writes the archive, or a reader pins its WAL: said once, then waited for. */
static void on_lock_wait(void *ctx, const char *why)
{
    const struct ingest_args *a = ctx;
    fprintf(stderr, "evtelem ingest: %s: waiting up to %.0f s for it (--lock-wait)\n", why,
            a->lock_wait_s);
}

static int mqtt(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct ingest_args *a = args;
    if (args_host_port(c->name, o->name, v, a->host, sizeof(a->host), &a->po.port) != 0)
        return -1;
    a->po.host = a->host;
    return 0;
}

/* --topic-root and --vehicle-id: a publish topic takes no wildcards; quotes would break the
 * JSON that names it */
static int topic(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct ingest_args *a = args;
    if (!*v || strlen(v) > 200 || strpbrk(v, "#+\"\\"))
        return opt_refuse(c, o, v, "1 to 200 characters, none of # + \" \\");
    *(strcmp(o->name, "topic-root") == 0 ? &a->po.root : &a->po.vehicle_id) = v;
    return 0;
}

static int session_name(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    (void)o;
    if (!*v || strlen(v) > 200) {
        fprintf(stderr, "evtelem %s: --name: 1 to 200 characters\n", c->name);
        return -1;
    }
    ((struct ingest_args *)args)->io.name = v;
    return 0;
}

static int ha_discovery(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    if (v && (!*v || strlen(v) > 100 || strpbrk(v, "#+")))
        return opt_refuse(c, o, v, "a topic prefix without wildcards");
    ((struct ingest_args *)args)->po.ha_prefix = v ? v : "homeassistant";
    return 0;
}

static int realtime(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    (void)c, (void)o, (void)v;
    ((struct ingest_args *)args)->io.speed = 1.0; /* as --speed 1: the later of the two wins */
    return 0;
}

#define A struct ingest_args
static const struct opt opts[] = {
    {"db", 0, OPT_PATH(A, so.path), "FILE", "the archive"},
    {"vehicle", 0, OPT_STR(A, io.vehicle), "SPEC", "the vehicle profile",
     .def = "bundle.ini's, else vw-beetle"},
    {"grid-hz", 0, OPT_NUM(A, io.grid_hz), "HZ", "the alignment grid", .lo = 1, .hi = 100,
     .unit = "Hz", .def = "10"},
    {"raw", 0, OPT_FLAG(A, io.keep_raw), NULL, "also store the raw frames"},
    {"quota-mb", 0, OPT_NUM(A, quota_mb), "MB",
     "cap the archive's size; the oldest sessions make way", .lo = 1, .hi = 1e9, .unit = "MB",
     .def = "the disk", .why = "1 to 1000000000 (MB)"},
    {"name", 0, OPT_FN(session_name), "NAME", "name the session, as evtelem sessions shows it",
     .def = "bundle.ini's name"},
    {"no-progress", 0, OPT_FLAG(A, no_progress), NULL,
     "no progress bar (none is drawn unless stderr is a terminal)"},
    {"mqtt", 0, OPT_FN(mqtt), "HOST:PORT",
     "publish as it goes (topics in docs/pipeline.md): a snapshot per second at QoS 1 through "
     "the archive's outbox (nothing lost while the broker is away), retained state/ and model/ "
     "values, events, the session summary"},
    {"topic-root", 0, OPT_FN(topic), "T", "the topics' root", .def = "evtelem/<vehicle id>"},
    {"vehicle-id", 0, OPT_FN(topic), "ID", "the vehicle id in the default root and client id",
     .def = "car"},
    {"mqtt-user", 0, OPT_STR(A, po.username), "U", "the broker's user name (with --mqtt-password)"},
    {"mqtt-password", 0, OPT_STR(A, po.password), "P", "its password"},
    {"mqtt-cafile", 0, OPT_PATH(A, po.cafile), "F", "TLS to the broker with F as the CA"},
    {"ha-discovery", 0, OPT_FN(ha_discovery), "PREFIX",
     "publish Home Assistant discovery configs (retained, on every connect) under PREFIX for "
     "the state/ and model/ values", .flags = OPTF_OPTIONAL, .def = "homeassistant"},
    {"realtime", 0, OPT_FN(realtime), NULL, "pace the replay at the recorded speed"},
    {"speed", 0, OPT_NUM(A, io.speed), "X", "pace it at X times the recorded speed", .lo = 0,
     .hi = 10000, .flags = OPTF_ABOVE},
    {"split", 0, OPT_FLAG(A, io.split), NULL,
     "apply the live daemon's session rules instead of one session: a session starts when the "
     "car has been active (moving above 0.5 m/s, or the controller on the CAN) for "
     "--start-after seconds and ends when it has been inactive for --stop-after seconds; rows "
     "between sessions are not stored"},
    {"start-after", 0, OPT_NUM(A, start_after_s), "S", "with --split", .lo = 0, .hi = 10,
     .unit = "s", .def = "3"},
    {"stop-after", 0, OPT_NUM(A, io.stop_after_s), "S", "with --split", .lo = 1, .hi = 3600,
     .unit = "s", .def = "300"},
    {"lock-wait", 0, OPT_NUM(A, lock_wait_s), "S",
     "wait this long for another evtelem ingest writing the same archive to finish, then give "
     "up (one ingest writes an archive at a time; one beside evtelemd is fine)", .lo = 0,
     .hi = 86400, .unit = "s", .def = "60"},
    {"force", 0, OPT_FLAG(A, io.force), NULL,
     "store the bundle even if the archive holds it completely already. Without it, a bundle "
     "(identified by a hash of its files' names, sizes and contents) stored completely before "
     "is not stored again: ingest says so and exits 0. An interrupted or truncated session of "
     "the same bundle is deleted once the bundle has been stored whole (not with --force, "
     "which replaces nothing). The options (--vehicle, --grid-hz, --split, ...) are not part "
     "of the identity: give --force to store the same bundle again with other ones."},
    {"in-memory", 0, OPT_FLAG(A, io.in_memory), NULL,
     "read the logs whole into memory before aligning them. By default they are read twice, a "
     "scan and then a stream a little ahead of the grid, so memory stays a few MB on a drive "
     "of any length; logs out of time order (clock steps) or a channel fed by two logs are "
     "read whole and sorted anyway. Both ways store the same rows."},
};
#undef A

const struct opt_cmd cmd_ingest_opts = {
    "ingest", opts, OPT_N(opts),
"NAME\n"
"    evtelem ingest - run a recorded drive through the pipeline into the archive\n"
"\n"
"SYNOPSIS\n"
"    evtelem ingest BUNDLE --db FILE [--vehicle PRESET|FILE] [--grid-hz HZ] [--raw]\n"
"                   [--quota-mb MB] [--name NAME] [--no-progress]\n"
"                   [--mqtt HOST:PORT [--topic-root T] [--vehicle-id ID]\n"
"                    [--mqtt-user U --mqtt-password P] [--mqtt-cafile F] [--ha-discovery[=PREFIX]]]\n"
"                   [--realtime | --speed X] [--split [--start-after S] [--stop-after S]]\n"
"                   [--force] [--in-memory]\n"
"\n"
"DESCRIPTION\n"
"    Decodes BUNDLE's can.log (candump -l, with the bundle's DBC and signal map, or the\n"
"    NetGain pair built in), gps.nmea and wind.nmea; estimates the GPS clock's offset from the\n"
"    CAN clock by cross-correlating GPS speed with the speed the motor rpm implies (unless\n"
"    bundle.ini states it); aligns everything onto a grid (10 Hz); runs the vehicle model in\n"
"    shadow mode beside the measurements; and stores samples, model outputs and events as one\n"
"    new session of the SQLite archive FILE (created if absent), or with --split as one\n"
"    session per drive found by the automatic start/stop rules. Prints each session's summary.\n"
"    The bundle format is described in pipeline/ingest.h and docs/pipeline.md.\n"
"\n",
"INTERRUPTION\n"
"    SIGINT (Ctrl-C) or SIGTERM stops the ingest after the batch it is writing: the session\n"
"    is closed with state 'interrupted' (evtelem sessions shows it), its extent and summary\n"
"    computed from the rows it holds, and the exit status is 128 + the signal's number. A\n"
"    session left open by an ingest or evtelemd that was killed (kill -9, a power cut) is\n"
"    closed the same way by the next ingest into the archive (an open session whose writer\n"
"    still runs is left alone). Interrupted sessions are deleted by age like the others when\n"
"    the archive is full.\n"
"\n"
"EXIT STATUS\n"
"    0 ingested (bad lines are counted and reported with file:line), 1 failure (also when the\n"
"    archive was full and no closed session was left to delete: the session is stored as\n"
"    'truncated'), 2 usage, 130 stopped by SIGINT, 143 by SIGTERM.\n",
    NULL};

static volatile sig_atomic_t stop_signal;

static void on_stop(int sig)
{
    stop_signal = sig;
}

/* The sessions an ingest closed, printed after it (the progress bar owns the terminal). */
struct closed {
    struct pipeline_session *s;
    size_t n, cap;
};

static void print_session(void *ctx, const struct pipeline_session *s)
{
    struct closed *c = ctx;
    if (c->n == c->cap) {
        size_t nc = c->cap ? 2 * c->cap : 8;
        struct pipeline_session *a = realloc(c->s, nc * sizeof(*a));
        if (!a)
            return; /* only the printout is short; the archive has it */
        c->s = a;
        c->cap = nc;
    }
    c->s[c->n++] = *s;
}

/* x for a terminal: "%.*f" (with its sign when signed), or "-" when not measured. */
static char *text_num(char *buf, size_t len, double x, int decimals, int sign)
{
    if (!isfinite(x))
        snprintf(buf, len, "-");
    else
        snprintf(buf, len, sign ? "%+.*f" : "%.*f", decimals, x);
    return buf;
}

int cmd_ingest(int argc, char **argv)
{
    struct closed closed = {NULL, 0, 0};
    struct ingest_args a = {.io = {.grid_hz = 10.0, .progress = 1, .on_session = print_session},
                            .po = {.port = 1883, .vehicle_id = "car", .keepalive_s = 30,
                                   .max_inflight = 100, .outbox_max = 100000},
                            .start_after_s = -1.0, .lock_wait_s = 60.0};
    struct ingest_opts io;
    struct publish_opts po;
    struct store_opts so;
    long long mq_acked = -1, mq_dropped = 0, mq_left = 0;
    struct ingest_summary sum;
    struct store *st;
    char err[1024];
    int rc, first;

    if ((rc = opts_parse(&cmd_ingest_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    io = a.io;
    po = a.po;
    so = a.so;
    io.progress = !a.no_progress;
    /* checked as a double first: 1e13 or nan would overflow the int64 conversion */
    so.quota_bytes = (int64_t)(a.quota_mb * 1048576.0);
    /* 0 s is a start as soon as the car is active, not the default (io's 0) */
    io.start_after_s = a.start_after_s < 0.0    ? 0.0
                       : a.start_after_s == 0.0 ? 1e-9
                                                : a.start_after_s;
    if (first + 1 != argc || !so.path) {
        fprintf(stderr, "evtelem ingest: %s\nTry 'evtelem ingest --help'.\n",
                !so.path ? "--db is required" : "give exactly one BUNDLE folder");
        return 2;
    }
    io.bundle = argv[first];
    io.ctx = &closed;
    if ((io.start_after_s > 0.0 || io.stop_after_s > 0.0) && !io.split) {
        fputs("evtelem ingest: --start-after and --stop-after go with --split\n", stderr);
        return 2;
    }
    io.progress = io.progress && isatty(2);
    if (access(io.bundle, R_OK | X_OK) != 0) {
        fprintf(stderr, "evtelem ingest: %s: not a readable folder\n", io.bundle);
        return 1;
    }
    {
        /* no SA_RESTART: a blocking read returns, and the loops look at the flag. A SIGINT
         * ignored at start (a background job of a script, nohup) stays ignored. */
        struct sigaction sa, was;
        memset(&sa, 0, sizeof(sa));
        sa.sa_handler = on_stop;
        sigemptyset(&sa.sa_mask);
        if (sigaction(SIGINT, NULL, &was) != 0 || was.sa_handler != SIG_IGN)
            sigaction(SIGINT, &sa, NULL);
        sigaction(SIGTERM, &sa, NULL);
        io.stop = &stop_signal;
    }
    {
        const struct store_writer w = {STORE_INGEST, a.lock_wait_s, on_lock_wait, &a};
        if (store_open_writer(&st, &so, &w, err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem ingest: %s\n", err);
            return 1;
        }
    }
    if (store_note(st)[0])
        fprintf(stderr, "evtelem ingest: %s: %s\n", so.path, store_note(st));
    rc = store_close_orphans(st);
    if (rc < 0)
        fprintf(stderr, "evtelem ingest: closing the sessions an earlier run left open: %s\n",
                store_error(st));
    else if (rc > 0)
        fprintf(stderr, "evtelem ingest: %d sessions left open by a run that was killed closed "
                        "as interrupted (their rows kept)\n", rc);
    if (po.host && publish_create(&io.pub, st, &po, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem ingest: %s\n", err);
        store_close(st);
        return 1;
    }
    rc = ingest_bundle(st, &io, &sum, err, sizeof(err));
    if (store_damaged(st)) { /* not a full disk: the file itself is broken */
        fprintf(stderr, "evtelem ingest: %s: the archive is damaged (%s); restore it from a copy\n",
                so.path, store_error(st));
        rc = 2;
    }
    if (io.pub) {
        struct publish_stats ps;
        /* stopped by a signal: no wait for a broker that may be gone (it took 50 s); what is
         * not acknowledged stays in the outbox for the next run */
        int64_t left = publish_drain(io.pub, stop_signal ? 0 : 30000);
        publish_get_stats(io.pub, &ps);
        if (left > 0)
            fprintf(stderr, "evtelem ingest: %lld MQTT messages not yet acknowledged stay in the "
                            "outbox for the next run\n", (long long)left);
        publish_destroy(io.pub, 0);
        mq_acked = ps.acked;
        mq_dropped = ps.dropped;
        mq_left = left;
    }
    if (rc == 0 && sum.already > 0) {
        store_close(st);
        free(closed.s);
        printf("%s: already stored completely as session %lld (same content, %s); not stored "
               "again (--force stores it again)\n", io.bundle, (long long)sum.already,
               sum.bundle_hash);
        return 0;
    }
    if (rc == 0 && sum.raw_only > 0) {
        store_close(st);
        free(closed.s);
        printf("session %lld: %s: %ld raw frames stored, nothing else (no signal of the DBC and "
               "map, no GPS); evtelem export --db %s --session %lld --format candump gives them "
               "back\n", (long long)sum.session, io.bundle, sum.raw_only, so.path,
               (long long)sum.session);
        return 0;
    }
    if (rc == 0 && sum.interrupted) {
        int64_t n = 0, ev = 0;
        if (sum.session > 0)
            store_session_counts(st, sum.session, &n, &ev);
        store_close(st);
        free(closed.s);
        if (sum.session > 0)
            fprintf(stderr, "evtelem ingest: interrupted by %s: session %lld closed as "
                            "interrupted with the %lld samples it holds\n",
                    sum.interrupted == SIGINT ? "SIGINT" : "SIGTERM", (long long)sum.session,
                    (long long)n);
        else
            fprintf(stderr, "evtelem ingest: interrupted by %s between sessions\n",
                    sum.interrupted == SIGINT ? "SIGINT" : "SIGTERM");
        return 128 + sum.interrupted;
    }
    store_close(st);
    if (rc != 0) {
        free(closed.s);
        if (rc != 2) /* 2: reported above */
            fprintf(stderr, "evtelem ingest: %s\n", err);
        return 1;
    }
    for (size_t k = 0; k < closed.n; k++) {
        const struct pipeline_session *x = &closed.s[k];
        char n1[32], n2[32], n3[32], n4[32];
        printf("session %lld: %s\n", (long long)x->id, io.bundle);
        printf("  duration %.0f s, distance %.2f km (%.2f mi), %ld aligned samples; speed from %s\n",
               x->t_end_s - x->t_start_s, x->distance_km, x->distance_km / 1.609344, x->samples,
               !x->speed_source ? "nothing (no speed)"
               : strcmp(x->speed_source, "bus") == 0 ? "the car's bus"
               : strcmp(x->speed_source, "gps") == 0 ? "the GPS"
                                                     : "the motor rpm and the gearing");
        /* what was not measured is "-": never 0, never nan */
        printf("  energy measured %s kWh, predicted %s kWh, error %s %%\n",
               text_num(n1, sizeof(n1), x->energy_measured_kwh, 3, 0),
               text_num(n2, sizeof(n2), x->energy_model_kwh, 3, 0),
               text_num(n3, sizeof(n3), x->energy_error_pct, 2, 1));
        if (x->soc_source && strcmp(x->soc_source, "bus") == 0)
            printf("  SOC %s %% -> %s %% (the car's own, from its bus); estimated from the "
                   "current %s %%; model %s %%\n",
                   text_num(n1, sizeof(n1), x->soc_start_pct, 1, 0),
                   text_num(n2, sizeof(n2), x->soc_end_pct, 1, 0),
                   text_num(n3, sizeof(n3), x->soc_estimate_end_pct, 1, 0),
                   text_num(n4, sizeof(n4), x->model_soc_end_pct, 1, 0));
        else if (x->soc_source)
            printf("  SOC %s %% -> %s %% (ch. 3 estimate from the measured current); model %s %%\n",
                   text_num(n1, sizeof(n1), x->soc_start_pct, 1, 0),
                   text_num(n2, sizeof(n2), x->soc_end_pct, 1, 0),
                   text_num(n3, sizeof(n3), x->model_soc_end_pct, 1, 0));
        else
            printf("  SOC - (no SOC on the bus and no measured current); model %s %%\n",
                   text_num(n3, sizeof(n3), x->model_soc_end_pct, 1, 0));
        for (size_t i = 0; i < x->refused.n; i++) {
            char w[200];
            printf("%s%s %lld", i ? ", " : "  refused as out of range: ",
                   out_text_safe(w, sizeof(w), x->refused.e[i].what),
                   (long long)x->refused.e[i].count);
            if (i + 1 == x->refused.n)
                printf(" (a DBC signal outside its declared [min|max], or a channel outside its "
                       "physical limits: not used)\n");
        }
    }
    free(closed.s);
    if (io.split)
        printf("%ld sessions found by the start/stop rules in %ld aligned samples\n",
               sum.sessions, sum.samples);
    if (sum.gps_offset_rejected && isnan(sum.gps_offset_corr))
        printf("  GPS clock offset not applied: the rpm and the GPS show too little motion "
               "together to compare; give gps_offset_s in bundle.ini\n");
    else if (sum.gps_offset_rejected)
        printf("  GPS clock offset not applied: the best match (correlation %.3f) is not "
               "trustworthy; give gps_offset_s in bundle.ini\n", sum.gps_offset_corr);
    else if (sum.gps_offset_estimated)
        printf("  GPS clock offset %+.2f s (estimated, correlation %.3f)\n", sum.gps_offset_s,
               sum.gps_offset_corr);
    else if (sum.gps_offset_s != 0.0)
        printf("  GPS clock offset %+.2f s (from bundle.ini)\n", sum.gps_offset_s);
    else
        printf("  GPS clock offset: none (no GPS and motor speed to compare)\n");
    if (sum.clock_steps || sum.out_of_window)
        printf("  %ld backward clock steps in the logs; %ld samples a day or more away dropped\n",
               sum.clock_steps, sum.out_of_window);
    printf("  inputs: %ld CAN frames (%ld decoded), %ld GPS fixes, %ld wind samples\n",
           sum.can_frames, sum.can_decoded, sum.gps_fixes, sum.wind_samples);
    if (sum.read_whole && !io.in_memory)
        printf("  logs out of time order (or a channel in two logs): read whole into memory "
               "and sorted\n");
    if (sum.parse_errors)
        printf("  %ld bad input lines skipped; the first: %s\n", sum.parse_errors, sum.first_error);
    if (sum.rows_dropped > 0) {
        fprintf(stderr, "evtelem ingest: the archive could not take %ld rows (%ld batches): %s; "
                        "the session is stored as truncated\n", sum.rows_dropped,
                sum.dropped_batches, sum.drop_reason);
        return 1;
    }
    if (sum.replaced > 0)
        printf("  %ld interrupted or truncated sessions of the same bundle replaced by this one\n",
               sum.replaced);
    if (mq_acked >= 0)
        printf("  mqtt: %lld messages acknowledged by the broker, %lld dropped, %lld waiting\n",
               mq_acked, mq_dropped, mq_left);
    return 0;
}

struct sessions_args {
    const char *db;
    int json;
};

#define SESSIONS_USAGE "usage: evtelem sessions --db FILE [--json]\n"

#define A struct sessions_args
static const struct opt sessions_opts[] = {
    {"db", 0, OPT_PATH(A, db), "FILE", "the archive"},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "one array of objects with the keys id, start_utc_s, duration_s, vehicle, source, name, "
     "state, samples (null where unknown)"},
};
#undef A

const struct opt_cmd cmd_sessions_opts = {
    "sessions", sessions_opts, OPT_N(sessions_opts),
    SESSIONS_USAGE "\n"
    "One line per session of the archive, tab-separated: id, start (UTC epoch s when known, "
    "else -), duration ('open' while open; followed by the state when it is not complete: "
    "'1872 s interrupted'), vehicle, source, name.\n"
    "State: open (being written), complete, truncated (the archive was full: some rows were "
    "not stored), interrupted (SIGINT, SIGTERM, kill -9 or a power cut: its extent and summary "
    "come from the rows it holds), deleting (retention is deleting it).\n\n",
    "Exit status: 0; 1 when FILE is not an evtelem archive (another application's database, a "
    "newer schema, not SQLite), is damaged, or a read fails part way (the list printed is then "
    "incomplete); 2 usage.\n",
    NULL};

int cmd_sessions(int argc, char **argv)
{
    struct sessions_args a = {0};
    sqlite3 *db;
    sqlite3_stmt *q;
    const char *path;
    char err[1024];
    int rc, json, first, n = 0, has_state;

    if ((rc = opts_parse(&cmd_sessions_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    if (first < argc) {
        fprintf(stderr, "evtelem sessions: unexpected '%s'\n%s", argv[first], SESSIONS_USAGE);
        return 2;
    }
    path = a.db;
    json = a.json;
    if (!path) {
        fputs(SESSIONS_USAGE, stderr);
        return 2;
    }
    if (archive_open_ro(path, &db, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem sessions: %s\n", err);
        return 1;
    }
    /* an archive before schema 3 has no state: its sessions are open or closed */
    has_state = sqlite3_prepare_v2(db, "SELECT state FROM sessions", -1, &q, NULL) == SQLITE_OK;
    sqlite3_finalize(q);
    if (sqlite3_prepare_v2(db,
                           has_state
                               ? "SELECT id, start_utc_s, (end_mono_ns - start_mono_ns) / 1e9, "
                                 "vehicle, source, name, state, (SELECT count(*) FROM samples "
                                 "WHERE session = sessions.id) FROM sessions ORDER BY id"
                               : "SELECT id, start_utc_s, (end_mono_ns - start_mono_ns) / 1e9, "
                                 "vehicle, source, name, CASE WHEN end_mono_ns IS NULL THEN "
                                 "'open' ELSE 'complete' END, (SELECT count(*) FROM samples "
                                 "WHERE session = sessions.id) FROM sessions ORDER BY id",
                           -1, &q, NULL) != SQLITE_OK) {
        fprintf(stderr, "evtelem sessions: %s: %s\n", path, sqlite3_errmsg(db));
        sqlite3_close(db);
        return 1;
    }
    if (json)
        putchar('[');
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        const char *name = sqlite3_column_type(q, 5) != SQLITE_NULL
                               ? (const char *)sqlite3_column_text(q, 5) : NULL;
        if (json) {
            printf("%s\n  {\"id\": %lld, \"start_utc_s\": ", n++ ? "," : "",
                   (long long)sqlite3_column_int64(q, 0));
            for (int c = 1; c <= 2; c++) {
                if (sqlite3_column_type(q, c) != SQLITE_NULL)
                    printf(c == 1 ? "%.3f" : "%.1f", sqlite3_column_double(q, c));
                else
                    fputs("null", stdout);
                fputs(c == 1 ? ", \"duration_s\": " : ", \"vehicle\": ", stdout);
            }
            out_json_str(stdout, (const char *)sqlite3_column_text(q, 3));
            fputs(", \"source\": ", stdout);
            out_json_str(stdout, (const char *)sqlite3_column_text(q, 4));
            fputs(", \"name\": ", stdout);
            if (name)
                out_json_str(stdout, name);
            else
                fputs("null", stdout);
            fputs(", \"state\": ", stdout);
            out_json_str(stdout, (const char *)sqlite3_column_text(q, 6));
            printf(", \"samples\": %lld}", (long long)sqlite3_column_int64(q, 7));
            continue;
        }
        char vehicle[256], source[4200], shown[400];
        printf("%lld", (long long)sqlite3_column_int64(q, 0));
        if (sqlite3_column_type(q, 1) != SQLITE_NULL)
            printf("\t%.0f", sqlite3_column_double(q, 1));
        else
            printf("\t-");
        /* the state where "open" always was, after the duration when it is not complete:
         * the columns (and a complete session's line) stay as they were */
        if (sqlite3_column_type(q, 2) == SQLITE_NULL)
            printf("\topen");
        else if (strcmp((const char *)sqlite3_column_text(q, 6), "complete") == 0)
            printf("\t%.0f s", sqlite3_column_double(q, 2));
        else
            printf("\t%.0f s %s", sqlite3_column_double(q, 2),
                   (const char *)sqlite3_column_text(q, 6));
        /* a name is whatever its writer gave: no escape sequence reaches the terminal */
        printf("\t%s\t%s\t%s\n",
               out_text_safe(vehicle, sizeof(vehicle), (const char *)sqlite3_column_text(q, 3)),
               out_text_safe(source, sizeof(source), (const char *)sqlite3_column_text(q, 4)),
               out_text_safe(shown, sizeof(shown), name ? name : ""));
    }
    if (json)
        puts(n ? "\n]" : "]");
    if (rc != SQLITE_DONE) /* a read error part way: the list above is not the whole archive */
        fprintf(stderr, "evtelem sessions: %s: reading the sessions: %s\n", path,
                sqlite3_errmsg(db));
    sqlite3_finalize(q);
    sqlite3_close(db);
    return rc == SQLITE_DONE ? 0 : 1;
}
