/* pgarchive: the central archive in PostgreSQL (libpq): migrations, partitions, batches. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libpq-fe.h>

#include "civil.h"
#include "pgarchive.h"

#define PART_CACHE 64
#define SYNCED_FROM_S 946684800.0 /* 2000-01-01: earlier times are a car's monotonic clock */
#define MIGRATE_LOCK 0x65767465   /* pg_advisory_xact_lock key of the migrations ("evte") */

struct pga {
    PGconn *conn;
    char *conninfo;
    int version;
    struct {
        const char *table;
        int64_t month;            /* year * 12 + month - 1 */
    } part[PART_CACHE];
    int n_part;
    char *buf;                    /* the COPY data of a batch */
    size_t used, cap;
};

int pga_schema_latest(void)
{
    int n = 0;
    for (const struct embedded_file *f = schema_pg_files; f->name; f++)
        n++;
    return n;
}

int pga_schema_version(const struct pga *a)
{
    return a->version;
}

void *pga_conn(struct pga *a)
{
    return a->conn;
}

int pga_connected(const struct pga *a)
{
    return a->conn && PQstatus(a->conn) == CONNECTION_OK;
}

/* The server's message without its trailing newline. */
static void pg_err(PGconn *c, const PGresult *r, const char *what, char *err, size_t len)
{
    const char *m = r ? PQresultErrorMessage(r) : "";
    size_t k;
    if (!m[0])
        m = c ? PQerrorMessage(c) : "no connection";
    k = strlen(m);
    while (k > 0 && (m[k - 1] == '\n' || m[k - 1] == ' '))
        k--;
    snprintf(err, len, "postgresql: %s: %.*s", what, (int)k, m);
    for (char *p = err; *p; p++) /* libpq's messages run over lines: one line in a log */
        if (*p == '\n' || *p == '\t')
            *p = ' ';
    for (char *p = err, *o = err;; p++) { /* and without the runs of spaces that leaves */
        if (!(*p == ' ' && o > err && o[-1] == ' '))
            *o++ = *p;
        if (!*p)
            break;
    }
}

int pga_exec(struct pga *a, const char *sql, char *err, size_t len)
{
    PGresult *r = PQexec(a->conn, sql);
    int ok = PQresultStatus(r) == PGRES_COMMAND_OK || PQresultStatus(r) == PGRES_TUPLES_OK;
    if (!ok)
        pg_err(a->conn, r, "query", err, len);
    PQclear(r);
    return ok ? 0 : -1;
}

static int64_t query_int(struct pga *a, const char *sql, char *err, size_t len)
{
    PGresult *r = PQexec(a->conn, sql);
    int64_t v = -1;
    if (PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1)
        v = PQgetisnull(r, 0, 0) ? 0 : strtoll(PQgetvalue(r, 0, 0), NULL, 10);
    else
        pg_err(a->conn, r, "query", err, len);
    PQclear(r);
    return v;
}

/* Applies the embedded files newer than the database, each in its own transaction with its
 * version row, under an advisory lock (fifty cars pushing at once must not migrate twice). */
