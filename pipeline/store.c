/* store: the SQLite archive with batched writes, schema migrations and a size quota. */
#define _GNU_SOURCE /* F_OFD_SETLK: locks of an open file description (the writer's lock) */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <time.h>
#include <unistd.h>

#include <sqlite3.h>

#include "archive.h"
#include "frames.h"
#include "output.h"
#include "store.h"

#define MAX_EVICT 8

/* Retention deletes a session a step at a time, each step one transaction of at most
 * chunk_rows rows of one table, then a checkpoint that empties the WAL (field notes: one
 * transaction for a whole session grows the WAL to the session's size, and on a full disk the
 * delete that should make room fails). Measured here (4 KiB pages, bench/retention.sh): a
 * step of 1000 rows writes 181 KB of WAL for samples, 119 KB for model (about 160 and 116 B
 * per row plus ~30 KB of interior and freelist pages); 100 rows, 29 KB. A 2 h drive (72,000
 * rows of each) takes 144 steps. */
#define CHUNK_ROWS_MAX 1000
#define CHUNK_ROWS_MIN 50
#define STEP_WAL_PER_ROW_B 300  /* the measured worst (~290 B/row at 100 rows), rounded up */
#define PROACTIVE_STEPS 8       /* steps per flush while the headroom is short */
#define HOLD_ROWS 36000         /* rows a daemon's store holds while a reader pins the WAL:
                                   half an hour at 10 Hz, 9 MB */

enum { S_SAMPLE, S_MODEL, S_BLOCK, S_LINE, S_SIGNAL, S_EVENT, S_OUTBOX, S_COUNT };

/* The other statements, prepared once at open (they run per session or per MQTT message). */
enum {
    Q_SESSION_BEGIN, Q_SESSION_START, Q_SESSION_END, Q_OUTBOX_FETCH, Q_OUTBOX_DELETE,
    Q_OUTBOX_TRIM, Q_SESSION_EXISTS, Q_COUNT
};

static const char *query_sql[Q_COUNT] = {
    /* the id after the highest ever given (schema/003 session_ids): never one retention freed */
    "INSERT INTO sessions (id, name, vehicle, profile, source, boot_id, start_mono_ns, "
    "start_utc_s, profile_sets, state, writer) VALUES ((SELECT max(last, coalesce((SELECT "
    "max(id) FROM sessions), 0)) + 1 FROM session_ids), ?,?,?,?,?,?,?,?,'open',?)",
    "UPDATE sessions SET start_mono_ns = ?, start_utc_s = ? WHERE id = ?",
    "UPDATE sessions SET end_mono_ns = ?, end_utc_s = ?, summary = ?, state = 'complete', "
    "writer = NULL WHERE id = ?",
    "SELECT id, topic, payload, qos, retain FROM outbox WHERE id > ? ORDER BY id LIMIT ?",
    "DELETE FROM outbox WHERE id = ?",
    "DELETE FROM outbox WHERE id IN (SELECT id FROM outbox ORDER BY qos, id LIMIT ?)",
    "SELECT 1 FROM sessions WHERE id = ?",
};

static const char *insert_sql[S_COUNT] = {
    "INSERT INTO samples VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
    "INSERT INTO model VALUES (?,?,?,?,?,?,?,?,?,?,?)",
    "INSERT INTO frame_blocks VALUES (?,?,?,?,?,?,?,?,?)",
    "INSERT INTO lines VALUES (?,?,?,?)",
    "INSERT INTO signals VALUES (?,?,?,?)",
    "INSERT INTO events VALUES (?,?,?,?,?)",
    "INSERT INTO outbox (topic, payload, qos, retain) VALUES (?,?,?,?)",
};

struct qrow {
    int kind;
    int64_t session;
    union {
        struct store_sample sample;
        struct store_model model;
        struct frames_block block; /* owns its ids and data */
        struct {
            int64_t mono_ns;
            double value, utc_s;
        } misc;
    } u;
    char *text1, *text2; /* line source/text, signal name, event name/detail: owned */
};

/* The rows a queued row stands for: a block its frames (the counts a user reads are of frames,
 * samples and events, whatever they are stored as). */
static int64_t row_weight(const struct qrow *r)
{
    return r->kind == S_BLOCK ? r->u.block.frames : 1;
}

static void free_row(struct qrow *r)
{
    free(r->text1);
    free(r->text2);
    if (r->kind == S_BLOCK)
        frames_block_free(&r->u.block);
}

struct store {
    sqlite3 *db;
    sqlite3_stmt *ins[S_COUNT];
    sqlite3_stmt *qs[Q_COUNT];
    struct qrow *q;
    size_t nq, capq;
    struct store_stats stats;
    char err[512];
    int version;
    int64_t outbox_rows;       /* rows in the outbox table: counted at open, then kept */
    int64_t outbox_last_id;    /* the newest committed outbox row's id */
    int damaged;               /* a statement met SQLITE_CORRUPT or SQLITE_NOTADB */
    int64_t max_pages;         /* the quota in pages */
    int64_t headroom_pages;    /* free pages kept inside the quota before a batch is written */
    int chunk_rows;            /* rows per retention step (its WAL fits the reserve) */
    int64_t victim;            /* the session retention is deleting, or 0 */
    int victim_table;          /* the table its steps have reached */
    char writer[112];          /* "<role> <boot id> <pid> <open>", stored with the sessions this
                                  store opens ("<boot id> <pid>" from builds before the lock) */
    int lock_fd;               /* ARCHIVE.lock, holding this writer's lock; -1 without one */
    char wal_path[4200];
    int64_t wal_budget;        /* bytes the WAL may take (inside the reserve) */
    double reader_wait_s;      /* how long a flush waits for a reader that pins the WAL */
    int pinned;                /* the last checkpoint could not empty the WAL: a reader holds
                                  an old snapshot */
    void (*on_wait)(void *ctx, const char *why); /* the writer's (store_writer) */
    void *wait_ctx;
    char path[4200];
    char reader[160];          /* who that reader is, when /proc tells (" (pid N, comm)") */
    char drop_why[512];        /* why the last batch that could not be written was dropped */
    char note[320];            /* what opening did that a user should hear of (a migration) */
    struct frames_builder *fb; /* raw frames into blocks (made at the first frame) */
    int frames_partial;        /* a flush also commits the open block (the daemon's bound) */
    int64_t frames_lost;       /* frames of blocks that could not be finished (no memory) */
    int role;                  /* enum store_role with a lock, -1 without */
    char lock_path[4200];
    struct {
        int64_t session, rows;
    } dropped[8];              /* rows the archive could not take, by session (the latest 8) */
};

static int evict_step(struct store *st);
static int frames_emit(struct store *st);

static int set_err(struct store *st, const char *what)
{
    snprintf(st->err, sizeof(st->err), "%s: %s", what, st->db ? sqlite3_errmsg(st->db) : "?");
    if (st->db && archive_rc_corrupt(sqlite3_extended_errcode(st->db)))
        st->damaged = 1;
    return -1;
}

const char *store_error(struct store *st)
{
    return st->err;
}

int store_damaged(struct store *st)
{
    return st->damaged;
}

void *store_db(struct store *st)
{
    return st->db;
}

static int exec(struct store *st, const char *sql)
{
    char *msg = NULL;
    int rc = sqlite3_exec(st->db, sql, NULL, NULL, &msg);
    if (rc != SQLITE_OK) {
        snprintf(st->err, sizeof(st->err), "%s", msg ? msg : sqlite3_errstr(rc));
        sqlite3_free(msg);
        if (archive_rc_corrupt(rc))
            st->damaged = 1;
    }
    return rc;
}

/* Ends a failed transaction, if SQLite has not already (it does on SQLITE_FULL). */
static void rollback(struct store *st)
{
    if (!sqlite3_get_autocommit(st->db))
        sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
}

/* The first column of a one-row query; NULL reads as 0. Returns 0, or -1 with the message
 * set (what names the query for it). */
static int query_int(struct store *st, const char *sql, const char *what, int64_t *out)
{
    sqlite3_stmt *s;
    int rc;
    if (sqlite3_prepare_v2(st->db, sql, -1, &s, NULL) != SQLITE_OK)
        return set_err(st, what);
    rc = sqlite3_step(s);
    *out = rc == SQLITE_ROW ? sqlite3_column_int64(s, 0) : 0;
    sqlite3_finalize(s);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : set_err(st, what);
}

int store_schema_version(struct store *st)
{
    return st->version;
}

/* Applies every embedded schema file newer than the database, each in its own transaction
 * with the version bump, so a crash mid-migration leaves the previous version. */
