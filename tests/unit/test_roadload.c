/* test_roadload: the profile keys of issue 13 each against a hand calculation:
 * [drivetrain] efficiency, [battery] usable_kwh with nominal_v, [roadload] in N and in the
 * EPA's lbf units (with wind and air density), and regen through the drivetrain. Every
 * expected value is worked out in the comments from the key's definition, not taken from the
 * program. */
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

#include "battery.h"
#include "profile.h"
#include "residual.h"
#include "sim.h"

/* A plain car: 1000 kg in all, constant motor efficiency 0.9, no battery resistance, no
 * accessories; traditional drag 0.5 rho A Cd v^2 and rolling Crr m g. */
#define BASE                                                                                   \
    "[vehicle]\nname = hand\nmass_unloaded_kg = 800\nbattery_mass_kg = 200\npassengers = 0\n"  \
    "frontal_area_m2 = 2\ncd = 0.3\ncrr = 0.01\ntire_radius_m = 0.3\n"                        \
    "[drivetrain]\ngear_ratios = 1\nfinal_drive = 9\n"                                         \
    "[motor]\nefficiency = 0.9\ncurrent_limit_a = 1000\n"                                      \
    "[battery]\nseries = 100\nparallel = 1\ncell_voltage_v = 3.5\ncell_capacity_ah = 100\n"    \
    "cell_resistance_ohm = 0\npeukert_k = 1\ninitial_soc_pct = 80\n"                          \
    "[accessories]\ntotal_w = 0\n[environment]\nair_density_kg_m3 = 1.2\n"

static void load(struct ev_vehicle *v, const char *extra)
{
    char text[4096], err[512];
    snprintf(text, sizeof(text), "%s%s", BASE, extra);
    if (profile_load_text(v, text, "hand.ini", NULL, 0, err, sizeof(err)) != 0)
        fail_msg("%s", err);
}

/* One 1 s step from v0 to v1 on a flat road (or theta), shadow mode; returns P_batt [W]. */
static double mass_add_kg; /* added to the declared mass in step_w */

static double step_w(const struct ev_vehicle *v, double v0, double v1, double wind_mps,
                     double wind_angle_rad, double rho, struct ev_step_out *out)
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_step_out o;
    assert_int_equal(ev_derive(v, &d), 0);
    ev_state_init(v, &d, &s);
    s.v_mps = v0;
    memset(&in, 0, sizeof(in));
    in.dt_s = 1.0;
    in.v_target_mps = v1;
    in.mass_kg = d.mass_kg + mass_add_kg;
    in.accessory_w = v->accessory_w;
    in.wind_mps = wind_mps;
    in.wind_angle_rad = wind_angle_rad;
    in.air_density_kg_m3 = rho;
    ev_step(v, &d, &s, &in, &o);
    if (out)
        *out = o;
    return o.p_batt_w;
}

/* [drivetrain] efficiency replaces 0.99^(2+1) = 0.970299. At a steady 20 m/s:
 * drag 0.5 x 1.2 x 2 x 0.3 x 400 = 144 N, rolling 0.01 x 1000 x 9.81 = 98.1 N, F = 242.1 N,
 * wheel 4842 W; battery 4842 / (eta_t x 0.9). */
static void drivetrain_efficiency(void **state)
{
    static struct ev_vehicle v;
    (void)state;
    load(&v, "");
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, NULL), 4842.0 / (0.970299 * 0.9), 1e-6);
    load(&v, "[drivetrain]\nefficiency = 0.95\n");
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, NULL), 4842.0 / (0.95 * 0.9), 1e-6);
}

/* [battery] usable_kwh = 60 with nominal_v = 350: 60 kWh of pack, 171.43 Ah. A steady
 * 35 kW for 360 s (no resistance) draws 100 A, 10 Ah: the SOC falls 10 / 171.43 = 5.8333 %
 * points, which is 3.5 kWh of 60. */
