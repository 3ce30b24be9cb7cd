/* residual_pg: central archive session -> comparison rows -> struct residual_in. */
#define _GNU_SOURCE /* open_memstream */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libpq-fe.h>

#include "pgarchive.h"
#include "residual_pg.h"
#include "units.h"

/* One-second means, as export.c's second_sql for a car's archive: the full-rate rows... */
static const char *samples_sql =
    "SELECT (r.mono_ns - coalesce(s.start_mono_ns, (SELECT min(mono_ns) FROM evtelem_samples "
    "WHERE vehicle_id = $1 AND session = $2))) / 1000000000 AS sec, avg(r.speed_mps), "
    "avg(r.elevation_m), avg(r.pack_v), avg(r.pack_a), avg(r.power_kw), max(r.energy_kwh), "
    "avg(r.soc_pct), avg(r.soc_measured_current_pct) "
    "FROM evtelem_samples r LEFT JOIN evtelem_sessions s ON s.vehicle_id = r.vehicle_id AND "
    "s.session = r.session WHERE r.vehicle_id = $1 AND r.session = $2 GROUP BY 1 ORDER BY 1";
/* ...or the live snapshots (1 Hz; soc_pct there is already the estimate when not measured) */
static const char *snapshots_sql =
    "SELECT floor((data->>'mono_s')::float8 - min((data->>'mono_s')::float8) OVER ())::bigint "
    "AS sec, (data->>'speed_mps')::float8, (data->>'elevation_m')::float8, "
    "(data->>'pack_v')::float8, (data->>'pack_a')::float8, (data->>'power_kw')::float8, "
    "(data->>'energy_kwh')::float8, (data->>'soc_pct')::float8, NULL::float8 "
    "FROM evtelem_snapshots WHERE vehicle_id = $1 AND session = $2 ORDER BY 1, seq";

static double cell(PGresult *r, int row, int col)
{
    return PQgetisnull(r, row, col) ? (double)NAN : strtod(PQgetvalue(r, row, col), NULL);
}

static double or0(double x)
{
    return isfinite(x) ? x : 0.0;
}

static int open_pg(struct pga **a, const char *conninfo, char *err, size_t len)
{
    return pga_open(a, conninfo, err, len) == 0 ? 0 : -1;
}

static PGresult *query(struct pga *a, const char *sql, const char *vid, int64_t session,
                       char *err, size_t len)
{
    char id[32];
    const char *v[] = {vid, id};
    PGresult *r;
    snprintf(id, sizeof(id), "%lld", (long long)session);
    r = PQexecParams(pga_conn(a), sql, 2, NULL, v, NULL, NULL, 0);
    if (PQresultStatus(r) != PGRES_TUPLES_OK) {
        snprintf(err, len, "postgresql: %s", PQresultErrorMessage(r));
        err[strcspn(err, "\n")] = '\0';
        PQclear(r);
        return NULL;
    }
    return r;
}

int residual_pg_comparison(const char *conninfo, const char *vehicle_id, int64_t session,
                           FILE *f, char *err, size_t len)
{
    struct pga *a;
    PGresult *r;
    double dist_mi = 0.0, prev_v = 0.0, elev = NAN;
    int from_snapshots = 0;

    if (open_pg(&a, conninfo, err, len) != 0)
        return -1;
    if (!(r = query(a, samples_sql, vehicle_id, session, err, len))) {
        pga_close(a);
        return -1;
    }
    if (PQntuples(r) == 0) {
        PQclear(r);
        if (!(r = query(a, snapshots_sql, vehicle_id, session, err, len))) {
            pga_close(a);
            return -1;
        }
        from_snapshots = 1;
    }
    pga_close(a);
    if (PQntuples(r) == 0) {
        snprintf(err, len, "the central archive has no rows of %s session %lld", vehicle_id,
                 (long long)session);
        PQclear(r);
        return -1;
    }
    if (from_snapshots)
        fprintf(stderr, "evtelem: %s session %lld: no full-rate rows in the central archive "
                        "(evtelem push sends them); using the 1 Hz snapshots\n",
                vehicle_id, (long long)session);
    fprintf(f, "# evtelem: %s session %lld of the central archive, 1 Hz (the thesis's "
               "comparison format, ch. 5 section 3.2)\nspeed_mph\televation_m\tdistance_mi\t"
               "soc_pct\tvoltage_v\tcurrent_a\tpower_kw\tenergy_kwh\n",
            vehicle_id, (long long)session);
    for (int i = 0; i < PQntuples(r); i++) {
        double v = cell(r, i, 1), e = cell(r, i, 2), soc = cell(r, i, 7);
        if (!isfinite(v))
            v = 0.0; /* not measured: no driving is made up across a gap */
        if (isfinite(e))
            elev = e;
        if (!isfinite(soc))
            soc = cell(r, i, 8);
        if (i > 0)
            dist_mi += 0.5 * (v + prev_v) / EV_MI_TO_M;
        prev_v = v;
        /* the thesis's Figure 5: discharge current and power negative */
        fprintf(f, "%.3f\t%.1f\t%.4f\t%.2f\t%.2f\t%.2f\t%.3f\t%.4f\n", v / EV_MPH_TO_MPS,
                or0(elev), dist_mi, or0(soc), or0(cell(r, i, 3)), -or0(cell(r, i, 4)),
                -or0(cell(r, i, 5)), or0(cell(r, i, 6)));
    }
    PQclear(r);
    if (ferror(f)) {
        snprintf(err, len, "write failed: %s", strerror(errno));
        return -1;
    }
    return 0;
}

