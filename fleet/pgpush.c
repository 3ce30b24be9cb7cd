/* pgpush: the car's archive (SQLite) into evtelem_samples and evtelem_sessions (see pgpush.h). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libpq-fe.h>
#include <sqlite3.h>

#include "jsonscan.h"
#include "pgarchive.h"
#include "pgpush.h"

/* The columns after (vehicle_id, session, seq, ts, mono_ns): the car's samples, then its
 * model outputs under their central names. */
static const char *car_cols[] = {
    "s.utc_s", "s.speed_mps", "s.lat", "s.lon", "s.elevation_m", "s.grade", "s.heading_deg",
    "s.wind_u_mps", "s.wind_v_mps", "s.air_temp_c", "s.pressure_kpa", "s.pack_v", "s.pack_a",
    "s.power_kw", "s.energy_kwh", "s.soc_pct", "s.motor_rpm", "s.battery_temp_c",
    "m.power_kw", "m.current_a", "m.energy_kwh", "m.soc_pct", "m.soc_measured_current_pct",
    "m.range_km", "m.residual_kw", "m.residual_mean_kw", "m.residual_sd_kw"};
static const char *pg_cols[] = {
    "utc_s", "speed_mps", "lat", "lon", "elevation_m", "grade", "heading_deg", "wind_u_mps",
    "wind_v_mps", "air_temp_c", "pressure_kpa", "pack_v", "pack_a", "power_kw", "energy_kwh",
    "soc_pct", "motor_rpm", "battery_temp_c", "model_power_kw", "model_current_a",
    "model_energy_kwh", "model_soc_pct", "soc_measured_current_pct", "model_range_km",
    "residual_kw", "residual_mean_kw", "residual_sd_kw"};
#define NCOLS (sizeof(pg_cols) / sizeof(pg_cols[0]))

struct pusher {
    const struct push_opts *o;
    struct push_stats *st;
    sqlite3 *db;
    struct pga *pga;
    PGconn *pg;
    char *buf;
    size_t used, cap;
    char insert[2048];
};

static int pg_ok(PGresult *r)
{
    int s = PQresultStatus(r);
    return s == PGRES_COMMAND_OK || s == PGRES_TUPLES_OK;
}

static void pg_msg(PGconn *c, PGresult *r, char *err, size_t len)
{
    const char *m = r && PQresultErrorMessage(r)[0] ? PQresultErrorMessage(r) : PQerrorMessage(c);
    size_t k = strlen(m);
    while (k > 0 && m[k - 1] == '\n')
        k--;
    snprintf(err, len, "postgresql: %.*s", (int)k, m);
}

/* A query with text parameters; returns the result (the caller clears it) or NULL (err). */
static PGresult *q(struct pusher *p, const char *sql, int n, const char *const *v, char *err,
                   size_t len)
{
    PGresult *r = PQexecParams(p->pg, sql, n, NULL, v, NULL, NULL, 0);
    if (!pg_ok(r)) {
        pg_msg(p->pg, r, err, len);
        PQclear(r);
        return NULL;
    }
    return r;
}

/* A COPY field as text (escaped), or the row's own tabs and numbers (raw). */
static int put_text(struct pusher *p, const char *s)
{
    return pga_copy_text(&p->buf, &p->used, &p->cap, s, strlen(s));
}

static int put_raw(struct pusher *p, const char *s)
{
    size_t n = strlen(s);
    if (p->used + n > p->cap) {
        size_t nc = p->cap ? 2 * p->cap : 1 << 16;
        char *b;
        while (nc < p->used + n)
            nc *= 2;
        if (!(b = realloc(p->buf, nc)))
            return -1;
        p->buf = b;
        p->cap = nc;
    }
    memcpy(p->buf + p->used, s, n);
    p->used += n;
    return 0;
}

/* Sends the staged chunk in one transaction. */
static int send_chunk(struct pusher *p, char *err, size_t len)
{
    PGresult *r;
    int ok;
    if (p->used == 0)
        return 0;
    r = PQexec(p->pg, "BEGIN");
    ok = pg_ok(r);
    PQclear(r);
    if (!ok)
        goto fail;
    r = PQexec(p->pg, "COPY evtelem_stage_samples FROM STDIN");
    ok = PQresultStatus(r) == PGRES_COPY_IN;
    PQclear(r);
    if (!ok || PQputCopyData(p->pg, p->buf, (int)p->used) != 1 || PQputCopyEnd(p->pg, NULL) != 1)
        goto fail;
    while ((r = PQgetResult(p->pg))) {
        if (!pg_ok(r))
            ok = 0;
        if (!ok && !err[0])
            pg_msg(p->pg, r, err, len);
        PQclear(r);
    }
    if (!ok)
        goto fail;
    r = PQexec(p->pg, p->insert);
    ok = pg_ok(r);
    if (!ok)
        pg_msg(p->pg, r, err, len);
    PQclear(r);
    if (!ok)
        goto fail;
    r = PQexec(p->pg, "COMMIT");
    ok = pg_ok(r);
    if (!ok)
        pg_msg(p->pg, r, err, len);
    PQclear(r);
    if (!ok)
        return -1;
    p->used = 0;
    return 0;
fail:
    if (!err[0])
        pg_msg(p->pg, NULL, err, len);
    r = PQexec(p->pg, "ROLLBACK");
    PQclear(r);
    return -1;
}

