/* test_store: the archive: migrations, NULL for missing values, the quota and oldest-session
 * retention, kill -9 at random points (integrity and complete batches), and a full disk (a
 * 2 MiB tmpfs in a private mount namespace, when run as root). */
#define _GNU_SOURCE /* unshare, CLONE_NEWNS, mount */
#include <errno.h>
#include <math.h>
#include <sched.h>
#include <setjmp.h>
#include <signal.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "check.h"
#include "check_sql.h"

#include "archive.h"
#include "store.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "store");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

static int integrity_ok(const char *path)
{
    sqlite3 *db;
    sqlite3_stmt *s;
    int ok = 0;
    if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK)
        return 0;
    if (sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &s, NULL) == SQLITE_OK) {
        ok = sqlite3_step(s) == SQLITE_ROW &&
             strcmp((const char *)sqlite3_column_text(s, 0), "ok") == 0;
        sqlite3_finalize(s);
    }
    sqlite3_close(db);
    return ok;
}

static struct store_sample sample_at(int64_t mono_ns)
{
    struct store_sample s;
    s.mono_ns = mono_ns;
    s.utc_s = 1.7e9 + (double)mono_ns * 1e-9;
    s.speed_mps = 10.0;
    s.lat = s.lon = s.elevation_m = s.grade = s.heading_deg = (double)NAN;
    s.wind_u_mps = s.wind_v_mps = s.air_temp_c = s.pressure_kpa = (double)NAN;
    s.pack_v = 120.0;
    s.pack_a = 50.0;
    s.power_kw = 6.0;
    s.energy_kwh = s.soc_pct = s.motor_rpm = s.battery_temp_c = (double)NAN;
    s.bus_speed_mps = s.aux_kw = s.motor_current_a = s.motor_voltage_v = s.motor_temp_c =
        s.controller_temp_c = s.throttle_pct = s.regen = s.brake = s.reverse = s.fault =
            (double)NAN; /* (not on this bus) */
    return s;
}

static struct store *open_store(const char *path, int64_t quota)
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

/* A new file gets every schema version; a file from each earlier version migrates; a newer
 * file is refused. */
static void migrations(void **state)
{
    char path[128], err[512];
    int latest = archive_schema_latest();
    (void)state;
    assert_true(latest >= 1);
    for (int from = 0; from < latest; from++) {
        sqlite3 *db;
        struct store *st;
        int v = 0;
        snprintf(path, sizeof(path), "%s/m%d.db", dir, from);
        assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
        for (const struct embedded_file *f = schema_files; f->name && v < from; f++, v++)
            assert_int_equal(sqlite3_exec(db, f->data, NULL, NULL, NULL), SQLITE_OK);
        {
            char bump[64];
            snprintf(bump, sizeof(bump), "PRAGMA user_version = %d", from);
            assert_int_equal(sqlite3_exec(db, bump, NULL, NULL, NULL), SQLITE_OK);
        }
        sqlite3_close(db);
        st = open_store(path, 0);
        assert_int_equal(store_schema_version(st), latest);
        store_close(st);
        assert_int_equal(check_sql_int(path, "PRAGMA user_version"), latest);
        assert_true(integrity_ok(path));
    }
    snprintf(path, sizeof(path), "%s/newer.db", dir);
    {
        sqlite3 *db;
        struct store *st;
        struct store_opts o = {path, 0, 0, 0};
        assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
        assert_int_equal(sqlite3_exec(db, "PRAGMA user_version = 999", NULL, NULL, NULL), SQLITE_OK);
        sqlite3_close(db);
        assert_int_equal(store_open(&st, &o, err, sizeof(err)), -1);
        assert_non_null(strstr(err, "newer than this build"));
    }
}

