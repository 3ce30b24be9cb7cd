/* archive: refuses files that are not evtelem archives before anything writes to them. */
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <sqlite3.h>

#include "archive.h"

int archive_rc_corrupt(int rc)
{
    return (rc & 0xff) == SQLITE_CORRUPT || (rc & 0xff) == SQLITE_NOTADB;
}

int archive_check_file(const char *path, int may_create, char *err, size_t len)
{
    unsigned char h[100];
    struct stat sb;
    ssize_t n;
    uint32_t version;
    int fd;

    if (stat(path, &sb) != 0) {
        if (errno == ENOENT && may_create)
            return 0;
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    if (!S_ISREG(sb.st_mode)) {
        snprintf(err, len, "%s: not a regular file, so not an evtelem archive", path);
        return -1;
    }
    if (sb.st_size == 0)
        return 0; /* SQLite's own empty database: a new archive */
    /* O_NONBLOCK: the file may have been swapped for a FIFO since stat */
    fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    n = read(fd, h, sizeof(h));
    close(fd);
    if (n < 0) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    if (n < (ssize_t)sizeof(h) || memcmp(h, "SQLite format 3", 16) != 0) {
        snprintf(err, len, "%s: not an SQLite database (no SQLite header), so not an evtelem "
                 "archive; refused, the file is not changed", path);
        return -1;
    }
    /* the header's user_version (offset 60, big-endian) is the schema version (store.c) */
    version = (uint32_t)h[60] << 24 | (uint32_t)h[61] << 16 | (uint32_t)h[62] << 8 | h[63];
    if (version > (uint32_t)archive_schema_latest()) {
        snprintf(err, len, "%s: the archive has schema version %lu, newer than this build's %d "
                 "(use a newer evtelem); refused, the file is not changed", path,
                 (unsigned long)version, archive_schema_latest());
        return -1;
    }
    return 0;
}

int archive_schema_latest(void)
{
    int n = 0;
    for (const struct embedded_file *f = schema_files; f->name; f++)
        n++;
    return n;
}

/* 1 when name is a table some schema/ file creates ("CREATE TABLE [IF NOT EXISTS] name"). */
static int our_table(const char *name)
{
    size_t nl = strlen(name);
    for (const struct embedded_file *f = schema_files; f->name; f++) {
        for (const char *p = f->data; *p; p++) {
            if (strncasecmp(p, "CREATE TABLE", 12) != 0)
                continue;
            p += 12;
            while (isspace((unsigned char)*p))
                p++;
            if (strncasecmp(p, "IF NOT EXISTS", 13) == 0) {
                p += 13;
                while (isspace((unsigned char)*p))
                    p++;
            }
            if (strncasecmp(p, name, nl) == 0 && !isalnum((unsigned char)p[nl]) && p[nl] != '_')
                return 1;
            if (!*p)
                break;
        }
    }
    return 0;
}

/* The column names of table, comma-separated, in order ("" when there is no such table). */
static void columns_of(sqlite3 *db, const char *table, char *out, size_t len)
{
    sqlite3_stmt *q;
    size_t k = 0;
    out[0] = '\0';
    if (sqlite3_prepare_v2(db, "SELECT name FROM pragma_table_info(?)", -1, &q, NULL) != SQLITE_OK)
        return;
    sqlite3_bind_text(q, 1, table, -1, SQLITE_STATIC);
    while (sqlite3_step(q) == SQLITE_ROW && k + 2 < len) {
        int n = snprintf(out + k, len - k, "%s%s", k ? ", " : "",
                         (const char *)sqlite3_column_text(q, 0));
        if (n < 0 || (size_t)n >= len - k)
            break;
        k += (size_t)n;
    }
    sqlite3_finalize(q);
}

/* The file's tables are exactly an evtelem archive's of its schema version, column for column
 * (the schema files 1..version applied to an empty database in memory): a file of another
 * program that happens to use our table names and a user_version is refused before anything
 * writes to it (it was switched to WAL and migrated before the error). Returns 0, or -1 with
 * what differs in problem. */
static int same_shape(sqlite3 *db, int64_t version, char *problem, size_t len)
{
    static const char *const list = "SELECT name FROM sqlite_schema WHERE type = 'table' AND "
                                    "name NOT LIKE 'sqlite\\_%' ESCAPE '\\' ORDER BY name";
    sqlite3 *ref = NULL;
    sqlite3_stmt *q;
    int rc = -1, v = 0;

    if (sqlite3_open_v2(":memory:", &ref, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK)
        goto out;
    for (const struct embedded_file *f = schema_files; f->name && v < version; f++, v++)
        if (sqlite3_exec(ref, f->data, NULL, NULL, NULL) != SQLITE_OK)
            goto out;
    for (int side = 0; side < 2; side++) { /* every table of the file, then of the reference */
        sqlite3 *a = side ? ref : db, *b = side ? db : ref;
        if (sqlite3_prepare_v2(a, list, -1, &q, NULL) != SQLITE_OK)
            goto out;
        while (sqlite3_step(q) == SQLITE_ROW) {
            const char *t = (const char *)sqlite3_column_text(q, 0);
            char ca[1024], cb[1024];
            columns_of(a, t, ca, sizeof(ca));
            columns_of(b, t, cb, sizeof(cb));
            if (strcmp(ca, cb) != 0) {
                if (!cb[0])
                    snprintf(problem, len, "%s table %.64s, which an archive of schema %lld %s",
                             side ? "it lacks the" : "it has a", t, (long long)version,
                             side ? "has" : "does not have");
                else
                    snprintf(problem, len, "its table %.64s has the columns (%.80s), an "
                             "archive of schema %lld (%.80s)", t, side ? cb : ca,
                             (long long)version, side ? ca : cb);
                sqlite3_finalize(q);
                goto out;
            }
        }
        sqlite3_finalize(q);
    }
    rc = 0;
out:
    if (rc != 0 && !problem[0])
        snprintf(problem, len, "its schema could not be compared with evtelem's");
    sqlite3_close(ref);
    return rc;
}

int archive_db_error(sqlite3 *db, const char *path, const char *what, int rc, char *err,
                     size_t len)
{
    snprintf(err, len, "%s: %s: %s%s", path, what, sqlite3_errmsg(db),
             archive_rc_corrupt(rc) ? " (the archive is damaged; restore it from a copy)" : "");
    return -1;
}

static int db_fail(sqlite3 *db, const char *path, const char *what, int rc, char *err, size_t len)
{
    return archive_db_error(db, path, what, rc, err, len);
}

static int check_db(sqlite3 *db, const char *path, int scope, char *err, size_t len);

/* The checks read one snapshot: another process may be creating or migrating the same archive
 * at this moment (two first ingests), and a version read before its commit with tables read
 * after it looked like a file of another program. */
int archive_check_db(sqlite3 *db, const char *path, int scope, char *err, size_t len)
{
    int in_tx = sqlite3_exec(db, "BEGIN", NULL, NULL, NULL) == SQLITE_OK;
    int rc = check_db(db, path, scope, err, len);
    if (in_tx)
        sqlite3_exec(db, rc == 0 ? "COMMIT" : "ROLLBACK", NULL, NULL, NULL);
    return rc;
}

/* PRAGMA integrity_check(table) (or of the whole file for NULL): its first finding into
 * problem, their count into *findings. Returns SQLITE_DONE or SQLite's error. */
static int integrity(sqlite3 *db, const char *table, char *problem, size_t len, int *findings)
{
    char sql[160];
    sqlite3_stmt *q;
    int rc;
    if (table)
        snprintf(sql, sizeof(sql), "PRAGMA integrity_check(\"%s\")", table);
    else
        snprintf(sql, sizeof(sql), "PRAGMA integrity_check");
    if ((rc = sqlite3_prepare_v2(db, sql, -1, &q, NULL)) != SQLITE_OK)
        return rc;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        const char *m = (const char *)sqlite3_column_text(q, 0);
        if (m && strcmp(m, "ok") != 0) {
            if (*findings == 0) {
                /* the first finding, on one line ("*** in database main ***\nPage 10: ...") */
                const char *line = strncmp(m, "***", 3) == 0 && strchr(m, '\n') ? strchr(m, '\n') + 1 : m;
                snprintf(problem, len, "%.*s", (int)strcspn(line, "\n"), line);
            }
            (*findings)++;
        }
    }
    sqlite3_finalize(q);
    return rc;
}

static int check_db(sqlite3 *db, const char *path, int scope, char *err, size_t len)
{
    sqlite3_stmt *q;
    int rc, tables = 0, sessions = 0, foreign = 0, ok = 1, findings = 0;
    int64_t version = 0;
    char first_foreign[128] = "", problem[512] = "";

    rc = sqlite3_prepare_v2(db, "PRAGMA user_version", -1, &q, NULL);
    if (rc == SQLITE_OK && (rc = sqlite3_step(q)) == SQLITE_ROW)
        version = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    if (rc != SQLITE_ROW)
        return db_fail(db, path, "reading the schema version", rc, err, len);
    if (version > archive_schema_latest()) {
        snprintf(err, len, "%s: the archive has schema version %lld, newer than this build's %d "
                 "(use a newer evtelem); refused, the file is not changed", path,
                 (long long)version, archive_schema_latest());
        return -1;
    }
    rc = sqlite3_prepare_v2(db, "SELECT name FROM sqlite_schema WHERE type = 'table' AND name "
                            "NOT LIKE 'sqlite\\_%' ESCAPE '\\' ORDER BY name", -1, &q, NULL);
    if (rc != SQLITE_OK)
        return db_fail(db, path, "reading the tables", rc, err, len);
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        const char *name = (const char *)sqlite3_column_text(q, 0);
        tables++;
        if (name && strcmp(name, "sessions") == 0)
            sessions = 1;
        if (name && !our_table(name) && foreign++ == 0)
            snprintf(first_foreign, sizeof(first_foreign), "%.100s", name);
    }
    sqlite3_finalize(q);
    if (rc != SQLITE_DONE)
        return db_fail(db, path, "reading the tables", rc, err, len);
    if (foreign)
        snprintf(problem, sizeof(problem), "it has %d table%s evtelem does not make (%s%s)",
                 foreign, foreign > 1 ? "s" : "", first_foreign, foreign > 1 ? ", ..." : "");
    else if (tables > 0 && (version == 0 || !sessions))
        snprintf(problem, sizeof(problem), "%s", version == 0 ? "it has tables but no schema "
                 "version" : "it has no sessions table");
    if (problem[0]) {
        snprintf(err, len, "%s: not an evtelem archive: %s; refused, the file is not changed",
                 path, problem);
        return -1;
    }
    if (tables == 0)
        return 0; /* a new archive: nothing to check */
    if (same_shape(db, version, problem, sizeof(problem)) != 0) {
        snprintf(err, len, "%s: not an evtelem archive: %s; refused, the file is not changed",
                 path, problem);
        return -1;
    }
    /* integrity_check, not quick_check: quick_check does not see keys out of order in an index
     * b-tree (the samples and model tables are WITHOUT ROWID: index b-trees), and such a file
     * was written to; on the whole file it costs about the same (the page reads), 0.29 s for
     * 131 MB here */
    if (scope == ARCHIVE_CHECK_ALL)
        rc = integrity(db, NULL, problem, sizeof(problem), &findings);
    else if (scope == ARCHIVE_CHECK_SESSIONS)
        rc = integrity(db, "sessions", problem, sizeof(problem), &findings);
    else {
        /* table by table, all but the raw frames' (each a name of ours: our_table above) */
        static const char *const skip[] = {"frame_blocks", "frames"};
        char names[32][64];
        int n = 0;
        rc = sqlite3_prepare_v2(db, "SELECT name FROM sqlite_schema WHERE type = 'table' AND "
                                "name NOT LIKE 'sqlite\\_%' ESCAPE '\\'", -1, &q, NULL);
        if (rc != SQLITE_OK)
            return db_fail(db, path, "reading the tables", rc, err, len);
        while ((rc = sqlite3_step(q)) == SQLITE_ROW && n < 32) {
            const char *t = (const char *)sqlite3_column_text(q, 0);
            int raw = 0;
            for (size_t k = 0; k < sizeof(skip) / sizeof(skip[0]); k++)
                raw |= t && strcmp(t, skip[k]) == 0;
            if (t && !raw)
                snprintf(names[n++], sizeof(names[0]), "%s", t);
        }
        sqlite3_finalize(q);
        rc = SQLITE_DONE;
        for (int i = 0; i < n && rc == SQLITE_DONE; i++)
            rc = integrity(db, names[i], problem, sizeof(problem), &findings);
    }
    ok = findings == 0;
    if (rc != SQLITE_DONE)
        return db_fail(db, path, "checking the archive (integrity_check)", rc, err, len);
    if (!ok) {
        snprintf(err, len, "%s: the archive is damaged (integrity_check: %s%s); restore it from "
                 "a copy", path, problem, findings > 1 ? ", and more" : "");
        return -1;
    }
    return 0;
}

