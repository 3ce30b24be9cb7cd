/* test_pipeline_wind: the pipeline (alignment, wind, shadow model, archive) against a drive
 * worked by hand: a car heading east into a 5 m/s wind from ahead, accelerating, cruising and
 * braking with regen, at 1 Hz. The model's power and signed energy (regen returns energy), the
 * measured energy (signed too), the chapter 3 SOC, the residual and its running statistics,
 * the distance and the stored wind vector are read back with plain SQL. The wind arrives once
 * as true wind and once as the apparent wind the car feels. */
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
#include "plain_car.h"

#include "pipeline.h"
#include "profile.h"
#include "store.h"

#define N 31
#define RHO 1.225
#define G_ 9.81

/* 1200 kg, C_D A 0.3 x 2 m^2, mu 0.01, a 90 % motor with one reduction gear (eta_t 0.99^3),
 * regen ratio 0.3 (a 1000 A limit that never binds), no battery resistance, 360 V, at 90 % SOC (below the 95 % regen ceiling),
 * no accessories. */
static const char *profile = PLAIN_CAR_MOTOR
                             "regen_ratio = 0.3\n"
                             "regen_current_limit_a = 1000\n"
                             PLAIN_CAR_BATTERY
                             "initial_soc_pct = 90\n";

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "pipe");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

/* The speed at second k: up at 2 m/s^2 to 10 m/s, 10 m/s to 20 s, down at 2 m/s^2, stopped. */
static double speed_at(int k)
{
    return k <= 5 ? 2.0 * k : k <= 20 ? 10.0 : k <= 25 ? 10.0 - 2.0 * (k - 20) : 0.0;
}

/* The measured pack: 360 V, 20 A out while driving, 10 A back from second 21. */
static double amps_at(int k)
{
    return k <= 20 ? 20.0 : -10.0;
}

/* Battery power by hand at second k (the model starts at rest): forces at the mean speed vm,
 * the air meeting the car at vm + 5 m/s; driving: F vm / (eta_t eta_m); braking: 0.3 F vm
 * (Eq. 19). At rest nothing turns: 0. */
static double model_w(int k)
{
    double v0 = k > 0 ? speed_at(k - 1) : 0.0, v1 = speed_at(k), vm = 0.5 * (v0 + v1);
    double vx = vm + 5.0;
    double f = 1200.0 * (v1 - v0) + 0.5 * RHO * 0.6 * vx * vx + (vm > 0.0 ? 0.01 * 1200.0 * G_ : 0.0);
    double p = f * vm;
    return p >= 0.0 ? p / (0.99 * 0.99 * 0.99 * 0.9) : 0.3 * p;
}

