/* export: sessions of the archive as CSV, the thesis's comparison format, or GPX; and the
 * comparison rows in memory for `evtelem residual --db`. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "archive.h"
#include "civil.h"
#include "export.h"
#include "units.h"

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
struct second {
    long sec;
    double speed_mps, elev_m, pack_v, pack_a, power_kw, energy_kwh, soc_pct, lat, lon, utc_s;
};

typedef int (*second_fn)(void *ctx, const struct second *s);

static int each_second(sqlite3 *db, int64_t session, second_fn fn, void *ctx, char *err,
                       size_t len)
{
    sqlite3_stmt *q;
    struct second last = {0};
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
        struct second s;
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

struct cmp_ctx {
    FILE *f;
    double dist_mi, prev_v;
    int first;
};

static double or0(double x)
{
    return isfinite(x) ? x : 0.0;
}

static int write_comparison(void *ctx, const struct second *s)
{
    struct cmp_ctx *c = ctx;
    if (!c->first)
        c->dist_mi += 0.5 * (s->speed_mps + c->prev_v) / EV_MI_TO_M;
    c->first = 0;
    c->prev_v = s->speed_mps;
    /* the thesis's Figure 5: discharge current and power negative */
    fprintf(c->f, "%.3f\t%.1f\t%.4f\t%.2f\t%.2f\t%.2f\t%.3f\t%.4f\n", s->speed_mps / EV_MPH_TO_MPS,
            or0(s->elev_m), c->dist_mi, or0(s->soc_pct), or0(s->pack_v), -or0(s->pack_a),
            -or0(s->power_kw), or0(s->energy_kwh));
    return 0;
}

static int write_gpx(void *ctx, const struct second *s)
{
    FILE *f = ctx;
    if (!isfinite(s->lat) || !isfinite(s->lon))
        return 0;
    fprintf(f, "<trkpt lat=\"%.7f\" lon=\"%.7f\">", s->lat, s->lon);
    if (isfinite(s->elev_m))
        fprintf(f, "<ele>%.1f</ele>", s->elev_m);
    if (isfinite(s->utc_s)) {
        long long t = llround(s->utc_s); /* the second's first fix, to the nearest second */
        long long rem = t % 86400;
        int64_t y;
        unsigned m, d;
        civil_from_days(t / 86400, &y, &m, &d);
        fprintf(f, "<time>%04lld-%02u-%02uT%02lld:%02lld:%02lldZ</time>", (long long)y, m, d,
                rem / 3600, rem / 60 % 60, rem % 60);
    }
    fputs("</trkpt>\n", f);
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
        struct cmp_ctx c = {f, 0.0, 0.0, 1};
        fprintf(f, "# evtelem export: session %lld of %s, 1 Hz (the thesis's comparison format, "
                   "ch. 5 section 3.2)\nspeed_mph\televation_m\tdistance_mi\tsoc_pct\tvoltage_v\t"
                   "current_a\tpower_kw\tenergy_kwh\n",
                (long long)session, db_path);
        rc = each_second(db, session, write_comparison, &c, err, len);
        break;
    }
    case EXPORT_GPX:
        fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<gpx version=\"1.1\" "
                   "creator=\"evtelem\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n<trk><name>"
                   "session %lld</name><trkseg>\n",
                (long long)session);
        rc = each_second(db, session, write_gpx, f, err, len);
        fputs("</trkseg></trk>\n</gpx>\n", f);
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
#include <xlsxwriter.h>

struct xl_ctx {
    lxw_worksheet *ws;
    lxw_row_t row;
    double dist_mi, prev_v;
};

static int xl_row(void *ctx, const struct second *s)
{
    struct xl_ctx *c = ctx;
    const double v[] = {(double)s->sec, s->speed_mps / EV_MPH_TO_MPS, s->elev_m, 0.0, s->soc_pct,
                        s->pack_v, s->pack_a, s->power_kw, s->energy_kwh, s->lat, s->lon};
    if (c->row > 1)
        c->dist_mi += 0.5 * (s->speed_mps + c->prev_v) / EV_MI_TO_M;
    c->prev_v = s->speed_mps;
    for (lxw_col_t k = 0; k < sizeof(v) / sizeof(v[0]); k++) { // NOLINT(bugprone-too-small-loop-variable): 11
        double x = k == 3 ? c->dist_mi : v[k];
        if (isfinite(x))
            worksheet_write_number(c->ws, c->row, k, x, NULL);
    }
    c->row++;
    return 0;
}

