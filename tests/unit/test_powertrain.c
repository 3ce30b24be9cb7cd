/* test_powertrain: transmission, motor, gearbox, accessories, battery current, regen,
 * charging and the lookup tables, against the thesis and hand calculations. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "interp.h"
#include "powertrain.h"
#include "units.h"

/* Eq. 11: 0.99^(2 + N). */
static void transmission_efficiency(void **state)
{
    (void)state;
    assert_near(ev_transmission_efficiency(1), 0.970299, 1e-9);
    assert_near(ev_transmission_efficiency(4), 0.99 * 0.99 * 0.99 * 0.99 * 0.99 * 0.99, 1e-12);
}

/* Eq. 10 corrected: the motor supplies more than the wheels receive. */
static void motor_output_divides(void **state)
{
    double eta = ev_transmission_efficiency(1);
    (void)state;
    assert_near(ev_motor_out_w(10000.0, eta), 10000.0 / 0.970299, 1e-6);
    assert_true(ev_motor_out_w(10000.0, eta) > 10000.0);
    /* braking: less comes back through the gears than the wheels give */
    assert_near(ev_motor_out_w(-10000.0, eta), -10000.0 * 0.970299, 1e-6);
}

/* Eq. 13 corrected: omega = G V / r. Beetle 2nd gear at 30 mph: 8.4975 * 13.4112 / 0.31725
 * = 359.2 rad/s = 3430 rpm. */
static void motor_speed(void **state)
{
    double w = ev_motor_speed_radps(2.06 * 4.125, 30 * EV_MPH_TO_MPS, 0.31725);
    (void)state;
    assert_near(w, 2.06 * 4.125 * 13.4112 / 0.31725, 1e-9);
    assert_near(w * EV_RADPS_TO_RPM, 3430.3, 0.5);
}

static struct ev_drivetrain four_speed(void)
{
    struct ev_drivetrain d;
    memset(&d, 0, sizeof(d));
    d.n_gears = 4;
    d.gear_ratio[0] = 3.8;
    d.gear_ratio[1] = 2.06;
    d.gear_ratio[2] = 1.26;
    d.gear_ratio[3] = 0.89;
    d.shift_rpm[0] = d.shift_rpm[1] = d.shift_rpm[2] = 4000.0;
    d.final_drive = 4.125;
    d.downshift_hysteresis_rpm = 500.0;
    return d;
}

static double rpm_at(const struct ev_drivetrain *d, int g, double v)
{
    return ev_motor_speed_radps(ev_overall_ratio(d, g), v, 0.31725) * EV_RADPS_TO_RPM;
}

/* Section 3.5: upshift above the shift point; downshift only when the motor speed in the lower
 * gear would be 500 rpm below that gear's shift point; no hunting in between. */
static void gearbox_shift_rule(void **state)
{
    struct ev_drivetrain d = four_speed();
    double v_shift = 4000.0 / rpm_at(&d, 0, 1.0); /* speed of 4000 rpm in 1st */
    (void)state;
    assert_int_equal(ev_gear_select(&d, 0, 0.0, v_shift * 0.99, 0.31725), 0);
    assert_int_equal(ev_gear_select(&d, 0, 0.0, v_shift * 1.01, 0.31725), 1);
    /* slowing just below the shift speed in 2nd: 1st would be at ~3960 rpm, not 500 below */
    assert_int_equal(ev_gear_select(&d, 1, v_shift * 1.01, v_shift * 0.99, 0.31725), 1);
    /* slowing to where 1st would turn 3400 rpm (< 3500): shift down */
    assert_int_equal(ev_gear_select(&d, 1, v_shift, v_shift * 3400.0 / 4000.0, 0.31725), 0);
    /* accelerating never downshifts */
    assert_int_equal(ev_gear_select(&d, 1, v_shift * 0.5, v_shift * 0.6, 0.31725), 1);
    /* a single gear is always gear 0 */
    d.n_gears = 1;
    assert_int_equal(ev_gear_select(&d, 0, 0.0, 100.0, 0.31725), 0);
}