static int migrate(struct pga *a, char *err, size_t len)
{
    int latest = pga_schema_latest();
    char sql[256];

    for (;;) {
        int64_t have;
        const struct embedded_file *f;
        if (pga_exec(a, "BEGIN", err, len) != 0)
            return -1;
        snprintf(sql, sizeof(sql), "SELECT pg_advisory_xact_lock(%d)", MIGRATE_LOCK);
        if (pga_exec(a, sql, err, len) != 0 ||
            pga_exec(a, "CREATE TABLE IF NOT EXISTS evtelem_schema_version (version integer "
                        "PRIMARY KEY, name text NOT NULL, applied_at timestamptz NOT NULL "
                        "DEFAULT now())", err, len) != 0 ||
            (have = query_int(a, "SELECT max(version) FROM evtelem_schema_version", err, len)) < 0)
            break;
        if (have > latest) {
            snprintf(err, len, "the central archive has schema version %lld, newer than this "
                               "build's %d", (long long)have, latest);
            break;
        }
        if (have == latest) {
            a->version = (int)have;
            return pga_exec(a, "COMMIT", err, len);
        }
        f = &schema_pg_files[have]; /* the file of version have + 1 */
        if (pga_exec(a, f->data, err, len) != 0) {
            char tmp[512];
            snprintf(tmp, sizeof(tmp), "schema/pg/%s.sql: %s", f->name, err);
            snprintf(err, len, "%s", tmp);
            break;
        }
        snprintf(sql, sizeof(sql),
                 "INSERT INTO evtelem_schema_version (version, name) VALUES (%lld, '%s')",
                 (long long)have + 1, f->name);
        if (pga_exec(a, sql, err, len) != 0 || pga_exec(a, "COMMIT", err, len) != 0)
            break;
    }
    {
        PGresult *r = PQexec(a->conn, "ROLLBACK");
        PQclear(r);
    }
    return -1;
}

/* A fresh connection, its session settings and the batch's staging table. */
static int connect_db(struct pga *a, char *err, size_t len)
{
    if (a->conn)
        PQfinish(a->conn);
    a->conn = PQconnectdb(a->conninfo);
    if (!a->conn || PQstatus(a->conn) != CONNECTION_OK) {
        pg_err(a->conn, NULL, "connect", err, len);
        return -1;
    }
    /* UTF8: what jsonscan checked; commits durable before the MQTT acknowledgement */
    if (pga_exec(a, "SET client_encoding = 'UTF8'", err, len) != 0 ||
        pga_exec(a, "SET synchronous_commit = on", err, len) != 0 ||
        pga_exec(a, "SET client_min_messages = warning", err, len) != 0)
        return -1;
    return 0;
}

static int make_stage(struct pga *a, char *err, size_t len)
{
    return pga_exec(a, "CREATE TEMP TABLE IF NOT EXISTS evtelem_stage (kind smallint, "
                       "vehicle_id text, session bigint, seq bigint, ts double precision, "
                       "name text, topic text, data text) ON COMMIT DELETE ROWS",
                    err, len);
}

int pga_open(struct pga **out, const char *conninfo, char *err, size_t len)
{
    struct pga *a = calloc(1, sizeof(*a));
    *out = NULL;
    if (!a || !(a->conninfo = strdup(conninfo))) {
        free(a);
        snprintf(err, len, "out of memory");
        return -1;
    }
    if (connect_db(a, err, len) != 0) {
        int rc = a->conn && PQstatus(a->conn) == CONNECTION_OK ? -2 : -1;
        pga_close(a);
        return rc;
    }
    if (migrate(a, err, len) != 0 || make_stage(a, err, len) != 0) {
        int rc = pga_connected(a) ? -2 : -1;
        pga_close(a);
        return rc;
    }
    *out = a;
    return 0;
}

int pga_open_ro(struct pga **out, const char *conninfo, char *err, size_t len)
{
    struct pga *a = calloc(1, sizeof(*a));
    int64_t have;
    int rc = -2;
    *out = NULL;
    if (!a || !(a->conninfo = strdup(conninfo))) {
        free(a);
        snprintf(err, len, "out of memory");
        return -1;
    }
    if (connect_db(a, err, len) != 0) {
        rc = a->conn && PQstatus(a->conn) == CONNECTION_OK ? -2 : -1;
        goto fail;
    }
    /* every transaction of this session read-only: the server refuses any write, whatever the
     * role may do (a reader's role may not even create a temporary table) */
    if (pga_exec(a, "SET default_transaction_read_only = on", err, len) != 0)
        goto fail;
    {
        PGresult *r = PQexec(a->conn, "SELECT to_regclass('evtelem_schema_version') IS NOT NULL");
        int there = PQresultStatus(r) == PGRES_TUPLES_OK && PQntuples(r) == 1 &&
                    strcmp(PQgetvalue(r, 0, 0), "t") == 0;
        if (PQresultStatus(r) != PGRES_TUPLES_OK) {
            pg_err(a->conn, r, "query", err, len);
            PQclear(r);
            goto fail;
        }
        PQclear(r);
        if (!there) {
            snprintf(err, len, "no evtelem central archive here (no table "
                               "evtelem_schema_version: evtelem collect or push makes it)");
            goto fail;
        }
    }
    if ((have = query_int(a, "SELECT max(version) FROM evtelem_schema_version", err, len)) < 0)
        goto fail;
    if (have > pga_schema_latest()) {
        snprintf(err, len, "the central archive has schema version %lld, newer than this "
                           "build's %d", (long long)have, pga_schema_latest());
        goto fail;
    }
    if (have < pga_schema_latest()) {
        snprintf(err, len, "the central archive has schema version %lld, older than this "
                           "build's %d: a reader does not upgrade it (evtelem collect or push "
                           "does, with a role that may)", (long long)have, pga_schema_latest());
        goto fail;
    }
    a->version = (int)have;
    *out = a;
    return 0;
fail:
    pga_close(a);
    return rc;
}

