/* test_residual: the residual loop on synthetic drives with one hidden effect of known size
 * (model/drivegen.c): the right effect named with its size within 25 %, the held-out energy
 * error after at most a third of before (or under 1 %), "none" on clean drives in at least
 * 95 % of seeds, and an effect outside the vocabulary never named with confidence. */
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

#include "drivegen.h"
#include "profile.h"
#include "residual.h"

#define N_SAMPLES 2400 /* a 40-minute drive at 1 Hz */

struct bufs {
    double a[10 * N_SAMPLES];
    struct ev_gen_drive g;
};

static struct bufs *new_bufs(void)
{
    struct bufs *b = calloc(1, sizeof(*b));
    double *a;
    assert_non_null(b);
    a = b->a;
    b->g = (struct ev_gen_drive){N_SAMPLES,     a,          a + N_SAMPLES, a + 2 * N_SAMPLES,
                                 a + 3 * N_SAMPLES, a + 4 * N_SAMPLES, a + 5 * N_SAMPLES,
                                 a + 6 * N_SAMPLES, a + 7 * N_SAMPLES, a + 8 * N_SAMPLES,
                                 a + 9 * N_SAMPLES};
    return b;
}

static void analyze(const struct ev_vehicle *v, struct bufs *b, const struct ev_gen_opts *go,
                    struct ev_residual_report *rep)
{
    struct ev_residual_opts ro;
    struct ev_drive d;
    assert_int_equal(ev_gen_drive(v, go, &b->g), 0);
    d = (struct ev_drive){N_SAMPLES, 1.0, b->g.speed_mps, b->g.elev_m, b->g.power_w, b->g.soc,
                          b->g.current_a};
    ev_residual_defaults(&ro);
    assert_int_equal(ev_residual_analyze(v, &d, &ro, rep), 0);
}

static void load_vehicle(struct ev_vehicle *v)
{
    char err[512];
    assert_int_equal(profile_load(v, "gmc-jimmy", NULL, 0, err, sizeof(err)), 0);
}

/* The effect vocabulary and the contract's names and units. */
static void vocabulary(void **state)
{
    static const char *names[] = {"accessory", "mass", "headwind", "rolling", "drag_area",
                                  "drivetrain", "regen", "capacity", "climate"};
    static const char *units[] = {"kW",       "kg",       "m/s",      "N",   "m^2",
                                  "fraction", "fraction", "fraction", "kW/K"};
    (void)state;
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        assert_string_equal(ev_effect_info(e)->name, names[e]);
        assert_string_equal(ev_effect_info(e)->unit, units[e]);
        assert_int_equal(ev_effect_find(names[e]), e);
    }
    assert_int_equal(ev_effect_find("warp"), EV_EFFECT_NONE);
}

struct case_ {
    const char *effect;
    double value;
};

/* The matrix: every effect at two sizes, three seeds. */
static void identifies_hidden_effects(void **state)
{
    static const struct case_ cases[] = {
        {"accessory", 1.5}, {"accessory", 3.0},  {"mass", 250},       {"mass", 500},
        {"headwind", 3.0},  {"headwind", 6.0},   {"rolling", 80},     {"rolling", 150},
        {"drag_area", 0.2}, {"drag_area", 0.4},  {"drivetrain", 0.9}, {"drivetrain", 0.8},
        {"regen", 0.15},    {"regen", 0.55},     {"capacity", 0.85},  {"capacity", 0.7},
    };
    static struct ev_vehicle v;
    struct bufs *b = new_bufs();
    int failures = 0;
    (void)state;
    load_vehicle(&v);
    for (size_t c = 0; c < sizeof(cases) / sizeof(cases[0]); c++) {
        for (uint64_t seed = 1; seed <= 3; seed++) {
            struct ev_gen_opts o;
            struct ev_residual_report rep;
            int e = ev_effect_find(cases[c].effect);
            double got, tol, before, after;
            ev_gen_defaults(&o);
            o.seed = seed;
            o.effect = e;
            o.value = cases[c].value;
            analyze(&v, b, &o, &rep);
            if (rep.chosen != e) {
                print_error("%s %g seed %u: identified %s\n", cases[c].effect, cases[c].value,
                            (unsigned)seed, rep.chosen >= 0 ? ev_effect_info(rep.chosen)->name : "none");
                failures++;
                continue;
            }
            got = rep.cand[e].value;
            tol = 0.25 * fabs(cases[c].value);
            if (fabs(got - cases[c].value) > tol) {
                print_error("%s %g seed %u: fitted %g\n", cases[c].effect, cases[c].value,
                            (unsigned)seed, got);
                failures++;
            }
            if (e == EV_EFFECT_CAPACITY) { /* no power change: judge the SOC error */
                before = rep.before_soc_rmse_pct;
                after = rep.after_soc_rmse_pct;
                if (!(after <= before / 3.0 || after < 0.5)) {
                    print_error("capacity %g seed %u: SOC error %g -> %g\n", cases[c].value,
                                (unsigned)seed, before, after);
                    failures++;
                }
            } else {
                before = fabs(rep.before_energy_error_pct);
                after = fabs(rep.after_energy_error_pct);
                if (!(after <= before / 3.0 || after < 1.0)) {
                    print_error("%s %g seed %u: energy error %g -> %g %%\n", cases[c].effect,
                                cases[c].value, (unsigned)seed, before, after);
                    failures++;
                }
            }
        }
    }
    free(b);
    assert_int_equal(failures, 0);
}