/* A downshift with a shift point of its own per gear (issue 23): 1st up at 3000 rpm, 2nd at
 * 4500, 3rd at 6000, hysteresis 500. Slowing in 3rd, the rule looks at the rpm 2nd would
 * turn against 2nd's point less 500, 4000 rpm (not 3rd's 5500, not 1st's 2500): 2nd at 4200
 * rpm stays in 3rd, 2nd at 3800 shifts down, and stops there (1st would turn 3800 x 3.8 /
 * 2.06 = 7010 rpm, far above 2500). Accelerating in 1st, the upshift looks at 1st's point:
 * 3100 rpm in 1st goes up (not at 2nd's 4500), 2900 does not. */
static void downshift_points_per_gear(void **state)
{
    struct ev_drivetrain d = four_speed();
    double r = 0.31725;
    double v_2nd_4200 = 4200.0 / rpm_at(&d, 1, 1.0), v_2nd_3800 = 3800.0 / rpm_at(&d, 1, 1.0);
    (void)state;
    d.shift_rpm[0] = 3000.0;
    d.shift_rpm[1] = 4500.0;
    d.shift_rpm[2] = 6000.0;
    /* (3rd at these speeds turns 4200 x 1.26 / 2.06 = 2569 rpm: no upshift either) */
    assert_int_equal(ev_gear_select(&d, 2, v_2nd_4200 * 1.05, v_2nd_4200, r), 2);
    assert_int_equal(ev_gear_select(&d, 2, v_2nd_3800 * 1.05, v_2nd_3800, r), 1);
    assert_int_equal(ev_gear_select(&d, 0, 0.0, 3100.0 / rpm_at(&d, 0, 1.0), r), 1);
    assert_int_equal(ev_gear_select(&d, 0, 0.0, 2900.0 / rpm_at(&d, 0, 1.0), r), 0);
}

/* ch. 5 Figure 9's defaults give "Average Total Accessory Draw [watts] 133":
 * coolant 20 W 100 %, fans 60 W 100 %, signals 50 W 1 %, brake lights 50 W 5 %,
 * constant systems 50 W 100 %, everything else 0 %. */
static void accessories_fig9(void **state)
{
    const struct ev_accessory list[] = {
        {0, 0},    {20, 1.0}, {60, 1.0}, {0, 0},     {64, 0.0},  {116, 0.0}, {0, 0},
        {20, 0.0}, {50, 0.01}, {50, 0.05}, {50, 1.0}, {0, 0},     {4000, 0.0}, {2500, 0.0},
    };
    (void)state;
    assert_near(ev_accessory_power_w(list, (int)(sizeof(list) / sizeof(list[0]))), 133.0,
                       0.001);
}

/* Eq. 18 by hand: V 120, R 0.1, P 9000: I = (120 - sqrt(14400 - 7200)) / 0.4 = 87.868 A,
 * and Eq. 17 holds for the result. */
static void battery_current_eq18(void **state)
{
    double i;
    (void)state;
    assert_int_equal(ev_battery_current_a(120.0, 0.1, 9000.0, &i), 0);
    assert_near(i, (120.0 - sqrt(14400.0 - 7200.0)) / 0.4, 1e-9);
    assert_near(120.0 * i - 2.0 * 0.1 * i * i, 9000.0, 1e-6);
    /* no resistance: P / V */
    assert_int_equal(ev_battery_current_a(120.0, 0.0, 9000.0, &i), 0);
    assert_near(i, 75.0, 1e-12);
    /* charging: negative current, Eq. 17 still holds */
    assert_int_equal(ev_battery_current_a(120.0, 0.2, -3000.0, &i), 0);
    assert_true(i < 0.0);
    assert_near(120.0 * i - 2.0 * 0.2 * i * i, -3000.0, 1e-6);
    /* beyond the maximum power V^2 / (8 R) = 18 kW */
    assert_int_equal(ev_battery_current_a(120.0, 0.1, 18001.0, &i), -1);
    assert_near(i, 300.0, 1e-9);
}