static void drive(const char *db_path, int apparent)
{
    static struct ev_vehicle v;
    struct store *st;
    struct store_opts so = {db_path, 0, 0, 0};
    struct pipeline_opts po;
    struct pipeline *p;
    char err[512];

    if (profile_load_text(&v, profile, "test.ini", NULL, 0, err, sizeof(err)) != 0 ||
        store_open(&st, &so, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    memset(&po, 0, sizeof(po));
    po.veh = &v;
    po.source = "test";
    po.grid_hz = 1.0;
    po.t_start_s = 0.0;
    po.st = st;
    p = pipeline_create(&po, err, sizeof(err));
    assert_non_null(p);
    for (int k = 0; k < N; k++) {
        double vk = speed_at(k);
        pipeline_push(p, PIPE_SPEED, k, vk);
        pipeline_push(p, PIPE_COURSE, k, 90.0); /* heading east */
        pipeline_push(p, PIPE_PACK_V, k, 360.0);
        pipeline_push(p, PIPE_PACK_A, k, amps_at(k));
        pipeline_push(p, PIPE_WIND_ANGLE, k, 0.0); /* from the bow */
        /* true 5 m/s from ahead; the apparent wind is the car's speed more (negative: apparent) */
        pipeline_push(p, PIPE_WIND_SPEED, k, apparent ? -(vk + 5.0) : 5.0);
    }
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_end_channel(p, (enum pipe_ch)ch);
    /* (the input has ended: without a last time the grid would run on past it) */
    assert_int_equal(pipeline_run(p, HUGE_VAL, 10.0), 11);
    /* distance by the trapezoid rule: 25 m up to 10 m/s in 5 s, then 5 s at 10 m/s (the sum
     * of the speeds, 30 + 50 m, would agree only where the speed returns to where it was) */
    assert_non_null(pipeline_current(p));
    assert_near(pipeline_current(p)->distance_km, 0.075, 1e-12);
    assert_int_equal(pipeline_run(p, HUGE_VAL, N - 1), N - 11);
    assert_near(pipeline_current(p)->distance_km, 0.2, 1e-12); /* 25 + 150 + 25 m */
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);
}

static void check(const char *db_path)
{
    sqlite3 *db;
    sqlite3_stmt *s;
    double e_model_j = 0.0, e_meas_j = 0.0, e_model_peak_kwh = -1e9, removed_ah = 10.0;
    double mean_kw = 0.0, var_kw2 = 0.0;
    int k = 0;

    assert_int_equal(sqlite3_open_v2(db_path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db,
                                        "SELECT s.mono_ns, s.wind_u_mps, s.wind_v_mps, s.power_kw, "
                                        "s.energy_kwh, m.power_kw, m.energy_kwh, "
                                        "m.soc_measured_current_pct, m.residual_kw, "
                                        "m.residual_mean_kw, m.residual_sd_kw, m.range_km "
                                        "FROM samples s JOIN model m USING (session, mono_ns) "
                                        "ORDER BY s.mono_ns",
                                        -1, &s, NULL),
                     SQLITE_OK);
    while (sqlite3_step(s) == SQLITE_ROW) {
        double p_meas_w = 360.0 * amps_at(k);
        assert_int_equal(sqlite3_column_int64(s, 0), (int64_t)k * 1000000000);
        /* heading east into wind from ahead: it blows toward the west, (u, v) = (-5, 0) */
        assert_near(sqlite3_column_double(s, 1), -5.0, 1e-9);
        assert_near(sqlite3_column_double(s, 2), 0.0, 1e-9);
        assert_near(sqlite3_column_double(s, 3), p_meas_w / 1000.0, 1e-12);
        /* the measured energy by the trapezoid over each step since the session's first row
         * (the interval the model's step energy covers) */
        if (k > 0)
            e_meas_j += 0.5 * (p_meas_w + 360.0 * amps_at(k - 1));
        assert_near(sqlite3_column_double(s, 4), e_meas_j / 3.6e6, 1e-12);
        assert_near(sqlite3_column_double(s, 5), model_w(k) / 1000.0, 1e-9);
        e_model_j += model_w(k);
        assert_near(sqlite3_column_double(s, 6), e_model_j / 3.6e6, 1e-12);
        e_model_peak_kwh = fmax(e_model_peak_kwh, sqlite3_column_double(s, 6));
        /* ch. 3 SOC from the measured current: 90 % of 100 Ah at the start (10 Ah removed),
         * k = 1 and one string: each second removes amps / 3600 Ah (charge returns alike) */
        removed_ah += amps_at(k) / 3600.0;
        assert_near(sqlite3_column_double(s, 7), 100.0 * (1.0 - removed_ah / 100.0), 1e-9);
        /* the residual (measured - model) and its running mean and spread over about a
         * minute: exponential with weight dt / 60 s, the spread about the updated mean */
        {
            double res = p_meas_w / 1000.0 - model_w(k) / 1000.0, w = 1.0 / 60.0;
            mean_kw += w * (res - mean_kw);
            var_kw2 += w * ((res - mean_kw) * (res - mean_kw) - var_kw2);
            assert_near(sqlite3_column_double(s, 8), res, 1e-9);
            assert_near(sqlite3_column_double(s, 9), mean_kw, 1e-9);
            assert_near(sqlite3_column_double(s, 10), sqrt(var_kw2), 1e-9);
        }
        /* no range from the first 200 m: it is estimated from the consumption after 1 km */
        assert_int_equal(sqlite3_column_type(s, 11), SQLITE_NULL);
        k++;
    }
    sqlite3_finalize(s);
    sqlite3_close(db);
    assert_int_equal(k, N);
    /* braking returned energy: 0.3 of the wheel power over the five braking seconds (mean
     * speeds 9, 7, 5, 3, 1 m/s: 5968 + 4682 + 3368 + 2033 + 681 W s, 0.00465 kWh), so the running
     * model energy ends below its peak */
    assert_true(model_w(21) < -5900.0 && model_w(25) < -600.0);
    assert_true(e_model_j / 3.6e6 < e_model_peak_kwh - 0.0046);
}

static void true_wind_by_hand(void **state)
{
    char path[128];
    (void)state;
    snprintf(path, sizeof(path), "%s/true.db", dir);
    drive(path, 0);
    check(path);
}

static void apparent_wind_by_hand(void **state)
{
    char path[128];
    (void)state;
    snprintf(path, sizeof(path), "%s/apparent.db", dir);
    drive(path, 1);
    check(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(true_wind_by_hand),
        cmocka_unit_test(apparent_wind_by_hand),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
