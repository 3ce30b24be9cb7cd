/* rawsql: the archive's raw frames to SQL, a loadable SQLite extension (evtelem_rawsql.so)
 * with one table-valued function:
 *
 *   SELECT * FROM raw_frames(SESSION [, FROM_S [, TO_S [, 'ID,ID,...']]])
 *
 * the frames of SESSION (ingest --raw, evtelemd's [record] frames; the blocks of schema 5 and
 * the rows of earlier builds alike) in the order they were read, those FROM_S <= t_s <= TO_S
 * seconds after the session's start, of the ids given (hex as candump writes them: 3 digits,
 * or 8 for 29 bits). Only the blocks that hold them are decoded (pipeline/frames.c). Columns:
 *   t_ns     receive time on the session's clock, nanoseconds (sessions.start_mono_ns's)
 *   t_s      seconds since the session's start
 *   iface    the interface
 *   id       the 11- or 29-bit id (the error class for an error frame)
 *   extended, rtr, fd, brs, esi, error   0 or 1
 *   len      payload bytes (RTR: the requested length)
 *   data     the payload (a BLOB)
 *   line     the frame as its candump -l line (what export --format candump writes)
 * Load it with `.load /usr/lib/evtelem/evtelem_rawsql` in sqlite3, or
 * connection.load_extension() in Python; docs/pipeline.md has examples. A bad argument or a
 * damaged block is an SQL error naming it. Reads only. */
#include <sqlite3ext.h>
SQLITE_EXTENSION_INIT1

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "frames.h"

enum {
    C_T_NS, C_T_S, C_IFACE, C_ID, C_EXT, C_RTR, C_FD, C_BRS, C_ESI, C_ERROR, C_LEN, C_DATA,
    C_LINE, C_SESSION, C_FROM, C_TO, C_IDS, C_COUNT
};
#define N_ARGS 4 /* the hidden columns: session, from, to, ids */

struct vtab {
    sqlite3_vtab base;
    sqlite3 *db;
};

struct cursor {
    sqlite3_vtab_cursor base;
    struct frames_reader *r;
    fb_frame fr;
    int64_t start_ns, rowid;
    int eof;
    sqlite3_value *args[N_ARGS];
};

static int vt_connect(sqlite3 *db, void *aux, int argc, const char *const *argv,
                      sqlite3_vtab **out, char **err)
{
    struct vtab *v;
    int rc;
    (void)aux, (void)argc, (void)argv, (void)err;
    rc = sqlite3_declare_vtab(db, "CREATE TABLE x(t_ns INTEGER, t_s REAL, iface TEXT, id INTEGER, "
                                  "extended INTEGER, rtr INTEGER, fd INTEGER, brs INTEGER, "
                                  "esi INTEGER, error INTEGER, len INTEGER, data BLOB, line TEXT, "
                                  "session HIDDEN, from_s HIDDEN, to_s HIDDEN, ids HIDDEN)");
    if (rc != SQLITE_OK)
        return rc;
    if (!(v = sqlite3_malloc(sizeof(*v))))
        return SQLITE_NOMEM;
    memset(v, 0, sizeof(*v));
    v->db = db;
    *out = &v->base;
    return SQLITE_OK;
}

static int vt_disconnect(sqlite3_vtab *v)
{
    sqlite3_free(v);
    return SQLITE_OK;
}

/* The arguments are the hidden columns' equality constraints: session is required, the rest
 * optional and in order (argument k is passed as argv[k]). */
static int vt_best_index(sqlite3_vtab *v, sqlite3_index_info *ix)
{
    int at[N_ARGS] = {-1, -1, -1, -1}, n = 0;
    (void)v;
    for (int i = 0; i < ix->nConstraint; i++) {
        const struct sqlite3_index_constraint *c = &ix->aConstraint[i];
        int k = c->iColumn - C_SESSION;
        if (k < 0 || k >= N_ARGS || c->op != SQLITE_INDEX_CONSTRAINT_EQ)
            continue;
        if (!c->usable)
            return SQLITE_CONSTRAINT;
        at[k] = i;
    }
    if (at[0] < 0) {
        /* no session: not a plan (the message comes from xFilter, which then gets none) */
        ix->estimatedCost = 1e99;
        ix->idxNum = 0;
        return SQLITE_OK;
    }
    for (int k = 0; k < N_ARGS && at[k] >= 0; k++) {
        ix->aConstraintUsage[at[k]].argvIndex = ++n;
        ix->aConstraintUsage[at[k]].omit = 1;
    }
    ix->idxNum = n;
    ix->estimatedCost = 1000.0 / n;
    return SQLITE_OK;
}

