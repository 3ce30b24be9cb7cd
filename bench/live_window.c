/* live_window: the cost of evtelemd's live analysis (daemon/evtelemd.c live_effect: the
 * session's rows read through drive_read_db_from, drive_finish, ev_loop_analyze), on a session
 * of an archive, whole and with [residual] window_s: what one turn of the daemon's loop spends
 * when the analysis comes due. Prints seconds (CPU and wall, the best of 3); never fails on time.
 * Usage: live_window DB SESSION PROFILE [WINDOW_S ...] */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include <sqlite3.h>

#include "drive.h"
#include "export.h"
#include "loop.h"
#include "profile.h"

static double clock_s(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* The session's last row, from the archive (SQL of our own). */
static int64_t last_ns(const char *db_path, int64_t session)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    int64_t t = 0;
    if (sqlite3_open_v2(db_path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK)
        return 0;
    if (sqlite3_prepare_v2(db, "SELECT max(mono_ns) FROM samples WHERE session = ?", -1, &q,
                           NULL) == SQLITE_OK) {
        sqlite3_bind_int64(q, 1, session);
        if (sqlite3_step(q) == SQLITE_ROW)
            t = sqlite3_column_int64(q, 0);
        sqlite3_finalize(q);
    }
    sqlite3_close(db);
    return t;
}

/* One analysis as the daemon runs it; *rows gets the rows read. Returns 0 or -1. */
static int once(const struct ev_vehicle *v, const char *db, int64_t session, int64_t from,
                size_t *rows)
{
    static struct ev_loop_report rep;
    struct ev_loop_drive_report per;
    struct ev_loop_opts lo;
    struct drive dr;
    char err[700];
    int rc;
    if (drive_read_db_from(&dr, db, session, from, 1, err, sizeof(err)) != 0 ||
        drive_finish(&dr, 120.0, err, sizeof(err)) != 0) {
        fprintf(stderr, "live_window: %s\n", err);
        drive_free(&dr);
        return -1;
    }
    *rows = dr.n;
    ev_loop_defaults(&lo);
    rc = ev_loop_analyze(v, &dr.m, 1, &lo, &rep, &per);
    drive_free(&dr);
    return rc;
}

int main(int argc, char **argv)
{
    static struct ev_vehicle v;
    char err[512];
    int64_t session, end;

    if (argc < 4) {
        fprintf(stderr, "usage: live_window DB SESSION PROFILE [WINDOW_S ...]\n");
        return 2;
    }
    session = strtoll(argv[2], NULL, 10);
    if (profile_load(&v, argv[3], NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "live_window: %s\n", err);
        return 1;
    }
    end = last_ns(argv[1], session);
    printf("%-12s %10s %10s %10s\n", "window [s]", "rows", "cpu s", "wall s");
    for (int k = 4; k < argc; k++) { /* 0: the whole session */
        double w = strtod(argv[k], NULL), best_cpu = 1e9, best_wall = 1e9;
        int64_t from = w > 0.0 ? end - (int64_t)llround(w * 1e9) : INT64_MIN;
        size_t rows = 0;
        for (int r = 0; r < 3; r++) {
            double c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID), w0 = clock_s(CLOCK_MONOTONIC);
            if (once(&v, argv[1], session, from, &rows) != 0)
                return 1;
            best_cpu = fmin(best_cpu, clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0);
            best_wall = fmin(best_wall, clock_s(CLOCK_MONOTONIC) - w0);
        }
        printf("%-12s %10zu %10.3f %10.3f\n", w > 0.0 ? argv[k] : "whole", rows, best_cpu,
               best_wall);
    }
    return 0;
}