/* Sessions, batches, NULL for what is not measured; the first session is id 1. */
static void sessions_and_batches(void **state)
{
    char path[128];
    struct store *st;
    struct store_session s = {"test drive", "Beetle", "vw-beetle", "bundle:x", NULL, "battery.series=44", 0, 1.7e9};
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/s.db", dir);
    st = open_store(path, 0);
    assert_int_equal(store_session_begin(st, &s, &id), 0);
    assert_int_equal((int)id, 1);
    for (int i = 0; i < 100; i++) {
        struct store_sample x = sample_at(i * 100000000LL);
        assert_int_equal(store_add_sample(st, id, &x), 0);
    }
    assert_int_equal(store_add_event(st, id, 5, 1.7e9, "gps_lost", NULL), 0);
    assert_int_equal(store_flush(st), 0);
    assert_int_equal(store_session_end(st, id, 10000000000LL, 1.7e9 + 10, "{\"distance_mi\": 0}"), 0);
    store_close(st);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE session = 1"), 100);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE lat IS NULL"), 100);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE pack_v = 120"), 100);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM events WHERE detail IS NULL"), 1);
    assert_int_equal(check_sql_int(path, "SELECT end_mono_ns FROM sessions WHERE id = 1"),
                     10000000000LL);
}

/* No row points at no session: rows queued for a session the archive does not hold (never
 * begun, or deleted by another tool while they waited) are dropped and counted, the rest of
 * the batch is stored, and SQLite's own foreign key check finds nothing. */
static void rows_need_their_session(void **state)
{
    char path[128];
    struct store *st;
    struct store_session s = {"a", "Beetle", "vw-beetle", "bundle:x", NULL, NULL, 0, 1.7e9};
    struct store_stats ss;
    const uint8_t data[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    int64_t id, gone;
    sqlite3 *db;
    (void)state;
    snprintf(path, sizeof(path), "%s/orphans.db", dir);
    st = open_store(path, 0);
    store_frames_commit_partial(st, 1); /* as the daemon: a flush writes the open block */
    assert_int_equal(store_session_begin(st, &s, &id), 0);
    for (int i = 0; i < 10; i++) {
        struct store_sample x = sample_at(i * 100000000LL);
        assert_int_equal(store_add_sample(st, id, &x), 0);
    }
    for (int i = 0; i < 5; i++)
        assert_int_equal(store_add_frame(st, 77, i, "can0", 0x123, 0, data, 8), 0);
    assert_int_equal(store_add_event(st, 77, 5, 1.7e9, "bus_off", NULL), 0);
    assert_int_equal(store_add_event(st, 0, 6, 1.7e9, "between", NULL), 0); /* no session: NULL */
    assert_int_equal(store_add_frame(st, id, 7, "can0", 0x124, 0, data, 8), 0);
    assert_int_equal(store_flush(st), 0);
    store_get_stats(st, &ss);
    assert_int_equal((int)ss.dropped_rows, 6);
    assert_non_null(strstr(store_error(st), "session 77"));
    /* a session deleted by another connection while its rows wait in the queue */
    assert_int_equal(store_session_begin(st, &s, &gone), 0);
    for (int i = 0; i < 3; i++)
        assert_int_equal(store_add_frame(st, gone, i, "can0", 0x125, 0, data, 8), 0);
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    sqlite3_busy_timeout(db, 2000);
    assert_int_equal(sqlite3_exec(db, "DELETE FROM sessions WHERE id = 2", NULL, NULL, NULL), SQLITE_OK);
    sqlite3_close(db);
    assert_int_equal(store_flush(st), 0);
    store_get_stats(st, &ss);
    assert_int_equal((int)ss.dropped_rows, 9);
    store_close(st);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE session = 1"), 10);
    assert_int_equal(check_sql_int(path, "SELECT sum(frames) FROM frame_blocks"), 1);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM events"), 1);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM events WHERE session IS NULL"), 1);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM pragma_foreign_key_check"), 0);
}

/* A session id is never given twice: with every session deleted (as retention does on a small
 * disk) the next is 3, not 1 again (the central archive, keyed by vehicle and session, already
 * holds a session 1 of this car). The rows are deleted by plain SQL, as another tool would. */
