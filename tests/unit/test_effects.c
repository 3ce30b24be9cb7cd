/* test_effects: the residual loop's effect vocabulary (model/residual.h) pinned to definitions
 * that do not go through the code that adds an effect to a model step:
 *   - each effect's shadow run against a hand calculation on a plain car at constant speed
 *     (and the headwind against the declared wind of the thesis's sign: +3 m/s of headwind is
 *     a 3 m/s wind at angle pi);
 *   - the round trip for every effect, on both presets (traditional and advanced forces):
 *     ev_effect_apply() to the profile, then the plain run, equals the shadow run with the
 *     effect; and the synthetic drive generator's truth is that same run.
 * The generator (model/drivegen.c) adds its hidden effect with the analyser's own code, so only
 * definitions like these can show that the effect it hides is the one it names. */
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
#include "plain_car.h"

#include "drivegen.h"
#include "profile.h"
#include "residual.h"

#define RHO 1.225
#define G_ 9.81
#define N_FLAT 60

/* A plain car: 1200 kg, C_D A 0.3 x 2 m^2, mu 0.01, 90 % motor, one reduction gear
 * (eta_t = 0.99^3), no battery resistance, 360 V, 100 Ah, k = 1, regen ratio 0, at 90 % SOC
 * (below the 95 % regen ceiling), no accessories, calm. */
static const char *plain_profile = PLAIN_CAR_MOTOR
                                   PLAIN_CAR_BATTERY
                                   "initial_soc_pct = 90\n";