/* A libpq host list entry on this computer: a socket folder, localhost, loopback. */
static int host_is_local(const char *h, size_t n)
{
    return n == 0 || h[0] == '/' || h[0] == '@' || (n == 9 && strncmp(h, "localhost", 9) == 0) ||
           (n >= 4 && strncmp(h, "127.", 4) == 0) || (n == 3 && strncmp(h, "::1", 3) == 0);
}

int pga_conninfo_check(const char *conninfo, char *warn, size_t len)
{
    const char *host = NULL, *hostaddr = NULL, *mode = NULL, *pw = NULL, *remote = NULL;
    char *msg = NULL;
    size_t rl = 0, used = 0;
    PQconninfoOption *opts = PQconninfoParse(conninfo, &msg);

    warn[0] = '\0';
    if (!opts) {
        snprintf(warn, len, "%s", msg ? msg : "out of memory");
        for (char *p = warn; *p; p++) /* libpq's message ends in a line end */
            if (*p == '\n')
                *p = *(p + 1) ? ' ' : '\0';
        PQfreemem(msg);
        return -1;
    }
    for (PQconninfoOption *o = opts; o->keyword; o++) {
        const char *v = o->val && o->val[0] ? o->val : NULL;
        if (strcmp(o->keyword, "host") == 0)
            host = v;
        else if (strcmp(o->keyword, "hostaddr") == 0)
            hostaddr = v;
        else if (strcmp(o->keyword, "sslmode") == 0)
            mode = v;
        else if (strcmp(o->keyword, "password") == 0)
            pw = v;
    }
    if (!host && !hostaddr)
        host = getenv("PGHOST");
    if (!mode)
        mode = getenv("PGSSLMODE") && getenv("PGSSLMODE")[0] ? getenv("PGSSLMODE") : "prefer";
    /* the first entry of the host list (or hostaddr's) that is on another computer */
    for (const char *h = hostaddr ? hostaddr : host; h && *h && !remote; h += rl + (h[rl] == ',')) {
        rl = strcspn(h, ",");
        if (!host_is_local(h, rl))
            remote = h;
    }
    if (pw)
        used += (size_t)snprintf(warn, len, "a password in the connection string is in the "
                                            "process list for every user of this computer: put "
                                            "it in a password file (passfile=FILE or ~/.pgpass, "
                                            "mode 0600).");
    if (remote && strcmp(mode, "verify-full") != 0 && strcmp(mode, "verify-ca") != 0 && used < len)
        snprintf(warn + used, len - used, "%s server %.*s is reached with sslmode %s, which "
                 "%s: give sslmode=verify-full sslrootcert=CA_FILE.", used ? " The" : "the", (int)rl,
                 remote, mode, strcmp(mode, "require") == 0 ? "encrypts but checks no "
                 "certificate (anyone on the way can pose as the server)" : "may send everything "
                 "in plain text and checks no certificate (the password and the data can be read "
                 "or changed on the way)");
    PQconninfoFree(opts);
    return warn[0] ? 1 : 0;
}