static void session_ids_never_reused(void **state)
{
    char path[128];
    struct store *st;
    struct store_session s = {"a", "Beetle", "vw-beetle", "bundle:x", NULL, NULL, 0, 1.7e9};
    int64_t id;
    sqlite3 *db;
    (void)state;
    snprintf(path, sizeof(path), "%s/ids.db", dir);
    st = open_store(path, 0);
    for (int k = 1; k <= 2; k++) {
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        assert_int_equal((int)id, k);
        assert_int_equal(store_session_end(st, id, 1000000000LL, 1.7e9 + 1, NULL), 0);
    }
    store_close(st);
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_exec(db, "DELETE FROM sessions", NULL, NULL, NULL), SQLITE_OK);
    sqlite3_close(db);
    st = open_store(path, 0);
    assert_int_equal(store_session_begin(st, &s, &id), 0);
    assert_int_equal((int)id, 3);
    store_close(st);
}

/* A small quota: old closed sessions make way; the open one and the archive stay whole. */
static void quota_retention(void **state)
{
    char path[128];
    struct store *st;
    struct store_stats stats;
    int64_t id = 0;
    (void)state;
    snprintf(path, sizeof(path), "%s/q.db", dir);
    st = open_store(path, 512 * 1024);
    for (int k = 0; k < 40; k++) {
        struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, (int64_t)k * 1000000000000LL, (double)NAN};
        assert_int_equal(store_session_begin(st, &s, &id), 0);
        for (int i = 0; i < 1000; i++) {
            struct store_sample x = sample_at(s.start_mono_ns + i * 100000000LL);
            store_add_sample(st, id, &x);
            if (i % 100 == 99)
                assert_int_equal(store_flush(st), 0);
        }
        assert_int_equal(store_session_end(st, id, s.start_mono_ns + 100000000000LL, (double)NAN, NULL), 0);
    }
    store_get_stats(st, &stats);
    store_close(st);
    assert_true(stats.evicted_sessions > 0);
    assert_int_equal(stats.dropped_rows, 0);
    assert_true(integrity_ok(path));
    /* the newest sessions are there, complete */
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE session = 40"), 1000);
    assert_true(check_sql_int(path, "SELECT min(id) FROM sessions") > 1);
}

/* kill -9 at random points, 100 times: integrity ok, every committed batch complete. The kill
 * times come from a seed: EVTELEM_TEST_SEED, or 1 (printed, so that a failure can be run
 * again with the same kill times, as far as the machine's speed repeats). */
static void crash_consistency(void **state)
{
    char path[128];
    const char *seed_env = getenv("EVTELEM_TEST_SEED");
    unsigned seed = seed_env ? (unsigned)strtoul(seed_env, NULL, 10) : 1u;
    (void)state;
    if (getenv("EVTELEM_EMULATED")) {
        /* a child forked under qemu-user never gets to its first commit (it spins inside the
         * emulator, as in full_disk); native builds run this test */
        print_message("SKIPPED crash_consistency: forked children do not run under qemu-user\n");
        skip();
    }
    snprintf(path, sizeof(path), "%s/k.db", dir);
    print_message("crash_consistency: seed %u (EVTELEM_TEST_SEED)\n", seed);
    srand(seed);
    store_close(open_store(path, 0)); /* the schema exists before the first kill */
    for (int run = 0; run < 100; run++) {
        /* the kill is timed from the child's first write, not from the fork (a sanitizer
         * build under load may take longer to start than the longest delay), and the first
         * run's child is killed only after its first commit, so that the end's check has
         * rows to see whatever the machine's speed */
        int ready[2];
        char c;
        pid_t pid;
        assert_int_equal(pipe(ready), 0);
        pid = fork();
        assert_true(pid >= 0);
        if (pid == 0) {
            struct store *st;
            struct store_opts o = {path, 0, 0, 0};
            struct store_session s = {NULL, "car", NULL, "crash", NULL, NULL, (int64_t)run << 40, (double)NAN};
            char err[512];
            int64_t id;
            close(ready[0]);
            if (store_open(&st, &o, err, sizeof(err)) != 0 || store_session_begin(st, &s, &id) != 0)
                _exit(3);
            if (write(ready[1], "o", 1) != 1)
                _exit(5);
            for (int64_t b = 0;; b++) {
                for (int i = 0; i < 50; i++) {
                    struct store_sample x = sample_at(s.start_mono_ns + b * 50 + i);
                    store_add_sample(st, id, &x);
                }
                store_add_event(st, id, s.start_mono_ns + b, (double)NAN, "batch", "50");
                if (store_flush(st) != 0)
                    _exit(4);
                if (b == 0 && write(ready[1], "f", 1) != 1)
                    _exit(5);
            }
        }
        close(ready[1]);
        assert_int_equal(read(ready[0], &c, 1), 1); /* writing */
        if (run == 0)
            assert_int_equal(read(ready[0], &c, 1), 1); /* its first batch committed */
        close(ready[0]);
        usleep((unsigned)(rand() % 40000));
        kill(pid, SIGKILL);
        waitpid(pid, NULL, 0);
        if (!integrity_ok(path)) {
            print_error("run %d: integrity_check failed\n", run);
            fail();
        }
        /* a batch is 50 samples and one event: never a part of one */
        assert_int_equal(check_sql_int(path, "SELECT count(*) FROM (SELECT session, count(*) AS n "
                                             "FROM samples GROUP BY session) WHERE n % 50 != 0"),
                         0);
        assert_int_equal(check_sql_int(path, "SELECT count(*) FROM sessions s WHERE (SELECT "
                                             "count(*) FROM samples WHERE session = s.id) != 50 "
                                             "* (SELECT count(*) FROM events WHERE session = "
                                             "s.id)"),
                         0);
    }
    assert_true(check_sql_int(path, "SELECT count(*) FROM samples") > 0);
}

