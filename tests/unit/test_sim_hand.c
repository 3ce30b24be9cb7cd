/* test_sim_hand: the simulator against hand calculations that share no code with it: battery
 * terminal energy with accessories, battery resistance (Eq. 18) and a two-speed gearbox that
 * shifts up and down (ch. 4 section 3.5) with an efficiency map; the regen current clip with
 * Eq. 17's 2 R I^2 loss; the idle-off timer reset by moving (section 3.9); at rest on a slope;
 * the regen SOC ceiling; the voltage map at the string's C-rate; the yaw of the relative wind. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "battery.h"
#include "forces.h"
#include "powertrain.h"
#include "sim.h"
#include "vehicle.h"

#define PI_ 3.14159265358979323846
#define G_ 9.81
#define RHO 1.225

/* The test car: 1000 kg, C_D A = 0.3 x 2 m^2, mu_RR 0.01, r 0.3 m; gears 3 and 1.5 with a
 * final drive of 4, upshift out of first at 3000 rpm, 500 rpm downshift hysteresis; a motor
 * map whose efficiency falls linearly with speed, 0.9 at rest to 0.6 at 6000 rpm (at any
 * torque); a 100S1P pack of 3.6 V 100 Ah cells, R 0.05 ohm, Peukert k 1, full; 400 W of
 * accessories; no limits that bind. */
static void test_car(struct ev_vehicle *v)
{
    ev_vehicle_defaults(v);
    v->body.mass_unloaded_kg = 1000.0;
    v->body.frontal_area_m2 = 2.0;
    v->body.cd = 0.3;
    v->body.crr = 0.01;
    v->body.tire_radius_m = 0.3;
    v->drivetrain.n_gears = 2;
    v->drivetrain.gear_ratio[0] = 3.0;
    v->drivetrain.gear_ratio[1] = 1.5;
    v->drivetrain.shift_rpm[0] = 3000.0;
    v->drivetrain.shift_rpm[1] = 1e9;
    v->drivetrain.final_drive = 4.0;
    v->drivetrain.downshift_hysteresis_rpm = 500.0;
    v->motor.use_map = 1;
    v->motor.eff_map.nx = 2;
    v->motor.eff_map.ny = 2;
    v->motor.eff_map.x[0] = 0.0;
    v->motor.eff_map.x[1] = 6000.0;
    v->motor.eff_map.y[0] = 0.0;
    v->motor.eff_map.y[1] = 1000.0;
    v->motor.eff_map.z[0][0] = v->motor.eff_map.z[1][0] = 0.9;
    v->motor.eff_map.z[0][1] = v->motor.eff_map.z[1][1] = 0.6;
    v->motor.current_limit_a = 1e5;
    v->pack.series = 100;
    v->pack.parallel = 1;
    v->pack.cell_voltage_v = 3.6;
    v->pack.cell_capacity_ah = 100.0;
    v->pack.cell_resistance_ohm = 0.05;
    v->pack.peukert_k = 1.0;
    v->pack.initial_soc_pct = 100.0;
    v->accessory_w = 400.0;
}

struct steps {
    int n, gear[16];
    double rpm[16], p_batt_w[16];
};

static void record(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct steps *r = ctx;
    (void)cycle;
    (void)s;
    if (r->n < 16) {
        r->gear[r->n] = o->gear;
        r->rpm[r->n] = o->motor_speed_rpm;
        r->p_batt_w[r->n] = o->p_batt_w;
    }
    r->n++;
}