int pga_reconnect(struct pga *a, char *err, size_t len)
{
    a->n_part = 0; /* (partitions made by others meanwhile are found again by the server) */
    if (connect_db(a, err, len) != 0)
        return -1;
    return make_stage(a, err, len);
}

void pga_close(struct pga *a)
{
    if (!a)
        return;
    if (a->conn)
        PQfinish(a->conn);
    free(a->conninfo);
    free(a->buf);
    free(a);
}

static int64_t month_of(double ts_s)
{
    int64_t y;
    unsigned m, d;
    civil_from_days((int64_t)floor(ts_s / 86400.0), &y, &m, &d);
    return y * 12 + (int64_t)m - 1;
}

int pga_partition(struct pga *a, const char *table, double ts_s, char *err, size_t len)
{
    int64_t mo;
    char sql[160];
    if (!isfinite(ts_s) || ts_s < SYNCED_FROM_S || ts_s > 1e11)
        return 0; /* the unsynced partition; a year beyond 5000 is refused by the insert */
    mo = month_of(ts_s);
    for (int i = 0; i < a->n_part; i++)
        if (a->part[i].month == mo && strcmp(a->part[i].table, table) == 0)
            return 0;
    snprintf(sql, sizeof(sql), "SELECT evtelem_partition('%s', to_timestamp(%.3f))", table, ts_s);
    if (pga_exec(a, sql, err, len) != 0)
        return -1;
    if (a->n_part == PART_CACHE)
        a->n_part = 0;
    a->part[a->n_part].table = table;
    a->part[a->n_part].month = mo;
    a->n_part++;
    return 0;
}

static int grow(char **buf, size_t *used, size_t *cap, size_t more)
{
    if (*used + more > *cap) {
        size_t nc = *cap ? *cap : 4096;
        char *b;
        while (nc < *used + more)
            nc *= 2;
        if (!(b = realloc(*buf, nc)))
            return -1;
        *buf = b;
        *cap = nc;
    }
    return 0;
}

int pga_copy_text(char **buf, size_t *used, size_t *cap, const char *s, size_t n)
{
    if (grow(buf, used, cap, 2 * n + 1) != 0)
        return -1;
    for (size_t i = 0; i < n; i++) {
        char c = s[i], *o = *buf + *used;
        switch (c) {
        case '\\': o[0] = '\\'; o[1] = '\\'; *used += 2; break;
        case '\t': o[0] = '\\'; o[1] = 't'; *used += 2; break;
        case '\n': o[0] = '\\'; o[1] = 'n'; *used += 2; break;
        case '\r': o[0] = '\\'; o[1] = 'r'; *used += 2; break;
        default: o[0] = c; *used += 1; break;
        }
    }
    return 0;
}

static int put(struct pga *a, const char *s)
{
    size_t n = strlen(s);
    if (grow(&a->buf, &a->used, &a->cap, n) != 0)
        return -1;
    memcpy(a->buf + a->used, s, n);
    a->used += n;
    return 0;
}

static int put_field(struct pga *a, const char *s, size_t n, int last)
{
    if ((s ? pga_copy_text(&a->buf, &a->used, &a->cap, s, n) : put(a, "\\N")) != 0)
        return -1;
    return put(a, last ? "\n" : "\t");
}

