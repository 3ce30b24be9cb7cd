/* test_grade: the one grade conditioning (model/grade.c) against hand calculations: a
 * least-squares slope over 150 m of travel recovers a constant grade from whole-metre
 * elevation, a stop adds nothing, the causal (live) window lags the centred one by half a
 * window, and the clamp counter counts what Eq. 3 would clamp. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "forces.h"
#include "grade.h"

#define N 600

/* 4 % up at 10 m/s for 600 s (6 km), elevation rounded to whole metres: every 25 m the GPS
 * steps 1 m, so Eq. 3 on the raw values sees 10 % over the steps and 0 between them. The
 * conditioned profile's grade (rise over run between samples) is 0.04 within 0.002 once a
 * whole window is known on both sides. */
static void constant_grade_from_whole_metres(void **state)
{
    static double sp[N], z[N], out[N], scratch[N];
    size_t raw_steep = 0;
    (void)state;
    for (int i = 0; i < N; i++) {
        sp[i] = 10.0;
        z[i] = floor(300.0 + 0.04 * 10.0 * i + 0.5);
    }
    for (int i = 1; i < N; i++)
        raw_steep += fabs(z[i] - z[i - 1]) / 10.0 > 0.05;
    assert_true(raw_steep > 200); /* the raw grade is 10 % on 240 steps, 0 on the rest */
    ev_grade_condition(sp, z, N, 1.0, out, scratch);
    for (int i = 10; i < N - 10; i++)
        assert_near((out[i] - out[i - 1]) / 10.0, 0.04, 0.002);
    /* the profile keeps the height: 0.04 x 5990 m = 239.6 m over the drive, within 2 m */
    assert_near(out[N - 1] - out[0], 239.6, 2.0);
}

/* Standing still for 200 s while the GPS wanders 1 m up and down adds no grade: the points
 * are taken every 2 m of travel. Flat road at 10 m/s, then the stop, then flat again. */
static void a_stop_is_not_a_hill(void **state)
{
    static double sp[N], z[N], out[N], scratch[N];
    (void)state;
    for (int i = 0; i < N; i++) {
        int stopped = i >= 200 && i < 400;
        sp[i] = stopped ? 0.0 : 10.0;
        /* (the first stopped sample is 5 m from the last moving one: still a road point) */
        z[i] = 250.0 + (stopped && i > 200 ? (double)(i % 3) - 1.0 : 0.0);
    }
    ev_grade_condition(sp, z, N, 1.0, out, scratch);
    for (int i = 0; i < N; i++)
        assert_near(out[i], 250.0, 1e-9);
}

/* On z = k x^2 the least-squares slope over [a, b] is k (a + b): the centred window at x gives
 * 2 k x, the causal one (the last 150 m) 2 k (x - 75). k = 1e-4, points every 2 m. */
static void causal_lags_centred_by_half_a_window(void **state)
{
    struct ev_grade g;
    double k = 1e-4, s = 0.0;
    (void)state;
    memset(&g, 0, sizeof(g));
    for (int i = 0; i <= 500; i++) {
        double x = 2.0 * i;
        s = ev_grade_push(&g, x, k * x * x);
    }
    /* at x = 1000: points 850..1000 */
    assert_near(s, 2.0 * k * (1000.0 - 75.0), 1e-9);
    /* before half a window of road: 0 */
    memset(&g, 0, sizeof(g));
    assert_near(ev_grade_push(&g, 0.0, 5.0), 0.0, 0.0);
    assert_true(isnan(ev_grade_push(&g, 2.0, (double)NAN)));
    {
        static double x[N], z[N], out[N], scratch[N];
        for (int i = 0; i < N; i++) {
            x[i] = 2.0 * i;
            z[i] = k * x[i] * x[i];
        }
        ev_grade_condition_x(x, z, N, out, scratch);
        /* between samples 300 and 301 (x 600, 602): mean of 2k 600 and 2k 602 = 0.1202 */
        assert_near((out[301] - out[300]) / 2.0, 2.0 * k * 601.0, 1e-9);
    }
}

/* The clamp (EV_MAX_SLOPE, 35 %) acts where a step rises more than 0.35 of its run. */
static void clamp_count(void **state)
{
    double sp[6] = {0, 2, 2, 2, 2, 0}, z[6] = {100, 100, 101, 101, 100, 100};
    (void)state;
    /* runs: 1, 2, 2, 2, 1 m; rises 0, 1, 0, -1, 0: steps 2 and 4 are at 50 % */
    assert_int_equal(ev_grade_clamped(sp, z, 6, 1.0), 2);
    assert_near(tan(ev_road_angle_rad(100, 101, 2, 2, 1.0)), EV_MAX_SLOPE, 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(constant_grade_from_whole_metres),
        cmocka_unit_test(a_stop_is_not_a_hill),
        cmocka_unit_test(causal_lags_centred_by_half_a_window),
        cmocka_unit_test(clamp_count),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
