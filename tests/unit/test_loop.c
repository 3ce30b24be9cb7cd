/* test_loop: the loop of issue 13 (model/loop.c) on drives made by an independent simulation
 * written here from the physics the profile declares, not by the model's code: a car with a
 * published road load F = a + b v + c v^2, constant drivetrain and motor efficiencies and
 * Eq. 19's regen, driven over a seeded stop-and-go route with hills, with hidden effects of
 * known size, GPS speed noise, 2 % power noise, whole-metre elevation and 0.1 % SOC steps.
 * Checked: two effects at once, a heater that switches on partway, SOC-only drives, pooled
 * drives (leave one drive out), clean drives, and the guard rails (no unphysical or
 * worsening effect; collinear effects not split). */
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
#include "loop_route.h"

#include "loop.h"
#include "profile.h"

#define N 2400 /* 40 minutes at 1 Hz */

/* The declared car: 1500 kg, a = 150 N, b = 2 N/(m/s), c = 0.4 N/(m/s)^2, transmission 0.97,
 * motor 0.9, regen 0.3 of the braking power (Eq. 19), 300 W of accessories, a 40 kWh pack at
 * 350 V without resistance (so the SOC falls by the battery energy over 40 kWh). */
static const char *car =
    "[vehicle]\nname = loop test car\nmass_unloaded_kg = 1200\nbattery_mass_kg = 300\n"
    "passengers = 0\ntire_radius_m = 0.31\n"
    "[roadload]\na_n = 150\nb_n_per_mps = 2\nc_n_per_mps2 = 0.4\n"
    "[drivetrain]\ngear_ratios = 1\nfinal_drive = 8\nefficiency = 0.97\n"
    "[motor]\nefficiency = 0.9\ncurrent_limit_a = 2000\nregen_ratio = 0.3\n"
    "regen_current_limit_a = 2000\n"
    "[battery]\nusable_kwh = 40\nnominal_v = 350\ninitial_soc_pct = 90\n"
    "[accessories]\ntotal_w = 300\n[environment]\nair_density_kg_m3 = 1.2\n";

/* What the test's car really had. */
struct truth {
    double accessory_kw, mass_kg, rolling_n, headwind_mps;
    double heater_kw, heater_on_s, heater_off_s; /* a load on over (on, off] */
    double wheel_eta; /* battery to wheels when driving; 0: the declared 0.97 x 0.9 */
};

/* The physics of the declared car plus the truth, step by step: forces at the step's mean
 * speed, grade from the elevation over the distance travelled, wheel power through 0.97 and
 * 0.9 when driving, 0.3 of it back when braking, then the accessories. */
static void drive_car(const double *v, const double *z, const struct truth *t, double *p_w,
                      double *soc)
{
    double m = 1500.0 + t->mass_kg;
    p_w[0] = 0.0;
    soc[0] = 0.9;
    for (size_t i = 1; i < N; i++) {
        double vm = 0.5 * (v[i - 1] + v[i]), f = m * (v[i] - v[i - 1]), va = vm + t->headwind_mps;
        double pw, pb, acc_kw = 0.3 + t->accessory_kw;
        if (vm > 0.0) {
            double th = atan((z[i] - z[i - 1]) / vm);
            f += m * 9.81 * sin(th) + 150.0 * m / 1500.0 * cos(th) + 2.0 * vm + t->rolling_n;
        }
        f += 0.4 * va * fabs(va);
        pw = f * vm;
        pb = pw >= 0.0 ? pw / (t->wheel_eta > 0.0 ? t->wheel_eta : 0.97 * 0.9) : 0.3 * pw;
        if (t->heater_kw > 0.0 && (double)i > t->heater_on_s && (double)i <= t->heater_off_s)
            acc_kw += t->heater_kw;
        pb += acc_kw * 1000.0;
        p_w[i] = pb;
        soc[i] = soc[i - 1] - pb / (40.0 * 3.6e6);
    }
}

/* One measured drive: the sensors of the test. */
struct meas {
    double v[N], z[N], sp[N], el[N], p_true[N], soc_true[N], p[N], soc[N];
    struct ev_meas m;
};

