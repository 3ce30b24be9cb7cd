/* test_forces: road-load forces against the thesis's own numbers and hand calculations. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>

#include "check.h"

#include "forces.h"
#include "units.h"

#define IN2_TO_M2 (0.0254 * 0.0254)

/* ch. 2 Eq. 24: Grover's model with Table 3 at 207 kPa and 1623 kg is
 * F_RR = 0.02464 V^2 + 4.723 V + 145.01 (the thesis's quadratic fit of Figure 9). */
static void grover_matches_eq24(void **state)
{
    double z = 1623.0 * 9.81;
    (void)state;
    for (double v = 0.0; v <= 30.0; v += 5.0) {
        double model = ev_force_rolling_grover_n(207.0, z, 0.119, 0.00388, 0.0000204, -0.292,
                                                 0.895, v);
        double eq24 = 0.02464 * v * v + 4.723 * v + 145.01;
        /* Table 3 prints 3 significant figures, Eq. 24 is a fit of a plot: 1 %. */
        assert_true(fabs(model - eq24) / eq24 < 0.01);
    }
}

/* ch. 2 Eq. 26: the mean of Eq. 24 over 0..30 m/s divided by the weight is mu_RR = 0.0141.
 * Here the mean of the model itself (trapezoid, 0.01 m/s) is divided by m g. */
static void mean_rolling_coefficient_eq26(void **state)
{
    double z = 1623.0 * 9.81, sum = 0.0, h = 0.01;
    (void)state;
    for (double v = 0.0; v < 30.0 - 1e-9; v += h)
        sum += 0.5 * h *
               (ev_force_rolling_grover_n(207.0, z, 0.119, 0.00388, 0.0000204, -0.292, 0.895, v) +
                ev_force_rolling_grover_n(207.0, z, 0.119, 0.00388, 0.0000204, -0.292, 0.895,
                                          v + h));
    assert_near(sum / 30.0 / z, 0.0141, 0.0002);
}

/* ch. 2 Figure 8 / section 4.2.2: with Table 3 (a_D 0.283, b_D 0.0891) the drag coefficient
 * falls with speed and converges on 0.286 at the top of the range (30 m/s). */
static void drag_coefficient_converges_fig8(void **state)
{
    double prev = 1e9;
    (void)state;
    for (double v = 2.0; v <= 30.0; v += 1.0) {
        double cd = ev_cd_advanced(0.283, 0.0891, 0.0, ev_airflow(v, 0.0, 0.0));
        assert_true(cd < prev);
        prev = cd;
    }
    assert_near(prev, 0.286, 0.0005);
    /* "decreases exponentially ... up to about 10 m/s": already within 3 % of a_D there */
    assert_true(ev_cd_advanced(0.283, 0.0891, 0.0, ev_airflow(10.0, 0.0, 0.0)) < 0.283 * 1.035);
}

/* Eq. 8 drag force equals Eq. 7's coefficient times 1/2 rho A v_x^2. */
static void advanced_drag_force_is_coefficient_times_dynamic_pressure(void **state)
{
    struct ev_airflow a = ev_airflow(20.0, 5.0, 2.0);
    double q = 0.5 * 1.2 * 2.0 * a.v_x_mps * a.v_x_mps;
    (void)state;
    assert_near(ev_force_drag_advanced_n(1.2, 2.0, 0.3, 0.09, 0.04, a),
                       ev_cd_advanced(0.3, 0.09, 0.04, a) * q, 1e-9);
}

/* Eq. 8 with a tailwind faster than the car (issue 23): 5 m/s in a 10 m/s tailwind is air
 * from behind at v_x = -5 m/s, no yaw. Both terms push: 1/2 x 1.2 x 2 x (0.3 x -5 x |-5| +
 * 0.5 x -5) = 1.2 x (-7.5 - 2.5) = -12 N. At rest in the same wind -1.2 x (0.3 x 100 + 5)
 * = -42 N; with the air at the car's speed, nothing. */
static void advanced_drag_tailwind_faster_than_the_car(void **state)
{
    (void)state;
    assert_near(ev_force_drag_advanced_n(1.2, 2.0, 0.3, 0.5, 0.04, ev_airflow(5.0, 10.0, 0.0)),
                -12.0, 1e-9);
    assert_near(ev_force_drag_advanced_n(1.2, 2.0, 0.3, 0.5, 0.04, ev_airflow(0.0, 10.0, 0.0)),
                -42.0, 1e-9);
    assert_near(ev_force_drag_advanced_n(1.2, 2.0, 0.3, 0.5, 0.04, ev_airflow(10.0, 10.0, 0.0)),
                0.0, 1e-12);
}

/* ch. 2 Eq. 3 and its sign convention: wind positive when assisting. */
static void relative_wind(void **state)
{
    struct ev_airflow tail = ev_airflow(20.0, 5.0, 0.0);
    struct ev_airflow head = ev_airflow(20.0, 5.0, EV_PI);
    struct ev_airflow cross = ev_airflow(20.0, 5.0, EV_PI / 2.0);
    (void)state;
    assert_near(tail.v_x_mps, 15.0, 1e-12);
    assert_near(head.v_x_mps, 25.0, 1e-12);
    assert_near(cross.v_x_mps, 20.0, 1e-12);
    assert_near(cross.yaw_rad, atan2(5.0, 20.0), 1e-12);
    assert_near(tail.yaw_rad, 0.0, 1e-12);
}