/* One staging row: kind, vehicle_id, session, seq, ts, name, topic, data. */
static int stage_row(struct pga *a, const struct pga_msg *m)
{
    char num[96];
    static const char hex[] = "0123456789abcdef";
    snprintf(num, sizeof(num), "%d\t", (int)m->kind);
    if (put(a, num) != 0 || put_field(a, m->vehicle_id, m->vehicle_id ? strlen(m->vehicle_id) : 0, 0))
        return -1;
    if (m->kind == PGA_REJECT)
        snprintf(num, sizeof(num), "\\N\t\\N\t\\N\t");
    else if (isfinite(m->ts_s))
        snprintf(num, sizeof(num), "%lld\t%lld\t%.6f\t", (long long)m->session, (long long)m->seq,
                 m->ts_s);
    else
        snprintf(num, sizeof(num), "%lld\t%lld\t\\N\t", (long long)m->session, (long long)m->seq);
    if (put(a, num) != 0)
        return -1;
    /* name: the event's name, or a rejected message's reason */
    if (put_field(a, m->kind == PGA_REJECT ? m->reason : m->name,
                  m->kind == PGA_REJECT ? strlen(m->reason) : m->name ? strlen(m->name) : 0, 0) ||
        put_field(a, m->topic, m->topic ? strlen(m->topic) : 0, 0))
        return -1;
    if (m->kind != PGA_REJECT)
        return put_field(a, m->payload, m->len, 1);
    /* a rejected payload may be any bytes: hex, decoded by the insert */
    if (grow(&a->buf, &a->used, &a->cap, 2 * m->len + 1) != 0)
        return -1;
    for (size_t i = 0; i < m->len; i++) {
        a->buf[a->used++] = hex[(unsigned char)m->payload[i] >> 4];
        a->buf[a->used++] = hex[(unsigned char)m->payload[i] & 15];
    }
    return put(a, "\n");
}

static const char *insert_sql =
    "INSERT INTO evtelem_snapshots (vehicle_id, session, seq, ts, data) "
    "SELECT vehicle_id, session, seq, to_timestamp(ts), data::jsonb FROM evtelem_stage "
    "WHERE kind = 0 ON CONFLICT DO NOTHING;"
    "INSERT INTO evtelem_events (vehicle_id, session, seq, ts, name, data) "
    "SELECT vehicle_id, session, seq, to_timestamp(ts), name, data::jsonb FROM evtelem_stage "
    "WHERE kind = 1 ON CONFLICT DO NOTHING;"
    "INSERT INTO evtelem_sessions (vehicle_id, session) SELECT DISTINCT vehicle_id, session "
    "FROM evtelem_stage WHERE kind IN (0, 1, 2) ON CONFLICT DO NOTHING;"
    /* a summary fills its session's row once (a redelivery changes nothing) */
    "UPDATE evtelem_sessions s SET summary = g.data::jsonb, end_ts = coalesce(s.end_ts, "
    "to_timestamp(g.ts)) FROM (SELECT DISTINCT ON (vehicle_id, session) vehicle_id, session, "
    "data, ts FROM evtelem_stage WHERE kind = 2) g WHERE s.vehicle_id = g.vehicle_id AND "
    "s.session = g.session AND s.summary IS NULL;"
    "INSERT INTO evtelem_rejected (topic, payload, reason) "
    "SELECT topic, decode(data, 'hex'), name FROM evtelem_stage WHERE kind = 3;"
    "COMMIT";

/* Transient: the connection, the server going away or starting, resources, a deadlock; the
 * batch is tried again whole later. Anything else is about a row. */
static int transient(PGconn *c, const PGresult *r)
{
    const char *st = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : NULL;
    if (PQstatus(c) != CONNECTION_OK || !st)
        return 1;
    return strncmp(st, "08", 2) == 0 || strncmp(st, "57", 2) == 0 || strncmp(st, "53", 2) == 0 ||
           strncmp(st, "40", 2) == 0 || strncmp(st, "58", 2) == 0 || strncmp(st, "XX", 2) == 0;
}

/* 0 committed, -1 transient failure (err), 1 a row was refused (err: the server's message). */
static int write_once(struct pga *a, const struct pga_msg *m, size_t n,
                      struct pga_batch_result *res, char *err, size_t len)
{
    static const char *tables[] = {"evtelem_snapshots", "evtelem_events"};
    long count[4] = {0}, done[5] = {0};
    PGresult *r;
    int rc = 0, k = 0, bad = 0;

