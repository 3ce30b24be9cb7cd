/* test_store_steps: retention deletes a session in steps whose WAL stays under the bound the
 * reserve is sized for (issue 15 item 1), and a session left open by a dead writer is closed
 * as interrupted with the extent and summary of its rows, worked by hand (item 3). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "check.h"
#include "check_sql.h"

#include "store.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "steps");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

static struct store *open_at(const char *path, int64_t quota)
{
    struct store *st;
    struct store_opts o = {path, quota, 0, 0};
    char err[512];
    if (store_open(&st, &o, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    return st;
}

/* every column set: the widest rows, the worst case for the WAL of a delete */
static void add_row(struct store *st, int64_t id, int64_t t_ns, int i)
{
    struct store_sample s = {t_ns, 1.7e9 + (double)t_ns * 1e-9, 10.0, 38.9 + i * 1e-6,
                             -95.2 - i * 1e-6, 250.0 + i * 1e-3, 0.01, 90.0 + i * 1e-3, 1.5,
                             -2.5, 21.0, 98.1, 350.0 + i * 1e-3, 50.0, 17.5, i * 1e-4, 80.0,
                             3000.0, 25.0, 10.0, 1.2, 40.0, 340.0, 45.0, 41.0, 30.0, 0.0,
                             1.0, 0.0, 0.0};
    struct store_model m = {t_ns, 17.0, 48.0, i * 1e-4, 79.0, 80.0, 120.0, 0.5, 0.1, 0.2};
    assert_int_equal(store_add_sample(st, id, &s), 0);
    assert_int_equal(store_add_model(st, id, &m), 0);
}

static int64_t wal_max_pages;

/* After each commit: the WAL's pages, recorded while retention still has sessions to delete
 * (each step ends with a checkpoint that empties the WAL, so a commit's count is its own);
 * then the autocheckpoint this hook replaces (1 MiB, as the store sets it for a 4 MiB
 * reserve). */
static int on_wal(void *ctx, sqlite3 *db, const char *name, int pages)
{
    struct store_stats ss;
    store_get_stats(ctx, &ss);
    if (ss.evicted_sessions < 3 && pages > wal_max_pages)
        wal_max_pages = pages;
    if (pages >= 256)
        sqlite3_wal_checkpoint(db, name);
    return SQLITE_OK;
}

/* Three sessions of 20,000 rows each (samples and model), then the quota lowered to 2 MiB:
 * the next batches delete the oldest sessions. One transaction per session would write about
 * 20,000 x (160 + 116) B = 5.5 MB of WAL (the per-row costs measured in store.c); in steps of
 * at most 1000 rows, each followed by a checkpoint, no commit may leave more than
 * 1000 x 300 B = 300 KB (75 pages of 4 KiB) in the WAL. */
static void steps_bound_the_wal(void **state)
{
    char path[128];
    struct store *st;
    struct store_stats ss;
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/steps.db", dir);
    st = open_at(path, 0);
    for (int k = 0; k < 3; k++) {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, (int64_t)k << 40, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        for (int i = 0; i < 20000; i++) {
            add_row(st, id, s.start_mono_ns + (int64_t)i * 100000000, i);
            if (i % 1000 == 999)
                assert_int_equal(store_flush(st), 0);
        }
        assert_int_equal(store_session_end(st, id, s.start_mono_ns + 19999LL * 100000000, (double)NAN,
                                           "{\"samples\": 20000}"),
                         0);
    }
    store_close(st);
    assert_true(
        check_sql_int(path,
                      "SELECT page_count * page_size FROM pragma_page_count, pragma_page_size") >
        8 << 20);

    st = open_at(path, 2 << 20);
    wal_max_pages = 0;
    sqlite3_wal_hook(store_db(st), on_wal, st);
    {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 4LL << 40, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        for (int i = 0; i < 400; i++) { /* 40 s of data, a batch a second */
            add_row(st, id, s.start_mono_ns + (int64_t)i * 100000000, i);
            if (i % 10 == 9)
                assert_int_equal(store_flush(st), 0);
        }
        assert_int_equal(store_session_end(st, id, s.start_mono_ns + 399LL * 100000000, (double)NAN,
                                           "{\"samples\": 400}"),
                         0);
    }
    store_get_stats(st, &ss);
    store_close(st);
    print_message("  evicted %lld sessions; largest WAL after a commit %lld pages\n",
                  (long long)ss.evicted_sessions, (long long)wal_max_pages);
    /* the file cannot shrink, so the lowered quota deletes every older session */
    assert_int_equal(ss.evicted_sessions, 3);
    assert_true(wal_max_pages > 0);
    assert_true(wal_max_pages <= 75);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions"), 1);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE session < 4"), 0);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM model WHERE session < 4"), 0);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE session = 4"), 400);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions WHERE state = 'complete'"),
                     1);
}

/* A session whose writer is gone (a pid that cannot exist) is closed as interrupted with its
 * rows' extent; one whose writer runs (this process) is left open. By hand: 100 rows at 10 Hz
 * from 5 s: extent 5.0 s to 14.9 s, duration 9.9 s; 99 steps of 0.1 s at 10 m/s = 99 m. */