static int migrate(struct store *st)
{
    int64_t have, before, legacy = 0;
    int latest = archive_schema_latest(), v = 0;

    if (query_int(st, "PRAGMA user_version", "reading user_version", &have) != 0)
        return -1;
    before = have;
    if (have > latest) {
        snprintf(st->err, sizeof(st->err),
                 "the archive has schema version %lld, newer than this build's %d",
                 (long long)have, latest);
        return -1;
    }
    for (const struct embedded_file *f = schema_files; f->name; f++) {
        char bump[64];
        v++;
        if (v <= have)
            continue;
        /* the version read again inside the write lock: another process opening the same new
         * archive at the same moment may have applied this file since (it failed "table meta
         * already exists" 3 times in 4) */
        if (exec(st, "BEGIN IMMEDIATE") != SQLITE_OK ||
            query_int(st, "PRAGMA user_version", "reading user_version", &have) != 0) {
            rollback(st);
            return -1;
        }
        if (v <= have) {
            exec(st, "COMMIT");
            continue;
        }
        if (exec(st, f->data) != SQLITE_OK) {
            char tmp[sizeof(st->err)];
            snprintf(tmp, sizeof(tmp), "schema %.40s: %.400s", f->name, st->err);
            rollback(st);
            snprintf(st->err, sizeof(st->err), "%s", tmp);
            return -1;
        }
        snprintf(bump, sizeof(bump), "PRAGMA user_version = %d", v);
        if (exec(st, bump) != SQLITE_OK || exec(st, "COMMIT") != SQLITE_OK) {
            rollback(st);
            return -1;
        }
    }
    st->version = v > have ? v : (int)have;
    /* schema 5 keeps an earlier build's raw frames where they are (one row each), readable as
     * before: said once, as the archive is upgraded */
    if (before > 0 && before < 5 && st->version >= 5 &&
        query_int(st, "SELECT count(*) FROM frames", "counting the raw frames", &legacy) == 0 &&
        legacy > 0)
        snprintf(st->note, sizeof(st->note), "archive upgraded from schema %lld to %d: its %lld "
                 "raw frames stored one per row by an earlier build stay so, readable as before "
                 "(export --format candump); new frames go into blocks", (long long)before,
                 st->version, (long long)legacy);
    return 0;
}

const char *store_note(const struct store *st)
{
    return st->note;
}

/* Caps the file below the free space so that SQLITE_FULL comes while the disk has room, and
 * sizes what the WAL may need. The reserve (kept free outside the quota, for the WAL and the
 * shm file) is a property of the disk, not of how full it is at this open: 4 MiB, or a quarter
 * of the space the archive can have (its file and WAL plus the free space) on a small disk.
 * (It was a quarter of the free space at open: a full disk left a reserve near 0 and the next
 * delete could not fit its WAL.) Inside it: the autocheckpoint at a quarter, the largest
 * transaction (a retention step: chunk_rows x STEP_WAL_PER_ROW_B, also a quarter; a batch of
 * a second of data is ~10 KB, --raw's 1000 frames ~100 KB), the rest slack. */
static int apply_quota(struct store *st, const struct store_opts *o)
{
    char dir[4096], *slash, sql[96], wal[4200];
    struct statvfs fs;
    struct stat sb;
    int64_t page, have = 0, free_b, quota, reserve, ckpt_pages;

    if (query_int(st, "PRAGMA page_size", "reading page_size", &page) != 0)
        return -1;
    if (page <= 0) { /* (SQLite's pages are 512 to 65536 bytes: never, but divided by below) */
        snprintf(st->err, sizeof(st->err), "page_size %lld", (long long)page);
        return -1;
    }

    snprintf(dir, sizeof(dir), "%s", o->path);
    slash = strrchr(dir, '/');
    if (slash)
        *slash = '\0';
    else
        strcpy(dir, ".");
    if (stat(o->path, &sb) == 0)
        have = (int64_t)sb.st_size;
    snprintf(wal, sizeof(wal), "%s-wal", o->path);
    if (stat(wal, &sb) == 0)
        have += (int64_t)sb.st_size; /* checkpointed into the file, then truncated */
    if (statvfs(dir, &fs) != 0) {
        snprintf(st->err, sizeof(st->err), "%.300s: %s", dir, strerror(errno));
        return -1;
    }
    free_b = (int64_t)fs.f_bavail * (int64_t)fs.f_frsize;
    reserve = o->reserve_bytes > 0 ? o->reserve_bytes
              : (have + free_b) / 4 < (4 << 20) ? (have + free_b) / 4 : 4 << 20;
    quota = have + free_b - reserve;
    if (o->quota_bytes > 0 && o->quota_bytes < quota)
        quota = o->quota_bytes;
    if (quota < 64 * page)
        quota = 64 * page;
    st->stats.quota_bytes = quota;
    st->max_pages = quota / page;
    /* room kept free before a batch: 1/32 of the quota, 16 pages to 1 MiB (a batch is less) */
    st->headroom_pages = quota / 32 / page;
    if (st->headroom_pages < 16)
        st->headroom_pages = 16;
    if (st->headroom_pages > (1 << 20) / page)
        st->headroom_pages = (1 << 20) / page;
    st->chunk_rows = (int)(reserve / 4 / STEP_WAL_PER_ROW_B);
    if (st->chunk_rows > CHUNK_ROWS_MAX)
        st->chunk_rows = CHUNK_ROWS_MAX;
    if (st->chunk_rows < CHUNK_ROWS_MIN)
        st->chunk_rows = CHUNK_ROWS_MIN;
    snprintf(sql, sizeof(sql), "PRAGMA max_page_count = %lld", (long long)st->max_pages);
    if (exec(st, sql) != SQLITE_OK)
        return -1;
    /* The WAL lives outside max_page_count: keep it inside the reserve (checkpoint at a
     * quarter of it, truncate back to a quarter). */
    ckpt_pages = reserve / 4 / page;
    snprintf(sql, sizeof(sql), "PRAGMA wal_autocheckpoint = %lld",
             (long long)(ckpt_pages < 16 ? 16 : ckpt_pages > 1000 ? 1000 : ckpt_pages));
    if (exec(st, sql) != SQLITE_OK)
        return -1;
    snprintf(sql, sizeof(sql), "PRAGMA journal_size_limit = %lld", (long long)(reserve / 4));
    /* what the WAL may grow to while a reader pins it (store_flush, make_room): the reserve
     * less the shm file and slack; past it the WAL would eat the disk (field notes) */
    st->wal_budget = reserve * 3 / 4;
    snprintf(st->wal_path, sizeof(st->wal_path), "%s-wal", o->path);
    return exec(st, sql) == SQLITE_OK ? 0 : -1;
}

static const char *const role_names[2] = {"daemon", "ingest"};
#define LOCK_REGION 256 /* bytes of ARCHIVE.lock per kind of writer: its lock and who holds it */

static void boot_id(char *boot, size_t len)
{
    FILE *f = fopen("/proc/sys/kernel/random/boot_id", "r");
    snprintf(boot, len, "unknown");
    if (f) {
        if (!fgets(boot, (int)len, f))
            snprintf(boot, len, "unknown");
        fclose(f);
        boot[strcspn(boot, "\n")] = '\0';
    }
}

/* "<role> <boot id> <pid> <this open>": who writes a session (kept with it while it is
 * open). The last word is new at every open (a random uuid's first 8 digits): two writers in
 * two containers may both be pid 1 on one boot, and only this store's sessions are its own. */
static void read_writer(struct store *st)
{
    char boot[64], open_id[64] = "0";
    FILE *f = fopen("/proc/sys/kernel/random/uuid", "r");
    if (f) {
        if (!fgets(open_id, sizeof(open_id), f))
            snprintf(open_id, sizeof(open_id), "0");
        fclose(f);
    }
    open_id[strspn(open_id, "0123456789abcdef")] = '\0';
    boot_id(boot, sizeof(boot));
    snprintf(st->writer, sizeof(st->writer), "%s %.40s %ld %.8s",
             st->role >= 0 ? role_names[st->role] : "none", boot, (long)getpid(), open_id);
}

/* Sets (type F_WRLCK, F_UNLCK) or tests (cmd F_OFD_GETLK) role's region of the lock file. */
static int lock_op(int fd, int role, int cmd, short type, short *held)
{
    struct flock l;
    memset(&l, 0, sizeof(l));
    l.l_type = type;
    l.l_whence = SEEK_SET;
    l.l_start = (off_t)role * LOCK_REGION;
    l.l_len = LOCK_REGION;
    if (fcntl(fd, cmd, &l) != 0)
        return -1;
    if (held)
        *held = l.l_type;
    return 0;
}

/* Who holds role's lock, as its holder wrote it ("pid N, on boot B, since T"), or "". */
static void lock_holder(int fd, int role, char *out, size_t len)
{
    char buf[LOCK_REGION];
    ssize_t n = pread(fd, buf, sizeof(buf) - 1, (off_t)role * LOCK_REGION);
    out[0] = '\0';
    if (n <= 0)
        return;
    buf[n] = '\0';
    buf[strcspn(buf, "\n")] = '\0';
    snprintf(out, len, "%s", buf);
}