static int vt_open(sqlite3_vtab *v, sqlite3_vtab_cursor **out)
{
    struct cursor *c = sqlite3_malloc(sizeof(*c));
    (void)v;
    if (!c)
        return SQLITE_NOMEM;
    memset(c, 0, sizeof(*c));
    *out = &c->base;
    return SQLITE_OK;
}

static void reset(struct cursor *c)
{
    frames_read_close(c->r);
    c->r = NULL;
    for (int k = 0; k < N_ARGS; k++) {
        sqlite3_value_free(c->args[k]);
        c->args[k] = NULL;
    }
}

static int vt_close(sqlite3_vtab_cursor *cur)
{
    reset((struct cursor *)cur);
    sqlite3_free(cur);
    return SQLITE_OK;
}

static int fail(struct cursor *c, const char *msg)
{
    sqlite3_free(c->base.pVtab->zErrMsg);
    c->base.pVtab->zErrMsg = sqlite3_mprintf("raw_frames: %s", msg);
    return SQLITE_ERROR;
}

static int step(struct cursor *c)
{
    char err[512];
    int k = frames_read_next(c->r, &c->fr, err, sizeof(err));
    if (k < 0)
        return fail(c, err);
    c->eof = k == 0;
    c->rowid++;
    return SQLITE_OK;
}

/* "1A4,244,18DAF110" into keys (fb_key's: 8 digits are 29 bits). Returns the count, or -1. */
static int parse_ids(const char *s, uint32_t *keys, int max)
{
    int n = 0;
    while (s && *s) {
        size_t d = strspn(s, "0123456789abcdefABCDEF");
        char *end;
        unsigned long v;
        if ((d != 3 && d != 8) || n == max || (s[d] != ',' && s[d] != '\0'))
            return -1;
        v = strtoul(s, &end, 16);
        if (d == 3 ? v > 0x7FF : v > 0x1FFFFFFF)
            return -1;
        keys[n++] = (uint32_t)v | (d == 8 ? FB_KEY_EXT : 0u);
        s += d + (s[d] == ',');
    }
    return n;
}

static int vt_filter(sqlite3_vtab_cursor *cur, int idx, const char *idx_str, int argc,
                     sqlite3_value **argv)
{
    struct cursor *c = (struct cursor *)cur;
    sqlite3 *db = ((struct vtab *)cur->pVtab)->db;
    uint32_t keys[256];
    int n_keys = -1;
    int64_t session, from = INT64_MIN, to = INT64_MAX;
    sqlite3_stmt *q;
    char err[512];
    (void)idx, (void)idx_str;

    reset(c);
    c->rowid = 0;
    c->eof = 1;
    if (argc < 1 || sqlite3_value_type(argv[0]) != SQLITE_INTEGER)
        return fail(c, "give the session: raw_frames(SESSION [, FROM_S [, TO_S [, 'ID,...']]])");
    session = sqlite3_value_int64(argv[0]);
    if (sqlite3_prepare_v2(db, "SELECT start_mono_ns FROM sessions WHERE id = ?", -1, &q, NULL) !=
        SQLITE_OK)
        return fail(c, "not an evtelem archive (no sessions table)");
    sqlite3_bind_int64(q, 1, session);
    if (sqlite3_step(q) != SQLITE_ROW) {
        sqlite3_finalize(q);
        snprintf(err, sizeof(err), "no session %lld in this archive", (long long)session);
        return fail(c, err);
    }
    c->start_ns = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    for (int k = 1; k < argc && k < 3; k++) {
        double s;
        int t = sqlite3_value_numeric_type(argv[k]);
        if (t == SQLITE_NULL)
            continue;
        s = sqlite3_value_double(argv[k]);
        if ((t != SQLITE_INTEGER && t != SQLITE_FLOAT) || !isfinite(s) || fabs(s) > 4.6e9)
            return fail(c, k == 1 ? "FROM_S: seconds since the session's start"
                                  : "TO_S: seconds since the session's start");
        if (k == 1)
            from = c->start_ns + (int64_t)llround(s * 1e9);
        else
            to = c->start_ns + (int64_t)llround(s * 1e9);
    }
    if (argc >= 4 && sqlite3_value_type(argv[3]) != SQLITE_NULL &&
        (n_keys = parse_ids((const char *)sqlite3_value_text(argv[3]), keys, 256)) < 0)
        return fail(c, "IDS: ids in hex as candump writes them (3 digits, or 8 for 29 bits), "
                       "comma-separated");
    for (int k = 0; k < argc && k < N_ARGS; k++)
        c->args[k] = sqlite3_value_dup(argv[k]);
    if (frames_read_open(&c->r, db, session, from, to, n_keys >= 0 ? keys : NULL,
                         n_keys >= 0 ? (size_t)n_keys : 0, err, sizeof(err)) != 0)
        return fail(c, err);
    return step(c);
}

