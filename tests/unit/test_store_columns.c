/* test_store_columns: every column the archive writes, read back by name with plain SQL (not
 * our reader), each given a value no other column has, so that a value stored in its
 * neighbour's column is caught; and the outbox trim order (QoS 0 first, oldest first). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "check.h"

#include "frames.h"
#include "store.h"

static char dir[64], path[128];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "columns");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

static struct store *open_store(void)
{
    struct store *st;
    struct store_opts o = {path, 0, 0, 0};
    char err[512];
    if (store_open(&st, &o, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    return st;
}

/* The one row of sql (bound to nothing), column by column: doubles, or NAN for NULL. */
static void row(sqlite3 *db, const char *sql, double *out, int n)
{
    sqlite3_stmt *s;
    if (sqlite3_prepare_v2(db, sql, -1, &s, NULL) != SQLITE_OK) {
        print_error("%s: %s\n", sql, sqlite3_errmsg(db));
        fail();
    }
    assert_int_equal(sqlite3_step(s), SQLITE_ROW);
    assert_int_equal(sqlite3_column_count(s), n);
    for (int i = 0; i < n; i++)
        out[i] = sqlite3_column_type(s, i) == SQLITE_NULL ? (double)NAN : sqlite3_column_double(s, i);
    assert_int_equal(sqlite3_step(s), SQLITE_DONE);
    sqlite3_finalize(s);
}

static void text(sqlite3 *db, const char *sql, char *out, size_t len)
{
    sqlite3_stmt *s;
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &s, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(s), SQLITE_ROW);
    snprintf(out, len, "%s",
             sqlite3_column_type(s, 0) == SQLITE_NULL ? "(null)" : (const char *)sqlite3_column_text(s, 0));
    sqlite3_finalize(s);
}