static void measure(struct meas *d, uint64_t seed, const struct truth *t, int soc_only)
{
    struct rng r = {seed * 0xD1B54A32D192ED03ULL + 7};
    loop_route(seed, N, d->v, d->z);
    drive_car(d->v, d->z, t, d->p_true, d->soc_true);
    for (size_t i = 0; i < N; i++) {
        d->sp[i] = d->v[i] > 0.0 ? fmax(0.0, d->v[i] + 0.05 * gauss(&r)) : 0.0;
        d->el[i] = floor(d->z[i] + 0.5);
        d->p[i] = d->p_true[i] * (1.0 + 0.02 * gauss(&r)) + 100.0 * gauss(&r);
        d->soc[i] = floor(d->soc_true[i] * 1000.0 + 0.5) / 1000.0; /* 0.1 % steps */
    }
    memset(&d->m, 0, sizeof(d->m));
    d->m.d = (struct ev_drive){N, 1.0, d->sp, d->el, soc_only ? NULL : d->p, d->soc, NULL};
}

static struct ev_vehicle *load_car(void)
{
    static struct ev_vehicle v;
    char err[512];
    if (profile_load_text(&v, car, "car.ini", NULL, 0, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    return &v;
}

static const struct ev_loop_effect *find(const struct ev_loop_report *r, const char *name)
{
    for (int i = 0; i < r->n_effects; i++)
        if (strcmp(ev_effect_info(r->effects[i].effect)->name, name) == 0)
            return &r->effects[i];
    return NULL;
}

static void show(const char *what, const struct ev_loop_report *r)
{
    print_message("%s: %d effects:", what, r->n_effects);
    for (int i = 0; i < r->n_effects; i++)
        print_message(" %s %.4g (from %g to %g, ambiguous with %s)",
                      ev_effect_info(r->effects[i].effect)->name, r->effects[i].value,
                      r->effects[i].from_s, r->effects[i].to_s,
                      r->effects[i].ambiguous_with >= 0
                          ? ev_effect_info(r->effects[i].ambiguous_with)->name : "-");
    print_message("; E%% %.2f -> %.2f, SOC %.3f -> %.3f; %s\n", r->before.energy_error_pct,
                  r->after.energy_error_pct, r->before.soc_rmse_pct, r->after.soc_rmse_pct,
                  r->reason);
}

/* Every named value inside its physical bound, and the held-out error not worse. */
static void guard_rails(const struct ev_vehicle *v, const struct ev_loop_report *r)
{
    for (int i = 0; i < r->n_effects; i++) {
        const struct ev_loop_effect *e = &r->effects[i];
        switch (e->effect) {
        /* the bounds relative to the declared car (docs/residual.md): mass -30 %..+100 % of
         * 1500 kg; rolling within 40 % of 150 N + 2 N/(m/s) at a mean speed of 8..20 m/s */
        case EV_EFFECT_MASS: assert_true(e->value >= -450.0 && e->value <= 1500.0); break;
        case EV_EFFECT_HEADWIND: assert_true(fabs(e->value) <= 20.0); break;
        case EV_EFFECT_ROLLING: assert_true(fabs(e->value) <= 0.4 * (150.0 + 2.0 * 20.0)); break;
        case EV_EFFECT_ACCESSORY: assert_true(e->value >= -v->accessory_w / 1000.0 - 1e-9); break;
        case EV_EFFECT_DRIVETRAIN: assert_true(e->value >= 0.6 && e->value * 0.97 * 0.9 <= 0.98 + 1e-9); break;
        case EV_EFFECT_REGEN: assert_true(e->value >= 0.0 && e->value <= 1.0); break;
        default: break;
        }
    }
    if (r->n_effects > 0)
        assert_true(fabs(r->after.energy_error_pct) <= fabs(r->before.energy_error_pct) + 0.5);
}

static void analyze(const struct ev_vehicle *v, struct meas **d, size_t n,
                    struct ev_loop_report *rep, struct ev_loop_drive_report *per)
{
    struct ev_meas ms[8];
    struct ev_loop_opts o;
    for (size_t i = 0; i < n; i++)
        ms[i] = d[i]->m;
    ev_loop_defaults(&o);
    assert_int_equal(ev_loop_analyze(v, ms, n, &o, rep, per), 0);
    guard_rails(v, rep);
}

/* A 2 kW heater and a 200 kg load together: both named, each within 25 %. (Their power
 * signatures are far from collinear: one is constant, the other follows the climbs and the
 * accelerations.) */
static void two_effects_at_once(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {2.0, 200.0, 0, 0, 0, 0, 0, 0};
    int ok = 0;
    (void)state;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        const struct ev_loop_effect *a, *m;
        measure(d, seed, &t, 0);
        analyze(v, &d, 1, &rep, per);
        show("heater + load", &rep);
        a = find(&rep, "accessory");
        m = find(&rep, "mass");
        if (a && m && fabs(a->value - 2.0) < 0.5 && fabs(m->value - 200.0) < 50.0)
            ok++;
        assert_true(fabs(rep.after.energy_error_pct) < 1.5);
        free(d);
    }
    assert_true(ok >= 2);
}

/* A 3 kW heater that comes on at minute 10 and stays on: an accessory with from_s near 600 s
 * (within a 10 s block and a half) and its size within 15 %. */
static void a_load_that_switches_on(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0, 0, 0, 0, 3.0, 600.0, 1e9, 0};
    (void)state;
    for (uint64_t seed = 4; seed <= 6; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        const struct ev_loop_effect *a;
        measure(d, seed, &t, 0);
        analyze(v, &d, 1, &rep, per);
        show("heater at 600 s", &rep);
        a = find(&rep, "accessory");
        assert_non_null(a);
        assert_true(isfinite(a->from_s));
        assert_near(a->from_s, 600.0, 15.0);
        assert_true(!isfinite(a->to_s));
        assert_near(a->value, 3.0, 0.45);
        free(d);
    }
}

