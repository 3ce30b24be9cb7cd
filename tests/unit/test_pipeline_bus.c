/* test_pipeline_bus: what a car's own bus says reaches the session (issue 19), against drives
 * worked by hand at 1 Hz on the plain car (tests/unit/plain_car.h):
 *   - speed by precedence: the bus's, else the GPS's, else the rpm through the gearing, with
 *     the distance by the trapezoid rule over the expected speeds and the source named;
 *   - the BMS's SOC is the session's (its zeros before it wakes are not readings), the ch. 3
 *     estimate starts from it and runs beside it;
 *   - a drive without current or SOC has no energy and no SOC: null, NULL, never 0;
 *   - values outside their limits are refused and counted in the summary;
 *   - grid times on an epoch-like timeline are whole nanoseconds. */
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
#include "plain_car.h"

#include "pipeline.h"
#include "profile.h"
#include "store.h"

#define N 60

static const char *profile = PLAIN_CAR_MOTOR PLAIN_CAR_BATTERY "initial_soc_pct = 90\n";

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "bus");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

/* The rpm that 8 m/s is on the plain car: v = rpm * 2 pi / 60 * 0.3 m / 8. */
static double rpm_for(double v_mps)
{
    return v_mps / (2.0 * 3.14159265358979323846 / 60.0 * 0.3 / 8.0);
}

static struct pipeline *start(const char *path, struct store **st, double t0, double hz)
{
    static struct ev_vehicle v;
    struct store_opts so = {path, 0, 0, 0};
    struct pipeline_opts po;
    struct pipeline *p;
    char err[512];

    if (profile_load_text(&v, profile, "test.ini", NULL, 0, err, sizeof(err)) != 0 ||
        store_open(st, &so, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    memset(&po, 0, sizeof(po));
    po.veh = &v;
    po.source = "test";
    po.grid_hz = hz;
    po.t_start_s = t0;
    po.st = *st;
    p = pipeline_create(&po, err, sizeof(err));
    if (!p) {
        print_error("%s\n", err);
        fail();
    }
    return p;
}

static void finish(struct pipeline *p, struct store *st)
{
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_end_channel(p, (enum pipe_ch)ch);
    pipeline_run(p, HUGE_VAL, N - 1);
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);
}

/* The expected speed of row k, by the rules alone (align.h: a sample counts up to its
 * staleness limit from the grid point, inclusive): the bus's 12 m/s is pushed for k <= 39 and
 * holds 1 s (row 40); the GPS's 10 m/s for 20 <= k <= 49 holds 2 s (rows 50, 51); the rpm's
 * 8 m/s from 50 on. */
static double speed_expected(int k, int *src)
{
    *src = k <= 40 ? 0 : k <= 51 ? 1 : 2;
    return k <= 40 ? 12.0 : k <= 51 ? 10.0 : 8.0;
}

static void summary_of(const char *path, char *out, size_t len)
{
    check_sql_text(path, "SELECT summary FROM sessions WHERE id = 1", out, len);
}

static void has(const char *summary, const char *member)
{
    if (!strstr(summary, member)) {
        print_error("the summary %s lacks %s\n", summary, member);
        fail();
    }
}

static void the_cars_own_speed_and_soc(void **state)
{
    char path[128], sum[4096];
    struct store *st;
    struct pipeline *p;
    sqlite3 *db;
    sqlite3_stmt *q;
    double dist_m = 0.0, v_prev = 0.0;
    int counts[3] = {0}, k = 0;
    (void)state;
    snprintf(path, sizeof(path), "%s/bus.db", dir);
    p = start(path, &st, 0.0, 1.0);
    for (int i = 0; i < N; i++) {
        if (i <= 39)
            pipeline_push(p, PIPE_BUS_SPEED, i, 12.0);
        if (i >= 20 && i <= 49)
            pipeline_push(p, PIPE_SPEED, i, 10.0);
        if (i >= 50)
            pipeline_push(p, PIPE_RPM, i, rpm_for(8.0));
        /* the BMS: 0 until it wakes at 5 s, then 56.7 % throughout */
        assert_int_equal(pipeline_push(p, PIPE_SOC, i, i < 5 ? 0.0 : i == 12 ? 150.0 : 56.7),
                         i == 12 ? -1 : 0);
        if (i < 30 || i > 34) { /* the inverter silent: no samples at 30..34 */
            pipeline_push(p, PIPE_PACK_V, i, 360.0);
            pipeline_push(p, PIPE_PACK_A, i, 20.0);
        }
        if (i == 10)
            assert_int_equal(pipeline_push(p, PIPE_LAT, i, 1e308), -1); /* gpsd's garbage */
        if (i == 15)
            pipeline_refuse(p, "NETGAIN_STATUS.MotorRPM", 3);
    }
    finish(p, st);

    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT s.mono_ns, s.speed_mps, s.bus_speed_mps, s.soc_pct, "
                                            "s.energy_kwh, m.soc_measured_current_pct, m.soc_pct "
                                            "FROM samples s JOIN model m USING (session, mono_ns) "
                                            "ORDER BY s.mono_ns", -1, &q, NULL), SQLITE_OK);
    while (sqlite3_step(q) == SQLITE_ROW) {
        int src;
        double v = speed_expected(k, &src);
        assert_int_equal(sqlite3_column_int64(q, 0), (int64_t)k * 1000000000);
        assert_near(sqlite3_column_double(q, 1), v, 1e-9);
        if (src == 0)
            assert_near(sqlite3_column_double(q, 2), 12.0, 1e-12);
        else
            assert_int_equal(sqlite3_column_type(q, 2), SQLITE_NULL);
        /* the BMS's 56.7 %, also before it woke (the first reading within 10 s), never 0 */
        assert_near(sqlite3_column_double(q, 3), 56.7, 1e-9);
        /* 7.2 kW over each step with a power at both ends: the pack's samples go stale after
         * 0.5 s, so rows 30..34 have no power and no energy (NULL, not the running sum), and
         * the six steps 29-30 .. 34-35 add nothing */
        if (k >= 30 && k <= 34)
            assert_int_equal(sqlite3_column_type(q, 4), SQLITE_NULL);
        else
            assert_near(sqlite3_column_double(q, 4), 7.2 * (k <= 29 ? k : k - 6) / 3600.0, 1e-12);
        /* the estimate starts from the BMS's 56.7 %, not the profile's 90 %: 20 A for each row
         * with a current (30..34 have none) out of 100 Ah */
        assert_near(sqlite3_column_double(q, 5),
                    56.7 - 100.0 * 20.0 * (k <= 29 ? k + 1 : k <= 34 ? 30 : k - 4) / 3600.0 / 100.0,
                    1e-9);
        if (k == 0) /* the model's battery also starts from it (after its first step) */
            assert_true(fabs(sqlite3_column_double(q, 6) - 56.7) < 0.1);
        if (k > 0)
            dist_m += 0.5 * (v + v_prev);
        v_prev = v;
        counts[src]++;
        k++;
    }
    sqlite3_finalize(q);
    sqlite3_close(db);
    assert_int_equal(k, N);
    /* 40 x 12 + 11 + 10 x 10 + 9 + 7 x 8 = 656 m */
    assert_near(dist_m, 656.0, 1e-9);
    assert_int_equal(counts[0], 41);
    summary_of(path, sum, sizeof(sum));
    has(sum, "\"distance_km\": 0.656,");
    has(sum, "\"energy_measured_kwh\": 0.1060,"); /* 7.2 kW for 59 - 6 steps */
    has(sum, "\"soc_start_pct\": 56.70,");
    has(sum, "\"soc_end_pct\": 56.70,");
    has(sum, "\"soc_source\": \"bus\"");
    has(sum, "\"soc_estimate_pct\": 56.39,"); /* 56.7 - 55 x 20 / 3600 */
    has(sum, "\"soc_estimate_start_pct\": 56.69,");
    has(sum, "\"speed_source\": \"bus\"");
    has(sum, "\"out_of_range\": {\"lat\": 1, \"soc_pct\": 1, \"NETGAIN_STATUS.MotorRPM\": 3}");
}