static void columns_by_name(void **state)
{
    static const char *sample_cols[] = {"mono_ns",   "utc_s",        "speed_mps",  "lat",
                                        "lon",       "elevation_m",  "grade",      "heading_deg",
                                        "wind_u_mps", "wind_v_mps",  "air_temp_c", "pressure_kpa",
                                        "pack_v",    "pack_a",       "power_kw",   "energy_kwh",
                                        "soc_pct",   "motor_rpm",    "battery_temp_c",
                                        "bus_speed_mps", "aux_kw",   "motor_current_a",
                                        "motor_voltage_v", "motor_temp_c", "controller_temp_c",
                                        "throttle_pct", "regen",     "brake",
                                        "reverse",   "fault"};
    static const char *model_cols[] = {"mono_ns",    "power_kw",     "current_a",
                                       "energy_kwh", "soc_pct",      "soc_measured_current_pct",
                                       "range_km",   "residual_kw",  "residual_mean_kw",
                                       "residual_sd_kw"};
    /* each field a value no other field has: field k holds 100 + k (mono_ns its own) */
    struct store_sample x = {5000000000LL, 101, 102, 103, 104, 105, 106, 107, 108, 109,
                             110,          111, 112, 113, 114, 115, 116, 117, 118,
                             119,          120, 121, 122, 123, 124, 125, 126, 127,
                             128,          129};
    struct store_model m = {5000000000LL, 201, 202, 203, 204, 205, 206, 207, 208, 209};
    struct store_session ss = {"name 1", "vehicle 1", "profile 1", "source 1", "boot 1",
                               "a.b=1", 4000000000LL, 1.7e9};
    static const uint8_t data[3] = {0xDE, 0xAD, 0x01};
    struct store *st;
    sqlite3 *db;
    int64_t id;
    double got[32];
    char sql[1024], t[256];
    (void)state;
    snprintf(path, sizeof(path), "%s/columns.db", dir);
    st = open_store();
    assert_int_equal(store_session_begin(st, &ss, &id), 0);
    assert_int_equal(store_add_sample(st, id, &x), 0);
    assert_int_equal(store_add_model(st, id, &m), 0);
    assert_int_equal(store_add_frame(st, id, 5100000000LL, "can1", 0x80000123u, 6, data, 3), 0);
    assert_int_equal(store_add_line(st, id, 5200000000LL, "wind", "$WIMWV,1,R,2,M,A*00"), 0);
    assert_int_equal(store_add_signal(st, id, 5300000000LL, "pack_voltage_v", 301.5), 0);
    assert_int_equal(store_add_event(st, id, 5400000000LL, 1.7e9 + 5, "gps_lost", "{\"k\": 1}"), 0);
    assert_int_equal(store_flush(st), 0);
    assert_int_equal(store_session_end(st, id, 9000000000LL, 1.7e9 + 9, "{\"samples\": 1}"), 0);
    store_close(st);

    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    /* samples */
    {
        char *p = sql;
        p += sprintf(p, "SELECT ");
        for (size_t k = 0; k < sizeof(sample_cols) / sizeof(sample_cols[0]); k++)
            p += sprintf(p, "%s%s", k ? ", " : "", sample_cols[k]);
        sprintf(p, " FROM samples WHERE session = %lld", (long long)id);
        row(db, sql, got, 30);
        assert_near(got[0], 5e9, 0.0);
        for (int k = 1; k < 30; k++) {
            if (got[k] != 100.0 + k) {
                print_error("samples.%s = %g, expected %d\n", sample_cols[k], got[k], 100 + k);
                fail();
            }
        }
    }
    /* model */
    {
        char *p = sql;
        p += sprintf(p, "SELECT ");
        for (size_t k = 0; k < sizeof(model_cols) / sizeof(model_cols[0]); k++)
            p += sprintf(p, "%s%s", k ? ", " : "", model_cols[k]);
        sprintf(p, " FROM model WHERE session = %lld", (long long)id);
        row(db, sql, got, 10);
        assert_near(got[0], 5e9, 0.0);
        for (int k = 1; k < 10; k++) {
            if (got[k] != 200.0 + k) {
                print_error("model.%s = %g, expected %d\n", model_cols[k], got[k], 200 + k);
                fail();
            }
        }
    }
    /* frames, lines, signals, events */
    /* a block of one frame: its row's columns, then the frame read back from it */
    row(db, "SELECT session, first_ns, last_ns, frames, codec, length(ids) FROM frame_blocks", got, 6);
    assert_near(got[0], (double)id, 0.0);
    assert_near(got[1], 5.1e9, 0.0);
    assert_near(got[2], 5.1e9, 0.0);
    assert_near(got[3], 1.0, 0.0);
    assert_near(got[4], 1.0, 0.0);
    assert_near(got[5], 4.0, 0.0);
    text(db, "SELECT ifaces FROM frame_blocks", t, sizeof(t));
    assert_string_equal(t, "can1");
    /* the id list: the frame's key, little-endian (0x123 | 29-bit 0x80000000 | error 0x40000000) */
    text(db, "SELECT hex(ids) FROM frame_blocks", t, sizeof(t));
    assert_string_equal(t, "230100C0");
    {
        struct frames_reader *fr;
        fb_frame f;
        char err[256];
        assert_int_equal(frames_read_open(&fr, db, id, INT64_MIN, INT64_MAX, NULL, 0, err,
                                          sizeof(err)), 0);
        assert_int_equal(frames_read_next(fr, &f, err, sizeof(err)), 1);
        assert_true(f.t_ns == 5100000000LL);
        assert_string_equal(f.iface, "can1");
        assert_int_equal(f.f.id, 0x123);
        assert_true(f.f.extended);
        assert_true(f.f.fd);
        assert_true(f.f.error);
        assert_false(f.f.rtr);
        assert_int_equal(f.f.len, 3);
        assert_memory_equal(f.f.data, data, 3);
        assert_int_equal(frames_read_next(fr, &f, err, sizeof(err)), 0);
        frames_read_close(fr);
    }
    row(db, "SELECT session, mono_ns FROM lines", got, 2);
    assert_near(got[1], 5.2e9, 0.0);
    text(db, "SELECT source FROM lines", t, sizeof(t));
    assert_string_equal(t, "wind");
    text(db, "SELECT line FROM lines", t, sizeof(t));
    assert_string_equal(t, "$WIMWV,1,R,2,M,A*00");
    row(db, "SELECT session, mono_ns, value FROM signals", got, 3);
    assert_near(got[1], 5.3e9, 0.0);
    assert_near(got[2], 301.5, 0.0);
    text(db, "SELECT name FROM signals", t, sizeof(t));
    assert_string_equal(t, "pack_voltage_v");
    row(db, "SELECT session, mono_ns, utc_s FROM events", got, 3);
    assert_near(got[0], (double)id, 0.0);
    assert_near(got[1], 5.4e9, 0.0);
    assert_near(got[2], 1.7e9 + 5, 0.0);
    text(db, "SELECT name FROM events", t, sizeof(t));
    assert_string_equal(t, "gps_lost");
    text(db, "SELECT detail FROM events", t, sizeof(t));
    assert_string_equal(t, "{\"k\": 1}");
    /* the session */
    snprintf(sql, sizeof(sql), "SELECT start_mono_ns, end_mono_ns, start_utc_s, end_utc_s FROM "
                               "sessions WHERE id = %lld", (long long)id);
    row(db, sql, got, 4);
    assert_near(got[0], 4e9, 0.0);
    assert_near(got[1], 9e9, 0.0);
    assert_near(got[2], 1.7e9, 0.0);
    assert_near(got[3], 1.7e9 + 9, 0.0);
    {
        static const char *cols[][2] = {{"name", "name 1"},       {"vehicle", "vehicle 1"},
                                        {"profile", "profile 1"}, {"source", "source 1"},
                                        {"boot_id", "boot 1"},    {"profile_sets", "a.b=1"},
                                        {"summary", "{\"samples\": 1}"}};
        for (size_t k = 0; k < sizeof(cols) / sizeof(cols[0]); k++) {
            snprintf(sql, sizeof(sql), "SELECT %s FROM sessions WHERE id = %lld", cols[k][0],
                     (long long)id);
            text(db, sql, t, sizeof(t));
            if (strcmp(t, cols[k][1]) != 0) {
                print_error("sessions.%s = %s, expected %s\n", cols[k][0], t, cols[k][1]);
                fail();
            }
        }
    }
    sqlite3_close(db);
}