struct car_session {
    int64_t id, start_mono_ns, end_mono_ns;
    double start_utc_s, end_utc_s;
    int open;
    const char *name, *vehicle, *profile, *source, *boot_id, *summary, *sets;
};

static const char *text_or_null(sqlite3_stmt *s, int i)
{
    return (const char *)sqlite3_column_text(s, i);
}

static double real_or_nan(sqlite3_stmt *s, int i)
{
    return sqlite3_column_type(s, i) == SQLITE_NULL ? (double)NAN : sqlite3_column_double(s, i);
}

static int64_t car_int(struct pusher *p, const char *sql, int64_t session)
{
    sqlite3_stmt *s;
    int64_t v = -1;
    if (sqlite3_prepare_v2(p->db, sql, -1, &s, NULL) != SQLITE_OK)
        return -1;
    sqlite3_bind_int64(s, 1, session);
    if (sqlite3_step(s) == SQLITE_ROW)
        v = sqlite3_column_type(s, 0) == SQLITE_NULL ? -2 : sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
    return v;
}

static void fmt_ts(char *b, size_t n, double utc_s)
{
    if (isfinite(utc_s))
        snprintf(b, n, "%.6f", utc_s);
    else
        b[0] = '\0';
}

/* The session's row in evtelem_sessions: made or completed (the collector may have made it
 * from the live messages; its summary is kept). */
static int push_meta(struct pusher *p, const char *vid, const struct car_session *cs, char *err,
                     size_t len)
{
    char id[32], st[32], en[32], su[32], eu[32];
    const char *summary = cs->summary;
    size_t off;
    const char *why;
    PGresult *r;
    if (summary && jsonscan_object(summary, strlen(summary), NULL, 0, &off, &why) != 0) {
        fprintf(stderr, "push: %s session %lld: the summary is not JSON (byte %zu: %s); not "
                        "copied\n", p->o->db_path, (long long)cs->id, off, why);
        summary = NULL;
    }
    snprintf(id, sizeof(id), "%lld", (long long)cs->id);
    snprintf(st, sizeof(st), "%lld", (long long)cs->start_mono_ns);
    snprintf(en, sizeof(en), "%lld", (long long)cs->end_mono_ns);
    fmt_ts(su, sizeof(su), cs->start_utc_s);
    fmt_ts(eu, sizeof(eu), cs->end_utc_s);
    {
        const char *v[] = {vid, id, summary, cs->name, cs->vehicle, cs->profile, cs->sets,
                           cs->source, cs->boot_id, st, cs->open ? NULL : en,
                           su[0] ? su : NULL, eu[0] ? eu : NULL};
        r = q(p,
              "INSERT INTO evtelem_sessions (vehicle_id, session, summary, name, vehicle, profile, "
              "profile_sets, source, boot_id, start_mono_ns, end_mono_ns, start_ts, end_ts) "
              "VALUES ($1, $2, $3::jsonb, $4, $5, $6, $7, $8, $9, $10, $11, "
              "to_timestamp($12::float8), to_timestamp($13::float8)) "
              "ON CONFLICT (vehicle_id, session) DO UPDATE SET "
              "summary = coalesce(evtelem_sessions.summary, EXCLUDED.summary), "
              "name = EXCLUDED.name, vehicle = EXCLUDED.vehicle, profile = EXCLUDED.profile, "
              "profile_sets = EXCLUDED.profile_sets, source = EXCLUDED.source, "
              "boot_id = EXCLUDED.boot_id, start_mono_ns = EXCLUDED.start_mono_ns, "
              "end_mono_ns = EXCLUDED.end_mono_ns, start_ts = EXCLUDED.start_ts, "
              "end_ts = coalesce(EXCLUDED.end_ts, evtelem_sessions.end_ts)",
              13, v, err, len);
    }
    if (!r)
        return -1;
    PQclear(r);
    return 0;
}