/* GPS speed only: no current, no voltage, no SOC. The model runs; nothing measured is made up. */
static void nothing_measured_is_absent(void **state)
{
    char path[128], sum[4096];
    struct store *st;
    struct pipeline *p;
    (void)state;
    snprintf(path, sizeof(path), "%s/absent.db", dir);
    p = start(path, &st, 0.0, 1.0);
    for (int i = 0; i < N; i++)
        pipeline_push(p, PIPE_SPEED, i, 10.0);
    finish(p, st);
    summary_of(path, sum, sizeof(sum));
    has(sum, "\"energy_measured_kwh\": null,");
    has(sum, "\"energy_error_pct\": null,");
    has(sum, "\"soc_start_pct\": null,");
    has(sum, "\"soc_end_pct\": null,");
    has(sum, "\"soc_source\": null");
    has(sum, "\"speed_source\": \"gps\"");
    has(sum, "\"out_of_range\": {}");
    assert_null(strstr(sum, "nan"));
    /* every row: no power, no energy, no estimate; the model's own energy is there */
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE energy_kwh IS NOT "
                                         "NULL OR power_kw IS NOT NULL OR soc_pct IS NOT NULL"), 0);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM model WHERE "
                                         "soc_measured_current_pct IS NOT NULL"), 0);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM model WHERE energy_kwh > 0"), N - 1);
}

/* A recording's timeline (epoch-like, 1.7e9 s) on a 10 Hz grid: every row's time is the grid's
 * in whole nanoseconds (the double 1700000000.1 s times 1e9 is 1700000000100000256). */
static void grid_times_exact(void **state)
{
    char path[128];
    struct store *st;
    struct pipeline *p;
    (void)state;
    snprintf(path, sizeof(path), "%s/grid.db", dir);
    p = start(path, &st, 1700000000.0, 10.0);
    for (int i = 0; i <= 50; i++)
        pipeline_push(p, PIPE_SPEED, 1700000000.0 + i * 0.1, 5.0);
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_end_channel(p, (enum pipe_ch)ch);
    pipeline_run(p, HUGE_VAL, 1700000005.0);
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples"), 51);
    /* every mono_ns is 1700000000 s plus a whole number of 100 ms */
    assert_int_equal(check_sql_int(path, "SELECT count(*) FROM samples WHERE (mono_ns - "
                                         "1700000000000000000) % 100000000 != 0"), 0);
    assert_int_equal(check_sql_int(path, "SELECT min(mono_ns) FROM samples WHERE mono_ns > "
                                         "1700000000000000000"), 1700000000100000000LL);
    assert_int_equal(check_sql_int(path, "SELECT end_mono_ns FROM sessions"),
                     1700000005000000000LL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(the_cars_own_speed_and_soc),
        cmocka_unit_test(nothing_measured_is_absent),
        cmocka_unit_test(grid_times_exact),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
