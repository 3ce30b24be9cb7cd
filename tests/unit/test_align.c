/* test_align: the grid aligner: exact on lines, never outside its neighbours (seeded random
 * property tests), NULL when stale, hold for states, angles across north, streaming decisions. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include <cmocka.h>

#include "check.h"

#include "align.h"

static void example_from_header(void **state)
{
    struct align_def d = {"x", ALIGN_LINEAR, 1.0};
    struct aligner *a = align_create(&d, 1, 0.25, 0.25);
    double t, v;
    (void)state;
    assert_non_null(a);
    assert_int_equal(align_push(a, 0, 0.0, 10.0), 0);
    assert_int_equal(align_push(a, 0, 0.5, 20.0), 0);
    assert_int_equal(align_next(a, 0.5, &t, &v), 1);
    assert_near(t, 0.25, 1e-12);
    assert_near(v, 15.0, 1e-12);
    assert_int_equal(align_next(a, 0.5, &t, &v), 1); /* t = 0.5: the sample itself */
    assert_near(v, 20.0, 1e-12);
    assert_int_equal(align_next(a, 0.6, &t, &v), 0); /* 0.75 not decided yet */
    for (int i = 0; i < 6; i++)
        assert_int_equal(align_next(a, HUGE_VAL, &t, &v), 1);
    assert_near(t, 2.0, 1e-12);
    assert_true(isnan(v)); /* 1.5 s after the last sample */
    /* out of order and non-finite samples are rejected */
    assert_int_equal(align_push(a, 0, 0.1, 1.0), -1);
    assert_int_equal(align_push(a, 0, 3.0, (double)NAN), -1);
    assert_int_equal((int)align_rejected(a), 2);
    align_destroy(a);
}

/* Property: on random irregular streams, every interpolated value lies between the two
 * neighbouring samples, is exact for a linear signal, and is NAN exactly when no sample is
 * within the limit. */
static void never_outside_neighbours(void **state)
{
    unsigned seed = 2026;
    (void)state;
    for (int trial = 0; trial < 200; trial++) {
        struct align_def d[2] = {{"noise", ALIGN_LINEAR, 0.7}, {"line", ALIGN_LINEAR, 0.7}};
        struct aligner *a = align_create(d, 2, 0.1, 0.0);
        double ts[400], vs[400], t = 0.0, tg, out[2];
        int n = 0;
        for (; n < 400; n++) {
            seed = seed * 1103515245u + 12345u;
            t += 0.01 + (double)(seed >> 16 & 0x7fff) / 32767.0 * (n % 50 == 49 ? 2.0 : 0.3);
            seed = seed * 1103515245u + 12345u;
            ts[n] = t;
            vs[n] = (double)(seed >> 16 & 0x7fff) / 32767.0 * 100.0 - 50.0;
            assert_int_equal(align_push(a, 0, t, vs[n]), 0);
            assert_int_equal(align_push(a, 1, t, 3.0 * t - 7.0), 0);
        }
        while (align_next(a, HUGE_VAL, &tg, out) && tg < t + 1.0) {
            int ia = -1, ib = -1;
            for (int i = 0; i < n; i++) {
                if (ts[i] <= tg)
                    ia = i;
                if (ts[i] >= tg && ib < 0)
                    ib = i;
            }
            int a_ok = ia >= 0 && tg - ts[ia] <= 0.7, b_ok = ib >= 0 && ts[ib] - tg <= 0.7;
            if (!a_ok && !b_ok) {
                assert_true(isnan(out[0]) && isnan(out[1]));
                continue;
            }
            assert_false(isnan(out[0]));
            if (a_ok && b_ok) {
                double lo = fmin(vs[ia], vs[ib]), hi = fmax(vs[ia], vs[ib]);
                assert_true(out[0] >= lo - 1e-9 && out[0] <= hi + 1e-9);
                assert_near(out[1], 3.0 * tg - 7.0, 1e-9);
            } else {
                /* at a gap or an end: the nearer sample itself, never a made-up value */
                assert_true(out[0] == vs[a_ok ? ia : ib]);
            }
        }
        align_destroy(a);
    }
}