static void usable_energy(void **state)
{
    static struct ev_vehicle v;
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_step_out o;
    double soc0;
    (void)state;
    load(&v, "[battery]\nusable_kwh = 60\nnominal_v = 350\n");
    assert_near(ev_pack_energy_kwh(&v.pack), 60.0, 1e-9);
    assert_near(ev_pack_voltage_v(&v.pack), 350.0, 1e-9);
    assert_int_equal(ev_derive(&v, &d), 0);
    ev_state_init(&v, &d, &s);
    soc0 = s.soc;
    memset(&in, 0, sizeof(in));
    in.dt_s = 1.0;
    in.mass_kg = d.mass_kg;
    in.accessory_w = 35000.0; /* standing still: the load is the whole draw */
    in.air_density_kg_m3 = 1.2;
    for (int i = 0; i < 360; i++)
        ev_step(&v, &d, &s, &in, &o);
    assert_near(o.i_batt_a, 100.0, 1e-9);
    assert_near((soc0 - s.soc) * 100.0, 3.5 / 60.0 * 100.0, 1e-9);
    /* the pair goes together */
    {
        char err[512];
        char text[4096];
        snprintf(text, sizeof(text), "%s[battery]\nusable_kwh = 60\n", BASE);
        assert_int_equal(profile_load_text(&v, text, "hand.ini", NULL, 0, err, sizeof(err)), -1);
        assert_non_null(strstr(err, "nominal_v"));
    }
}

/* [roadload] a 150 N, b 2 N/(m/s), c 0.4 N/(m/s)^2 replaces drag and rolling. Drivetrain
 * efficiency 1 so the battery sees F V / 0.9.
 *   20 m/s calm:           150 + 40 + 160 = 350 N -> 7000 W wheel -> 7777.78 W
 *   5 m/s headwind:        c on 25 m/s air: 150 + 40 + 250 = 440 N -> 8800 W -> 9777.78 W
 *   air 1.0 kg/m^3 (profile 1.2): c x 1/1.2: 150 + 40 + 133.33 = 323.33 N -> 7185.19 W */
static void roadload_newtons(void **state)
{
    static struct ev_vehicle v;
    struct ev_step_out o;
    (void)state;
    load(&v, "[drivetrain]\nefficiency = 1\n[roadload]\na_n = 150\nb_n_per_mps = 2\n"
             "c_n_per_mps2 = 0.4\n");
    assert_true(v.roadload.enabled);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, &o), 7000.0 / 0.9, 1e-6);
    assert_near(o.f_aero_n, 160.0, 1e-9);
    assert_near(o.f_rolling_n, 190.0, 1e-9);
    assert_near(step_w(&v, 20, 20, 5.0, 3.14159265358979323846, 1.2, NULL), 8800.0 / 0.9, 1e-6);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.0, NULL), (190.0 + 160.0 / 1.2) * 20.0 / 0.9, 1e-6);
    /* a holds for the declared 1000 kg: 100 kg more gives 165 N, F = 365 N */
    mass_add_kg = 100.0;
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, &o), 365.0 * 20.0 / 0.9, 1e-6);
    assert_near(o.f_rolling_n, 205.0, 1e-9);
    mass_add_kg = 0.0;
    /* all three or none */
    {
        char err[512], text[4096];
        snprintf(text, sizeof(text), "%s[roadload]\na_n = 150\nb_n_per_mps = 2\n", BASE);
        assert_int_equal(profile_load_text(&v, text, "hand.ini", NULL, 0, err, sizeof(err)), -1);
        assert_non_null(strstr(err, "c_n_per_mps2"));
    }
}