/* What is not measured is NULL in its own column and nowhere else. */
static void nan_is_null(void **state)
{
    struct store_sample x = {1, NAN, 2.0, NAN, NAN, NAN, NAN, NAN, NAN, -3.0,
                             NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN,
                             NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
    struct store_session ss = {NULL, "v", NULL, "s", NULL, NULL, 0, NAN};
    struct store *st;
    sqlite3 *db;
    int64_t id;
    double got[3];
    char sql[256];
    (void)state;
    snprintf(path, sizeof(path), "%s/null.db", dir);
    st = open_store();
    assert_int_equal(store_session_begin(st, &ss, &id), 0);
    assert_int_equal(store_add_sample(st, id, &x), 0);
    assert_int_equal(store_session_end(st, id, 2, NAN, NULL), 0);
    store_close(st);
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    snprintf(sql, sizeof(sql), "SELECT speed_mps, wind_u_mps, wind_v_mps FROM samples WHERE "
                               "session = %lld", (long long)id);
    row(db, sql, got, 3);
    assert_near(got[0], 2.0, 0.0);
    assert_true(isnan(got[1]));
    assert_near(got[2], -3.0, 0.0);
    snprintf(sql, sizeof(sql), "SELECT start_utc_s, end_utc_s FROM sessions WHERE id = %lld",
             (long long)id);
    row(db, sql, got, 2);
    assert_true(isnan(got[0]) && isnan(got[1]));
    sqlite3_close(db);
}

static int64_t count(const char *sql)
{
    sqlite3 *db;
    sqlite3_stmt *s;
    int64_t n = -1;
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &s, NULL), SQLITE_OK);
    if (sqlite3_step(s) == SQLITE_ROW)
        n = sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
    sqlite3_close(db);
    return n;
}

/* The outbox is trimmed QoS 0 first, oldest first (store.h): of 1:q1 2:q0 3:q1 4:q0 5:q0
 * 6:q1, trimming to 4 drops 2 and 4; to 2, then 5 and 1. The topics say which row is which. */
static void outbox_trims_qos0_first(void **state)
{
    static const int qos[6] = {1, 0, 1, 0, 0, 1};
    struct store *st;
    char t[64];
    (void)state;
    snprintf(path, sizeof(path), "%s/outbox.db", dir);
    st = open_store();
    for (int i = 0; i < 6; i++) {
        snprintf(t, sizeof(t), "t/%d", i + 1);
        assert_int_equal(store_outbox_add(st, t, "{}", qos[i], 0), 0);
    }
    assert_int_equal(store_flush(st), 0);
    assert_int_equal((int)store_outbox_count(st), 6);
    assert_int_equal((int)store_outbox_trim(st, 4), 2);
    store_close(st);
    assert_int_equal(count("SELECT group_concat(substr(topic, 3), '') FROM (SELECT topic FROM "
                           "outbox ORDER BY id)"),
                     1356);
    st = open_store();
    assert_int_equal((int)store_outbox_trim(st, 2), 2);
    store_close(st);
    assert_int_equal(count("SELECT count(*) FROM outbox WHERE qos = 0"), 0);
    assert_int_equal(count("SELECT group_concat(substr(topic, 3), '') FROM (SELECT topic FROM "
                           "outbox ORDER BY id)"),
                     36);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(columns_by_name),
        cmocka_unit_test(nan_is_null),
        cmocka_unit_test(outbox_trims_qos0_first),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