/* Eq. 6 yaw drag k_D (1 - cos 6 psi): zero head-on, 2 k_D at 30 degrees. */
static void yaw_drag_term(void **state)
{
    struct ev_airflow a = {10.0, EV_PI / 6.0};
    (void)state;
    assert_near(ev_cd_advanced(0.3, 0.0, 0.05, a), 0.3 + 2.0 * 0.05, 1e-12);
    a.yaw_rad = 0.0;
    assert_near(ev_cd_advanced(0.3, 0.0, 0.05, a), 0.3, 1e-12);
}

/* Eq. 4 by hand: 1/2 * 1.225 * 1.4097 * 0.48 * 20^2 = 165.77 N. */
static void traditional_drag_by_hand(void **state)
{
    (void)state;
    assert_near(ev_force_drag_traditional_n(1.225, 1.4097, 0.48, ev_airflow(20, 0, 0)),
                       0.5 * 1.225 * 1.4097 * 0.48 * 400.0, 1e-9);
    /* a tailwind faster than the car pushes it */
    assert_true(ev_force_drag_traditional_n(1.225, 1.4, 0.48, ev_airflow(2, 5, 0)) < 0.0);
}

/* Eqs. 2-3: 1 m rise while averaging 10 m/s over 1 s is atan(0.1); no movement, no grade. */
static void road_angle(void **state)
{
    (void)state;
    assert_near(ev_road_angle_rad(100.0, 101.0, 9.0, 11.0, 1.0), atan(0.1), 1e-12);
    assert_near(ev_road_angle_rad(100.0, 101.0, 0.0, 0.0, 1.0), 0.0, 0.0);
    assert_near(ev_road_angle_rad(5.0, 4.0, 10.0, 10.0, 1.0), -atan(0.1), 1e-12);
    /* whole-metre steps at a crawl are clamped to a 35 % slope */
    assert_near(ev_road_angle_rad(0.0, 1.0, 0.0, 0.2, 1.0), atan(0.35), 1e-12);
    assert_near(ev_force_grade_n(1000.0, atan(0.1)), 1000.0 * 9.81 * sin(atan(0.1)), 1e-9);
}

/* Eq. 10 normal load and Eq. 6 rolling resistance by hand. */
static void normal_load_and_traditional_rolling(void **state)
{
    double th = 0.05;
    (void)state;
    assert_near(ev_normal_load_n(1411.0, th, 200.0), 1411.0 * 9.81 * cos(th) - 200.0, 1e-9);
    assert_near(ev_force_rolling_traditional_n(0.01, ev_normal_load_n(1411.0, th, 0.0)),
                       0.01 * 1411.0 * 9.81 * cos(th), 1e-9);
}

/* Eq. 15 lift by hand, with frontal area for planform area. */
static void lift_by_hand(void **state)
{
    struct ev_airflow a = {20.0, 0.0};
    (void)state;
    assert_near(ev_force_lift_n(1.2, 2.0, 0.001, 0.1, 0.5, 0.3, a),
                       0.5 * 1.2 * 2.0 * (0.001 * 8000.0 + 0.1 * 400.0 + 0.5 * 20.0), 1e-9);
    a.yaw_rad = EV_PI / 6.0; /* sin^2(3 psi) = 1 */
    assert_near(ev_force_lift_n(1.2, 2.0, 0.0, 0.0, 0.0, 0.3, a), 0.5 * 1.2 * 2.0 * 0.3 * 400.0,
                       1e-9);
}

/* Eq. 8 backward difference. */
static void accel_force(void **state)
{
    (void)state;
    assert_near(ev_force_accel_n(1500.0, 10.0, 12.0, 1.0), 3000.0, 1e-12);
    assert_near(ev_force_accel_n(1500.0, 10.0, 12.0, 0.5), 6000.0, 1e-12);
}

/* ch. 4 section 3.2: the Beetle's body is 42 in x 61 in -> 2177 in^2 by Eq. 35; by the grid,
 * 1052 squares where 30 squares span the 42 in height -> 2062 in^2. */
static void frontal_area_both_methods(void **state)
{
    (void)state;
    assert_near(ev_frontal_area_rect_m2(42 * 0.0254, 61 * 0.0254) / IN2_TO_M2, 2177.0, 1.0);
    assert_near(ev_frontal_area_grid_m2(1052, 42 * 0.0254, 30) / IN2_TO_M2, 2062.0, 1.0);
    /* the model's Table 4 dimensions */
    assert_near(ev_frontal_area_rect_m2(1.07, 1.55), 0.85 * 1.07 * 1.55, 1e-12);
}

/* ch. 5 Figure 2: 195/65R15 -> 0.3175 m (the GUI rounds). */
static void tire_radius(void **state)
{
    (void)state;
    assert_near(ev_tire_radius_m(195, 65, 15), 0.3175, 0.0005);
}

/* ISA sea level: 15 degC, 101.325 kPa -> 1.225 kg/m^3. */
static void air_density(void **state)
{
    (void)state;
    assert_near(ev_air_density_kg_m3(15.0, 101.325), 1.225, 0.001);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(grover_matches_eq24),
        cmocka_unit_test(mean_rolling_coefficient_eq26),
        cmocka_unit_test(drag_coefficient_converges_fig8),
        cmocka_unit_test(advanced_drag_force_is_coefficient_times_dynamic_pressure),
        cmocka_unit_test(advanced_drag_tailwind_faster_than_the_car),
        cmocka_unit_test(relative_wind),
        cmocka_unit_test(yaw_drag_term),
        cmocka_unit_test(traditional_drag_by_hand),
        cmocka_unit_test(road_angle),
        cmocka_unit_test(normal_load_and_traditional_rolling),
        cmocka_unit_test(lift_by_hand),
        cmocka_unit_test(accel_force),
        cmocka_unit_test(frontal_area_both_methods),
        cmocka_unit_test(tire_radius),
        cmocka_unit_test(air_density),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