/* 1 when the file is in WAL mode (header bytes 18 and 19 are 2) and has no -wal beside it:
 * no writer has it open, so an immutable read sees all of it and creates no -wal or -shm. */
static int wal_at_rest(const char *path)
{
    unsigned char h[20];
    char wal[4200];
    struct stat sb;
    ssize_t n;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        return 0;
    n = read(fd, h, sizeof(h));
    close(fd);
    if (n != (ssize_t)sizeof(h) || h[18] != 2 || h[19] != 2)
        return 0;
    if ((size_t)snprintf(wal, sizeof(wal), "%s-wal", path) >= sizeof(wal))
        return 0;
    return stat(wal, &sb) != 0 && errno == ENOENT;
}

/* path as an SQLite URI with immutable=1 (RFC 3986 escapes for ?, #, % and the rest). */
static int immutable_uri(const char *path, char *out, size_t len)
{
    static const char hex[] = "0123456789ABCDEF";
    size_t k = (size_t)snprintf(out, len, "file:");
    for (const unsigned char *p = (const unsigned char *)path; *p; p++) {
        if (k + 4 >= len)
            return -1;
        if (isalnum(*p) || strchr("/-._~", *p))
            out[k++] = (char)*p;
        else {
            out[k++] = '%';
            out[k++] = hex[*p >> 4];
            out[k++] = hex[*p & 15];
        }
    }
    return (size_t)snprintf(out + k, len - k, "?immutable=1") < len - k ? 0 : -1;
}