static void orphans_by_writer(void **state)
{
    char path[128];
    struct store *st, *other;
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/orphan.db", dir);
    st = open_at(path, 0);
    {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 0, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
    }
    for (int i = 0; i < 100; i++)
        add_row(st, id, 5000000000LL + (int64_t)i * 100000000, i);
    assert_int_equal(store_flush(st), 0);

    other = open_at(path, 0); /* a second start while the writer (this process) runs */
    assert_int_equal(store_close_orphans(other), 0);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions WHERE state = 'open'"), 1);

    /* the writer dies: its pid is one no process can have (above the kernel's pid_max) */
    assert_int_equal(sqlite3_exec(store_db(other),
                                  "UPDATE sessions SET writer = substr(writer, 1, "
                                  "instr(writer, ' ')) || '999999999'", NULL, NULL, NULL),
                     SQLITE_OK);
    assert_int_equal(store_close_orphans(other), 1);
    store_close(other);
    store_close(st);
    assert_int_equal(
        check_sql_int(path, "SELECT count(*) FROM sessions WHERE state = 'interrupted'"), 1);
    assert_int_equal(check_sql_int(path, "SELECT start_mono_ns FROM sessions"), 5000000000LL);
    assert_int_equal(check_sql_int(path, "SELECT end_mono_ns FROM sessions"), 14900000000LL);
    assert_int_equal(check_sql_int(path, "SELECT json_extract(summary, '$.samples') FROM sessions"),
                     100);
    assert_int_equal(check_sql_int(path,
                                   "SELECT round(json_extract(summary, '$.duration_s') * 10) FROM "
                                   "sessions"),
                     99);
    assert_int_equal(check_sql_int(path,
                                   "SELECT round(json_extract(summary, '$.distance_km') * 1000) "
                                   "FROM sessions"),
                     99);
    assert_int_equal(check_sql_int(path, "SELECT writer IS NULL FROM sessions"), 1);
}

/* An archive that needs room, and a run that stops before any row of data: only an event was
 * queued (ingest's clock_step at its start, then SIGTERM). Nothing is deleted (issue 20: the
 * proactive steps ran for the event and the half-deleted victim was finished at close). */
static void early_stop_costs_nothing(void **state)
{
    char path[128];
    struct store *st;
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/early.db", dir);
    st = open_at(path, 0);
    for (int k = 0; k < 2; k++) {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, (int64_t)k << 40, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        for (int i = 0; i < 20000; i++) {
            add_row(st, id, s.start_mono_ns + (int64_t)i * 100000000, i);
            if (i % 1000 == 999)
                assert_int_equal(store_flush(st), 0);
        }
        assert_int_equal(store_session_end(st, id, s.start_mono_ns + 19999LL * 100000000,
                                           (double)NAN, "{\"samples\": 20000}"), 0);
    }
    store_close(st);
    st = open_at(path, 2 << 20); /* below the file: every batch of rows would need room */
    {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 4LL << 40, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        assert_int_equal(store_add_event(st, id, s.start_mono_ns, NAN, "clock_step", NULL), 0);
        assert_int_equal(store_flush(st), 0);
        assert_int_equal(store_session_interrupt(st, id, "stopped by signal 15"), 0);
    }
    store_close(st);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions WHERE state = 'complete'"),
                     2);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples"), 40000);
}

/* One writer of a kind at a time (ARCHIVE.lock), in this process too (an open file
 * description's lock); the lock is also who is alive: a session of my kind left open by a
 * writer that is gone is an orphan, one of a live writer of the other kind is not. */
static void one_writer_of_a_kind(void **state)
{
    char path[128], err[512];
    struct store *a, *b, *d;
    struct store_opts o = {path, 0, 0, 0};
    const struct store_writer ingest = {STORE_INGEST, 0.0, NULL, NULL};
    const struct store_writer daemon = {STORE_DAEMON, 0.0, NULL, NULL};
    struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 0, (double)NAN};
    int64_t ia, id;
    (void)state;
    snprintf(path, sizeof(path), "%s/lock.db", dir);
    assert_int_equal(store_open_writer(&a, &o, &ingest, err, sizeof(err)), 0);
    assert_int_equal(store_open_writer(&b, &o, &ingest, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "another evtelem ingest (pid "));
    assert_non_null(strstr(err, path));
    assert_int_equal(store_open_writer(&d, &o, &daemon, err, sizeof(err)), 0); /* beside it */
    assert_int_equal(store_session_begin(a, &s, &ia), 0);
    assert_int_equal(store_session_begin(d, &s, &id), 0);
    store_close(a); /* gone without closing its session (as a kill -9 would) */
    assert_int_equal(store_open_writer(&b, &o, &ingest, err, sizeof(err)), 0);
    /* a's session is an orphan (b holds the only ingest lock); d's lives (its lock is held) */
    assert_int_equal(store_close_orphans(b), 1);
    assert_int_equal(check_sql_int(path, "SELECT state = 'interrupted' FROM sessions WHERE id = 1"),
                     1);
    assert_int_equal(check_sql_int(path, "SELECT state = 'open' FROM sessions WHERE id = 2"), 1);
    store_close(d); /* the daemon gone too: now its session is an orphan for b */
    assert_int_equal(store_close_orphans(b), 1);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions WHERE state = 'open'"), 0);
    store_close(b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(steps_bound_the_wal),
        cmocka_unit_test(orphans_by_writer),
        cmocka_unit_test(early_stop_costs_nothing),
        cmocka_unit_test(one_writer_of_a_kind),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