/* 1 and the value of a one-cell result, 0 when NULL or no row, -1 on error. */
static int central_int(struct pusher *p, const char *sql, const char *vid, int64_t session,
                       int64_t *v, char *err, size_t len)
{
    char id[32];
    const char *pv[] = {vid, id};
    PGresult *r;
    int got = 0;
    snprintf(id, sizeof(id), "%lld", (long long)session);
    if (!(r = q(p, sql, 2, pv, err, len)))
        return -1;
    if (PQntuples(r) == 1 && !PQgetisnull(r, 0, 0)) {
        *v = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
        got = 1;
    }
    PQclear(r);
    return got;
}

static void progress(struct pusher *p, int64_t session, long done, long total)
{
    if (p->o->progress)
        fprintf(stderr, "\rpush: session %lld: %ld of %ld rows", (long long)session, done, total);
}

static int same_text(const char *a, const char *b)
{
    return (!a && !b) || (a && b && strcmp(a, b) == 0);
}

/* 0 if the central archive's (vid, session) is this archive's session or unknown there; -1
 * (err) if it is another's: its recorded source or boot differ, or its first row does. */
static int same_session(struct pusher *p, const char *vid, const struct car_session *cs,
                        char *err, size_t len)
{
    char id[32];
    const char *pv[] = {vid, id};
    PGresult *r;
    sqlite3_stmt *s;
    int other = 0;

    snprintf(id, sizeof(id), "%lld", (long long)cs->id);
    if (!(r = q(p, "SELECT source, boot_id FROM evtelem_sessions WHERE vehicle_id = $1 AND "
                   "session = $2 AND source IS NOT NULL", 2, pv, err, len)))
        return -1;
    if (PQntuples(r) == 1)
        other = !same_text(PQgetvalue(r, 0, 0), cs->source ? cs->source : "") ||
                !same_text(PQgetisnull(r, 0, 1) ? NULL : PQgetvalue(r, 0, 1), cs->boot_id);
    PQclear(r);
    if (!other) {
        if (!(r = q(p, "SELECT mono_ns, speed_mps, pack_v, pack_a FROM evtelem_samples WHERE "
                       "vehicle_id = $1 AND session = $2 AND seq = 0", 2, pv, err, len)))
            return -1;
        if (PQntuples(r) == 1 &&
            sqlite3_prepare_v2(p->db, "SELECT mono_ns, speed_mps, pack_v, pack_a FROM samples "
                                      "WHERE session = ? ORDER BY mono_ns LIMIT 1",
                               -1, &s, NULL) == SQLITE_OK) {
            sqlite3_bind_int64(s, 1, cs->id);
            if (sqlite3_step(s) == SQLITE_ROW) {
                other = sqlite3_column_int64(s, 0) != strtoll(PQgetvalue(r, 0, 0), NULL, 10);
                for (int k = 1; k < 4 && !other; k++) /* pushed exactly (%.17g): equal or not */
                    other = (sqlite3_column_type(s, k) == SQLITE_NULL) != PQgetisnull(r, 0, k) ||
                            (!PQgetisnull(r, 0, k) &&
                             sqlite3_column_double(s, k) != strtod(PQgetvalue(r, 0, k), NULL));
            }
            sqlite3_finalize(s);
        }
        PQclear(r);
    }
    if (other)
        snprintf(err, len, "the central archive's %s session %lld comes from another archive "
                           "(its source, boot or first row differ from this one's): give this "
                           "car its own --vehicle-id", vid, (long long)cs->id);
    return other ? -1 : 0;
}