static void load_text(struct ev_vehicle *v, const char *const *sets, int n)
{
    char err[512];
    if (profile_load_text(v, plain_profile, "test.ini", sets, n, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
}

/* The presets as shipped use the traditional forces and carry no payload, with the pack as
 * rated; the Beetle's profile also carries its coastdown coefficients (ch. 4 Table 2), so
 * "vw-beetle advanced" runs the advanced drag and Grover rolling models; "gmc-jimmy loaded"
 * has 150 kg of cargo and an aged pack (90 % capacity), which an applied effect adds to. */
#define N_CARS 4
static const char *car_name[N_CARS] = {"gmc-jimmy", "vw-beetle", "vw-beetle advanced",
                                       "gmc-jimmy loaded"};

static void load_preset(struct ev_vehicle *v, const char *name)
{
    static const char *advanced[] = {"model.aero=advanced", "model.rolling=advanced"};
    static const char *loaded[] = {"vehicle.payload_kg=150", "battery.capacity_factor=0.9"};
    char err[512], preset[32];
    int adv = strstr(name, " advanced") != NULL, load = strstr(name, " loaded") != NULL;
    snprintf(preset, sizeof(preset), "%.*s", (int)strcspn(name, " "), name);
    if (profile_load(v, preset, adv ? advanced : load ? loaded : NULL, adv || load ? 2 : 0, err,
                     sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    assert_int_equal(v->aero_model, adv ? EV_AERO_ADVANCED : EV_AERO_TRADITIONAL);
    assert_int_equal(v->rolling_model, adv ? EV_ROLLING_ADVANCED : EV_ROLLING_TRADITIONAL);
    assert_near(v->body.payload_kg, load ? 150.0 : 0.0, 0.0);
    assert_near(v->pack.capacity_factor, load ? 0.9 : 1.0, 0.0);
}

/* 0 m/s, then 15 m/s for 50 s, then braking at 3 m/s^2 to rest, then stopped; flat. */
static void flat_route(double *sp, double *el)
{
    for (int i = 0; i < N_FLAT; i++) {
        sp[i] = i == 0 ? 0.0 : i <= 50 ? 15.0 : fmax(0.0, 15.0 - 3.0 * (i - 50));
        el[i] = 0.0;
    }
}

/* Battery power by hand at a constant-speed step, 15 m/s: (drag + rolling + extra) v / eta,
 * drag 1/2 rho (C_D A + dcda) v_x^2 with v_x the air speed. */
static double cruise_w(double v_x, double dcda, double mass, double extra_n, double eta_m)
{
    double eta_t = 0.99 * 0.99 * 0.99;
    double f = 0.5 * RHO * (0.6 + dcda) * v_x * fabs(v_x) + 0.01 * mass * G_ + extra_n;
    return f * 15.0 / (eta_t * eta_m);
}

static void run(const struct ev_vehicle *v, const double *sp, const double *el, size_t n,
                int effect, double value, double *p, double *soc)
{
    assert_int_equal(ev_shadow_run(v, sp, el, n, 1.0, effect, value, p, soc), 0);
}

/* Every power effect at a constant-speed step, by hand. */
static void effects_by_hand(void **state)
{
    static struct ev_vehicle v;
    double sp[N_FLAT], el[N_FLAT], p[N_FLAT], soc[N_FLAT];
    (void)state;
    flat_route(sp, el);
    load_text(&v, NULL, 0);
    run(&v, sp, el, N_FLAT, EV_EFFECT_NONE, 0.0, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.0, 1200.0, 0.0, 0.9), 1e-9);
    /* headwind +3: the air meets the car at 18 m/s; -3 (a tailwind): at 12 m/s */
    run(&v, sp, el, N_FLAT, ev_effect_find("headwind"), 3.0, p, soc);
    assert_near(p[20], cruise_w(18.0, 0.0, 1200.0, 0.0, 0.9), 1e-9);
    run(&v, sp, el, N_FLAT, ev_effect_find("headwind"), -3.0, p, soc);
    assert_near(p[20], cruise_w(12.0, 0.0, 1200.0, 0.0, 0.9), 1e-9);
    /* accessory 1.5 kW on top */
    run(&v, sp, el, N_FLAT, ev_effect_find("accessory"), 1.5, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.0, 1200.0, 0.0, 0.9) + 1500.0, 1e-9);
    /* mass +250 kg: rolling mu (m + 250) g */
    run(&v, sp, el, N_FLAT, ev_effect_find("mass"), 250.0, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.0, 1450.0, 0.0, 0.9), 1e-9);
    /* rolling +80 N: a constant force while moving */
    run(&v, sp, el, N_FLAT, ev_effect_find("rolling"), 80.0, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.0, 1200.0, 80.0, 0.9), 1e-9);
    /* drag area +0.2 m^2 */
    run(&v, sp, el, N_FLAT, ev_effect_find("drag_area"), 0.2, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.2, 1200.0, 0.0, 0.9), 1e-9);
    /* drag area with a tailwind faster than the car (20 m/s from behind at 15 m/s): the air
     * meets the car at -5 m/s and the added area pushes too, 1/2 rho 0.2 (-5) |-5| */
    {
        static struct ev_vehicle w;
        w = v;
        w.env.wind_mps = 20.0;
        w.env.wind_angle_deg = 0.0;
        run(&w, sp, el, N_FLAT, ev_effect_find("drag_area"), 0.2, p, soc);
        assert_near(p[20], cruise_w(-5.0, 0.2, 1200.0, 0.0, 0.9), 1e-9);
        assert_true(cruise_w(-5.0, 0.2, 1200.0, 0.0, 0.9) < cruise_w(-5.0, 0.0, 1200.0, 0.0, 0.9));
    }
    /* drivetrain 0.9: motor x transmission efficiency times 0.9 */
    run(&v, sp, el, N_FLAT, ev_effect_find("drivetrain"), 0.9, p, soc);
    assert_near(p[20], cruise_w(15.0, 0.0, 1200.0, 0.0, 0.81), 1e-9);
    /* regen 0.3 (declared 0): braking 15 -> 12 m/s returns 0.3 of the wheel power (Eq. 19) */
    run(&v, sp, el, N_FLAT, ev_effect_find("regen"), 0.3, p, soc);
    {
        double vm = 13.5, f = 1200.0 * -3.0 + 0.5 * RHO * 0.6 * vm * vm + 0.01 * 1200.0 * G_;
        assert_true(f < 0.0);
        assert_near(p[51], 0.3 * f * vm, 1e-9);
    }
    /* no regen declared, no effect: braking draws nothing */
    run(&v, sp, el, N_FLAT, EV_EFFECT_NONE, 0.0, p, soc);
    assert_near(p[51], 0.0, 0.0);
}