static int vt_next(sqlite3_vtab_cursor *cur)
{
    return step((struct cursor *)cur);
}

static int vt_eof(sqlite3_vtab_cursor *cur)
{
    return ((struct cursor *)cur)->eof;
}

static int vt_column(sqlite3_vtab_cursor *cur, sqlite3_context *ctx, int col)
{
    struct cursor *c = (struct cursor *)cur;
    const fb_frame *x = &c->fr;
    switch (col) {
    case C_T_NS: sqlite3_result_int64(ctx, x->t_ns); break;
    case C_T_S: sqlite3_result_double(ctx, (double)(x->t_ns - c->start_ns) * 1e-9); break;
    case C_IFACE: sqlite3_result_text(ctx, x->iface, -1, SQLITE_TRANSIENT); break;
    case C_ID: sqlite3_result_int64(ctx, x->f.id); break;
    case C_EXT: sqlite3_result_int(ctx, x->f.extended); break;
    case C_RTR: sqlite3_result_int(ctx, x->f.rtr); break;
    case C_FD: sqlite3_result_int(ctx, x->f.fd); break;
    case C_BRS: sqlite3_result_int(ctx, (x->f.fd_flags & CD_FD_BRS) != 0); break;
    case C_ESI: sqlite3_result_int(ctx, (x->f.fd_flags & CD_FD_ESI) != 0); break;
    case C_ERROR: sqlite3_result_int(ctx, x->f.error); break;
    case C_LEN: sqlite3_result_int(ctx, x->f.len); break;
    case C_DATA:
        sqlite3_result_blob(ctx, x->f.data, x->f.rtr ? 0 : x->f.len, SQLITE_TRANSIENT);
        break;
    case C_LINE: {
        cd_line l;
        char text[256];
        fb_line(x, &l);
        if (cd_format_line(&l, text, sizeof(text)) < 0)
            sqlite3_result_null(ctx);
        else
            sqlite3_result_text(ctx, text, -1, SQLITE_TRANSIENT);
        break;
    }
    default:
        if (col >= C_SESSION && col < C_COUNT && c->args[col - C_SESSION])
            sqlite3_result_value(ctx, c->args[col - C_SESSION]);
        else
            sqlite3_result_null(ctx);
    }
    return SQLITE_OK;
}

static int vt_rowid(sqlite3_vtab_cursor *cur, sqlite3_int64 *rowid)
{
    *rowid = ((struct cursor *)cur)->rowid;
    return SQLITE_OK;
}

static sqlite3_module raw_frames_module = {
    .xConnect = vt_connect,
    .xBestIndex = vt_best_index,
    .xDisconnect = vt_disconnect,
    .xOpen = vt_open,
    .xClose = vt_close,
    .xFilter = vt_filter,
    .xNext = vt_next,
    .xEof = vt_eof,
    .xColumn = vt_column,
    .xRowid = vt_rowid,
};

/* The entry point SQLite looks for in evtelem_rawsql.so */
int sqlite3_evtelemrawsql_init(sqlite3 *db, char **err, const sqlite3_api_routines *api);
int sqlite3_evtelemrawsql_init(sqlite3 *db, char **err, const sqlite3_api_routines *api)
{
    (void)err;
    SQLITE_EXTENSION_INIT2(api);
    return sqlite3_create_module(db, "raw_frames", &raw_frames_module, NULL);
}