int archive_open_ro(const char *path, sqlite3 **db, char *err, size_t len)
{
    char uri[12800];
    int checked = 0;

    *db = NULL;
    if (archive_check_file(path, 0, err, len) != 0)
        return -1;
    /* a WAL file nobody has open is checked without the -wal and -shm an ordinary reader
     * creates, so that a refused file is left exactly as it was */
    if (wal_at_rest(path) && immutable_uri(path, uri, sizeof(uri)) == 0 &&
        sqlite3_open_v2(uri, db, SQLITE_OPEN_READONLY | SQLITE_OPEN_URI, NULL) == SQLITE_OK) {
        int rc = archive_check_db(*db, path, ARCHIVE_CHECK_READ, err, len);
        sqlite3_close(*db);
        *db = NULL;
        if (rc != 0)
            return -1;
        checked = 1;
    } else if (*db) {
        sqlite3_close(*db);
        *db = NULL;
    }
    if (sqlite3_open_v2(path, db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: %s", path, *db ? sqlite3_errmsg(*db) : "out of memory");
        sqlite3_close(*db);
        *db = NULL;
        return -1;
    }
    if (!checked && archive_check_db(*db, path, ARCHIVE_CHECK_READ, err, len) != 0) {
        sqlite3_close(*db);
        *db = NULL;
        return -1;
    }
    return 0;
}