/* ... and one that is on from minute 5 to minute 20 only. */
static void a_load_on_and_off(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0, 0, 0, 0, 2.5, 300.0, 1200.0, 0};
    struct meas *d = calloc(1, sizeof(*d));
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[1];
    const struct ev_loop_effect *a;
    (void)state;
    measure(d, 8, &t, 0);
    analyze(v, &d, 1, &rep, per);
    show("heater 300-1200 s", &rep);
    a = find(&rep, "accessory");
    assert_non_null(a);
    assert_near(a->from_s, 300.0, 15.0);
    assert_near(a->to_s, 1200.0, 15.0);
    assert_near(a->value, 2.5, 0.4);
    free(d);
}

/* A logger with SOC in 0.1 % steps and no power: a 1.5 kW load found through the SOC; the
 * energy error against the SOC-implied energy falls to a third or under 1.5 %, and the SOC
 * follows. Whatever is named, the correction predicts. */
static void soc_only_drives(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {1.5, 0, 0, 0, 0, 0, 0, 0};
    (void)state;
    for (uint64_t seed = 11; seed <= 13; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        measure(d, seed, &t, 1);
        analyze(v, &d, 1, &rep, per);
        show("SOC only, 1.5 kW", &rep);
        assert_true(rep.soc_only);
        assert_true(rep.n_effects >= 1);
        assert_true(fabs(rep.after.energy_error_pct) <= fabs(rep.before.energy_error_pct) / 3.0 ||
                    fabs(rep.after.energy_error_pct) < 1.5);
        assert_true(per[0].after.soc_rmse_pct < per[0].before.soc_rmse_pct);
        if (rep.effects[0].effect == EV_EFFECT_ACCESSORY)
            assert_near(rep.effects[0].value, 1.5, 0.5);
        free(d);
    }
}

/* Four drives with the same 250 kg: held out by whole drives; the mass within 20 %, and each
 * drive, predicted from the other three, better than the declared car. */