/* A full disk: a 2 MiB tmpfs of our own. The store must keep going by evicting old
 * sessions, never wedge, and leave a sound file. Needs root (a mount namespace). */
static void full_disk(void **state)
{
    pid_t pid;
    int status;
    (void)state;
    if (geteuid() != 0) {
        print_message("SKIPPED full_disk: needs root for a private tmpfs (unshare -m)\n");
        skip();
    }
    if (getenv("EVTELEM_EMULATED")) {
        /* under qemu-user a forked child spins without a system call (qemu 7.2, aarch64:
         * fork of the multithreaded emulator); it runs on every native build */
        print_message("SKIPPED full_disk: under qemu-user emulation (see the comment)\n");
        skip();
    }
    pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        char mnt[128], path[160], err[512];
        struct store *st;
        struct store_opts o = {path, 0, 0, 0};
        struct store_stats stats;
        int flush_fail = 0;
        snprintf(mnt, sizeof(mnt), "%s/tmpfs", dir);
        if (mkdir(mnt, 0700) != 0 || unshare(CLONE_NEWNS) != 0 ||
            mount(NULL, "/", NULL, MS_REC | MS_PRIVATE, NULL) != 0 ||
            mount("tmpfs", mnt, "tmpfs", 0, "size=2m") != 0)
            _exit(77); /* no namespaces here */
        snprintf(path, sizeof(path), "%s/full.db", mnt);
        if (store_open(&st, &o, err, sizeof(err)) != 0)
            _exit(10);
        for (int k = 0; k < 30; k++) {
            struct store_session s = {NULL, "car", NULL, "full", NULL, NULL, (int64_t)k << 40, (double)NAN};
            int64_t id;
            if (store_session_begin(st, &s, &id) != 0)
                _exit(11);
            for (int i = 0; i < 2000; i++) {
                struct store_sample x = sample_at(s.start_mono_ns + i);
                store_add_sample(st, id, &x);
                if (i % 200 == 199 && store_flush(st) != 0)
                    flush_fail++;
            }
            if (store_session_end(st, id, s.start_mono_ns + 2000, (double)NAN, NULL) != 0)
                _exit(12);
        }
        store_get_stats(st, &stats);
        store_close(st);
        if (flush_fail || stats.evicted_sessions == 0)
            _exit(13);
        if (!integrity_ok(path))
            _exit(14);
        _exit(0);
    }
    waitpid(pid, &status, 0);
    if (WIFEXITED(status) && WEXITSTATUS(status) == 77) {
        print_message("SKIPPED full_disk: mount namespaces are not available here\n");
        skip();
    }
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(migrations),        cmocka_unit_test(sessions_and_batches),
        cmocka_unit_test(quota_retention),   cmocka_unit_test(crash_consistency),
        cmocka_unit_test(full_disk),         cmocka_unit_test(session_ids_never_reused),
        cmocka_unit_test(rows_need_their_session),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
