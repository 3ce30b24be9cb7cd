/* test_perf_fit_hand: the performance run (ch. 4 Eqs. 27-31) and the least-squares driver
 * against hand calculations: constant thrust without drag or rolling, where the speed is a
 * straight line in time, on the level and on a 6 % grade (an angle of atan 0.06, not 0.06 rad),
 * with a coarse time step (the time a speed is reached lies inside a step); and a fit whose
 * answer, residual RMS and standard error are known in closed form. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "fit.h"
#include "perf.h"
#include "vehicle.h"

/* 1200 kg, one 8:1 reduction (eta_t 0.99^3), r 0.3 m, a flat 200 N m torque curve and no
 * speed, current or electrical limit worth the name; no drag, no rolling resistance. Thrust
 * 200 x 8 x 0.970299 / 0.3 = 5174.9 N (below the tires' grip, 1.0 x m g = 11772 N). */
static void thrust_only_car(struct ev_vehicle *v)
{
    ev_vehicle_defaults(v);
    v->body.mass_unloaded_kg = 1200.0;
    v->body.tire_radius_m = 0.3;
    v->body.frontal_area_m2 = 2.0;
    v->drivetrain.final_drive = 8.0;
    v->motor.torque_max.n = 1;
    v->motor.torque_max.y[0] = 200.0;
    v->motor.current_limit_a = 1e6;
    v->pack.series = 100;
    v->pack.cell_voltage_v = 3.6;
    v->pack.cell_capacity_ah = 100.0;
}

static void accel_by_hand(void **state)
{
    static struct ev_vehicle v;
    const double f = 200.0 * 8.0 * 0.99 * 0.99 * 0.99 / 0.3, m = 1200.0;
    const double sp[2] = {1.0, 13.4112}; /* 1 m/s and 30 mph */
    double t[2];
    (void)state;
    thrust_only_car(&v);
    /* level: a = F / m, t = v / a, whatever the step (0.5 s here) */
    ev_perf_accel_run(&v, 0.0, 0.5, 60.0, sp, t, 2);
    assert_near(t[0], 1.0 / (f / m), 1e-9);
    assert_near(t[1], 13.4112 / (f / m), 1e-9);
    /* 6 % grade: a = F / m - g sin(atan 0.06) (sin(atan x) = x / sqrt(1 + x^2)) */
    ev_perf_accel_run(&v, 6.0, 0.01, 60.0, sp, t, 2);
    assert_near(t[1], 13.4112 / (f / m - 9.81 * 0.06 / sqrt(1.0 + 0.06 * 0.06)), 1e-9);
}

struct data {
    const double *y;
    size_t n;
};

static int constant_residuals(const double *x, double *r, void *ctx)
{
    const struct data *d = ctx;
    for (size_t i = 0; i < d->n; i++)
        r[i] = d->y[i] - x[0];
    return 0;
}

/* A constant fitted to 1, 2, 3, 6: the mean, 3; residuals -2, -1, 0, 3, chi^2 = 14; RMS
 * sqrt(14 / 4) = 1.8708; the mean's standard error sqrt(s^2 / n) with s^2 = 14 / (4 - 1). */
static void least_squares_by_hand(void **state)
{
    static const double y[4] = {1.0, 2.0, 3.0, 6.0};
    struct data d = {y, 4};
    struct ev_fit_problem pb;
    struct ev_fit_result r;
    (void)state;
    memset(&pb, 0, sizeof(pb));
    pb.p = 1;
    pb.m = 4;
    pb.lo[0] = -100.0;
    pb.hi[0] = 100.0;
    pb.fn = constant_residuals;
    pb.ctx = &d;
    assert_int_equal(ev_fit_least_squares(&pb, &r), 0);
    assert_near(r.x[0], 3.0, 1e-6);
    assert_near(r.rms, sqrt(14.0 / 4.0), 1e-6);
    assert_near(r.se[0], sqrt(14.0 / 3.0 / 4.0), 1e-4);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(accel_by_hand),
        cmocka_unit_test(least_squares_by_hand),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
