/* export: sessions of the archive as CSV, the thesis's comparison format, or GPX; and the
 * comparison rows in memory for `evtelem residual --db`. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "archive.h"
#include "drive.h"
#include "export.h"
#include "exportfmt.h"
#include "frames.h"

/* One-second means of the aligned samples joined with the model outputs. */
static const char *second_sql =
    "SELECT CAST((s.mono_ns - (SELECT start_mono_ns FROM sessions WHERE id = ?1)) / 1000000000 AS "
    "INTEGER) AS sec, avg(s.speed_mps), avg(s.elevation_m), avg(s.pack_v), avg(s.pack_a), "
    "avg(s.power_kw), max(s.energy_kwh), avg(s.soc_pct), avg(m.soc_measured_current_pct), "
    "avg(s.lat), avg(s.lon), min(s.utc_s) "
    "FROM samples s LEFT JOIN model m ON m.session = s.session AND m.mono_ns = s.mono_ns "
    "WHERE s.session = ?1 GROUP BY sec ORDER BY sec";

/* 1 if the session exists, 0 if not, -1 on a database error (message in err). */
static int session_check(sqlite3 *db, int64_t session, char *err, size_t len)
{
    sqlite3_stmt *q;
    int rc;
    if (sqlite3_prepare_v2(db, "SELECT 1 FROM sessions WHERE id = ?", -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s", sqlite3_errmsg(db));
        return -1;
    }
    sqlite3_bind_int64(q, 1, session);
    rc = sqlite3_step(q);
    sqlite3_finalize(q);
    if (rc == SQLITE_ROW)
        return 1;
    if (rc == SQLITE_DONE) {
        snprintf(err, len, "no session %lld in the archive", (long long)session);
        return 0;
    }
    snprintf(err, len, "%s", sqlite3_errmsg(db));
    return -1;
}

static double col(sqlite3_stmt *q, int i)
{
    return sqlite3_column_type(q, i) == SQLITE_NULL ? (double)NAN : sqlite3_column_double(q, i);
}

/* Calls fn for every second; fills speed/elev gaps by holding the last value. */
typedef int (*second_fn)(void *ctx, const struct export_second *s);

static int each_second(sqlite3 *db, int64_t session, second_fn fn, void *ctx, char *err,
                       size_t len)
{
    sqlite3_stmt *q;
    struct export_second last = {0};
    int rc;

    if (session_check(db, session, err, len) != 1)
        return -1;
    if (sqlite3_prepare_v2(db, second_sql, -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s", sqlite3_errmsg(db));
        return -1;
    }
    sqlite3_bind_int64(q, 1, session);
    last.elev_m = NAN;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        struct export_second s;
        s.sec = (long)sqlite3_column_int64(q, 0);
        s.speed_mps = col(q, 1);
        s.elev_m = col(q, 2);
        s.pack_v = col(q, 3);
        s.pack_a = col(q, 4);
        s.power_kw = col(q, 5);
        s.energy_kwh = col(q, 6);
        s.soc_pct = isfinite(col(q, 7)) ? col(q, 7) : col(q, 8);
        s.lat = col(q, 9);
        s.lon = col(q, 10);
        s.utc_s = col(q, 11);
        if (!isfinite(s.speed_mps))
            s.speed_mps = 0.0; /* not measured: no driving is made up across a gap */
        if (!isfinite(s.elev_m))
            s.elev_m = last.elev_m;
        last = s;
        if (fn(ctx, &s) != 0)
            break;
    }
    sqlite3_finalize(q);
    if (rc != SQLITE_ROW && rc != SQLITE_DONE) {
        snprintf(err, len, "%s", sqlite3_errmsg(db));
        return -1;
    }
    return 0;
}

static int cmp_row(void *ctx, const struct export_second *s)
{
    exportfmt_cmp_row(ctx, s);
    return 0;
}

static int gpx_point(void *ctx, const struct export_second *s)
{
    exportfmt_gpx_point(ctx, s);
    return 0;
}

static int write_csv(sqlite3 *db, int64_t session, FILE *f, char *err, size_t len)
{
    sqlite3_stmt *q;
    int rc, cols;

    if (session_check(db, session, err, len) != 1)
        return -1;
    if (sqlite3_prepare_v2(db,
                           "SELECT s.*, m.power_kw AS model_power_kw, m.current_a AS model_current_a, "
                           "m.energy_kwh AS model_energy_kwh, m.soc_pct AS model_soc_pct, "
                           "m.soc_measured_current_pct, m.range_km AS model_range_km, m.residual_kw, "
                           "m.residual_mean_kw, m.residual_sd_kw FROM samples s LEFT JOIN model m "
                           "ON m.session = s.session AND m.mono_ns = s.mono_ns WHERE s.session = ? "
                           "ORDER BY s.mono_ns",
                           -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s", sqlite3_errmsg(db));
        return -1;
    }
    sqlite3_bind_int64(q, 1, session);
    cols = sqlite3_column_count(q);
    for (int i = 1; i < cols; i++) /* without the session column */
        fprintf(f, "%s%s", i > 1 ? "," : "", sqlite3_column_name(q, i));
    fputc('\n', f);
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        for (int i = 1; i < cols; i++) {
            if (i > 1)
                fputc(',', f);
            if (sqlite3_column_type(q, i) == SQLITE_INTEGER)
                fprintf(f, "%lld", (long long)sqlite3_column_int64(q, i));
            else if (sqlite3_column_type(q, i) != SQLITE_NULL)
                fprintf(f, "%.15g", sqlite3_column_double(q, i));
        }
        fputc('\n', f);
    }
    sqlite3_finalize(q);
    if (rc != SQLITE_DONE) {
        snprintf(err, len, "%s", sqlite3_errmsg(db));
        return -1;
    }
    return 0;
}

int export_exists(const char *db_path, int64_t session, char *err, size_t len)
{
    sqlite3 *db;
    int rc;
    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    rc = session_check(db, session, err, len);
    sqlite3_close(db);
    return rc == 1 ? 0 : -1;
}

int export_session_profile(const char *db_path, int64_t session, char *profile, size_t plen,
                           char **sets_text, char *err, size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *q = NULL;
    int rc = -1, has_sets;

    *sets_text = NULL;
    profile[0] = '\0';
    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (session_check(db, session, err, len) != 1)
        goto out;
    /* profile_sets arrived with schema version 2 */
    has_sets = sqlite3_prepare_v2(db, "SELECT profile_sets FROM sessions LIMIT 0", -1, &q, NULL) ==
               SQLITE_OK;
    sqlite3_finalize(q);
    q = NULL;
    if (sqlite3_prepare_v2(db, has_sets ? "SELECT profile, profile_sets FROM sessions WHERE id = ?"
                                        : "SELECT profile, NULL FROM sessions WHERE id = ?",
                           -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", db_path, sqlite3_errmsg(db));
        goto out;
    }
    sqlite3_bind_int64(q, 1, session);
    if (sqlite3_step(q) == SQLITE_ROW) {
        const unsigned char *pr = sqlite3_column_text(q, 0), *st = sqlite3_column_text(q, 1);
        snprintf(profile, plen, "%s", pr ? (const char *)pr : "");
        if (st && !(*sets_text = strdup((const char *)st))) {
            snprintf(err, len, "out of memory");
            goto out;
        }
        rc = 0;
    } else
        snprintf(err, len, "%s: no session %lld", db_path, (long long)session);
out:
    sqlite3_finalize(q);
    sqlite3_close(db);
    return rc;
}

int export_session(const char *db_path, int64_t session, enum export_format fmt, FILE *f,
                   char *err, size_t len)
{
    sqlite3 *db;
    int rc = -1;

    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (session_check(db, session, err, len) != 1) {
        sqlite3_close(db);
        return -1;
    }
    switch (fmt) {
    case EXPORT_CSV:
        rc = write_csv(db, session, f, err, len);
        break;
    case EXPORT_COMPARISON: {
        struct exportfmt_cmp c;
        exportfmt_cmp_begin(&c, f, (long long)session, db_path);
        rc = each_second(db, session, cmp_row, &c, err, len);
        break;
    }
    case EXPORT_GPX:
        exportfmt_gpx_begin(f, (long long)session);
        rc = each_second(db, session, gpx_point, f, err, len);
        exportfmt_gpx_end(f);
        break;
    }
    {
        int werr = errno; /* the failed write's, before sqlite3_close can change it */
        sqlite3_close(db);
        if (rc == 0 && ferror(f)) {
            snprintf(err, len, "write failed: %s", strerror(werr));
            rc = -1;
        }
    }
    return rc;
}

/* --- xlsx --- */

static int xl_row(void *ctx, const struct export_second *s)
{
    exportfmt_xlsx_row(ctx, s);
    return 0;
}

int export_xlsx(const char *db_path, int64_t session, const char *xlsx_path, char *err,
                size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    struct exportfmt_xlsx *x;
    struct exportfmt_info info, *have = NULL;
    int rc;

    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (session_check(db, session, err, len) != 1) {
        sqlite3_close(db);
        return -1;
    }
    q = NULL;
    if (sqlite3_prepare_v2(db, "SELECT vehicle, source, start_utc_s, (end_mono_ns - start_mono_ns) "
                               "/ 1e9, summary FROM sessions WHERE id = ?",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_int64(q, 1, session);
        if (sqlite3_step(q) == SQLITE_ROW) {
            info.vehicle = (const char *)sqlite3_column_text(q, 0);
            info.source = (const char *)sqlite3_column_text(q, 1);
            info.start_utc_s = col(q, 2);
            info.duration_s = col(q, 3);
            info.summary = (const char *)sqlite3_column_text(q, 4);
            have = &info;
        }
    }
    x = exportfmt_xlsx_begin(xlsx_path, (long long)session, have, err, len);
    sqlite3_finalize(q); /* after begin: info's strings are the statement's */
    if (!x) {
        sqlite3_close(db);
        return -1;
    }
    rc = each_second(db, session, xl_row, x, err, len);
    sqlite3_close(db);
    {
        char werr[640];
        if (exportfmt_xlsx_end(x, werr, sizeof(werr)) != 0 && rc == 0) {
            snprintf(err, len, "%s", werr);
            rc = -1;
        }
    }
    return rc;
}

int export_candump(const char *db_path, int64_t session, double from_s, double to_s,
                   const uint32_t *keys, size_t n_keys, FILE *f, long *written, long *blocks,
                   char *err, size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    struct frames_reader *r = NULL;
    int64_t start = 0, from, to;
    long n = 0;
    int rc = -1, k, w;

    if (written)
        *written = 0;
    if (blocks)
        *blocks = 0;
    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (session_check(db, session, err, len) != 1)
        goto out;
    if (sqlite3_prepare_v2(db, "SELECT start_mono_ns FROM sessions WHERE id = ?", -1, &q, NULL) ==
        SQLITE_OK) {
        sqlite3_bind_int64(q, 1, session);
        if (sqlite3_step(q) == SQLITE_ROW)
            start = sqlite3_column_int64(q, 0);
        sqlite3_finalize(q);
    }
    /* seconds since the session's start, onto its timeline; beyond +-2^62 ns: unbounded */
    from = isfinite(from_s) && fabs(from_s) < 4.6e9 ? start + (int64_t)llround(from_s * 1e9)
                                                    : INT64_MIN;
    to = isfinite(to_s) && fabs(to_s) < 4.6e9 ? start + (int64_t)llround(to_s * 1e9) : INT64_MAX;
    if (frames_read_open(&r, db, session, from, to, keys, n_keys, err, len) != 0)
        goto named;
    for (;;) {
        fb_frame fr;
        cd_line l;
        char line[256];
        if ((k = frames_read_next(r, &fr, err, len)) < 0)
            goto named;
        if (k == 0)
            break;
        fb_line(&fr, &l);
        if ((w = cd_format_line(&l, line, sizeof(line) - 1)) < 0) {
            snprintf(err, len, "session %lld: a frame at %lld ns cannot be written as a candump "
                     "line", (long long)session, (long long)fr.t_ns);
            goto out;
        }
        line[w] = '\n';
        fwrite(line, 1, (size_t)w + 1, f);
        n++;
    }
    if (ferror(f)) {
        snprintf(err, len, "write failed: %s", strerror(errno));
        goto out;
    }
    rc = 0;
    goto out;
named: { /* the reader's message, with the file */
        char m[1024];
        snprintf(m, sizeof(m), "%s", err);
        snprintf(err, len, "%s: %s", db_path, m);
    }
out:
    if (written)
        *written = n;
    if (blocks && r)
        *blocks = frames_read_blocks(r);
    frames_read_close(r);
    sqlite3_close(db);
    return rc;
}

int export_session_state(const char *db_path, int64_t session, char *state, size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    int rc = -1;

    snprintf(state, len, "complete"); /* before schema 3: closed sessions had no state */
    if (sqlite3_open_v2(db_path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        sqlite3_close(db);
        return -1;
    }
    if (sqlite3_prepare_v2(db, "SELECT state FROM sessions WHERE id = ?", -1, &q, NULL) ==
        SQLITE_OK) {
        sqlite3_bind_int64(q, 1, session);
        if (sqlite3_step(q) == SQLITE_ROW) {
            snprintf(state, len, "%s", (const char *)sqlite3_column_text(q, 0));
            rc = 0;
        }
        sqlite3_finalize(q);
    } else
        rc = 0;
    sqlite3_close(db);
    return rc;
}

void export_warn_state(const char *prog, const char *db_path, int64_t session)
{
    char state[32];
    if (export_session_state(db_path, session, state, sizeof(state)) != 0 ||
        strcmp(state, "complete") == 0)
        return;
    fprintf(stderr, "%s: warning: session %lld is %s: %s\n", prog, (long long)session, state,
            strcmp(state, "interrupted") == 0
                ? "its recording was cut short (SIGINT, SIGTERM, kill -9 or a power cut); its "
                  "rows end where it stopped"
            : strcmp(state, "truncated") == 0
                ? "the archive was full and some of its rows were not stored"
            : strcmp(state, "open") == 0 ? "it is still being written"
                                         : "retention is deleting it");
}

/* --- a session as a drive --- */

int drive_read_db(struct drive *dr, const char *db_path, int64_t session, char *err,
                  size_t len)
{
    return drive_read_db_from(dr, db_path, session, INT64_MIN, 0, err, len);
}

int drive_read_db_from(struct drive *dr, const char *db_path, int64_t session,
                       int64_t from_mono_ns, int own, char *err, size_t len)
{
    const struct drive_column *m = drive_archive_columns;
    const int nm = DRIVE_ARCHIVE_NCOLUMNS;
    char sql[1024], source[sizeof(dr->source)];
    size_t k;
    sqlite3 *db = NULL;
    sqlite3_stmt *q = NULL;
    struct drive_rows *w = NULL;
    int present[DRV_COUNT] = {0}, step, ok = 0, has_aux;
    double bin_s = 1.0;

    memset(dr, 0, sizeof(*dr));
    snprintf(source, sizeof(source), "%.500s session %lld", db_path, (long long)session);
    if (own) {
        if (sqlite3_open_v2(db_path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
            snprintf(err, len, "%s: %s", db_path, db ? sqlite3_errmsg(db) : "out of memory");
            sqlite3_close(db);
            return -1;
        }
    } else if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (sqlite3_prepare_v2(db, "SELECT 1 FROM sessions WHERE id = ?", -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", db_path, sqlite3_errmsg(db));
        sqlite3_close(db);
        return -1;
    }
    sqlite3_bind_int64(q, 1, session);
    step = sqlite3_step(q);
    sqlite3_finalize(q);
    q = NULL;
    if (step != SQLITE_ROW) {
        snprintf(err, len, "%s: no session %lld in the archive", db_path, (long long)session);
        sqlite3_close(db);
        return -1;
    }
    /* the archive's grid (10 Hz by default): the model then runs on the very rows shadow
     * mode ran on, so the two agree on the session's energy */
    if (sqlite3_prepare_v2(db, "SELECT mono_ns FROM samples WHERE session = ?1 AND mono_ns >= ?2 "
                               "ORDER BY mono_ns LIMIT 200", -1, &q, NULL) == SQLITE_OK) {
        int64_t prev = 0, best = 0;
        int first = 1;
        sqlite3_bind_int64(q, 1, session);
        sqlite3_bind_int64(q, 2, from_mono_ns);
        while (sqlite3_step(q) == SQLITE_ROW) {
            int64_t t = sqlite3_column_int64(q, 0);
            if (!first && t > prev && (best == 0 || t - prev < best))
                best = t - prev;
            prev = t;
            first = 0;
        }
        if (best >= 10000000 && best <= 1000000000) /* 1 to 100 Hz */
            bin_s = (double)llround((double)best / 1e6) / 1e3;
    }
    sqlite3_finalize(q);
    q = NULL;
    /* schema 4's measured accessory load, where the archive has it (the central archive's
     * columns, drive_archive_columns, do not) */
    has_aux = sqlite3_prepare_v2(db, "SELECT aux_kw FROM samples LIMIT 0", -1, &q, NULL) ==
              SQLITE_OK;
    sqlite3_finalize(q);
    q = NULL;
    k = (size_t)snprintf(sql, sizeof(sql), "SELECT mono_ns");
    for (int i = 0; i < nm; i++)
        k += (size_t)snprintf(sql + k, sizeof(sql) - k, ", %s", m[i].col);
    k += (size_t)snprintf(sql + k, sizeof(sql) - k, "%s", has_aux ? ", aux_kw" : "");
    snprintf(sql + k, sizeof(sql) - k, " FROM samples WHERE session = ?1 AND mono_ns >= ?2 ORDER "
                                       "BY mono_ns");
    if (sqlite3_prepare_v2(db, sql, -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", db_path, sqlite3_errmsg(db));
        sqlite3_close(db);
        return -1;
    }
    sqlite3_bind_int64(q, 1, session);
    sqlite3_bind_int64(q, 2, from_mono_ns);
    for (int i = 0; i < nm; i++)
        present[m[i].ch] = 1;
    present[DRV_AUX] = has_aux;
    if (!(w = drive_rows_begin(dr, source, bin_s, present))) {
        snprintf(err, len, "%s: out of memory", source);
        sqlite3_finalize(q);
        sqlite3_close(db);
        return -1;
    }
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        double v[DRV_COUNT], t = (double)sqlite3_column_int64(q, 0) / 1e9;
        for (int c = 0; c < DRV_COUNT; c++)
            v[c] = (double)NAN;
        for (int i = 0; i < nm; i++)
            if (sqlite3_column_type(q, i + 1) != SQLITE_NULL)
                v[m[i].ch] = sqlite3_column_double(q, i + 1) * m[i].scale;
        if (has_aux && sqlite3_column_type(q, nm + 1) != SQLITE_NULL)
            v[DRV_AUX] = sqlite3_column_double(q, nm + 1) * 1000.0; /* kW to W */
        if (drive_rows_push(w, t, v) != 0)
            break;
    }
    ok = step == SQLITE_DONE;
    if (!ok && step != SQLITE_ROW) /* a failed read; a failed push is drive_rows_end's to say */
        snprintf(err, len, "%s: %s", db_path, sqlite3_errmsg(db));
    sqlite3_finalize(q);
    sqlite3_close(db);
    return drive_rows_end(w, ok, err, len);
}
