/* test_align_angles: headings and wind angles on the grid are interpolated as directions, and
 * always come out in [0, 360): by hand across north, and on seeded random pairs (the result
 * lies on the shorter arc between its two samples). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include <cmocka.h>

#include "check.h"

#include "align.h"

#define DEG (3.14159265358979323846 / 180.0)

/* The value at t = f between a at 0 and b at 1. */
static double mix(double a, double b, double f)
{
    struct align_def d = {"heading", ALIGN_ANGLE, 2.0};
    struct aligner *al = align_create(&d, 1, f, 0.0);
    double t, v = NAN;
    assert_non_null(al);
    assert_int_equal(align_push(al, 0, 0.0, a), 0);
    assert_int_equal(align_push(al, 0, 1.0, b), 0);
    assert_int_equal(align_next(al, 1.0, &t, &v), 1); /* t 0 */
    assert_int_equal(align_next(al, 1.0, &t, &v), 1); /* t f */
    assert_near(t, f, 1e-12);
    align_destroy(al);
    return v;
}

/* 350 -> 10 at a quarter: the mean of the unit vectors 3:1 points at
 * atan2(0.75 sin 350 + 0.25 sin 10, 0.75 cos 350 + 0.25 cos 10) = -atan(0.5 tan 10)
 * = -5.0384 degrees, i.e. 354.9616; at three quarters +5.0384. */
static void across_north_by_hand(void **state)
{
    double quarter = atan(0.5 * tan(10.0 * DEG)) / DEG;
    (void)state;
    assert_near(quarter, 5.0384, 1e-4);
    assert_near(mix(350.0, 10.0, 0.25), 360.0 - quarter, 1e-9);
    assert_near(mix(350.0, 10.0, 0.75), quarter, 1e-9);
    assert_near(mix(10.0, 350.0, 0.25), quarter, 1e-9);
    assert_near(mix(10.0, 350.0, 0.75), 360.0 - quarter, 1e-9);
    /* the same away from north: 80 -> 100 */
    assert_near(mix(80.0, 100.0, 0.25), 90.0 - quarter, 1e-9);
    assert_near(mix(180.0, 200.0, 0.75), 190.0 + quarter, 1e-9);
}

/* Random pairs: in [0, 360), and on the shorter arc from a to b. Seed printed. */
static void always_in_range_on_the_short_arc(void **state)
{
    unsigned seed = getenv("EVTELEM_TEST_SEED") ? (unsigned)strtoul(getenv("EVTELEM_TEST_SEED"), NULL, 10)
                                                : 1590u;
    (void)state;
    printf("seed %u (EVTELEM_TEST_SEED)\n", seed);
    for (int i = 0; i < 2000; i++) {
        double a, b, f, v, arc, off;
        seed = seed * 1103515245u + 12345u;
        a = (double)(seed >> 8 & 0xffff) / 65536.0 * 360.0;
        seed = seed * 1103515245u + 12345u;
        b = (double)(seed >> 8 & 0xffff) / 65536.0 * 360.0;
        seed = seed * 1103515245u + 12345u;
        f = 0.05 + 0.9 * (double)(seed >> 8 & 0xff) / 255.0;
        arc = fmod(b - a + 540.0, 360.0) - 180.0; /* signed shorter arc a -> b */
        if (fabs(fabs(arc) - 180.0) < 1.0)
            continue; /* opposite: either way round is right */
        v = mix(a, b, f);
        if (!(v >= 0.0 && v < 360.0)) {
            print_error("%g -> %g at %g: %g\n", a, b, f, v);
            fail();
        }
        off = fmod(v - a + 540.0, 360.0) - 180.0; /* from a toward v */
        if (!(off * arc >= -1e-9 && fabs(off) <= fabs(arc) + 1e-9)) {
            print_error("%g -> %g at %g: %g is off the arc\n", a, b, f, v);
            fail();
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(across_north_by_hand),
        cmocka_unit_test(always_in_range_on_the_short_arc),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