/* Eq. 19 and the 95 % SOC ceiling. */
static void regen_power(void **state)
{
    (void)state;
    assert_near(ev_regen_power_w(0.3, -10000.0, 0.5, 0.95), -3000.0, 1e-9);
    assert_near(ev_regen_power_w(0.3, -10000.0, 0.96, 0.95), 0.0, 0.0);
    assert_near(ev_regen_power_w(0.3, 10000.0, 0.5, 0.95), 0.0, 0.0);
}

/* Eqs. 24-26 with ch. 5 Figure 14: 7.9 kWh used and 10.1 h total; a 230 V, 10 A, 85 %
 * charger is 1.955 kW, so 7.9 / 1.955 * 2.5 = 10.10 h. */
static void charge_time(void **state)
{
    double kw = ev_charger_power_kw(230.0, 10.0, 0.85);
    (void)state;
    assert_near(kw, 1.955, 1e-12);
    assert_near(ev_charge_time_total_h(ev_charge_time_bulk_h(7.9, kw)), 10.1, 0.05);
    assert_near(ev_charge_time_bulk_h(-1.0, kw), 0.0, 0.0);
}

/* Motor limits: torque curve interpolation, zero torque past the speed limit, constant
 * efficiency without a map. */
static void motor_limits(void **state)
{
    struct ev_motor m;
    (void)state;
    memset(&m, 0, sizeof(m));
    m.use_map = 1;
    m.max_speed_rpm = 6000;
    m.torque_max.n = 3;
    m.torque_max.x[0] = 0;
    m.torque_max.x[1] = 2000;
    m.torque_max.x[2] = 6000;
    m.torque_max.y[0] = 200;
    m.torque_max.y[1] = 200;
    m.torque_max.y[2] = 50;
    assert_near(ev_motor_torque_limit_nm(&m, 4000), 125.0, 1e-9);
    assert_near(ev_motor_torque_limit_nm(&m, 6001), 0.0, 0.0);
    m.use_map = 0;
    m.efficiency = 0.87;
    assert_near(ev_motor_efficiency(&m, 100, 3000), 0.87, 0.0);
}

/* Bilinear interpolation: at the corners, the centre, on edges, and clamped outside. */
static void tables(void **state)
{
    static struct ev_table2 m;
    struct ev_table1 t;
    (void)state;
    memset(&m, 0, sizeof(m));
    m.nx = m.ny = 2;
    m.x[0] = 0;
    m.x[1] = 10;
    m.y[0] = 0;
    m.y[1] = 100;
    m.z[0][0] = 0.5;
    m.z[0][1] = 0.7;
    m.z[1][0] = 0.6;
    m.z[1][1] = 0.9;
    assert_near(ev_table2_eval(&m, 0, 0), 0.5, 1e-12);
    assert_near(ev_table2_eval(&m, 10, 100), 0.9, 1e-12);
    assert_near(ev_table2_eval(&m, 5, 50), (0.5 + 0.7 + 0.6 + 0.9) / 4.0, 1e-12);
    assert_near(ev_table2_eval(&m, 5, 0), 0.6, 1e-12);
    assert_near(ev_table2_eval(&m, -5, 500), 0.6, 1e-12);
    assert_true(ev_table2_valid(&m));
    m.x[1] = 0; /* not increasing */
    assert_false(ev_table2_valid(&m));
    memset(&t, 0, sizeof(t));
    t.n = 2;
    t.x[1] = 10;
    t.y[1] = 100;
    assert_near(ev_table1_eval(&t, 2.5), 25.0, 1e-12);
    assert_near(ev_table1_eval(&t, 20), 100.0, 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(transmission_efficiency), cmocka_unit_test(motor_output_divides),
        cmocka_unit_test(motor_speed),             cmocka_unit_test(gearbox_shift_rule),
        cmocka_unit_test(downshift_points_per_gear),
        cmocka_unit_test(accessories_fig9),        cmocka_unit_test(battery_current_eq18),
        cmocka_unit_test(regen_power),             cmocka_unit_test(charge_time),
        cmocka_unit_test(motor_limits),            cmocka_unit_test(tables),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
