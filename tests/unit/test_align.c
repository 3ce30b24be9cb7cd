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

/* Live: each signal holds a point back until its next sample is overdue (late 1/16 s past its
 * last sample plus its interval), at most max_wait; a stopped signal holds a point only 1/16 s;
 * an absent one holds nothing and can come back. Times are binary fractions (exact); values
 * by hand: fast = 1 + 4t, slow = 5 + 4t. */
static void waits_follow_each_signals_interval(void **state)
{
    struct align_def d[2] = {{"fast", ALIGN_LINEAR, 0.5}, {"slow", ALIGN_LINEAR, 2.0}};
    struct aligner *a = align_create(d, 2, 0.25, 0.0);
    double t, v[2];
    (void)state;
    assert_non_null(a);
    align_set_max_wait(a, 2.0, 0.0625);
    align_push(a, 0, 0.0, 1.0);
    align_push(a, 1, 0.0, 5.0);
    assert_int_equal(align_next(a, 0.0, &t, v), 1); /* t = 0: both have a sample at it */
    align_push(a, 0, 0.25, 2.0); /* fast: every 0.25 s */
    align_push(a, 1, 0.5, 7.0);  /* slow: every 0.5 s */
    assert_int_equal(align_next(a, 0.5, &t, v), 1);
    assert_near(t, 0.25, 0);
    assert_near(v[1], 6.0, 1e-12);
    /* t = 0.5: fast's next sample is due at 0.5, so it may still come until 0.5625 */
    assert_int_equal(align_next(a, 0.5, &t, v), 0);
    align_push(a, 0, 0.5, 3.0);
    assert_int_equal(align_next(a, 0.5, &t, v), 1);
    /* t = 0.75 lies between two slow samples: the point waits for slow's next one (due at 1.0,
     * overdue at 1.0625), not max_wait_ms after it as a fixed wait of 1/16 s would (that held
     * 7.0, the staircase of a 5 Hz GPS on a 10 Hz grid) */
    align_push(a, 0, 0.75, 4.0);
    assert_int_equal(align_next(a, 1.0, &t, v), 0);
    align_push(a, 0, 1.0, 5.0);
    assert_int_equal(align_next(a, 1.0, &t, v), 0);
    align_push(a, 1, 1.0, 9.0);
    assert_int_equal(align_next(a, 1.0, &t, v), 1);
    assert_near(t, 0.75, 0);
    assert_near(v[0], 4.0, 1e-12);
    assert_near(v[1], 8.0, 1e-12); /* interpolated */
    assert_int_equal(align_next(a, 1.0, &t, v), 1);
    assert_near(v[1], 9.0, 1e-12);
    /* slow stops after 1.0: t = 1.25 waits until its sample due at 1.5 is overdue (1.5625),
     * then holds 9.0; t = 1.5 goes at the same moment, and t = 1.75 1/16 s after its time */
    align_push(a, 0, 1.25, 6.0);
    align_push(a, 0, 1.5, 7.0);
    assert_int_equal(align_next(a, 1.5, &t, v), 0);
    assert_int_equal(align_next(a, 1.5625, &t, v), 1);
    assert_near(t, 1.25, 0);
    assert_near(v[1], 9.0, 1e-12);
    assert_int_equal(align_next(a, 1.5625, &t, v), 1);
    assert_near(t, 1.5, 0);
    assert_int_equal(align_next(a, 1.5625, &t, v), 0); /* 1.75 is in the future */
    align_push(a, 0, 1.75, 8.0);
    assert_int_equal(align_next(a, 1.8, &t, v), 0);
    assert_int_equal(align_next(a, 1.8125, &t, v), 1);
    assert_near(v[0], 8.0, 1e-12);
    assert_near(v[1], 9.0, 1e-12); /* 0.75 s old: within its limit */
    /* slow absent: t = 2.0 goes as soon as fast passes it */
    align_set_absent(a, 1, 1);
    align_push(a, 0, 2.0, 9.0);
    assert_int_equal(align_next(a, 2.0, &t, v), 1);
    assert_near(t, 2.0, 0);
    align_set_absent(a, 1, 0); /* back: t = 2.25 waits for it again, 1/16 s */
    align_push(a, 0, 2.25, 10.0);
    assert_int_equal(align_next(a, 2.3, &t, v), 0);
    assert_int_equal(align_next(a, 2.3125, &t, v), 1);
    align_destroy(a);
}

/* max_wait bounds the latency: a 1 Hz signal with max_wait 0.5 s is held at a point whose next
 * sample is more than 0.5 s away, and interpolated where its sample is in by then. */
static void max_wait_bounds_the_wait(void **state)
{
    struct align_def d = {"wind", ALIGN_LINEAR, 3.0};
    struct aligner *a = align_create(&d, 1, 0.25, 0.0);
    double t, v;
    (void)state;
    align_set_max_wait(a, 0.5, 0.0625);
    align_push(a, 0, 0.0, 0.0);
    align_push(a, 0, 1.0, 10.0);
    for (int i = 0; i <= 4; i++)
        assert_int_equal(align_next(a, 1.0, &t, &v), 1);
    assert_near(v, 10.0, 0);
    assert_int_equal(align_next(a, 1.74, &t, &v), 0); /* t = 1.25: due 2.0, but at most 0.5 s */
    assert_int_equal(align_next(a, 1.75, &t, &v), 1);
    assert_near(t, 1.25, 0);
    assert_near(v, 10.0, 0); /* held */
    align_push(a, 0, 2.0, 20.0);
    assert_int_equal(align_next(a, 2.0, &t, &v), 1);
    assert_near(t, 1.5, 0);
    assert_near(v, 15.0, 1e-12); /* in by 2.0: interpolated */
    align_destroy(a);
}

/* Nothing to align: with every signal absent (a daemon without sources) no point is ever
 * decided, whatever the watermark, so a caller's loop over align_next ends; and no point after
 * the watermark is decided even when no signal holds it back. */
static void no_signal_no_point(void **state)
{
    struct align_def d[2] = {{"a", ALIGN_LINEAR, 0.5}, {"b", ALIGN_LINEAR, 2.0}};
    struct aligner *a = align_create(d, 2, 0.1, 100.0);
    double t = -1.0, v[2];
    (void)state;
    align_set_max_wait(a, 1.5, 0.05);
    align_set_absent(a, 0, 1);
    align_set_absent(a, 1, 1);
    assert_int_equal(align_next(a, 100.0, &t, v), 0);
    assert_int_equal(align_next(a, 200.0, &t, v), 0);
    assert_int_equal(align_next(a, HUGE_VAL, &t, v), 0);
    assert_near(t, -1.0, 0); /* nothing written */
    align_set_absent(a, 1, 0); /* one signal back (SIGHUP): the grid runs again */
    align_push(a, 1, 100.0, 1.0);
    assert_int_equal(align_next(a, 100.0, &t, v), 1);
    assert_near(t, 100.0, 0);
    align_end(a, 1); /* ended: holds nothing back, but the next point is still in the future */
    assert_int_equal(align_next(a, 100.05, &t, v), 0);
    assert_int_equal(align_next(a, 100.1, &t, v), 1);
    align_destroy(a);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(example_from_header),
        cmocka_unit_test(never_outside_neighbours),
        cmocka_unit_test(hold_and_angles),
        cmocka_unit_test(streaming_decisions),
        cmocka_unit_test(waits_follow_each_signals_interval),
        cmocka_unit_test(max_wait_bounds_the_wait),
        cmocka_unit_test(no_signal_no_point),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