/* One session: metadata, then its rows after what the central archive already holds. */
static int push_session(struct pusher *p, const struct car_session *cs, char *err, size_t len)
{
    /* the MQTT default (publish.c): the id the car's snapshots and events arrive under */
    const char *vid = p->o->vehicle_id ? p->o->vehicle_id : "car";
    char sql[2048];
    sqlite3_stmt *s;
    int64_t car_rows, have = 0, max_seq = -1, from;
    long sent = 0, k = 0;
    int rc;

    car_rows = car_int(p, "SELECT count(*) FROM samples WHERE session = ?", cs->id);
    if (car_rows < 0) {
        snprintf(err, len, "%s: %s", p->o->db_path, sqlite3_errmsg(p->db));
        return -1;
    }
    /* the same (vehicle_id, session) from another archive (a new car.db restarts at 1) */
    if (same_session(p, vid, cs, err, len) != 0)
        return -1;
    if (push_meta(p, vid, cs, err, len) != 0)
        return -1;
    if (central_int(p, "SELECT count(*) FROM evtelem_samples WHERE vehicle_id = $1 AND "
                       "session = $2", vid, cs->id, &have, err, len) < 0 ||
        central_int(p, "SELECT max(seq) FROM evtelem_samples WHERE vehicle_id = $1 AND "
                       "session = $2", vid, cs->id, &max_seq, err, len) < 0)
        return -1;
    /* a prefix 0..max_seq is there: go on after it; otherwise all again (idempotent) */
    from = have == max_seq + 1 ? have : 0;
    {
        size_t o = 0;
        o += (size_t)snprintf(sql + o, sizeof(sql) - o, "SELECT s.mono_ns");
        for (size_t i = 0; i < NCOLS; i++)
            o += (size_t)snprintf(sql + o, sizeof(sql) - o, ", %s", car_cols[i]);
        snprintf(sql + o, sizeof(sql) - o,
                 " FROM samples s LEFT JOIN model m ON m.session = s.session AND m.mono_ns = "
                 "s.mono_ns WHERE s.session = ? ORDER BY s.mono_ns LIMIT -1 OFFSET ?");
    }
    if (sqlite3_prepare_v2(p->db, sql, -1, &s, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", p->o->db_path, sqlite3_errmsg(p->db));
        return -1;
    }
    sqlite3_bind_int64(s, 1, cs->id);
    sqlite3_bind_int64(s, 2, from);
    p->used = 0;
    {
        int64_t seq = from;
        char num[160], sess[32];
        snprintf(sess, sizeof(sess), "%lld", (long long)cs->id);
        while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
            int64_t mono = sqlite3_column_int64(s, 0);
            double utc = real_or_nan(s, 1), ts = isfinite(utc) ? utc : (double)mono / 1e9;
            int bad = 0;
            if (pga_partition(p->pga, "evtelem_samples", ts, err, len) != 0)
                break;
            snprintf(num, sizeof(num), "\t%s\t%lld\t%.6f\t%lld", sess, (long long)seq, ts,
                     (long long)mono);
            bad = put_text(p, vid) != 0 || put_raw(p, num) != 0;
            for (size_t i = 0; i < NCOLS && !bad; i++) {
                double x = real_or_nan(s, (int)i + 1);
                if (isfinite(x))
                    snprintf(num, sizeof(num), "\t%.17g", x); /* exact: the same double back */
                else
                    snprintf(num, sizeof(num), "\t\\N");
                bad = put_raw(p, num) != 0;
            }
            if (bad || put_raw(p, "\n") != 0) {
                snprintf(err, len, "out of memory");
                break;
            }
            seq++;
            if (++k % p->o->chunk_rows == 0) {
                if (send_chunk(p, err, len) != 0)
                    break;
                sent = k;
                progress(p, cs->id, (long)(from + k), (long)car_rows);
            }
        }
        if (rc == SQLITE_DONE && send_chunk(p, err, len) == 0)
            sent = k;
        else if (rc != SQLITE_DONE && rc != SQLITE_ROW)
            snprintf(err, len, "%s: %s", p->o->db_path, sqlite3_errmsg(p->db));
    }
    sqlite3_finalize(s);
    if (p->o->progress && k > 0)
        fputc('\n', stderr);
    p->st->rows_sent += sent;
    if (sent != k || rc != SQLITE_DONE)
        return -1;
    if (central_int(p, "SELECT count(*) FROM evtelem_samples WHERE vehicle_id = $1 AND "
                       "session = $2", vid, cs->id, &have, err, len) < 0)
        return -1;
    p->st->rows_central += have;
    p->st->rows_car += car_rows;
    if (have != car_rows) {
        snprintf(err, len, "%lld rows in the car's archive, %lld in the central archive after "
                           "the push", (long long)car_rows, (long long)have);
        return -1;
    }
    return 0;
}