static void hold_and_angles(void **state)
{
    struct align_def d[2] = {{"gear", ALIGN_HOLD, 2.0}, {"heading", ALIGN_ANGLE, 2.0}};
    struct aligner *a = align_create(d, 2, 0.5, 0.0);
    double t, v[2];
    (void)state;
    align_push(a, 0, 0.0, 1.0);
    align_push(a, 0, 1.0, 2.0);
    align_push(a, 1, 0.0, 350.0);
    align_push(a, 1, 1.0, 10.0);
    assert_int_equal(align_next(a, 1.0, &t, v), 1); /* t 0 */
    assert_near(v[0], 1.0, 0.0);
    assert_near(v[1], 350.0, 1e-9);
    assert_int_equal(align_next(a, 1.0, &t, v), 1); /* t 0.5: hold 1, heading through north */
    assert_near(v[0], 1.0, 0.0);
    assert_true(v[1] < 1e-6 || v[1] > 360.0 - 1e-6);
    assert_int_equal(align_next(a, 1.0, &t, v), 1); /* t 1.0 */
    assert_near(v[0], 2.0, 0.0);
    assert_near(v[1], 10.0, 1e-9);
    for (int i = 0; i < 4; i++)
        align_next(a, HUGE_VAL, &t, v);
    assert_near(t, 3.0, 1e-12);
    assert_near(v[0], 2.0, 0.0); /* 2 s old: still within the limit */
    align_next(a, HUGE_VAL, &t, v);
    assert_true(isnan(v[0]) && isnan(v[1])); /* 2.5 s: stale */
    align_destroy(a);
}

/* A slow source holds the grid back until the watermark passes its staleness limit; a fast
 * source never loses the samples the grid still needs. */
static void streaming_decisions(void **state)
{
    struct align_def d[2] = {{"can", ALIGN_LINEAR, 0.5}, {"gps", ALIGN_LINEAR, 1.5}};
    struct aligner *a = align_create(d, 2, 0.1, 0.0);
    double t, v[2];
    int emitted = 0;
    (void)state;
    align_push(a, 1, 0.0, 0.0);
    for (int i = 0; i <= 300; i++) /* 3 s of a 100 Hz signal, GPS silent after t = 0 */
        align_push(a, 0, i * 0.01, i * 0.01);
    while (align_next(a, 3.0, &t, v)) {
        emitted++;
        assert_near(v[0], t, 1e-9);
    }
    /* decided up to 1.5 s (the GPS limit) of the 3 s watermark */
    assert_int_equal(emitted, 16);
    align_push(a, 1, 3.0, 30.0);
    while (align_next(a, 3.0, &t, v)) {
        assert_near(v[0], t, 1e-9);
        if (t > 1.5 + 1e-9 && t < 3.0 - 1.5 - 1e-9)
            assert_true(isnan(v[1])); /* in the GPS gap: NULL, not interpolated over 3 s */
    }
    assert_near(t, 3.0, 1e-9);
    assert_near(v[1], 30.0, 1e-9);
    align_destroy(a);
}

/* Live: a fast signal waits 0.15 s for its next sample, a slow one 0.05 s; an absent signal
 * holds nothing back, and can come back. Values by hand. */
static void per_signal_wait_and_absent(void **state)
{
    struct align_def d[2] = {{"fast", ALIGN_LINEAR, 0.5}, {"slow", ALIGN_LINEAR, 2.0}};
    struct aligner *a = align_create(d, 2, 0.1, 0.0);
    double t, v[2];
    (void)state;
    assert_non_null(a);
    align_set_max_wait(a, 0.05);
    align_set_signal_max_wait(a, 0, 0.15);
    align_push(a, 0, 0.0, 1.0);
    align_push(a, 1, 0.0, 5.0);
    assert_int_equal(align_next(a, 0.0, &t, v), 1); /* t = 0: both have a sample at it */
    /* t = 0.1 at watermark 0.16: the slow one has waited enough (0.06 >= 0.05), the fast
     * one not (0.06 < 0.15) */
    assert_int_equal(align_next(a, 0.16, &t, v), 0);
    align_push(a, 0, 0.18, 2.8);
    assert_int_equal(align_next(a, 0.18, &t, v), 1);
    assert_near(t, 0.1, 1e-12);
    assert_near(v[0], 1.0 + 1.8 * 0.1 / 0.18, 1e-12); /* 2.0: interpolated, not held */
    assert_near(v[1], 5.0, 1e-12);                     /* held within its staleness */
    /* t = 0.2: without a fast sample after it, decided at watermark 0.35 (0.15 later) */
    assert_int_equal(align_next(a, 0.34, &t, v), 0);
    assert_int_equal(align_next(a, 0.35, &t, v), 1);
    assert_near(v[0], 2.8, 1e-12);
    /* the slow signal absent: t = 0.3 goes as soon as the fast one passes it */
    align_set_absent(a, 1, 1);
    align_push(a, 0, 0.31, 3.1);
    assert_int_equal(align_next(a, 0.31, &t, v), 1);
    assert_near(t, 0.3, 1e-12);
    align_set_absent(a, 1, 0); /* back: t = 0.4 waits for it again (0.05) */
    align_push(a, 0, 0.41, 4.1);
    assert_int_equal(align_next(a, 0.42, &t, v), 0);
    assert_int_equal(align_next(a, 0.45, &t, v), 1);
    align_destroy(a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(example_from_header),
        cmocka_unit_test(never_outside_neighbours),
        cmocka_unit_test(hold_and_angles),
        cmocka_unit_test(streaming_decisions),
        cmocka_unit_test(per_signal_wait_and_absent),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