/* 0 -> 5 -> 10 -> 10 -> 10 -> 5 -> 0 m/s at 1 s steps, flat. By hand:
 *   motor rpm in gear g at v = G_g v / r x 60 / (2 pi), G = 12 (first) or 6 (second):
 *   first gear 381.97 rpm per m/s, second 190.99.
 *   step 1 (0 -> 5): first at 5 m/s is 1910 rpm < 3000: first; motor at the mean 2.5 m/s.
 *   step 2 (5 -> 10): first at 10 m/s is 3820 > 3000: second.
 *   steps 3, 4: second (no upshift beyond the top gear; not slowing).
 *   step 5 (10 -> 5): slowing; first at 5 m/s would be 1910 < 3000 - 500: down to first.
 *   step 6 (5 -> 0): first.
 * Forces at the mean speed vm (Eq. 1): m dv/dt + 1/2 rho C_D A vm^2 + mu m g; wheel power
 * F vm; motor input F vm / (eta_t eta_m) with eta_t = 0.99^(2 + 2) (Eq. 11) and eta_m from
 * the map at the motor speed; braking (regen ratio 0) draws nothing but the accessories.
 * Battery: P = motor input + 400 W; I = (V - sqrt(V^2 - 8 R P)) / (4 R) (Eq. 18), V = 360 V. */
static void energy_accessories_resistance_gears(void **state)
{
    static struct ev_vehicle v;
    static const double sp[7] = {0, 5, 10, 10, 10, 5, 0};
    static const int gear_by_hand[6] = {0, 1, 1, 1, 0, 0};
    const double eta_t = 0.99 * 0.99 * 0.99 * 0.99, m = 1000.0, volt = 360.0, r_ohm = 0.05;
    struct ev_route rt = {sp, NULL, 7, 1.0};
    struct ev_sim_opts o = {EV_STOP_CYCLES, 1, 0.0, 0};
    struct ev_sim_result res;
    struct steps rec;
    double e_j = 0.0, ah = 0.0, dist_m = 0.0;
    (void)state;
    test_car(&v);
    memset(&rec, 0, sizeof(rec));
    assert_int_equal(ev_sim_route(&v, &rt, &o, record, &rec, &res), 0);
    assert_int_equal(rec.n, 6);
    for (int k = 0; k < 6; k++) {
        double v0 = sp[k], v1 = sp[k + 1], vm = 0.5 * (v0 + v1);
        double g = gear_by_hand[k] == 0 ? 12.0 : 6.0;
        double rpm = g * vm / 0.3 * 60.0 / (2.0 * PI_);
        double eta_m = 0.9 - 0.3 * rpm / 6000.0;
        double f = m * (v1 - v0) + 0.5 * RHO * 0.3 * 2.0 * vm * vm + 0.01 * m * G_;
        double p = (f * vm >= 0.0 ? f * vm / (eta_t * eta_m) : 0.0) + 400.0;
        double i = (volt - sqrt(volt * volt - 8.0 * r_ohm * p)) / (4.0 * r_ohm);
        assert_int_equal(rec.gear[k], gear_by_hand[k]);
        assert_near(rec.rpm[k], rpm, 1e-6);
        assert_near(rec.p_batt_w[k], p, 1e-6);
        e_j += p;
        ah += i / 3600.0;
        dist_m += vm;
    }
    assert_near(res.energy_kwh, e_j / 3.6e6, 1e-12);
    assert_near(res.accessory_kwh, 400.0 * 6.0 / 3.6e6, 1e-15);
    assert_near(res.range_mi * 1609.344, dist_m, 1e-9);
    assert_near(res.ending_soc_pct, 100.0 * (1.0 - ah / 100.0), 1e-9);
}

/* Regen clipped at the charging current limit (ch. 4 text after Eq. 19): 20 m/s -> 10 m/s in
 * one second with regen ratio 1 and a 20 A limit. The battery takes I = -20 A, and with the
 * charging resistance doubled (2 x 0.05 ohm) Eq. 17 gives P = V I - 2 R I^2
 * = 360 (-20) - 2 (0.1) 400 = -7280 W; the rest of the braking goes to the friction brakes. */
