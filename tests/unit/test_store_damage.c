/* test_store_damage: an archive damaged while it is open (bytes overwritten at the samples
 * table's root page behind SQLite's back) makes the next batch fail with store_damaged() set,
 * so that ingest exits 1 naming the file instead of counting a full disk; and the next
 * store_open refuses the file (quick_check). The page is found with plain SQL, not our code. */
#include <fcntl.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "check.h"

#include "store.h"

static char dir[64], path[128];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "damage");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

static void add_rows(struct store *st, int64_t id, int n, int64_t t0)
{
    for (int i = 0; i < n; i++) {
        struct store_sample s;
        memset(&s, 0, sizeof(s));
        s.mono_ns = t0 + (int64_t)i * 100000000;
        s.speed_mps = 10.0;
        assert_int_equal(store_add_sample(st, id, &s), 0);
    }
}

/* The byte offset of a table's root page, read with SQLite directly. */
static long root_offset(const char *table)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    long page_size, root;
    char sql[128];
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "PRAGMA page_size", -1, &q, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    page_size = (long)sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    snprintf(sql, sizeof(sql), "SELECT rootpage FROM sqlite_schema WHERE name = '%s'", table);
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    root = (long)sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    sqlite3_close(db);
    return (root - 1) * page_size;
}

static void damaged_during_a_run(void **state)
{
    struct store_opts o = {path, 0, 0, 0};
    struct store_session ss = {"d", "car", NULL, "test", NULL, NULL, 0, 0.0};
    struct store *st;
    char err[512];
    unsigned char junk[64];
    int64_t id;
    long off;
    int fd;

    (void)state;
    snprintf(path, sizeof(path), "%s/a.db", dir);
    assert_int_equal(store_open(&st, &o, err, sizeof(err)), 0);
    assert_int_equal(store_session_begin(st, &ss, &id), 0);
    add_rows(st, id, 3000, 0); /* several pages: the root becomes an interior page */
    assert_int_equal(store_flush(st), 0);
    store_close(st); /* checkpointed: the pages are in the main file */

    assert_int_equal(store_open(&st, &o, err, sizeof(err)), 0);
    assert_int_equal(store_damaged(st), 0);
    off = root_offset("samples");
    memset(junk, 0xff, sizeof(junk)); /* 0xff is no b-tree page type */
    fd = open(path, O_WRONLY);
    assert_true(fd >= 0);
    assert_int_equal(pwrite(fd, junk, sizeof(junk), off), (ssize_t)sizeof(junk));
    close(fd);
    sqlite3_db_release_memory(store_db(st)); /* forget the cached copy of the page */
    add_rows(st, id, 10, 400000000000);
    assert_int_equal(store_flush(st), -1);
    assert_int_equal(store_damaged(st), 1);
    assert_non_null(strstr(store_error(st), "malformed"));
    store_close(st);

    assert_int_equal(store_open(&st, &o, err, sizeof(err)), -1);
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "damaged"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(damaged_during_a_run, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