/* The EPA's units: 30 lbf, 0.2 lbf/mph, 0.02 lbf/mph^2. 1 lbf = 4.4482216152605 N,
 * 1 mph = 0.44704 m/s: a = 133.4466 N, b = 0.2 x 4.4482216 / 0.44704 = 1.990082 N/(m/s),
 * c = 0.02 x 4.4482216 / 0.1998448 = 0.445168 N/(m/s)^2. At 20 m/s F = 133.4466 + 39.8016
 * + 178.0671 = 351.3153 N: 7026.31 W at the wheel. */
static void roadload_epa_units(void **state)
{
    static struct ev_vehicle v;
    (void)state;
    load(&v, "[drivetrain]\nefficiency = 1\n[roadload]\na_lbf = 30\nb_lbf_per_mph = 0.2\n"
             "c_lbf_per_mph2 = 0.02\n");
    assert_near(v.roadload.a_n, 133.446648, 1e-5);
    assert_near(v.roadload.b_n_per_mps, 1.990082, 1e-5);
    assert_near(v.roadload.c_n_per_mps2, 0.445168, 1e-5);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, NULL), 351.3153 * 20.0 / 0.9, 0.05);
}

/* The road load at rest and on a slope (issue 23). Standing still, a coastdown polynomial
 * pushes nothing: no force, and the battery gives only the accessories (none here). Up a 10 %
 * grade at 20 m/s, a is the rolling part and scales with the normal load, cos(atan 0.1) =
 * 0.995037: 150 x 0.995037 + 40 + 160 = 349.2556 N of road load, beside the grade force
 * 1000 x 9.81 x sin(atan 0.1) = 976.1286 N. */
static void roadload_at_rest_and_on_a_slope(void **state)
{
    static struct ev_vehicle v;
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_step_out o;
    (void)state;
    load(&v, "[drivetrain]\nefficiency = 1\n[roadload]\na_n = 150\nb_n_per_mps = 2\n"
             "c_n_per_mps2 = 0.4\n");
    assert_near(step_w(&v, 0, 0, 0, 0, 1.2, &o), 0.0, 1e-12);
    assert_near(o.f_rolling_n, 0.0, 1e-12);
    assert_near(o.f_total_n, 0.0, 1e-12);
    assert_int_equal(ev_derive(&v, &d), 0);
    ev_state_init(&v, &d, &s);
    s.v_mps = 20.0;
    memset(&in, 0, sizeof(in));
    in.dt_s = 1.0;
    in.v_target_mps = 20.0;
    in.mass_kg = d.mass_kg;
    in.air_density_kg_m3 = 1.2;
    in.theta_rad = atan(0.1);
    ev_step(&v, &d, &s, &in, &o);
    assert_near(o.f_rolling_n, 150.0 * cos(atan(0.1)) + 40.0, 1e-9);
    assert_near(o.f_rolling_n + o.f_aero_n, 349.2556, 1e-3);
    assert_near(o.f_grade_n, 1000.0 * 9.81 * sin(atan(0.1)), 1e-2);
}

/* The drag_area effect on a profile with coastdown coefficients (issue 23): the coefficients
 * replace C_D and A, so an added area dA goes into c as 1/2 rho dA at the profile's air
 * (rho_ref 1.2). Road load a 150 N, b 2 N/(m/s), c 0.4 N/(m/s)^2, drivetrain 1, motor 0.9.
 *   +0.25 m^2: c = 0.4 + 0.5 x 1.2 x 0.25 = 0.55; at 20 m/s F = 150 + 40 + 220 = 410 N,
 *              8200 W at the wheel, 9111.11 W from the battery
 *   air 1.0 kg/m^3: c x 1.0 / 1.2 = 0.45833, aero 183.33 N, F = 373.33 N
 *   -1 m^2: 0.4 - 0.6 < 0, no drag at all (a road load does not pull): F = 190 N
 * The shadow run's added area (in.extra_cda_m2, what the fit tries) gives the same 220 N. */