int push_run(const struct push_opts *o, struct push_stats *st, FILE *out, char *err, size_t len)
{
    struct pusher p = {0};
    sqlite3_stmt *s = NULL;
    int has_sets, failed = 0, rc, n = 0;
    size_t off = 0;

    memset(st, 0, sizeof(*st));
    p.o = o;
    p.st = st;
    if (o->chunk_rows < 1) {
        snprintf(err, len, "push: bad chunk size");
        return -1;
    }
    if (sqlite3_open_v2(o->db_path, &p.db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", o->db_path, p.db ? sqlite3_errmsg(p.db) : "cannot open");
        sqlite3_close(p.db);
        return -1;
    }
    sqlite3_busy_timeout(p.db, 5000);
    /* profile_sets came with schema 2 of the car's archive */
    has_sets = sqlite3_prepare_v2(p.db, "SELECT profile_sets FROM sessions LIMIT 0", -1, &s,
                                  NULL) == SQLITE_OK;
    sqlite3_finalize(s);
    if (sqlite3_prepare_v2(p.db,
                           has_sets ? "SELECT id, name, vehicle, profile, source, boot_id, "
                                      "start_mono_ns, end_mono_ns, start_utc_s, end_utc_s, "
                                      "summary, profile_sets FROM sessions WHERE ?1 = 0 OR id = ?1 "
                                      "ORDER BY id"
                                    : "SELECT id, name, vehicle, profile, source, boot_id, "
                                      "start_mono_ns, end_mono_ns, start_utc_s, end_utc_s, "
                                      "summary, NULL FROM sessions WHERE ?1 = 0 OR id = ?1 "
                                      "ORDER BY id",
                           -1, &s, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: not an evtelem archive (%s)", o->db_path, sqlite3_errmsg(p.db));
        sqlite3_close(p.db);
        return -1;
    }
    sqlite3_bind_int64(s, 1, o->session);
    rc = pga_open(&p.pga, o->conninfo, err, len);
    if (rc != 0) {
        sqlite3_finalize(s);
        sqlite3_close(p.db);
        return -1;
    }
    p.pg = pga_conn(p.pga);
    off = (size_t)snprintf(p.insert, sizeof(p.insert),
                           "INSERT INTO evtelem_samples (vehicle_id, session, seq, ts, mono_ns");
    for (size_t i = 0; i < NCOLS; i++)
        off += (size_t)snprintf(p.insert + off, sizeof(p.insert) - off, ", %s", pg_cols[i]);
    off += (size_t)snprintf(p.insert + off, sizeof(p.insert) - off,
                            ") SELECT vehicle_id, session, seq, to_timestamp(ts), mono_ns");
    for (size_t i = 0; i < NCOLS; i++)
        off += (size_t)snprintf(p.insert + off, sizeof(p.insert) - off, ", %s", pg_cols[i]);
    snprintf(p.insert + off, sizeof(p.insert) - off,
             " FROM evtelem_stage_samples ON CONFLICT DO NOTHING");
    if (pga_exec(p.pga, "CREATE TEMP TABLE evtelem_stage_samples (LIKE evtelem_samples) "
                        "ON COMMIT DELETE ROWS", err, len) != 0 ||
        pga_exec(p.pga, "ALTER TABLE evtelem_stage_samples ALTER ts TYPE double precision "
                        "USING NULL", err, len) != 0) {
        sqlite3_finalize(s);
        sqlite3_close(p.db);
        pga_close(p.pga);
        return -1;
    }
    while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
        struct car_session cs = {0};
        char e[640] = "";
        long before = st->rows_sent;
        n++;
        cs.id = sqlite3_column_int64(s, 0);
        cs.name = text_or_null(s, 1);
        cs.vehicle = text_or_null(s, 2);
        cs.profile = text_or_null(s, 3);
        cs.source = text_or_null(s, 4);
        cs.boot_id = text_or_null(s, 5);
        cs.start_mono_ns = sqlite3_column_int64(s, 6);
        cs.open = sqlite3_column_type(s, 7) == SQLITE_NULL;
        cs.end_mono_ns = sqlite3_column_int64(s, 7);
        cs.start_utc_s = real_or_nan(s, 8);
        cs.end_utc_s = real_or_nan(s, 9);
        cs.summary = text_or_null(s, 10);
        cs.sets = text_or_null(s, 11);
        st->sessions++;
        if (push_session(&p, &cs, e, sizeof(e)) != 0) {
            fprintf(stderr, "push: %s session %lld: %s\n", o->db_path, (long long)cs.id, e);
            st->sessions_failed++;
            failed = 1;
            if (!pga_connected(p.pga))
                break; /* the server went away: the next run goes on from here */
            continue;
        }
        fprintf(out, "session %lld (%s): %ld rows sent, complete in the central archive%s\n",
                (long long)cs.id,
                o->vehicle_id ? o->vehicle_id : cs.vehicle ? cs.vehicle : "",
                st->rows_sent - before, cs.open ? " (still open on the car: push again later)" : "");
    }
    if (rc != SQLITE_DONE && rc != SQLITE_ROW) {
        fprintf(stderr, "push: %s: %s\n", o->db_path, sqlite3_errmsg(p.db));
        failed = 1;
    }
    sqlite3_finalize(s);
    sqlite3_close(p.db);
    pga_close(p.pga);
    free(p.buf);
    if (n == 0 && o->session > 0) {
        snprintf(err, len, "%s: no session %lld", o->db_path, (long long)o->session);
        return -1;
    }
    return failed;
}
