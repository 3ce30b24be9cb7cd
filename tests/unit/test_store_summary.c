/* test_store_summary: the summary the archive computes from a session's rows when it closes
 * one cut short (interrupted by a signal, left open by a writer that died, truncated by a full
 * archive) says which way the model was wrong: energy_error_pct is (model - measured) /
 * measured, as the pipeline's own summary of a complete session (docs/pipeline.md), so a
 * model that used less than the car is negative (issue 23). By hand: the rows' running
 * energies rise 2.0e-4 kWh a row measured and 1.5e-4 (or 2.4e-4) a row in the model, so over
 * any run of rows the model used 0.75 (or 1.2) times what was measured: -25 % (or +20 %),
 * whichever rows the archive kept. */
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
#include "check_sql.h"

#include "store.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "summary");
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

/* Row i of a session at 10 Hz from 1 s: 10 m/s, measured energy 2e-4 i kWh, the model's
 * model_kwh_per_row x i. */
static void add_row(struct store *st, int64_t id, int i, double model_kwh_per_row)
{
    struct store_sample s;
    struct store_model m;
    s.utc_s = s.speed_mps = s.lat = s.lon = s.elevation_m = s.grade = s.heading_deg =
        s.wind_u_mps = s.wind_v_mps = s.air_temp_c = s.pressure_kpa = s.pack_v = s.pack_a =
            s.power_kw = s.energy_kwh = s.soc_pct = s.motor_rpm = s.battery_temp_c =
                s.bus_speed_mps = s.aux_kw = s.motor_current_a = s.motor_voltage_v =
                    s.motor_temp_c = s.controller_temp_c = s.throttle_pct = s.regen = s.brake =
                        s.reverse = s.fault = (double)NAN;
    s.mono_ns = 1000000000LL + (int64_t)i * 100000000LL;
    s.speed_mps = 10.0;
    s.power_kw = 7.2;
    s.energy_kwh = 2e-4 * i;
    memset(&m, 0, sizeof(m));
    m.mono_ns = s.mono_ns;
    m.power_kw = 5.4;
    m.energy_kwh = model_kwh_per_row * i;
    m.soc_pct = 80.0;
    m.soc_measured_current_pct = 80.0;
    assert_int_equal(store_add_sample(st, id, &s), 0);
    assert_int_equal(store_add_model(st, id, &m), 0);
}

static double summary_num(const char *path, int64_t id, const char *key)
{
    char sql[200], out[64];
    snprintf(sql, sizeof(sql), "SELECT json_extract(summary, '$.%s') FROM sessions WHERE id = %lld",
             key, (long long)id);
    check_sql_text(path, sql, out, sizeof(out));
    return strcmp(out, "(null)") == 0 || !out[0] ? (double)NAN : strtod(out, NULL);
}

static void state_is(const char *path, int64_t id, const char *want)
{
    char sql[120], out[32];
    snprintf(sql, sizeof(sql), "SELECT state FROM sessions WHERE id = %lld", (long long)id);
    check_sql_text(path, sql, out, sizeof(out));
    assert_string_equal(out, want);
}

/* SIGINT or SIGTERM: store_session_interrupt. 100 rows: measured 99 x 2e-4 = 0.0198 kWh,
 * the model 99 x 1.5e-4 = 0.01485 kWh: (0.01485 - 0.0198) / 0.0198 = -25 %; then a model
 * that used more, 99 x 2.4e-4 = 0.02376 kWh: +20 %. */
static void interrupted(void **state)
{
    char path[128];
    struct store *st;
    struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 0, (double)NAN};
    int64_t a, b;
    (void)state;
    snprintf(path, sizeof(path), "%s/int.db", dir);
    st = open_at(path, 0);
    assert_int_equal(store_session_begin(st, &s, &a), 0);
    for (int i = 0; i < 100; i++)
        add_row(st, a, i, 1.5e-4);
    assert_int_equal(store_session_interrupt(st, a, "stopped by signal 2 (SIGINT)"), 0);
    assert_int_equal(store_session_begin(st, &s, &b), 0);
    for (int i = 0; i < 100; i++)
        add_row(st, b, i, 2.4e-4);
    assert_int_equal(store_session_interrupt(st, b, "stopped by signal 15 (SIGTERM)"), 0);
    store_close(st);
    state_is(path, a, "interrupted");
    assert_near(summary_num(path, a, "energy_measured_kwh"), 0.0198, 1e-9);
    assert_near(summary_num(path, a, "energy_model_kwh"), 0.01485, 5e-5); /* 4 decimals */
    assert_near(summary_num(path, a, "energy_error_pct"), -25.0, 1e-9);
    state_is(path, b, "interrupted");
    assert_near(summary_num(path, b, "energy_error_pct"), 20.0, 1e-9);
}

/* kill -9: the session stays open; the next writer's start (store_close_orphans) closes it
 * from its rows. The writer is made one that cannot be alive (a pid above pid_max). */
static void orphaned(void **state)
{
    char path[128];
    struct store *st, *next;
    struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 0, (double)NAN};
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/orphan.db", dir);
    st = open_at(path, 0);
    assert_int_equal(store_session_begin(st, &s, &id), 0);
    for (int i = 0; i < 100; i++)
        add_row(st, id, i, 1.5e-4);
    assert_int_equal(store_flush(st), 0);
    next = open_at(path, 0);
    assert_int_equal(sqlite3_exec(store_db(next),
                                  "UPDATE sessions SET writer = substr(writer, 1, "
                                  "instr(writer, ' ')) || '999999999'", NULL, NULL, NULL),
                     SQLITE_OK);
    assert_int_equal(store_close_orphans(next), 1);
    store_close(next);
    store_close(st);
    state_is(path, id, "interrupted");
    assert_near(summary_num(path, id, "energy_error_pct"), -25.0, 1e-9);
}

/* A full archive: a quota the one open session outgrows, with no closed session to delete,
 * drops rows, and the close makes it truncated with the summary of the rows it kept (the
 * pipeline's summary, which counted every row, is not stored). Whichever rows those are, the
 * model's energy over them is 0.75 of the measured: -25 %. */
static void truncated(void **state)
{
    char path[128], stored[4096];
    struct store *st;
    struct store_stats ss;
    struct store_session s = {NULL, "car", NULL, "test", NULL, NULL, 0, (double)NAN};
    int64_t id;
    (void)state;
    snprintf(path, sizeof(path), "%s/full.db", dir);
    st = open_at(path, 1 << 20);
    assert_int_equal(store_session_begin(st, &s, &id), 0);
    for (int i = 0; i < 40000; i++) {
        add_row(st, id, i, 1.5e-4);
        if (i % 100 == 99)
            store_flush(st);
    }
    store_get_stats(st, &ss);
    assert_true(ss.dropped_rows > 0);
    assert_int_equal(store_session_end_stored(st, id, 1000000000LL + 39999LL * 100000000LL, NAN,
                                              "{\"energy_error_pct\": 99}", stored,
                                              sizeof(stored)),
                     1);
    store_close(st);
    state_is(path, id, "truncated");
    assert_true(check_sql_int(path, "SELECT count(*) FROM samples") < 40000);
    assert_near(summary_num(path, id, "energy_error_pct"), -25.0, 1e-9);
    assert_non_null(strstr(stored, "\"energy_error_pct\": -25.00,"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(interrupted),
        cmocka_unit_test(orphaned),
        cmocka_unit_test(truncated),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