static void regen_clip_by_hand(void **state)
{
    static struct ev_vehicle v;
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in = {.dt_s = 1.0, .v_target_mps = 10.0, .mass_kg = 1000.0,
                            .air_density_kg_m3 = RHO};
    struct ev_step_out out;
    double vm = 15.0, f = 1000.0 * -10.0 + 0.5 * RHO * 0.6 * vm * vm + 0.01 * 1000.0 * G_;
    (void)state;
    test_car(&v);
    v.drivetrain.n_gears = 1;
    v.motor.use_map = 0;
    v.motor.efficiency = 0.9;
    v.motor.regen_ratio = 1.0;
    v.motor.regen_current_limit_a = 20.0;
    v.pack.initial_soc_pct = 80.0;
    v.accessory_w = 0.0;
    assert_int_equal(ev_derive(&v, &d), 0);
    ev_state_init(&v, &d, &s);
    s.v_mps = 20.0;
    ev_step(&v, &d, &s, &in, &out);
    assert_true(out.limited & EV_LIMIT_REGEN);
    assert_near(out.i_batt_a, -20.0, 1e-12);
    assert_near(out.p_batt_w, -7280.0, 1e-9);
    assert_near(out.loss_battery_w, 80.0, 1e-9);
    assert_near(out.p_wheel_w, f * vm, 1e-9);
    assert_near(out.p_friction_brake_w, -f * vm - 7280.0, 1e-6);
    assert_near(s.regen_kwh, 7280.0 / 3.6e6, 1e-15);
    assert_near(s.energy_kwh, -7280.0 / 3.6e6, 1e-15);
    /* charge returned linearly (Peukert's exponent is for discharge): 20 A for 1 s */
    assert_near(s.soc, 0.8 + 20.0 / 3600.0 / 100.0, 1e-12);
}

/* Idle-off (section 3.9): 70 s stopped, 10 s moving, 30 s stopped, 1000 W of accessories.
 * The timer counts the time stopped before a step; the accessories are off from the step
 * that starts 60 s into a stop: steps 1-60 on, 61-70 off, 71-80 moving (on), and the second
 * stop restarts the count, so 81-110 are on: 100 s on. */
static void idle_timer_resets_when_moving(void **state)
{
    static struct ev_vehicle v;
    double sp[111] = {0};
    struct ev_route rt = {sp, NULL, 111, 1.0};
    struct ev_sim_opts o = {EV_STOP_CYCLES, 1, 0.0, 0};
    struct ev_sim_result res;
    (void)state;
    for (int i = 71; i <= 80; i++)
        sp[i] = 10.0;
    test_car(&v);
    v.pack.cell_resistance_ohm = 0.0;
    v.accessory_w = 1000.0;
    v.opt.idle_off = 1;
    v.opt.idle_off_s = 60.0;
    assert_int_equal(ev_sim_route(&v, &rt, &o, NULL, NULL, &res), 0);
    assert_near(res.accessory_kwh, 1000.0 * 100.0 / 3.6e6, 1e-12);
}

/* At rest on a 5 % slope with an added rolling force (the residual loop's effect): the
 * brakes hold the car, no wheel turns, so there is no grade or rolling force, no torque and
 * no power but the accessories'. */
static void at_rest_on_a_slope(void **state)
{
    static struct ev_vehicle v;
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in = {.dt_s = 1.0, .v_target_mps = 0.0, .mass_kg = 1000.0,
                            .theta_rad = 0.05, .air_density_kg_m3 = RHO, .accessory_w = 400.0,
                            .extra_force_n = 80.0};
    struct ev_step_out out;
    (void)state;
    test_car(&v);
    assert_int_equal(ev_derive(&v, &d), 0);
    ev_state_init(&v, &d, &s);
    ev_step(&v, &d, &s, &in, &out);
    assert_near(out.f_grade_n, 0.0, 0.0);
    assert_near(out.f_rolling_n, 0.0, 0.0);
    assert_near(out.f_total_n, 0.0, 0.0);
    assert_near(out.motor_torque_nm, 0.0, 0.0);
    assert_near(out.p_batt_w, 400.0, 1e-12);
    /* moving at 1 m/s on it: both forces are there */
    s.v_mps = 1.0;
    in.v_target_mps = 1.0;
    ev_step(&v, &d, &s, &in, &out);
    assert_near(out.f_grade_n, 1000.0 * G_ * sin(0.05), 1e-9);
    assert_near(out.f_rolling_n, 0.01 * 1000.0 * G_ * cos(0.05) + 80.0, 1e-9);
}