static void pooled_drives(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0, 250.0, 0, 0, 0, 0, 0, 0};
    struct meas *d[4];
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[4];
    const struct ev_loop_effect *m;
    (void)state;
    for (int i = 0; i < 4; i++) {
        d[i] = calloc(1, sizeof(*d[i]));
        measure(d[i], 20 + (uint64_t)i, &t, 0);
    }
    analyze(v, d, 4, &rep, per);
    show("4 drives, 250 kg", &rep);
    assert_true(rep.leave_one_out);
    m = find(&rep, "mass");
    assert_non_null(m);
    assert_near(m->value, 250.0, 50.0);
    for (int i = 0; i < 4; i++) {
        assert_true(fabs(per[i].after.energy_error_pct) < fabs(per[i].before.energy_error_pct));
        assert_int_equal(per[i].heldout, per[i].samples);
        free(d[i]);
    }
}

/* Issue 21's case: four drives of one car with an undeclared 180 kg, each on a day with its
 * own wind along the travel (+5, -4, +2, -6 m/s). The car's property is named (within 20 %),
 * the winds are the drives' (scope drive, one each, the days' spread about their mean), and
 * a profile would carry the mass and no wind. */
static void winds_are_the_drives(void **state)
{
    static const double wind[4] = {5.0, -4.0, 2.0, -6.0};
    struct ev_vehicle *v = load_car();
    struct meas *d[4];
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[4];
    const struct ev_loop_effect *m, *w;
    struct ev_vehicle applied = *v;
    double mean = 0.0;
    (void)state;
    for (int i = 0; i < 4; i++) {
        struct truth t = {0, 180.0, 0, wind[i], 0, 0, 0, 0};
        d[i] = calloc(1, sizeof(*d[i]));
        measure(d[i], 70 + (uint64_t)i, &t, 0);
        mean += wind[i] / 4.0;
    }
    analyze(v, d, 4, &rep, per);
    show("4 drives, 180 kg, winds +5 -4 +2 -6", &rep);
    m = find(&rep, "mass");
    w = find(&rep, "headwind");
    assert_non_null(m);
    assert_near(m->value, 180.0, 36.0);
    assert_int_equal(m->scope, EV_SCOPE_VEHICLE);
    assert_non_null(w);
    assert_int_equal(w->scope, EV_SCOPE_DRIVE);
    assert_true(w->per_drive);
    for (int i = 0; i < 4; i++) {
        print_message("  drive %d: wind %.2f (truth %.1f, less the days' mean %.2f)\n", i,
                      per[i].headwind_mps, wind[i], mean);
        assert_near(per[i].headwind_mps, wind[i] - mean, 1.5);
    }
    ev_loop_apply(&applied, &rep, NULL, 0);
    assert_near(applied.body.payload_kg, m->value, 1e-9);
    assert_true(applied.env.wind_mps == v->env.wind_mps); /* no wind in the profile */
    for (int i = 0; i < 4; i++)
        free(d[i]);
}

/* Clean drives: nothing named in at least 9 of 10. */
static void clean_drives(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0};
    int none = 0;
    (void)state;
    for (uint64_t seed = 40; seed < 50; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        measure(d, seed, &t, 0);
        analyze(v, &d, 1, &rep, per);
        if (rep.n_effects == 0) {
            none++;
            assert_true(rep.reason[0] != '\0');
            assert_near(rep.after.energy_error_pct, rep.before.energy_error_pct, 0.0);
        } else {
            show("clean", &rep);
        }
        free(d);
    }
    assert_true(none >= 9);
}

/* A hidden extra rolling force (60 N, a third of the declared 180 N at the mean speed: inside
 * the +-40 % bound): rolling, or headwind reported with it as ambiguous, never the two split
 * between them. */
static void collinear_not_split(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0, 0, 60.0, 0, 0, 0, 0, 0};
    (void)state;
    for (uint64_t seed = 30; seed <= 32; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        measure(d, seed, &t, 0);
        analyze(v, &d, 1, &rep, per);
        show("rolling 60 N", &rep);
        assert_true(rep.n_effects >= 1);
        assert_false(find(&rep, "rolling") && find(&rep, "headwind"));
        if (rep.effects[0].effect == EV_EFFECT_ROLLING)
            assert_near(rep.effects[0].value, 60.0, 15.0);
        assert_true(fabs(rep.after.energy_error_pct) < 1.5);
        free(d);
    }
}