/* Capacity 0.8: the same charge is 1 / 0.8 as much SOC. From 90 %: (0.9 - soc) / 0.8. */
static void capacity_by_hand(void **state)
{
    static struct ev_vehicle v;
    double sp[N_FLAT], el[N_FLAT], p0[N_FLAT], s0[N_FLAT], p1[N_FLAT], s1[N_FLAT];
    (void)state;
    flat_route(sp, el);
    load_text(&v, NULL, 0);
    run(&v, sp, el, N_FLAT, EV_EFFECT_NONE, 0.0, p0, s0);
    run(&v, sp, el, N_FLAT, ev_effect_find("capacity"), 0.8, p1, s1);
    assert_true(0.9 - s0[N_FLAT - 1] > 1e-4);
    for (int i = 0; i < N_FLAT; i++) {
        assert_near(p1[i], p0[i], 0.0);
        assert_near(0.9 - s1[i], (0.9 - s0[i]) / 0.8, 1e-12);
    }
}

/* Headwind +3 is the model stepped with the declared wind of 3 m/s at angle pi (the thesis's
 * sign, ch. 2 Eq. 3: angle 0 is a tailwind), and -3 is the same wind at angle 0. On a
 * generated drive with hills, stops and the highway. */
static void headwind_is_declared_wind_from_ahead(void **state)
{
    static struct ev_vehicle v, w;
    static double sp[1200], el[1200], p0[1200], s0[1200], p1[1200], s1[1200];
    struct ev_gen_opts go;
    (void)state;
    ev_gen_defaults(&go);
    ev_gen_route(11, &go, 1200, sp, el);
    for (int k = 0; k < N_CARS; k++) {
        for (int sign = -1; sign <= 1; sign += 2) {
            load_preset(&v, car_name[k]);
            w = v;
            w.env.wind_mps = 3.0;
            w.env.wind_angle_deg = sign > 0 ? 180.0 : 0.0;
            run(&v, sp, el, 1200, ev_effect_find("headwind"), 3.0 * sign, p0, s0);
            run(&w, sp, el, 1200, EV_EFFECT_NONE, 0.0, p1, s1);
            for (int i = 0; i < 1200; i++) {
                assert_near(p0[i], p1[i], 1e-9 * fmax(1.0, fabs(p1[i])));
                assert_near(s0[i], s1[i], 1e-12);
            }
        }
    }
}

struct rt_case {
    const char *effect;
    double value;
};

static const struct rt_case rt_cases[] = {
    {"accessory", 1.5}, {"mass", 250.0},      {"headwind", 3.0},   {"headwind", -4.0},
    {"rolling", 80.0},  {"drag_area", 0.2},   {"drivetrain", 0.9}, {"regen", 0.55},
    {"regen", 0.0},     {"capacity", 0.8},
};

/* The largest difference of two runs, relative to the power's scale (1 kW) and in SOC. */
static void compare(const char *what, const double *pa, const double *sa, const double *pb,
                    const double *sb, size_t n, double tol_w, double tol_soc)
{
    double dp = 0.0, ds = 0.0;
    for (size_t i = 0; i < n; i++) {
        dp = fmax(dp, fabs(pa[i] - pb[i]));
        ds = fmax(ds, fabs(sa[i] - sb[i]));
    }
    if (!(dp <= tol_w) || !(ds <= tol_soc)) {
        print_error("%s: power differs by %g W, SOC by %g\n", what, dp, ds);
        fail();
    }
}

/* apply(effect) then the plain run == the shadow run with the effect, on a flat generated
 * drive (on a slope the applied rolling coefficient scales with cos theta, the added force does
 * not: equal only on the flat), for both presets, traditional and advanced, loaded and aged,
 * and every effect. */