/* Regen only below the SOC ceiling (Eq. 19; "regen only below this SOC", vehicle.h): at the
 * ceiling itself none, just under it theta F V. */
static void regen_ceiling(void **state)
{
    (void)state;
    assert_near(ev_regen_power_w(0.3, -1000.0, 0.95, 0.95), 0.0, 0.0);
    assert_near(ev_regen_power_w(0.3, -1000.0, 0.96, 0.95), 0.0, 0.0);
    assert_near(ev_regen_power_w(0.3, -1000.0, 0.9499, 0.95), -300.0, 1e-12);
    assert_near(ev_regen_power_w(0.3, 1000.0, 0.5, 0.95), 0.0, 0.0); /* driving: none */
}

/* The voltage map is read at the string's C-rate (ch. 4: the map is a cell's): a 10S2P pack of
 * 100 Ah cells whose map falls 0.5 V per 1 C from 4.0 V; 100 A out of the pack is 50 A a
 * string, 0.5 C: 10 x 3.75 = 37.5 V. Charging reads the open-circuit row: 40 V. */
static void voltage_map_at_the_string_c_rate(void **state)
{
    struct ev_pack p;
    (void)state;
    memset(&p, 0, sizeof(p));
    p.series = 10;
    p.parallel = 2;
    p.cell_capacity_ah = 100.0;
    p.vmap.nx = p.vmap.ny = 2;
    p.vmap.x[1] = 1.0; /* depth of discharge 0 .. 1 */
    p.vmap.y[1] = 2.0; /* C-rate 0 .. 2 */
    p.vmap.z[0][0] = p.vmap.z[0][1] = 4.0;
    p.vmap.z[1][0] = p.vmap.z[1][1] = 3.0;
    assert_near(ev_pack_map_voltage_v(&p, 0.8, 100.0), 37.5, 1e-12);
    assert_near(ev_pack_map_voltage_v(&p, 0.8, 400.0), 30.0, 1e-12);
    assert_near(ev_pack_map_voltage_v(&p, 0.8, -100.0), 40.0, 1e-12);
}

/* The relative wind (ch. 2 Eq. 3): at 10 m/s with 5 m/s blowing at 120 degrees from the
 * direction of travel (from ahead and the side), the air meets the car along its axis at
 * 10 - 5 cos 120 = 12.5 m/s and across it at 5 sin 120 = 4.330 m/s: yaw atan(4.330 / 12.5) =
 * 19.107 degrees (not atan(4.330 / 10), the car's own speed). The yaw drag k_D (1 - cos 6 psi)
 * with k_D 0.1, a_D 0.3, b_D 0.1 m/s, A 2 m^2: 1/2 rho A [(a_D + k_D (1 - cos 6 psi)) v_x^2 +
 * b_D v_x]. */
static void yaw_by_hand(void **state)
{
    struct ev_airflow air = ev_airflow(10.0, 5.0, 120.0 * PI_ / 180.0);
    double yaw = atan(5.0 * sin(120.0 * PI_ / 180.0) / 12.5);
    (void)state;
    assert_near(air.v_x_mps, 12.5, 1e-12);
    assert_near(yaw * 180.0 / PI_, 19.107, 1e-3);
    assert_near(air.yaw_rad, yaw, 1e-12);
    assert_near(ev_force_drag_advanced_n(RHO, 2.0, 0.3, 0.1, 0.1, air),
                0.5 * RHO * 2.0 * ((0.3 + 0.1 * (1.0 - cos(6.0 * yaw))) * 12.5 * 12.5 + 0.1 * 12.5),
                1e-9);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(energy_accessories_resistance_gears),
        cmocka_unit_test(regen_clip_by_hand),
        cmocka_unit_test(idle_timer_resets_when_moving),
        cmocka_unit_test(at_rest_on_a_slope),
        cmocka_unit_test(regen_ceiling),
        cmocka_unit_test(voltage_map_at_the_string_c_rate),
        cmocka_unit_test(yaw_by_hand),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