/* Clean drives: "none" in at least 95 % of seeds. */
static void none_on_clean_drives(void **state)
{
    static struct ev_vehicle v;
    struct bufs *b = new_bufs();
    int none = 0, total = 40;
    (void)state;
    load_vehicle(&v);
    for (int seed = 100; seed < 100 + total; seed++) {
        struct ev_gen_opts o;
        struct ev_residual_report rep;
        ev_gen_defaults(&o);
        o.seed = (uint64_t)seed;
        analyze(&v, b, &o, &rep);
        if (rep.chosen == EV_EFFECT_NONE) {
            none++;
            assert_near(rep.after_energy_error_pct, rep.before_energy_error_pct, 0.0);
        } else {
            print_error("clean seed %d: identified %s %g\n", seed,
                        ev_effect_info(rep.chosen)->name, rep.cand[rep.chosen].value);
        }
    }
    free(b);
    assert_true(none * 100 >= 95 * total);
}

/* An effect outside the vocabulary (a 3 kW fan running below 12 m/s): never a confident
 * wrong name. */
static void unlisted_effect_not_forced(void **state)
{
    static struct ev_vehicle v;
    struct bufs *b = new_bufs();
    (void)state;
    load_vehicle(&v);
    for (uint64_t seed = 1; seed <= 8; seed++) {
        struct ev_gen_opts o;
        struct ev_residual_report rep;
        ev_gen_defaults(&o);
        o.seed = seed;
        o.lowspeed_load_w = 3000.0;
        analyze(&v, b, &o, &rep);
        if (rep.chosen != EV_EFFECT_NONE && rep.confident) {
            print_error("fan seed %u: named %s with confidence\n", (unsigned)seed,
                        ev_effect_info(rep.chosen)->name);
            fail();
        }
    }
    free(b);
}

/* The distance smoothing by hand, and bad input. */
static void smoothing_and_bad_input(void **state)
{
    static struct ev_vehicle v;
    double sp[5] = {10, 10, 10, 10, 10}, el[5] = {0, 10, 20, 30, 40}, out[5], scratch[5];
    double small[10] = {0};
    struct ev_drive d = {10, 1.0, small, small, small, NULL, NULL};
    struct ev_residual_opts o;
    struct ev_residual_report rep;
    (void)state;
    /* +-10 m at 10 m/s covers the neighbours: a 3-point mean inside, 2 points at the ends */
    ev_smooth_by_distance(sp, el, out, scratch, 5, 1.0, 10.0);
    assert_near(out[0], 5.0, 1e-12);
    assert_near(out[2], 20.0, 1e-12);
    assert_near(out[4], 35.0, 1e-12);
    load_vehicle(&v);
    ev_residual_defaults(&o);
    assert_int_equal(ev_residual_analyze(&v, &d, &o, &rep), -1); /* too short */
    d.n = 10;
    d.power_w = NULL;
    assert_int_equal(ev_residual_analyze(&v, &d, &o, &rep), -1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(vocabulary),
        cmocka_unit_test(identifies_hidden_effects),
        cmocka_unit_test(none_on_clean_drives),
        cmocka_unit_test(unlisted_effect_not_forced),
        cmocka_unit_test(smoothing_and_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