static void apply_round_trip(void **state)
{
    static struct ev_vehicle v, a;
    static double sp[1200], el[1200], p0[1200], s0[1200], p1[1200], s1[1200];
    struct ev_gen_opts go;
    (void)state;
    ev_gen_defaults(&go);
    ev_gen_route(5, &go, 1200, sp, el);
    for (int i = 0; i < 1200; i++)
        el[i] = 0.0;
    for (int k = 0; k < N_CARS; k++) {
        for (size_t c = 0; c < sizeof(rt_cases) / sizeof(rt_cases[0]); c++) {
            char what[96];
            int e = ev_effect_find(rt_cases[c].effect);
            load_preset(&v, car_name[k]);
            a = v;
            ev_effect_apply(&a, e, rt_cases[c].value);
            run(&v, sp, el, 1200, e, rt_cases[c].value, p0, s0);
            run(&a, sp, el, 1200, EV_EFFECT_NONE, 0.0, p1, s1);
            snprintf(what, sizeof(what), "%s %s %g", car_name[k], rt_cases[c].effect,
                     rt_cases[c].value);
            compare(what, p0, s0, p1, s1, 1200, 1e-6, 1e-12);
        }
    }
}

/* The generator's truth with a hidden effect is the applied profile's plain run: the drive it
 * makes hides exactly the effect it names. Its route has hills, where the applied rolling
 * coefficient scales with cos theta and the added force does not: 80 N x (1 - cos theta) at
 * grades up to ~10 % is under 0.5 % of 80 N, at most ~15 W at highway speed (dividing the
 * force by the mass instead of the weight would apply 9.81 times it: hundreds of W). It also
 * drives: stops, the highway, hills, and it ends at rest. */
static void generator_truth_is_the_applied_profile(void **state)
{
    static struct ev_vehicle v, a;
    static double p1[2400], s1[2400], buf[10 * 2400];
    struct ev_gen_drive g = {2400,           buf,           buf + 2400,    buf + 2 * 2400,
                             buf + 3 * 2400, buf + 4 * 2400, buf + 5 * 2400, buf + 6 * 2400,
                             buf + 7 * 2400, buf + 8 * 2400, buf + 9 * 2400};
    (void)state;
    for (size_t c = 0; c < sizeof(rt_cases) / sizeof(rt_cases[0]); c++) {
        struct ev_gen_opts o;
        int e = ev_effect_find(rt_cases[c].effect);
        int rolling = strcmp(rt_cases[c].effect, "rolling") == 0;
        load_preset(&v, "gmc-jimmy");
        ev_gen_defaults(&o);
        o.seed = 7 + c;
        o.effect = e;
        o.value = rt_cases[c].value;
        assert_int_equal(ev_gen_drive(&v, &o, &g), 0);
        a = v;
        ev_effect_apply(&a, e, rt_cases[c].value);
        run(&a, g.true_speed_mps, g.true_elev_m, 2400, EV_EFFECT_NONE, 0.0, p1, s1);
        compare(rt_cases[c].effect, g.true_power_w, g.true_soc, p1, s1, 2400,
                rolling ? 20.0 : 1e-6, rolling ? 2e-5 : 1e-12);
    }
    {
        double vmax = 0.0, emin = 1e9, emax = -1e9;
        int stops = 0;
        for (size_t i = 1; i < 2400; i++) {
            vmax = fmax(vmax, g.true_speed_mps[i]);
            emin = fmin(emin, g.true_elev_m[i]);
            emax = fmax(emax, g.true_elev_m[i]);
            stops += g.true_speed_mps[i] == 0.0 && g.true_speed_mps[i - 1] > 0.0;
        }
        assert_true(vmax > 22.0);
        assert_true(stops >= 3);
        assert_true(emax - emin > 10.0);
        assert_true(g.true_speed_mps[2399] == 0.0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(effects_by_hand),
        cmocka_unit_test(capacity_by_hand),
        cmocka_unit_test(headwind_is_declared_wind_from_ahead),
        cmocka_unit_test(apply_round_trip),
        cmocka_unit_test(generator_truth_is_the_applied_profile),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