/* Takes w's lock on path.lock, waiting up to w->wait_s for another writer of its kind. */
static int take_lock(struct store *st, const char *path, const struct store_writer *w,
                     char *err, size_t len)
{
    char who[LOCK_REGION], boot[64], since[32], line[LOCK_REGION];
    struct timespec t0, now;
    time_t wall = time(NULL);
    struct tm tm;
    int said = 0;

    if ((size_t)snprintf(st->lock_path, sizeof(st->lock_path), "%s.lock", path) >=
        sizeof(st->lock_path)) {
        snprintf(err, len, "%.200s...: the lock file's path is too long", path);
        return -1;
    }
    st->lock_fd = open(st->lock_path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (st->lock_fd < 0) {
        snprintf(err, len, "%s: %s (the writers' lock beside the archive)", st->lock_path,
                 strerror(errno));
        return -1;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    while (lock_op(st->lock_fd, (int)w->role, F_OFD_SETLK, F_WRLCK, NULL) != 0) {
        double waited;
        if (errno != EAGAIN && errno != EACCES) {
            snprintf(err, len, "%s: locking: %s", st->lock_path, strerror(errno));
            return -1;
        }
        lock_holder(st->lock_fd, (int)w->role, who, sizeof(who));
        if (!said && w->on_wait && w->wait_s > 0.0) {
            char why[LOCK_REGION + 4400];
            snprintf(why, sizeof(why), "another evtelem %s (%s) writes %s", role_names[w->role],
                     who[0] ? who : "its pid unknown", path);
            w->on_wait(w->ctx, why);
        }
        said = 1;
        clock_gettime(CLOCK_MONOTONIC, &now);
        waited = (double)(now.tv_sec - t0.tv_sec) + (double)(now.tv_nsec - t0.tv_nsec) * 1e-9;
        if (waited >= w->wait_s) {
            snprintf(err, len, "another evtelem %s (%s) writes %s%s", role_names[w->role],
                     who[0] ? who : "its pid unknown", path,
                     w->wait_s > 0.0 ? "; waited for it in vain" : "");
            return -1;
        }
        nanosleep(&(struct timespec){0, 100000000}, NULL);
    }
    st->role = (int)w->role;
    boot_id(boot, sizeof(boot));
    gmtime_r(&wall, &tm);
    strftime(since, sizeof(since), "%Y-%m-%dT%H:%M:%SZ", &tm);
    memset(line, ' ', sizeof(line));
    line[sizeof(line) - 1] = '\n';
    {
        int n = snprintf(line, sizeof(line) - 1, "pid %ld, on boot %.40s, since %s", (long)getpid(),
                         boot, since);
        if (n > 0 && (size_t)n < sizeof(line) - 1)
            line[n] = '\n'; /* (the region's rest stays blank) */
    }
    if (pwrite(st->lock_fd, line, sizeof(line), (off_t)w->role * LOCK_REGION) !=
        (ssize_t)sizeof(line)) {
        /* who holds it is for messages only: the lock itself is taken */
    }
    return 0;
}

int store_open(struct store **out, const struct store_opts *o, char *err, size_t len)
{
    return store_open_writer(out, o, NULL, err, len);
}

int store_open_writer(struct store **out, const struct store_opts *o,
                      const struct store_writer *w, char *err, size_t len)
{
    struct store *st = calloc(1, sizeof(*st));

    *out = NULL;
    if (!st) {
        snprintf(err, len, "%s: out of memory", o->path);
        return -1;
    }
    st->lock_fd = -1;
    st->role = -1;
    st->reader_wait_s = w ? w->wait_s : 0.0;
    st->on_wait = w ? w->on_wait : NULL;
    st->wait_ctx = w ? w->ctx : NULL;
    snprintf(st->path, sizeof(st->path), "%s", o->path);
    /* another application's file, a newer schema or a damaged archive is refused before the
     * first pragma that writes (journal_mode), so that a refused file keeps every byte */
    if (archive_check_file(o->path, 1, err, len) != 0) {
        store_close(st);
        return -1;
    }
    /* One thread uses a connection (the daemon's one loop, or a command): no connection mutex,
     * and no memory statistics, whose global mutex SQLite takes on every allocation (a frame
     * stored took ~7 lock/unlock pairs; bench/raw.sh). The config call fails harmlessly once
     * SQLite is initialised (a second archive in the same process). */
    sqlite3_config(SQLITE_CONFIG_MEMSTATUS, 0);
    if (sqlite3_open_v2(o->path, &st->db,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                        NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", o->path, st->db ? sqlite3_errmsg(st->db) : "cannot open");
        store_close(st);
        return -1;
    }
    sqlite3_busy_timeout(st->db, 2000);
    if (archive_check_db(st->db, o->path, o->check_sessions_only, err, len) != 0) {
        store_close(st);
        return -1;
    }
    /* (after the checks, which write nothing: a refused file gets no lock file beside it) */
    if (w && take_lock(st, o->path, w, err, len) != 0) {
        store_close(st);
        return -1;
    }
    if (exec(st, "PRAGMA journal_mode = WAL") != SQLITE_OK ||
        exec(st, "PRAGMA synchronous = NORMAL") != SQLITE_OK ||
        /* a writer touches the tables' last pages: 1 MiB of cache is as fast as SQLite's
         * default 2 MB and keeps a Pi's RSS 1.7 MB lower (bench/raw.sh) */
        exec(st, "PRAGMA cache_size = -1024") != SQLITE_OK ||
        /* The schema's session references are kept by the store instead (check_sessions, once
         * per session per batch; deletes go children first): enforced per row they cost a
         * sixth of storing a raw frame (bench/raw.sh). */
        exec(st, "PRAGMA foreign_keys = OFF") != SQLITE_OK ||
        migrate(st) != 0 ||
        apply_quota(st, o) != 0) {
        snprintf(err, len, "%s: %s", o->path, st->err);
        store_close(st);
        return -1;
    }
    read_writer(st);
    for (int k = 0; k < S_COUNT; k++)
        if (sqlite3_prepare_v3(st->db, insert_sql[k], -1, SQLITE_PREPARE_PERSISTENT, &st->ins[k],
                               NULL) != SQLITE_OK) {
            snprintf(err, len, "%s: %s", o->path, sqlite3_errmsg(st->db));
            store_close(st);
            return -1;
        }
    for (int k = 0; k < Q_COUNT; k++)
        if (sqlite3_prepare_v3(st->db, query_sql[k], -1, SQLITE_PREPARE_PERSISTENT, &st->qs[k],
                               NULL) != SQLITE_OK) {
            snprintf(err, len, "%s: %s", o->path, sqlite3_errmsg(st->db));
            store_close(st);
            return -1;
        }
    if (query_int(st, "SELECT count(*) FROM outbox", "counting the outbox", &st->outbox_rows) != 0 ||
        query_int(st, "SELECT max(id) FROM outbox", "reading the outbox", &st->outbox_last_id) != 0) {
        snprintf(err, len, "%s: %s", o->path, st->err);
        store_close(st);
        return -1;
    }
    *out = st;
    return 0;
}

static void free_queue(struct store *st)
{
    for (size_t i = 0; i < st->nq; i++)
        free_row(&st->q[i]);
    st->nq = 0;
}

void store_close(struct store *st)
{
    if (!st)
        return;
    if (st->fb)
        frames_emit(st);
    if (st->db && st->nq)
        store_flush(st);
    while (st->db && st->victim && evict_step(st) > 0)
        ; /* a session being deleted goes whole, not half */
    free_queue(st);
    free(st->q);
    frames_builder_destroy(st->fb);
    for (int k = 0; k < S_COUNT; k++)
        sqlite3_finalize(st->ins[k]);
    for (int k = 0; k < Q_COUNT; k++)
        sqlite3_finalize(st->qs[k]);
    if (st->db)
        sqlite3_close(st->db);
    if (st->lock_fd >= 0)
        close(st->lock_fd); /* the lock goes with it (never the file: another may hold it) */
    free(st);
}

static struct qrow *push(struct store *st, int kind, int64_t session)
{
    struct qrow *r;
    if (st->nq == st->capq) {
        size_t nc = st->capq ? st->capq * 2 : 1024;
        struct qrow *q = realloc(st->q, nc * sizeof(*q));
        if (!q) {
            st->stats.dropped_rows++;
            return NULL;
        }
        st->q = q;
        st->capq = nc;
    }
    r = &st->q[st->nq++];
    memset(r, 0, sizeof(*r));
    r->kind = kind;
    r->session = session;
    return r;
}

static char *dup_or_null(const char *s)
{
    size_t n;
    char *d;
    if (!s)
        return NULL;
    n = strlen(s) + 1;
    d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

int store_add_sample(struct store *st, int64_t session, const struct store_sample *s)
{
    struct qrow *r = push(st, S_SAMPLE, session);
    if (!r)
        return -1;
    r->u.sample = *s;
    return 0;
}

int store_add_model(struct store *st, int64_t session, const struct store_model *m)
{
    struct qrow *r = push(st, S_MODEL, session);
    if (!r)
        return -1;
    r->u.model = *m;
    return 0;
}

/* A finished block (k = 1) into the queue, or the frames it held (n) counted lost. */
static int queue_block(struct store *st, int k, struct frames_block *blk, size_t n)
{
    struct qrow *r;
    if (k == 0)
        return 0;
    if (k < 0 || !(r = push(st, S_BLOCK, blk->session))) {
        if (k > 0)
            frames_block_free(blk);
        /* push counted one row of them already */
        st->stats.dropped_rows += (int64_t)n - (k > 0 ? 1 : 0);
        snprintf(st->err, sizeof(st->err), "a block of %zu raw frames could not be made (no "
                 "memory)", n);
        return -1;
    }
    r->u.block = *blk;
    return 0;
}

/* The open block, finished into the queue (its row is written with the next batch). */
static int frames_emit(struct store *st)
{
    struct frames_block blk;
    size_t n;
    if (!st->fb || (n = frames_builder_pending(st->fb)) == 0)
        return 0;
    return queue_block(st, frames_builder_finish(st->fb, &blk), &blk, n);
}

int store_add_frame_rec(struct store *st, int64_t session, const fb_frame *fr)
{
    struct frames_block blk;
    size_t n;
    if (!st->fb && !(st->fb = frames_builder_create())) {
        st->stats.dropped_rows++;
        snprintf(st->err, sizeof(st->err), "no memory for a block of raw frames");
        return -1;
    }
    n = frames_builder_pending(st->fb);
    return queue_block(st, frames_builder_add(st->fb, session, fr, &blk), &blk, n);
}

int store_add_frame(struct store *st, int64_t session, int64_t mono_ns, const char *iface,
                    uint32_t can_id, unsigned flags, const uint8_t *data, size_t len)
{
    fb_frame fr;
    memset(&fr, 0, sizeof(fr));
    fr.t_ns = mono_ns;
    snprintf(fr.iface, sizeof(fr.iface), "%s", iface);
    fr.f.extended = (can_id & 0x80000000u) != 0;
    fr.f.id = can_id & 0x1FFFFFFFu;
    fr.f.rtr = flags & 1u;
    fr.f.fd = (flags & 2u) != 0;
    fr.f.error = (flags & 4u) != 0;
    fr.f.fd_flags = (uint8_t)((flags >> 4) & 3u);
    fr.f.len = (uint8_t)(len > 64 ? 64 : len);
    memcpy(fr.f.data, data, fr.f.len);
    return store_add_frame_rec(st, session, &fr);
}

void store_frames_commit_partial(struct store *st, int on)
{
    st->frames_partial = on;
}

static int add_text(struct store *st, int kind, int64_t session, int64_t mono_ns, double value,
                    double utc_s, const char *t1, const char *t2)
{
    struct qrow *r = push(st, kind, session);
    if (!r)
        return -1;
    r->u.misc.mono_ns = mono_ns;
    r->u.misc.value = value;
    r->u.misc.utc_s = utc_s;
    r->text1 = dup_or_null(t1);
    r->text2 = dup_or_null(t2);
    if ((t1 && !r->text1) || (t2 && !r->text2)) {
        free(r->text1);
        free(r->text2);
        st->nq--;
        st->stats.dropped_rows++;
        return -1;
    }
    return 0;
}

int store_add_line(struct store *st, int64_t session, int64_t mono_ns, const char *source,
                   const char *line)
{
    return add_text(st, S_LINE, session, mono_ns, 0.0, 0.0, source, line);
}

int store_add_signal(struct store *st, int64_t session, int64_t mono_ns, const char *name,
                     double value)
{
    return add_text(st, S_SIGNAL, session, mono_ns, value, 0.0, name, NULL);
}

int store_add_event(struct store *st, int64_t session, int64_t mono_ns, double utc_s,
                    const char *name, const char *detail)
{
    return add_text(st, S_EVENT, session, mono_ns, 0.0, utc_s, name, detail);
}

static void bind_real(sqlite3_stmt *s, int i, double x)
{
    if (isfinite(x))
        sqlite3_bind_double(s, i, x);
    else
        sqlite3_bind_null(s, i);
}

static int write_row(struct store *st, const struct qrow *r)
{
    sqlite3_stmt *s = st->ins[r->kind];
    int i = 1, rc;

    sqlite3_reset(s);
    if (r->kind == S_OUTBOX) {
        sqlite3_bind_text(s, 1, r->text1, -1, SQLITE_STATIC);
        sqlite3_bind_blob(s, 2, r->text2, (int)strlen(r->text2), SQLITE_STATIC);
        sqlite3_bind_int(s, 3, (int)r->u.misc.value);
        sqlite3_bind_int(s, 4, (int)r->u.misc.utc_s);
        rc = sqlite3_step(s);
        sqlite3_reset(s);
        return rc;
    }
    if (r->session > 0)
        sqlite3_bind_int64(s, i++, r->session);
    else
        sqlite3_bind_null(s, i++); /* an event outside every session (events.session NULL) */
    switch (r->kind) {
    case S_SAMPLE: {
        const struct store_sample *x = &r->u.sample;
        const double v[] = {x->utc_s, x->speed_mps, x->lat, x->lon, x->elevation_m, x->grade,
                            x->heading_deg, x->wind_u_mps, x->wind_v_mps, x->air_temp_c,
                            x->pressure_kpa, x->pack_v, x->pack_a, x->power_kw, x->energy_kwh,
                            x->soc_pct, x->motor_rpm, x->battery_temp_c, x->bus_speed_mps,
                            x->aux_kw, x->motor_current_a, x->motor_voltage_v, x->motor_temp_c,
                            x->controller_temp_c, x->throttle_pct, x->regen, x->brake,
                            x->reverse, x->fault};
        sqlite3_bind_int64(s, i++, x->mono_ns);
        for (size_t k = 0; k < sizeof(v) / sizeof(v[0]); k++)
            bind_real(s, i++, v[k]);
        break;
    }
    case S_MODEL: {
        const struct store_model *x = &r->u.model;
        const double v[] = {x->power_kw, x->current_a, x->energy_kwh, x->soc_pct,
                            x->soc_measured_current_pct, x->range_km, x->residual_kw,
                            x->residual_mean_kw, x->residual_sd_kw};
        sqlite3_bind_int64(s, i++, x->mono_ns);
        for (size_t k = 0; k < sizeof(v) / sizeof(v[0]); k++)
            bind_real(s, i++, v[k]);
        break;
    }
    case S_BLOCK: {
        const struct frames_block *b = &r->u.block;
        sqlite3_bind_int64(s, i++, b->first_ns);
        sqlite3_bind_int64(s, i++, b->last_ns);
        sqlite3_bind_int64(s, i++, b->frames);
        sqlite3_bind_blob(s, i++, b->ids, (int)b->ids_len, SQLITE_STATIC);
        sqlite3_bind_text(s, i++, b->ifaces, -1, SQLITE_STATIC);
        sqlite3_bind_int(s, i++, FRAMES_CODEC);
        sqlite3_bind_int64(s, i++, b->raw_bytes);
        sqlite3_bind_blob(s, i++, b->data, (int)b->len, SQLITE_STATIC);
        break;
    }
    case S_LINE:
        sqlite3_bind_int64(s, i++, r->u.misc.mono_ns);
        sqlite3_bind_text(s, i++, r->text1, -1, SQLITE_STATIC);
        sqlite3_bind_text(s, i++, r->text2, -1, SQLITE_STATIC);
        break;
    case S_SIGNAL:
        sqlite3_bind_int64(s, i++, r->u.misc.mono_ns);
        sqlite3_bind_text(s, i++, r->text1, -1, SQLITE_STATIC);
        sqlite3_bind_double(s, i++, r->u.misc.value);
        break;
    case S_EVENT:
        sqlite3_bind_int64(s, i++, r->u.misc.mono_ns);
        bind_real(s, i++, r->u.misc.utc_s);
        sqlite3_bind_text(s, i++, r->text1, -1, SQLITE_STATIC);
        if (r->text2)
            sqlite3_bind_text(s, i++, r->text2, -1, SQLITE_STATIC);
        else
            sqlite3_bind_null(s, i++);
        break;
    default:
        break;
    }
    rc = sqlite3_step(s);
    sqlite3_reset(s);
    return rc;
}

/* Another process that has the archive open: " (pid N, comm)" into st->reader, from /proc (""
 * when it does not tell: another PID namespace, no permission). Run only when a reader pins the
 * WAL, to say who. */
static void find_reader(struct store *st)
{
    char real[4200], link[4200], fdp[64], path[4300];
    DIR *d = opendir("/proc");
    struct dirent *e;
    st->reader[0] = '\0';
    if (!d || !realpath(st->wal_path, real)) {
        if (d)
            closedir(d);
        return;
    }
    real[strlen(real) - 4] = '\0'; /* the archive itself, not its -wal */
    while ((e = readdir(d)) && !st->reader[0]) {
        long pid = strtol(e->d_name, NULL, 10);
        DIR *fds;
        struct dirent *f;
        if (pid <= 0 || pid == (long)getpid())
            continue;
        snprintf(fdp, sizeof(fdp), "/proc/%ld/fd", pid);
        if (!(fds = opendir(fdp)))
            continue;
        while ((f = readdir(fds))) {
            ssize_t n;
            snprintf(path, sizeof(path), "%s/%s", fdp, f->d_name);
            n = readlink(path, link, sizeof(link) - 1);
            if (n <= 0)
                continue;
            link[n] = '\0';
            if (strcmp(link, real) == 0) {
                char comm[64] = "?";
                FILE *c;
                snprintf(path, sizeof(path), "/proc/%ld/comm", pid);
                if ((c = fopen(path, "r"))) {
                    if (fgets(comm, sizeof(comm), c))
                        comm[strcspn(comm, "\n")] = '\0';
                    fclose(c);
                }
                snprintf(st->reader, sizeof(st->reader), " (pid %ld, %.60s)", pid, comm);
                break;
            }
        }
        closedir(fds);
    }
    closedir(d);
}

static int64_t wal_bytes(const struct store *st)
{
    struct stat sb;
    return st->wal_path[0] && stat(st->wal_path, &sb) == 0 ? (int64_t)sb.st_size : 0;
}

/* Empties the WAL into the file (TRUNCATE), without waiting: a reader holding an old snapshot
 * makes it SQLITE_BUSY, which is noted (st->pinned), not an error. */
static int checkpoint(struct store *st)
{
    int rc;
    sqlite3_busy_timeout(st->db, 0);
    rc = sqlite3_wal_checkpoint_v2(st->db, NULL, SQLITE_CHECKPOINT_TRUNCATE, NULL, NULL);
    sqlite3_busy_timeout(st->db, 2000);
    if (rc == SQLITE_BUSY) {
        if (!st->pinned)
            find_reader(st);
        st->pinned = 1;
        return 0;
    }
    if (rc == SQLITE_OK)
        st->pinned = 0;
    return rc == SQLITE_OK ? 0 : set_err(st, "checkpointing the WAL");
}

/* Room for need more bytes in the WAL (its budget, inside the reserve). A reader that holds an
 * old snapshot keeps the WAL from being emptied, and every write then grows it (the field
 * notes: until the disk is full); a writer allowed to wait (reader_wait_s) waits for it, up to
 * that long. Returns 1 with room, 0 when a reader still pins it (st->pinned, st->reader). */
static int wal_room(struct store *st, int64_t need)
{
    struct timespec t0, now;
    int said = 0;
    if (!st->wal_budget || wal_bytes(st) + need <= st->wal_budget)
        return 1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (;;) {
        if (checkpoint(st) != 0)
            return 1; /* not a reader: the write will say what is wrong */
        if (!st->pinned && wal_bytes(st) + need <= st->wal_budget)
            return 1;
        if (!st->pinned)
            return 1; /* emptied, and still short: the batch is larger than the budget */
        clock_gettime(CLOCK_MONOTONIC, &now);
        if ((double)(now.tv_sec - t0.tv_sec) + (double)(now.tv_nsec - t0.tv_nsec) * 1e-9 >=
            st->reader_wait_s)
            return 0;
        if (!said && st->on_wait) {
            char why[4600];
            snprintf(why, sizeof(why), "a reader%s holds %s: its WAL cannot be emptied",
                     st->reader, st->path);
            st->on_wait(st->wait_ctx, why);
        }
        said = 1;
        nanosleep(&(struct timespec){0, 100000000}, NULL);
    }
}

/* One retention step: marks the oldest closed session (complete, truncated or interrupted, by
 * age) 'deleting', or goes on with the one marked; deletes at most chunk_rows rows of one of its
 * tables, or at the end the session's row; then checkpoints. Each step is its own transaction
 * (a crash between steps leaves a 'deleting' session, finished by the next step). Returns 1
 * after a step, 0 when no session is left to delete, -1 with the message set. */
static int evict_step(struct store *st)
{
    static const char *const del[] = {
        /* blocks of up to 4,096 frames each: a sixteenth of the rows a step (their pages go to
         * the freelist; only the b-tree's and the freelist's pages reach the WAL) */
        "DELETE FROM frame_blocks WHERE rowid IN (SELECT rowid FROM frame_blocks WHERE session = "
        "?1 LIMIT ?2)",
        "DELETE FROM frames WHERE rowid IN (SELECT rowid FROM frames WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM lines WHERE rowid IN (SELECT rowid FROM lines WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM signals WHERE rowid IN (SELECT rowid FROM signals WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM events WHERE rowid IN (SELECT rowid FROM events WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM samples WHERE session = ?1 AND mono_ns IN (SELECT mono_ns FROM samples "
        "WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM model WHERE session = ?1 AND mono_ns IN (SELECT mono_ns FROM model "
        "WHERE session = ?1 LIMIT ?2)",
        "DELETE FROM sessions WHERE id = ?1",
    };
    const int n_del = (int)(sizeof(del) / sizeof(del[0]));
    sqlite3_stmt *q;
    int rc;

    /* a step's WAL must fit: with a reader pinning the WAL, deleting only grows it */
    if (!wal_room(st, (int64_t)st->chunk_rows * STEP_WAL_PER_ROW_B))
        return 0;
    if (st->victim == 0) {
        int64_t id;
        char sql[96];
        if (query_int(st, "SELECT coalesce((SELECT min(id) FROM sessions WHERE state = "
                          "'deleting'), (SELECT min(id) FROM sessions WHERE end_mono_ns IS NOT "
                          "NULL AND state <> 'open'))", "finding a session to delete", &id) != 0)
            return -1;
        if (id <= 0)
            return 0;
        snprintf(sql, sizeof(sql), "UPDATE sessions SET state = 'deleting' WHERE id = %lld",
                 (long long)id);
        if (exec(st, sql) != SQLITE_OK)
            return set_err(st, "marking a session for deletion");
        st->victim = id;
        st->victim_table = 0;
    }
    while (st->victim_table < n_del) {
        int last = st->victim_table == n_del - 1;
        if (sqlite3_prepare_v2(st->db, del[st->victim_table], -1, &q, NULL) != SQLITE_OK)
            return set_err(st, "deleting an old session");
        sqlite3_bind_int64(q, 1, st->victim);
        if (!last)
            sqlite3_bind_int(q, 2, st->victim_table == 0 ? st->chunk_rows / 16 + 1 : st->chunk_rows);
        rc = sqlite3_step(q);
        sqlite3_finalize(q);
        if (rc != SQLITE_DONE)
            return set_err(st, "deleting an old session");
        if (last) {
            st->stats.evicted_sessions++;
            st->victim = 0;
            return checkpoint(st) == 0 ? 1 : -1;
        }
        if (sqlite3_changes(st->db) > 0)
            return checkpoint(st) == 0 ? 1 : -1;
        st->victim_table++; /* this table holds no more of it */
    }
    return 1;
}

/* Free pages inside the quota (never-used ones and the freelist's) into *out: negative when
 * the file is over a quota lowered since it grew. Returns 0, or -1 with the message set. */
static int free_pages(struct store *st, int64_t *out)
{
    int64_t used, freelist;
    if (query_int(st, "PRAGMA page_count", "reading page_count", &used) != 0 ||
        query_int(st, "PRAGMA freelist_count", "reading freelist_count", &freelist) != 0)
        return -1;
    *out = st->max_pages - used + freelist;
    return 0;
}

/* Retention steps until the headroom is free and no session is half deleted, at most max_steps
 * of them. Returns 1 if the headroom is free, 0 if it is not (no session left to delete, or
 * the steps ran out), -1 with the message set. */
static int make_room(struct store *st, int max_steps)
{
    for (int k = 0;; k++) {
        int64_t f;
        int rc;
        if (free_pages(st, &f) != 0)
            return -1;
        if (f >= st->headroom_pages && st->victim == 0)
            return 1;
        if (k == max_steps)
            return f >= st->headroom_pages;
        if ((rc = evict_step(st)) <= 0)
            return rc;
    }
}

/* Counts a dropped batch's rows against their sessions (the latest 8 sessions are kept). */
static void note_dropped(struct store *st)
{
    const size_t n = sizeof(st->dropped) / sizeof(st->dropped[0]);
    for (size_t i = 0; i < st->nq; i++) {
        int64_t id = st->q[i].session;
        size_t k;
        if (id <= 0 || st->q[i].kind == S_OUTBOX)
            continue;
        for (k = 0; k < n && st->dropped[k].session != id; k++)
            ;
        if (k == n) { /* a new one replaces the oldest */
            memmove(&st->dropped[1], &st->dropped[0], (n - 1) * sizeof(st->dropped[0]));
            st->dropped[0].session = id;
            st->dropped[0].rows = 0;
            k = 0;
        }
        st->dropped[k].rows += row_weight(&st->q[i]);
    }
}

static int64_t queued_rows(const struct store *st)
{
    int64_t n = 0;
    for (size_t i = 0; i < st->nq; i++)
        n += row_weight(&st->q[i]);
    return n;
}

/* The WAL the queue's batch needs: a row's measured worst, a block's compressed bytes twice
 * (its overflow pages, and their b-tree's) */
static int64_t queued_wal_b(const struct store *st)
{
    int64_t b = 0;
    for (size_t i = 0; i < st->nq; i++)
        b += st->q[i].kind == S_BLOCK ? 2 * (int64_t)st->q[i].u.block.len + STEP_WAL_PER_ROW_B
                                      : STEP_WAL_PER_ROW_B;
    return b;
}

static int64_t dropped_rows_of(struct store *st, int64_t id)
{
    for (size_t k = 0; k < sizeof(st->dropped) / sizeof(st->dropped[0]); k++)
        if (st->dropped[k].session == id)
            return st->dropped[k].rows;
    return 0;
}

/* Inside the batch's transaction: rows of a session the archive does not hold (never begun,
 * or deleted meanwhile) are not written but dropped and counted, with a message, so that no
 * row ever points at no session. Returns SQLITE_OK or SQLite's error. */
static int check_sessions(struct store *st)
{
    sqlite3_stmt *q = st->qs[Q_SESSION_EXISTS];
    int64_t known = 0, missing = 0;
    size_t k = 0;

    for (size_t i = 0; i < st->nq; i++) {
        struct qrow *r = &st->q[i];
        int64_t id = r->kind == S_OUTBOX ? 0 : r->session;
        if (id > 0 && id != known && id != missing) {
            int rc;
            sqlite3_reset(q);
            sqlite3_bind_int64(q, 1, id);
            rc = sqlite3_step(q);
            sqlite3_reset(q);
            if (rc == SQLITE_ROW)
                known = id;
            else if (rc == SQLITE_DONE)
                missing = id;
            else
                return rc;
        }
        if (id > 0 && id == missing) {
            st->stats.dropped_rows += row_weight(r);
            free_row(r);
            snprintf(st->err, sizeof(st->err), "rows of session %lld, which the archive does "
                     "not hold, not stored", (long long)id);
            continue;
        }
        if (k != i)
            st->q[k] = *r;
        k++;
    }
    st->nq = k;
    return SQLITE_OK;
}

/* Rows of data in the queue (not only events, outbox messages or nothing): what makes room
 * worth making. An ingest stopped at once deleted an old drive for a session of no rows. */
static int data_queued(const struct store *st)
{
    for (size_t i = 0; i < st->nq; i++)
        if (st->q[i].kind != S_EVENT && st->q[i].kind != S_OUTBOX)
            return 1;
    return 0;
}

int store_flush(struct store *st)
{
    int attempt;

    if (st->frames_partial && st->fb && frames_builder_pending(st->fb) > 0)
        frames_emit(st); /* the daemon: what came since the last commit, as a (small) block */
    if (st->nq == 0)
        return 0;
    /* room made before it is needed: a few steps per batch while the headroom is short (a
     * failure here is kept in the message; the batch is still written if it fits), and only
     * for rows that are coming */
    if (data_queued(st))
        make_room(st, PROACTIVE_STEPS);
    /* the batch's WAL must fit: a reader pinning it is waited for (an ingest), or the batch
     * held in memory, bounded (the daemon, whose loop must not wait) */
    if (!wal_room(st, queued_wal_b(st))) {
        if (st->reader_wait_s <= 0.0 && st->nq < HOLD_ROWS) {
            snprintf(st->err, sizeof(st->err), "a reader%s holds the archive: %zu rows held "
                     "until its WAL can be emptied", st->reader, st->nq);
            return 0;
        }
        snprintf(st->err, sizeof(st->err), "a reader%s held the archive past the wait: its WAL "
                 "could not be emptied; the batch is not written", st->reader);
        snprintf(st->drop_why, sizeof(st->drop_why), "%s", st->err);
        st->stats.dropped_rows += queued_rows(st);
        note_dropped(st);
        free_queue(st);
        return -1;
    }
    for (attempt = 0; attempt <= MAX_EVICT; attempt++) {
        int rc = exec(st, "BEGIN IMMEDIATE");
        int64_t outbox_n = 0, outbox_last = 0;
        size_t i;
        if (rc == SQLITE_OK)
            rc = check_sessions(st);
        if (rc == SQLITE_OK) {
            for (i = 0; i < st->nq; i++) {
                rc = write_row(st, &st->q[i]);
                if (rc != SQLITE_DONE)
                    break;
                if (st->q[i].kind == S_OUTBOX) {
                    outbox_n++;
                    outbox_last = sqlite3_last_insert_rowid(st->db);
                }
            }
            if (i == st->nq)
                rc = exec(st, "COMMIT");
        }
        if (rc == SQLITE_OK || rc == SQLITE_DONE) {
            st->outbox_rows += outbox_n;
            if (outbox_n > 0)
                st->outbox_last_id = outbox_last;
            st->stats.batches++;
            st->stats.rows += queued_rows(st);
            free_queue(st);
            return 0;
        }
        set_err(st, "writing a batch");
        rollback(st);
        /* full: delete whole sessions, a step at a time, until the headroom is free */
        if ((rc & 0xff) != SQLITE_FULL || make_room(st, 1 << 30) != 1)
            break;
    }
    if (st->pinned)
        snprintf(st->drop_why, sizeof(st->drop_why), "a reader%s held the archive, so that its "
                 "WAL could not be emptied and no room could be made", st->reader);
    else
        snprintf(st->drop_why, sizeof(st->drop_why), "it is full and no closed session is left "
                 "to make room");
    st->stats.dropped_rows += queued_rows(st);
    note_dropped(st);
    free_queue(st);
    return -1;
}

const char *store_drop_reason(struct store *st)
{
    return st->drop_why;
}

int store_session_begin(struct store *st, const struct store_session *s, int64_t *id)
{
    return store_session_begin_bundle(st, s, NULL, 0, id, NULL);
}

/* A stored complete session of the bundle: 1 with its id, 0 without, -1 on an error. */
static int bundle_complete(struct store *st, const char *hash, int64_t *id)
{
    sqlite3_stmt *q;
    int rc;
    *id = 0;
    if (sqlite3_prepare_v2(st->db, "SELECT min(id) FROM sessions WHERE bundle_hash = ? AND "
                                   "state = 'complete'", -1, &q, NULL) != SQLITE_OK)
        return -1;
    sqlite3_bind_text(q, 1, hash, -1, SQLITE_STATIC);
    rc = sqlite3_step(q);
    if (rc == SQLITE_ROW)
        *id = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    return rc == SQLITE_ROW ? *id > 0 : -1;
}

int store_session_begin_bundle(struct store *st, const struct store_session *s,
                               const char *bundle_hash, int unless_stored, int64_t *id,
                               int64_t *already)
{
    sqlite3_stmt *q = st->qs[Q_SESSION_BEGIN];
    int rc, attempt;

    if (already)
        *already = 0;
    if (store_flush(st) != 0)
        return -1;
    for (attempt = 0; attempt <= MAX_EVICT; attempt++) {
        /* the check and the insert in one transaction: two ingests of one bundle at once
         * (they were stored twice, both complete, 3 times in 3) */
        if (exec(st, "BEGIN IMMEDIATE") != SQLITE_OK)
            return set_err(st, "starting a session");
        if (bundle_hash && unless_stored) {
            int64_t found;
            int k = bundle_complete(st, bundle_hash, &found);
            if (k != 0) {
                if (k > 0) {
                    exec(st, "COMMIT");
                    if (already)
                        *already = found;
                    *id = 0;
                    return 0;
                }
                set_err(st, "looking for a bundle");
                rollback(st);
                return -1;
            }
        }
        sqlite3_reset(q);
        sqlite3_bind_text(q, 1, s->name, -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(q, 2, s->vehicle ? s->vehicle : "", -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(q, 3, s->profile, -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(q, 4, s->source ? s->source : "", -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(q, 5, s->boot_id, -1, SQLITE_TRANSIENT);
        sqlite3_bind_int64(q, 6, s->start_mono_ns);
        bind_real(q, 7, s->start_utc_s);
        sqlite3_bind_text(q, 8, s->profile_sets, -1, SQLITE_TRANSIENT);
        sqlite3_bind_text(q, 9, st->writer, -1, SQLITE_STATIC);
        rc = sqlite3_step(q);
        sqlite3_reset(q);
        if (rc == SQLITE_DONE) {
            *id = sqlite3_last_insert_rowid(st->db);
            if (bundle_hash) {
                sqlite3_stmt *h;
                if (sqlite3_prepare_v2(st->db, "UPDATE sessions SET bundle_hash = ? WHERE id = ?",
                                       -1, &h, NULL) != SQLITE_OK)
                    rc = SQLITE_ERROR;
                else {
                    sqlite3_bind_text(h, 1, bundle_hash, -1, SQLITE_STATIC);
                    sqlite3_bind_int64(h, 2, *id);
                    rc = sqlite3_step(h);
                    sqlite3_finalize(h);
                }
            }
            if (rc == SQLITE_DONE && (rc = exec(st, "COMMIT")) == SQLITE_OK)
                return 0;
        }
        set_err(st, "starting a session");
        rollback(st);
        if ((rc & 0xff) != SQLITE_FULL || make_room(st, 1 << 30) != 1)
            return -1;
    }
    return set_err(st, "starting a session");
}

int store_session_set_start(struct store *st, int64_t id, int64_t start_mono_ns, double start_utc_s)
{
    sqlite3_stmt *q = st->qs[Q_SESSION_START];
    int rc;

    sqlite3_reset(q);
    sqlite3_bind_int64(q, 1, start_mono_ns);
    bind_real(q, 2, start_utc_s);
    sqlite3_bind_int64(q, 3, id);
    rc = sqlite3_step(q);
    sqlite3_reset(q);
    return rc == SQLITE_DONE ? 0 : set_err(st, "starting a session");
}

/* Closed sessions retention could delete (for a message). */
static int64_t closed_sessions(struct store *st)
{
    int64_t n = 0;
    query_int(st, "SELECT count(*) FROM sessions WHERE end_mono_ns IS NOT NULL AND state <> "
                  "'open'", "counting closed sessions", &n);
    return n;
}

/* Closes a session from the rows it holds: its extent (first and last row; with no samples,
 * its frames' or events'), and a summary computed from them, marked with the state and why. */
static int close_from_rows(struct store *st, int64_t id, const char *state, const char *why,
                           char *stored, size_t slen)
{
    static const char *const sql =
        "SELECT (SELECT count(*) FROM samples WHERE session = ?1), "
        "coalesce((SELECT min(mono_ns) FROM samples WHERE session = ?1), (SELECT min(first_ns) "
        "FROM frame_blocks WHERE session = ?1), (SELECT min(mono_ns) "
        "FROM frames WHERE session = ?1), (SELECT min(mono_ns) FROM events WHERE session = ?1), "
        "(SELECT start_mono_ns FROM sessions WHERE id = ?1)), "
        "coalesce((SELECT max(mono_ns) FROM samples WHERE session = ?1), (SELECT max(last_ns) "
        "FROM frame_blocks WHERE session = ?1), (SELECT max(mono_ns) "
        "FROM frames WHERE session = ?1), (SELECT max(mono_ns) FROM events WHERE session = ?1), "
        "(SELECT start_mono_ns FROM sessions WHERE id = ?1)), "
        "(SELECT utc_s FROM samples WHERE session = ?1 ORDER BY mono_ns LIMIT 1), "
        "(SELECT utc_s FROM samples WHERE session = ?1 ORDER BY mono_ns DESC LIMIT 1), "
        "(SELECT energy_kwh FROM samples WHERE session = ?1 AND energy_kwh IS NOT NULL ORDER BY "
        "mono_ns LIMIT 1), "
        "(SELECT energy_kwh FROM samples WHERE session = ?1 AND energy_kwh IS NOT NULL ORDER BY "
        "mono_ns DESC LIMIT 1), "
        "(SELECT energy_kwh FROM model WHERE session = ?1 AND energy_kwh IS NOT NULL ORDER BY "
        "mono_ns LIMIT 1), "
        "(SELECT energy_kwh FROM model WHERE session = ?1 AND energy_kwh IS NOT NULL ORDER BY "
        "mono_ns DESC LIMIT 1), "
        /* SOC: the car's own where the bus gave one, else the ch. 3 estimate (pipeline.c) */
        "coalesce((SELECT soc_pct FROM samples WHERE session = ?1 AND soc_pct IS NOT NULL "
        "ORDER BY mono_ns LIMIT 1), (SELECT soc_measured_current_pct FROM model WHERE session = "
        "?1 AND soc_measured_current_pct IS NOT NULL ORDER BY mono_ns LIMIT 1)), "
        "coalesce((SELECT soc_pct FROM samples WHERE session = ?1 AND soc_pct IS NOT NULL "
        "ORDER BY mono_ns DESC LIMIT 1), (SELECT soc_measured_current_pct FROM model WHERE "
        "session = ?1 AND soc_measured_current_pct IS NOT NULL ORDER BY mono_ns DESC LIMIT 1)), "
        /* distance: each row's speed over the step before it (holes of over 2 s not bridged) */
        "(SELECT sum(speed_mps * dt) FROM (SELECT speed_mps, (mono_ns - lag(mono_ns) OVER "
        "(ORDER BY mono_ns)) / 1e9 AS dt FROM samples WHERE session = ?1) WHERE dt > 0 AND "
        "dt <= 2.0), "
        "EXISTS (SELECT 1 FROM samples WHERE session = ?1 AND soc_pct IS NOT NULL)";
    sqlite3_stmt *q;
    int64_t n, t0, t1, lost;
    double v[9];
    char js[4096];
    struct jbuf b;
    int rc, bus_soc;

    frames_emit(st);
    store_flush(st); /* what it cannot take is counted (lost) */
    lost = dropped_rows_of(st, id);
    if (sqlite3_prepare_v2(st->db, sql, -1, &q, NULL) != SQLITE_OK)
        return set_err(st, "reading a session's rows");
    sqlite3_bind_int64(q, 1, id);
    if (sqlite3_step(q) != SQLITE_ROW) {
        set_err(st, "reading a session's rows");
        sqlite3_finalize(q);
        return -1;
    }
    n = sqlite3_column_int64(q, 0);
    t0 = sqlite3_column_int64(q, 1);
    t1 = sqlite3_column_int64(q, 2);
    for (int k = 0; k < 9; k++)
        v[k] = sqlite3_column_type(q, 3 + k) == SQLITE_NULL ? (double)NAN
                                                         : sqlite3_column_double(q, 3 + k);
    bus_soc = sqlite3_column_int(q, 12);
    sqlite3_finalize(q);
    /* v: utc first, last; energy measured first, last; model first, last; soc first, last;
     * distance m. Energies over the rows held: last minus first of the running sums; absent
     * (null) where no row had one, as in the pipeline's own summary. */
    {
        double e = v[3] - v[2], m = v[5] - v[4];
        jb_init(&b, js, sizeof(js));
        jb_begin(&b, NULL);
        jb_str(&b, "state", state);
        jb_num(&b, "duration_s", (double)(t1 - t0) / 1e9, 1);
        jb_num(&b, "distance_km", isfinite(v[8]) ? v[8] / 1000.0 : 0.0, 3);
        jb_num(&b, "energy_measured_kwh", e, 4);
        jb_num(&b, "energy_model_kwh", m, 4);
        jb_num(&b, "energy_error_pct", isfinite(e) && e > 0.0 && isfinite(m) ? (m - e) / e * 100.0
                                                                             : (double)NAN, 2);
        jb_num(&b, "soc_start_pct", v[6], 2);
        jb_num(&b, "soc_end_pct", v[7], 2);
        jb_str(&b, "soc_source", bus_soc ? "bus" : isfinite(v[6]) ? "current" : NULL);
        jb_int(&b, "samples", n);
        jb_int(&b, "session", id);
        jb_int(&b, "rows_lost", lost);
        jb_bool(&b, "from_rows", 1);
        jb_str(&b, "detail", why ? why : "");
        jb_end(&b);
    }
    for (int attempt = 0; attempt <= MAX_EVICT; attempt++) {
        if (sqlite3_prepare_v2(st->db,
                               "UPDATE sessions SET start_mono_ns = ?, end_mono_ns = ?, "
                               "start_utc_s = coalesce(?, start_utc_s), end_utc_s = ?, "
                               "summary = ?, state = ?, writer = NULL WHERE id = ?",
                               -1, &q, NULL) != SQLITE_OK)
            return set_err(st, "closing a session");
        sqlite3_bind_int64(q, 1, t0);
        sqlite3_bind_int64(q, 2, t1);
        bind_real(q, 3, v[0]);
        bind_real(q, 4, v[1]);
        sqlite3_bind_text(q, 5, js, -1, SQLITE_STATIC);
        sqlite3_bind_text(q, 6, state, -1, SQLITE_STATIC);
        sqlite3_bind_int64(q, 7, id);
        rc = sqlite3_step(q);
        sqlite3_finalize(q);
        if (rc == SQLITE_DONE) {
            if (stored)
                snprintf(stored, slen, "%s", js);
            return 0;
        }
        if ((rc & 0xff) != SQLITE_FULL || make_room(st, 1 << 30) != 1)
            break;
    }
    return set_err(st, "closing a session");
}

int store_session_end(struct store *st, int64_t id, int64_t end_mono_ns, double end_utc_s,
                      const char *summary_json)
{
    return store_session_end_stored(st, id, end_mono_ns, end_utc_s, summary_json, NULL, 0) < 0
               ? -1
               : 0;
}

int store_session_end_stored(struct store *st, int64_t id, int64_t end_mono_ns,
                             double end_utc_s, const char *summary_json, char *stored,
                             size_t slen)
{
    sqlite3_stmt *q = st->qs[Q_SESSION_END];
    int rc = SQLITE_ERROR;

    /* rows the archive could not take make it truncated: summary and extent from its rows */
    frames_emit(st);
    store_flush(st);
    if (dropped_rows_of(st, id) > 0) {
        char why[320];
        if (st->pinned)
            snprintf(why, sizeof(why), "a reader%s held the archive, so that its WAL could not "
                     "be emptied and %lld closed sessions could not be freed", st->reader,
                     (long long)closed_sessions(st));
        else
            snprintf(why, sizeof(why), "the archive was full and no closed session was left to "
                     "delete");
        return close_from_rows(st, id, "truncated", why, stored, slen) == 0 ? 1 : -1;
    }
    for (int attempt = 0; attempt <= MAX_EVICT; attempt++) {
        sqlite3_reset(q);
        sqlite3_bind_int64(q, 1, end_mono_ns);
        bind_real(q, 2, end_utc_s);
        sqlite3_bind_text(q, 3, summary_json, -1, SQLITE_TRANSIENT);
        sqlite3_bind_int64(q, 4, id);
        rc = sqlite3_step(q);
        sqlite3_reset(q);
        if (rc == SQLITE_DONE)
            return 0;
        if ((rc & 0xff) != SQLITE_FULL || make_room(st, 1 << 30) != 1)
            break;
    }
    return set_err(st, "closing a session");
}

int store_session_end_frames(struct store *st, int64_t id, const char *why)
{
    return close_from_rows(st, id, "complete", why, NULL, 0);
}

int store_session_interrupt(struct store *st, int64_t id, const char *why)
{
    return close_from_rows(st, id, "interrupted", why, NULL, 0);
}

/* A session's writer still runs. "<role> <boot> <pid>": its kind's lock is held (by this
 * store: then the session is another's of our kind, which died, since we hold the kind's only
 * lock). "<boot> <pid>" (a build before the lock) and a store without a lock: same boot and the
 * pid exists, as before (not proof in a PID namespace: a container's pid 1 looks alive). */
static int writer_alive(const struct store *st, const char *writer)
{
    char role[16], boot[64], myboot[64];
    long pid;
    int r = -1;

    if (!writer)
        return 0;
    if (sscanf(writer, "%15s %63s %ld", role, boot, &pid) == 3) {
        for (int k = 0; k < 2; k++)
            if (strcmp(role, role_names[k]) == 0)
                r = k;
        if (r >= 0 && st->lock_fd >= 0) {
            short held = F_UNLCK;
            if (r == st->role)
                return strcmp(writer, st->writer) == 0; /* ours, or of a dead writer */
            if (lock_op(st->lock_fd, r, F_OFD_GETLK, F_WRLCK, &held) != 0)
                return 1; /* cannot tell: left alone */
            return held != F_UNLCK;
        }
    } else if (sscanf(writer, "%63s %ld", boot, &pid) != 2)
        return 0;
    boot_id(myboot, sizeof(myboot));
    if (strcmp(boot, myboot) != 0 || strcmp(boot, "unknown") == 0)
        return 0; /* another boot (or unknown): it is gone */
    return pid > 0 && (kill((pid_t)pid, 0) == 0 || errno == EPERM);
}

int store_outbox_add(struct store *st, const char *topic, const char *payload, int qos, int retain)
{
    return add_text(st, S_OUTBOX, 0, 0, (double)qos, (double)retain, topic, payload);
}

int store_outbox_fetch(struct store *st, int64_t after_id, int max,
                       void (*fn)(void *ctx, const struct store_outbox_row *r), void *ctx)
{
    sqlite3_stmt *q = st->qs[Q_OUTBOX_FETCH];
    int n = 0, rc;

    sqlite3_reset(q);
    sqlite3_bind_int64(q, 1, after_id);
    sqlite3_bind_int(q, 2, max);
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        struct store_outbox_row r;
        r.id = sqlite3_column_int64(q, 0);
        r.topic = (const char *)sqlite3_column_text(q, 1);
        r.payload = (const char *)sqlite3_column_text(q, 2);
        r.qos = sqlite3_column_int(q, 3);
        r.retain = sqlite3_column_int(q, 4);
        fn(ctx, &r);
        n++;
    }
    if (rc != SQLITE_DONE)
        set_err(st, "reading the outbox");
    sqlite3_reset(q);
    return rc == SQLITE_DONE ? n : -1;
}

int store_outbox_delete(struct store *st, const int64_t *ids, size_t n)
{
    sqlite3_stmt *q = st->qs[Q_OUTBOX_DELETE];
    int rc = SQLITE_DONE;
    int64_t gone = 0;

    if (n == 0)
        return 0;
    if (exec(st, "BEGIN IMMEDIATE") != SQLITE_OK)
        return -1;
    for (size_t i = 0; i < n && rc == SQLITE_DONE; i++) {
        sqlite3_reset(q);
        sqlite3_bind_int64(q, 1, ids[i]);
        rc = sqlite3_step(q);
        gone += sqlite3_changes(st->db);
    }
    sqlite3_reset(q);
    if (rc != SQLITE_DONE || exec(st, "COMMIT") != SQLITE_OK) {
        if (rc != SQLITE_DONE)
            set_err(st, "deleting acknowledged outbox rows");
        rollback(st);
        return -1;
    }
    st->outbox_rows -= gone;
    return 0;
}

int64_t store_outbox_count(struct store *st)
{
    return st->outbox_rows;
}

int64_t store_outbox_last_id(struct store *st)
{
    return st->outbox_last_id;
}

int64_t store_outbox_trim(struct store *st, int64_t max_rows)
{
    sqlite3_stmt *q = st->qs[Q_OUTBOX_TRIM];
    int64_t drop = st->outbox_rows - max_rows, gone;
    int rc;

    if (drop <= 0)
        return 0;
    sqlite3_reset(q);
    sqlite3_bind_int64(q, 1, drop);
    rc = sqlite3_step(q);
    gone = sqlite3_changes(st->db);
    sqlite3_reset(q);
    if (rc != SQLITE_DONE)
        return set_err(st, "trimming the outbox");
    st->outbox_rows -= gone;
    return gone;
}

void store_get_stats(struct store *st, struct store_stats *s)
{
    *s = st->stats;
}

int store_close_orphans(struct store *st)
{
    sqlite3_stmt *q;
    int64_t ids[64];
    int n = 0, closed = 0, rc;

    /* (64 at a time: more are closed by the next call) */
    if (sqlite3_prepare_v2(st->db, "SELECT id, writer FROM sessions WHERE end_mono_ns IS NULL "
                                   "ORDER BY id", -1, &q, NULL) != SQLITE_OK)
        return set_err(st, "finding sessions left open");
    while (n < 64 && (rc = sqlite3_step(q)) == SQLITE_ROW)
        if (!writer_alive(st, (const char *)sqlite3_column_text(q, 1)))
            ids[n++] = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    for (int k = 0; k < n; k++) {
        if (close_from_rows(st, ids[k], "interrupted",
                            "closed at a later start: its writer stopped without closing it "
                            "(killed, crashed or a power cut)", NULL, 0) != 0)
            return -1;
        closed++;
    }
    return closed;
}

int store_session_counts(struct store *st, int64_t id, int64_t *samples, int64_t *events)
{
    char sql[160];
    snprintf(sql, sizeof(sql), "SELECT count(*) FROM samples WHERE session = %lld", (long long)id);
    if (query_int(st, sql, "counting a session's samples", samples) != 0)
        return -1;
    snprintf(sql, sizeof(sql), "SELECT count(*) FROM events WHERE session = %lld", (long long)id);
    return query_int(st, sql, "counting a session's events", events);
}

int store_session_set_hash(struct store *st, int64_t id, const char *hash)
{
    sqlite3_stmt *q;
    int rc;
    if (sqlite3_prepare_v2(st->db, "UPDATE sessions SET bundle_hash = ? WHERE id = ?", -1, &q,
                           NULL) != SQLITE_OK)
        return set_err(st, "storing a bundle's hash");
    sqlite3_bind_text(q, 1, hash, -1, SQLITE_STATIC);
    sqlite3_bind_int64(q, 2, id);
    rc = sqlite3_step(q);
    sqlite3_finalize(q);
    return rc == SQLITE_DONE ? 0 : set_err(st, "storing a bundle's hash");
}

int store_bundle_find(struct store *st, const char *hash, int64_t *complete_id, int64_t *others)
{
    sqlite3_stmt *q;
    int rc;
    *complete_id = 0;
    *others = 0;
    if (sqlite3_prepare_v2(st->db, "SELECT (SELECT min(id) FROM sessions WHERE bundle_hash = ?1 "
                                   "AND state = 'complete'), (SELECT count(*) FROM sessions "
                                   "WHERE bundle_hash = ?1 AND state IN ('interrupted', "
                                   "'truncated'))", -1, &q, NULL) != SQLITE_OK)
        return set_err(st, "looking for a bundle");
    sqlite3_bind_text(q, 1, hash, -1, SQLITE_STATIC);
    rc = sqlite3_step(q);
    if (rc == SQLITE_ROW) {
        *complete_id = sqlite3_column_int64(q, 0);
        *others = sqlite3_column_int64(q, 1);
    }
    sqlite3_finalize(q);
    return rc == SQLITE_ROW ? 0 : set_err(st, "looking for a bundle");
}

int store_bundle_drop_partial(struct store *st, const char *hash, int64_t keep_id)
{
    int n = 0;
    for (;;) {
        int64_t id;
        char sql[200];
        int rc;
        sqlite3_stmt *q;
        if (st->victim) { /* retention's half-deleted session first: it goes whole */
            while ((rc = evict_step(st)) > 0 && st->victim)
                ;
            if (rc < 0)
                return -1;
        }
        if (sqlite3_prepare_v2(st->db, "SELECT min(id) FROM sessions WHERE bundle_hash = ? AND "
                                       "state IN ('interrupted', 'truncated') AND id <> ?",
                               -1, &q, NULL) != SQLITE_OK)
            return set_err(st, "looking for a bundle");
        sqlite3_bind_text(q, 1, hash, -1, SQLITE_STATIC);
        sqlite3_bind_int64(q, 2, keep_id);
        rc = sqlite3_step(q);
        id = rc == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
        sqlite3_finalize(q);
        if (rc != SQLITE_ROW)
            return set_err(st, "looking for a bundle");
        if (id <= 0)
            return n;
        /* deleted as retention deletes: marked, then in bounded steps */
        snprintf(sql, sizeof(sql), "UPDATE sessions SET state = 'deleting' WHERE id = %lld",
                 (long long)id);
        if (exec(st, sql) != SQLITE_OK)
            return set_err(st, "replacing a cut-short session");
        st->victim = id;
        st->victim_table = 0;
        while ((rc = evict_step(st)) > 0 && st->victim)
            ;
        if (rc < 0)
            return -1;
        st->stats.evicted_sessions--; /* replaced, not evicted */
        n++;
    }
}