/* The same force at 150 N, 83 % over the declared: beyond the bound, so rolling is not named
 * (whatever else is, within its own bound), and a headwind, if named, is the drive's. */
static void beyond_the_bound(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0, 0, 150.0, 0, 0, 0, 0, 0};
    struct meas *d = calloc(1, sizeof(*d));
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[1];
    const struct ev_loop_effect *w;
    (void)state;
    measure(d, 33, &t, 0);
    analyze(v, &d, 1, &rep, per);
    show("rolling 150 N", &rep);
    assert_null(find(&rep, "rolling"));
    assert_true(rep.cand[EV_EFFECT_ROLLING].fitted);
    /* alone, the fit wants about 150 N: the candidate says which bound it presses against */
    assert_true(rep.cand[EV_EFFECT_ROLLING].value > 72.0);
    assert_non_null(strstr(rep.bound_of[EV_EFFECT_ROLLING], "+40 %"));
    w = find(&rep, "headwind");
    if (w)
        assert_int_equal(w->scope, EV_SCOPE_DRIVE);
    free(d);
}

/* The same car declared with a 0.99 transmission (0.891 battery to wheels) whose drive unit
 * really passes 98.5 % to the wheels: a drivetrain factor of 1.106, beyond the bound of 0.98
 * at the wheels (1.0999; the motor itself would still be under 1). No drivetrain is named
 * above the bound, and the reason or the candidate says which bound. */
static void no_chain_above_098(void **state)
{
    static struct ev_vehicle v;
    static const char *sets[] = {"drivetrain.efficiency=0.99"};
    struct truth t = {0, 0, 0, 0, 0, 0, 0, 0.985};
    struct meas *d = calloc(1, sizeof(*d));
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[1];
    const struct ev_loop_effect *e;
    char err[512];
    (void)state;
    if (profile_load_text(&v, car, "car.ini", sets, 1, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    measure(d, 61, &t, 0);
    analyze(&v, &d, 1, &rep, per);
    show("chain 0.985 declared 0.891", &rep);
    e = find(&rep, "drivetrain");
    if (e)
        assert_true(e->value * 0.99 * 0.9 <= 0.98 + 1e-9);
    assert_true(rep.cand[EV_EFFECT_DRIVETRAIN].fitted);
    assert_true((strstr(rep.reason, "drivetrain") && strstr(rep.reason, "0.98")) ||
                strstr(rep.bound_of[EV_EFFECT_DRIVETRAIN], "0.98"));
    free(d);
}

/* A measurement the vocabulary cannot explain physically (the battery delivers 8 kW less than
 * the car can use: a negative load no accessory can be): nothing unphysical is named. */
static void unphysical_not_named(void **state)
{
    struct ev_vehicle *v = load_car();
    struct truth t = {0};
    struct meas *d = calloc(1, sizeof(*d));
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[1];
    (void)state;
    measure(d, 60, &t, 0);
    for (size_t i = 0; i < N; i++)
        d->p[i] -= 8000.0;
    analyze(v, &d, 1, &rep, per); /* guard_rails() checks every named value */
    show("8 kW missing", &rep);
    assert_null(find(&rep, "accessory"));
    free(d);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(two_effects_at_once),  cmocka_unit_test(a_load_that_switches_on),
        cmocka_unit_test(a_load_on_and_off),    cmocka_unit_test(soc_only_drives),
        cmocka_unit_test(pooled_drives),        cmocka_unit_test(winds_are_the_drives),
        cmocka_unit_test(clean_drives),
        cmocka_unit_test(collinear_not_split),  cmocka_unit_test(beyond_the_bound),
        cmocka_unit_test(no_chain_above_098),   cmocka_unit_test(unphysical_not_named),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