int residual_pg_profile(const char *conninfo, const char *vehicle_id, int64_t session,
                        char *profile, size_t plen, char **sets_text, char *err, size_t len)
{
    struct pga *a;
    PGresult *r;
    int rc = -1;

    *sets_text = NULL;
    profile[0] = '\0';
    if (open_pg(&a, conninfo, err, len) != 0)
        return -1;
    r = query(a, "SELECT profile, profile_sets FROM evtelem_sessions WHERE vehicle_id = $1 AND "
                 "session = $2", vehicle_id, session, err, len);
    pga_close(a);
    if (!r)
        return -1;
    if (PQntuples(r) != 1)
        snprintf(err, len, "the central archive has no %s session %lld", vehicle_id,
                 (long long)session);
    else {
        snprintf(profile, plen, "%s", PQgetisnull(r, 0, 0) ? "" : PQgetvalue(r, 0, 0));
        if (!PQgetisnull(r, 0, 1) && !(*sets_text = strdup(PQgetvalue(r, 0, 1))))
            snprintf(err, len, "out of memory");
        else
            rc = 0;
    }
    PQclear(r);
    return rc;
}

/* The checks and arrays of residual_in.c's finish() (static there; the lead merges the two
 * when the residual input's rewrite has landed). */
static int finish(struct residual_in *in, char *err, size_t len)
{
    struct route_data *r = &in->route;
    if (!r->has_comparison) {
        snprintf(err, len, "%s: the comparison rows are incomplete", in->source);
        return -1;
    }
    if (r->n < 120) {
        snprintf(err, len, "%s: %zu rows; the analysis needs at least 120 s", in->source, r->n);
        return -1;
    }
    in->power_w = malloc(r->n * sizeof(double));
    in->soc = malloc(r->n * sizeof(double));
    in->current_a = malloc(r->n * sizeof(double));
    if (!in->power_w || !in->soc || !in->current_a) {
        snprintf(err, len, "out of memory");
        return -1;
    }
    for (size_t i = 0; i < r->n; i++) {
        in->power_w[i] = -r->cmp[ROUTE_C_POWER][i] * 1000.0;
        in->current_a[i] = -r->cmp[ROUTE_C_CURR][i];
        in->soc[i] = r->cmp[ROUTE_C_SOC][i] / 100.0;
    }
    in->d.n = r->n;
    in->d.dt_s = 1.0;
    in->d.speed_mps = r->speed_mps;
    in->d.elevation_m = r->elevation_m;
    in->d.power_w = in->power_w;
    in->d.soc = in->soc;
    in->d.current_a = in->current_a;
    for (size_t i = 1; i < r->n && in->d.soc; i++) /* constant: not measured */
        if (in->soc[i] != in->soc[0])
            break;
        else if (i == r->n - 1)
            in->d.soc = NULL;
    for (size_t i = 1; i < r->n && in->d.current_a; i++)
        if (in->current_a[i] != in->current_a[0])
            break;
        else if (i == r->n - 1)
            in->d.current_a = NULL;
    return 0;
}

int residual_in_pg(struct residual_in *in, const char *conninfo, const char *vehicle_id,
                   int64_t session, char *err, size_t len)
{
    char *buf = NULL;
    size_t blen = 0;
    FILE *mf;
    int rc;

    memset(in, 0, sizeof(*in));
    snprintf(in->source, sizeof(in->source), "central archive %.400s session %lld", vehicle_id,
             (long long)session);
    if (!(mf = open_memstream(&buf, &blen))) {
        snprintf(err, len, "%s", strerror(errno));
        return -1;
    }
    rc = residual_pg_comparison(conninfo, vehicle_id, session, mf, err, len);
    fclose(mf);
    if (rc == 0)
        rc = route_parse(buf, blen, in->source, &in->route, err, len);
    free(buf);
    return rc != 0 ? -1 : finish(in, err, len);
}
