/* residual_pg: a central archive session read as a drive (formats/drive.h), as drive_read_db
 * reads a car's archive: the same columns (drive_archive_columns) where evtelem push copied
 * the rows; else the 1 Hz snapshots, which carry the keys they share with the archive (speed,
 * power, SOC, elevation, ...) and lack the rest (grade, the wind vector, air and battery
 * temperatures: not measured, so the road is the measured elevation). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libpq-fe.h>

#include "pgarchive.h"
#include "residual_pg.h"

static double cell(PGresult *r, int row, int col)
{
    return PQgetisnull(r, row, col) ? (double)NAN : strtod(PQgetvalue(r, row, col), NULL);
}

static int open_pg(struct pga **a, const char *conninfo, char *err, size_t len)
{
    return pga_open_ro(a, conninfo, err, len) == 0 ? 0 : -1;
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

/* The full-rate rows (evtelem push) when there are any, else the live snapshots (evtelem
 * collect, 1 Hz). Column 0 is the time in seconds, then the channels in drive_archive_columns[] order. */
static PGresult *session_rows(struct pga *a, const char *vid, int64_t session, int *snapshots,
                              char *err, size_t len)
{
    char sql[2048];
    size_t k;
    PGresult *r;

    k = (size_t)snprintf(sql, sizeof(sql), "SELECT mono_ns / 1e9");
    for (int i = 0; i < DRIVE_ARCHIVE_NCOLUMNS; i++)
        k += (size_t)snprintf(sql + k, sizeof(sql) - k, ", %s", drive_archive_columns[i].col);
    snprintf(sql + k, sizeof(sql) - k,
             " FROM evtelem_samples WHERE vehicle_id = $1 AND session = $2 ORDER BY mono_ns");
    if (!(r = query(a, sql, vid, session, err, len)))
        return NULL;
    *snapshots = 0;
    if (PQntuples(r) > 0)
        return r;
    PQclear(r);
    k = (size_t)snprintf(sql, sizeof(sql), "SELECT (data->>'mono_s')::float8");
    for (int i = 0; i < DRIVE_ARCHIVE_NCOLUMNS; i++)
        k += (size_t)snprintf(sql + k, sizeof(sql) - k, ", (data->>'%s')::float8", drive_archive_columns[i].col);
    snprintf(sql + k, sizeof(sql) - k,
             " FROM evtelem_snapshots WHERE vehicle_id = $1 AND session = $2 AND data ? "
             "'mono_s' ORDER BY (data->>'mono_s')::float8, seq");
    *snapshots = 1;
    return query(a, sql, vid, session, err, len);
}

/* The rows' grid: the shortest step among the first 200 rows, when it is 1 to 100 Hz (as
 * drive_read_db finds the car archive's), else 1 s. */
static double grid_s(PGresult *r)
{
    double best = 0.0;
    for (int i = 1; i < PQntuples(r) && i < 200; i++) {
        double d = cell(r, i, 0) - cell(r, i - 1, 0);
        if (d > 0.0 && (best == 0.0 || d < best))
            best = d;
    }
    return best >= 0.01 && best <= 1.0 ? (double)llround(best * 1e3) / 1e3 : 1.0;
}

int drive_read_pg(struct drive *dr, const char *conninfo, const char *vehicle_id,
                  int64_t session, char *err, size_t len)
{
    struct pga *a;
    struct drive_rows *w;
    PGresult *r;
    int present[DRV_COUNT] = {0}, snapshots = 0, ok = 1;
    char source[600];

    memset(dr, 0, sizeof(*dr));
    if (open_pg(&a, conninfo, err, len) != 0)
        return -1;
    r = session_rows(a, vehicle_id, session, &snapshots, err, len);
    pga_close(a);
    if (!r)
        return -1;
    if (PQntuples(r) == 0) {
        snprintf(err, len, "the central archive has no rows of %s session %lld", vehicle_id,
                 (long long)session);
        PQclear(r);
        return -1;
    }
    if (snapshots)
        fprintf(stderr, "evtelem: %s session %lld: no full-rate rows in the central archive "
                        "(evtelem push sends them); using the 1 Hz snapshots\n",
                vehicle_id, (long long)session);
    snprintf(source, sizeof(source), "central archive %.400s session %lld", vehicle_id,
             (long long)session);
    for (int i = 0; i < DRIVE_ARCHIVE_NCOLUMNS; i++)
        present[drive_archive_columns[i].ch] = 1;
    if (!(w = drive_rows_begin(dr, source, snapshots ? 1.0 : grid_s(r), present))) {
        snprintf(err, len, "out of memory");
        PQclear(r);
        return -1;
    }
    for (int i = 0; i < PQntuples(r) && ok; i++) {
        double v[DRV_COUNT];
        for (int c = 0; c < DRV_COUNT; c++)
            v[c] = (double)NAN;
        for (int j = 0; j < DRIVE_ARCHIVE_NCOLUMNS; j++)
            v[drive_archive_columns[j].ch] = cell(r, i, j + 1) * drive_archive_columns[j].scale;
        ok = drive_rows_push(w, cell(r, i, 0), v) == 0;
    }
    PQclear(r);
    return drive_rows_end(w, ok, err, len);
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