    for (size_t i = 0; i < n; i++) {
        count[m[i].kind]++;
        if ((m[i].kind == PGA_SNAPSHOT || m[i].kind == PGA_EVENT) &&
            pga_partition(a, tables[m[i].kind], m[i].ts_s, err, len) != 0)
            return transient(a->conn, NULL) ? -1 : 1;
    }
    a->used = 0;
    for (size_t i = 0; i < n; i++)
        if (stage_row(a, &m[i]) != 0) {
            snprintf(err, len, "out of memory");
            return -1;
        }
    r = PQexec(a->conn, "BEGIN");
    if (PQresultStatus(r) != PGRES_COMMAND_OK) {
        pg_err(a->conn, r, "begin", err, len);
        PQclear(r);
        return -1;
    }
    PQclear(r);
    r = PQexec(a->conn, "COPY evtelem_stage (kind, vehicle_id, session, seq, ts, name, topic, "
                        "data) FROM STDIN");
    if (PQresultStatus(r) != PGRES_COPY_IN) {
        pg_err(a->conn, r, "copy", err, len);
        PQclear(r);
        goto rollback;
    }
    PQclear(r);
    if (PQputCopyData(a->conn, a->buf, (int)a->used) != 1 || PQputCopyEnd(a->conn, NULL) != 1) {
        pg_err(a->conn, NULL, "copy", err, len);
        goto rollback;
    }
    while ((r = PQgetResult(a->conn))) {
        if (PQresultStatus(r) != PGRES_COMMAND_OK && !rc) {
            pg_err(a->conn, r, "copy", err, len);
            bad = !transient(a->conn, r);
            rc = -1;
        }
        PQclear(r);
    }
    if (rc) {
        rc = 0;
        goto rollback;
    }
    if (!PQsendQuery(a->conn, insert_sql)) {
        pg_err(a->conn, NULL, "insert", err, len);
        goto rollback;
    }
    while ((r = PQgetResult(a->conn))) {
        if (PQresultStatus(r) == PGRES_COMMAND_OK) {
            if (k < 5)
                done[k] = strtol(PQcmdTuples(r), NULL, 10);
            k++;
        } else if (!rc) {
            pg_err(a->conn, r, "insert", err, len);
            rc = transient(a->conn, r) ? -1 : 1;
        }
        PQclear(r);
    }
    if (rc == 0 && k == 6) {
        res->stored += done[0] + done[1] + done[3];
        res->duplicates += (count[0] - done[0]) + (count[1] - done[1]) + (count[2] - done[3]);
        res->rejected += done[4];
        return 0;
    }
    if (rc == 0) {
        snprintf(err, len, "postgresql: the batch ended early (%d of 6 statements)", k);
        rc = -1;
    }
    r = PQexec(a->conn, "ROLLBACK");
    PQclear(r);
    return rc;
rollback:
    r = PQexec(a->conn, "ROLLBACK");
    PQclear(r);
    return bad && pga_connected(a) ? 1 : -1;
}

int pga_write_batch(struct pga *a, const struct pga_msg *m, size_t n,
                    struct pga_batch_result *r, char *err, size_t len)
{
    int rc;
    err[0] = '\0';
    if (n == 0)
        return 0;
    if (!pga_connected(a)) {
        snprintf(err, len, "postgresql: not connected");
        return -1;
    }
    rc = write_once(a, m, n, r, err, len);
    if (rc <= 0)
        return rc;
    /* a row the server refused: each message alone, the refused ones kept as rejects */
    for (size_t i = 0; i < n; i++) {
        char e1[512] = "";
        rc = write_once(a, &m[i], 1, r, e1, sizeof(e1));
        if (rc < 0) {
            snprintf(err, len, "%s", e1);
            return -1;
        }
        if (rc > 0) {
            struct pga_msg rej = m[i];
            rej.kind = PGA_REJECT;
            rej.reason = e1;
            if (!rej.topic) /* evtelem_rejected.topic is NOT NULL: a NULL would fail for ever */
                rej.topic = "";
            if (write_once(a, &rej, 1, r, err, len) != 0)
                return -1;
        }
    }
    return 0;
}