int export_xlsx(const char *db_path, int64_t session, const char *xlsx_path, char *err,
                size_t len)
{
    static const char *heads[] = {"time [s]", "speed [mph]", "elevation [m]", "distance [mi]",
                                  "SOC [%]", "voltage [V]", "current [A]", "power [kW]",
                                  "energy [kWh]", "latitude", "longitude"};
    sqlite3 *db;
    sqlite3_stmt *q;
    lxw_workbook *wb;
    lxw_worksheet *res, *ts;
    lxw_format *bold;
    struct xl_ctx c = {0};
    int rc;

    if (archive_open_ro(db_path, &db, err, len) != 0)
        return -1;
    if (session_check(db, session, err, len) != 1) {
        sqlite3_close(db);
        return -1;
    }
    wb = workbook_new(xlsx_path);
    if (!wb) {
        snprintf(err, len, "%s: cannot create the workbook", xlsx_path);
        sqlite3_close(db);
        return -1;
    }
    bold = workbook_add_format(wb);
    format_set_bold(bold);
    res = workbook_add_worksheet(wb, "Results");
    ts = workbook_add_worksheet(wb, "Time series");
    worksheet_write_string(res, 0, 0, "Session", bold);
    worksheet_write_number(res, 0, 1, (double)session, NULL);
    if (sqlite3_prepare_v2(db, "SELECT vehicle, source, start_utc_s, (end_mono_ns - start_mono_ns) "
                               "/ 1e9, summary FROM sessions WHERE id = ?",
                           -1, &q, NULL) == SQLITE_OK) {
        sqlite3_bind_int64(q, 1, session);
        if (sqlite3_step(q) == SQLITE_ROW) {
            const char *summary = (const char *)sqlite3_column_text(q, 4);
            lxw_row_t r = 5;
            worksheet_write_string(res, 1, 0, "Vehicle", bold);
            worksheet_write_string(res, 1, 1, (const char *)sqlite3_column_text(q, 0), NULL);
            worksheet_write_string(res, 2, 0, "Source", bold);
            worksheet_write_string(res, 2, 1, (const char *)sqlite3_column_text(q, 1), NULL);
            worksheet_write_string(res, 3, 0, "Start [UTC epoch s]", bold);
            if (sqlite3_column_type(q, 2) != SQLITE_NULL)
                worksheet_write_number(res, 3, 1, sqlite3_column_double(q, 2), NULL);
            worksheet_write_string(res, 4, 0, "Duration [s]", bold);
            if (sqlite3_column_type(q, 3) != SQLITE_NULL)
                worksheet_write_number(res, 4, 1, sqlite3_column_double(q, 3), NULL);
            /* the summary is a flat JSON object of numbers: one row per key */
            for (const char *p = summary; p && (p = strchr(p, '"'));) {
                const char *e = strchr(p + 1, '"');
                char key[64];
                double x;
                if (!e || (size_t)(e - p - 1) >= sizeof(key))
                    break;
                memcpy(key, p + 1, (size_t)(e - p - 1));
                key[e - p - 1] = '\0';
                if (sscanf(e + 1, " : %lf", &x) == 1) {
                    worksheet_write_string(res, r, 0, key, bold);
                    worksheet_write_number(res, r, 1, x, NULL);
                    r++;
                }
                p = e + 1;
            }
        }
        sqlite3_finalize(q);
    }
    worksheet_set_column(res, 0, 0, 24, NULL);
    for (lxw_col_t k = 0; k < sizeof(heads) / sizeof(heads[0]); k++) // NOLINT(bugprone-too-small-loop-variable): 11
        worksheet_write_string(ts, 0, k, heads[k], bold);
    c.ws = ts;
    c.row = 1;
    rc = each_second(db, session, xl_row, &c, err, len);
    sqlite3_close(db);
    if (workbook_close(wb) != LXW_NO_ERROR && rc == 0) {
        snprintf(err, len, "%s: writing the workbook failed", xlsx_path);
        rc = -1;
    }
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