static void drag_area_on_roadload(void **state)
{
    static struct ev_vehicle v;
    struct ev_step_out o;
    const char *rl = "[drivetrain]\nefficiency = 1\n[roadload]\na_n = 150\nb_n_per_mps = 2\n"
                     "c_n_per_mps2 = 0.4\n";
    (void)state;
    load(&v, rl);
    ev_effect_apply(&v, EV_EFFECT_DRAG_AREA, 0.25);
    assert_near(v.roadload.c_n_per_mps2, 0.55, 1e-12);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, &o), 410.0 * 20.0 / 0.9, 1e-6);
    assert_near(o.f_aero_n, 220.0, 1e-9);
    assert_near(o.f_rolling_n, 190.0, 1e-9);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.0, &o), (190.0 + 0.55 / 1.2 * 400.0) * 20.0 / 0.9, 1e-6);
    load(&v, rl);
    ev_effect_apply(&v, EV_EFFECT_DRAG_AREA, -1.0);
    assert_near(step_w(&v, 20, 20, 0, 0, 1.2, &o), 190.0 * 20.0 / 0.9, 1e-6);
    assert_near(o.f_aero_n, 0.0, 1e-12);
    /* the shadow run's added area on the unchanged profile */
    load(&v, rl);
    {
        struct ev_derived d;
        struct ev_state s;
        struct ev_step_in in;
        assert_int_equal(ev_derive(&v, &d), 0);
        ev_state_init(&v, &d, &s);
        s.v_mps = 20.0;
        memset(&in, 0, sizeof(in));
        in.dt_s = 1.0;
        in.v_target_mps = 20.0;
        in.mass_kg = d.mass_kg;
        in.air_density_kg_m3 = 1.2;
        ev_effect_add(&v, &d, &in, EV_EFFECT_DRAG_AREA, 0.25);
        ev_step(&v, &d, &s, &in, &o);
        assert_near(o.f_aero_n, 220.0, 1e-9);
        assert_near(o.p_batt_w, 410.0 * 20.0 / 0.9, 1e-6);
    }
}

/* Braking from 20 to 18 m/s in 1 s on a road load of zero: F = 1000 x -2 = -2000 N at the
 * mean 19 m/s, P_wheel = -38 kW. Regen ratio 0.5: Eq. 19 returns -19 kW to the battery;
 * through the drivetrain (efficiency 0.95) and the motor (0.9): -19 x 0.95 x 0.9 = -16.245 kW. */
static void regen_through_drivetrain(void **state)
{
    static struct ev_vehicle v;
    struct ev_step_out o;
    const char *rl = "[roadload]\na_n = 0\nb_n_per_mps = 0\nc_n_per_mps2 = 0\n"
                     "[drivetrain]\nefficiency = 0.95\n"
                     "[motor]\nregen_ratio = 0.5\nregen_current_limit_a = 1000\n";
    char extra[512];
    (void)state;
    load(&v, rl);
    assert_near(step_w(&v, 20, 18, 0, 0, 1.2, &o), -19000.0, 1e-6);
    assert_near(o.p_friction_brake_w, 19000.0, 1e-6);
    snprintf(extra, sizeof(extra), "%s[motor]\nregen_through_drivetrain = yes\n", rl);
    load(&v, extra);
    assert_near(step_w(&v, 20, 18, 0, 0, 1.2, &o), -16245.0, 1e-6);
    assert_near(o.loss_transmission_w, 950.0, 1e-6);   /* 19 kW x 0.05 */
    assert_near(o.loss_motor_w, 1805.0, 1e-6);         /* 18.05 kW x 0.1 */
    assert_near(o.p_friction_brake_w, 19000.0, 1e-6);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(drivetrain_efficiency),  cmocka_unit_test(usable_energy),
        cmocka_unit_test(roadload_newtons),       cmocka_unit_test(roadload_epa_units),
        cmocka_unit_test(regen_through_drivetrain), cmocka_unit_test(drag_area_on_roadload),
        cmocka_unit_test(roadload_at_rest_and_on_a_slope),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
