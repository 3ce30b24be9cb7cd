/* test_loop_step: the loop's 1 s step (model/loop_step.c, issue 20). A drive sampled at 0.1 s
 * (an archive session's grid) is averaged to 1 s steps before the analysis. Checked against
 * what the test knows by construction: the drive's own sample counts (gaps included) counted
 * here; the measured energy summed here from the 0.1 s samples; the same drive at 1 Hz naming
 * the same hidden effect with nearly the same value; the steps' power the mean of their
 * samples (a 3 Hz ripple that averages out); and a short drive whose steps would fall under
 * the loop's 120 s analysed as sampled instead of refused. */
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
#include "loop.h"
#include "profile.h"

#define N1 3601 /* an hour at 1 Hz */
#define N10 (10 * (N1 - 1) + 1)

static struct ev_vehicle car;
static double b1[10 * N1], b10[6 * N10];
static unsigned char valid10[N10];

static int setup(void **state)
{
    char err[512];
    (void)state;
    if (profile_load(&car, "gmc-jimmy", NULL, 0, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    return 0;
}

/* A generated hour at 1 Hz with 200 kg hidden (the generator's truth is not what is checked
 * here: the two samplings of one drive are compared with each other, and with counts and
 * sums made here). */
static void hour_1hz(struct ev_meas *m)
{
    struct ev_gen_opts go;
    struct ev_gen_drive g = {N1,          b1,          b1 + N1,     b1 + 2 * N1, b1 + 3 * N1,
                             b1 + 4 * N1, b1 + 5 * N1, b1 + 6 * N1, b1 + 7 * N1, b1 + 8 * N1,
                             b1 + 9 * N1};
    ev_gen_defaults(&go);
    go.seed = 11;
    go.effect = ev_effect_find("mass");
    go.value = 200.0;
    assert_int_equal(ev_gen_drive(&car, &go, &g), 0);
    memset(m, 0, sizeof(*m));
    m->d = (struct ev_drive){N1, 1.0, g.speed_mps, g.elev_m, g.power_w, g.soc, NULL};
}

/* The same drive at 0.1 s: speed, elevation and SOC interpolated between the seconds, the
 * power of second k's step (k-1, k] held over its ten samples, plus a 3 Hz ripple of 4 kW that
 * each whole second averages out (its phase puts 1.9 kW on every whole second's own sample, so
 * that a step taken from one sample is not the second's mean); valid10 all 1 unless a test cuts
 * a gap. */
static void at_10hz(const struct ev_meas *m1, struct ev_meas *m10, double ripple_w)
{
    double *sp = b10, *el = b10 + N10, *p = b10 + 2 * N10, *soc = b10 + 3 * N10;
    for (size_t i = 0; i < N10; i++) {
        size_t k = i / 10, k1 = k + 1 < N1 ? k + 1 : k, s = (i + 9) / 10;
        double f = (double)(i % 10) / 10.0;
        sp[i] = m1->d.speed_mps[k] + f * (m1->d.speed_mps[k1] - m1->d.speed_mps[k]);
        el[i] = m1->d.elevation_m[k] + f * (m1->d.elevation_m[k1] - m1->d.elevation_m[k]);
        soc[i] = m1->d.soc[k] + f * (m1->d.soc[k1] - m1->d.soc[k]);
        p[i] = m1->d.power_w[s] + ripple_w * sin(2.0 * 3.14159265358979 * 3.0 * (double)i / 10.0 + 0.5);
        valid10[i] = 1;
    }
    memset(m10, 0, sizeof(*m10));
    m10->d = (struct ev_drive){N10, 0.1, sp, el, p, soc, NULL};
    m10->valid = valid10;
}

static const struct ev_loop_effect *named(const struct ev_loop_report *r, const char *name)
{
    for (int i = 0; i < r->n_effects; i++)
        if (strcmp(ev_effect_info(r->effects[i].effect)->name, name) == 0)
            return &r->effects[i];
    return NULL;
}

/* One drive, two samplings: each second of the 0.1 s drive averages back to the 1 Hz drive
 * (its ripple has whole periods in a second), so the same effect is named with the same value
 * (to 0.1 %) and the same errors (to 0.01 points); the report counts the 0.1 s samples. */
static void ten_hz_as_one(void **state)
{
    struct ev_meas m1, m10;
    struct ev_loop_report r1, r10;
    struct ev_loop_drive_report p1, p10;
    struct ev_loop_opts o;
    const struct ev_loop_effect *e1, *e10;
    (void)state;
    hour_1hz(&m1);
    at_10hz(&m1, &m10, 4000.0);
    ev_loop_defaults(&o);
    assert_int_equal(ev_loop_analyze(&car, &m1, 1, &o, &r1, &p1), 0);
    assert_int_equal(ev_loop_analyze(&car, &m10, 1, &o, &r10, &p10), 0);
    print_message("1 Hz: %s %.1f, E%% %.2f; 10 Hz: %s %.1f, E%% %.2f, step %g s\n",
                  r1.n_effects ? ev_effect_info(r1.effects[0].effect)->name : "-",
                  r1.n_effects ? r1.effects[0].value : 0.0, r1.before.energy_error_pct,
                  r10.n_effects ? ev_effect_info(r10.effects[0].effect)->name : "-",
                  r10.n_effects ? r10.effects[0].value : 0.0, r10.before.energy_error_pct,
                  r10.step_s);
    e1 = named(&r1, "mass");
    e10 = named(&r10, "mass");
    assert_non_null(e1);
    assert_non_null(e10);
    assert_true(fabs(e10->value - e1->value) <= 1e-3 * e1->value);
    assert_true(fabs(r10.before.energy_error_pct - r1.before.energy_error_pct) <= 0.01);
    assert_true(fabs(r10.after.energy_error_pct - r1.after.energy_error_pct) <= 0.01);
    assert_true(fabs(r10.before.power_rmse_kw - r1.before.power_rmse_kw) <= 1e-3);
    assert_true(r10.step_s == 1.0 && r1.step_s == 1.0);
    /* every one of the 36,001 samples measured; held out: the last 30 % of the drive, from
     * the first sample of its first held-out second: ten samples for each held-out second */
    assert_int_equal(p10.samples, N10);
    assert_int_equal(r10.n_samples, N10);
    assert_int_equal(p10.heldout, 10 * p1.heldout);
    assert_int_equal(r10.n_fit + r10.n_heldout, N10);
}

/* The measured energy is the drive's: sum of p dt over the 0.1 s samples the loop compares
 * (each second's step from its first, which only places the car, on), here by hand; and with
 * a 2.35 s gap cut, the samples counted are the drive's own measured ones. */
static void energy_and_gaps(void **state)
{
    struct ev_meas m1, m10;
    struct ev_loop_report r;
    struct ev_loop_drive_report p;
    struct ev_loop_opts o;
    double e_kwh = 0.0;
    size_t measured = 0;
    (void)state;
    hour_1hz(&m1);
    at_10hz(&m1, &m10, 4000.0);
    for (size_t i = 12000; i < 12000 + 23; i++)
        valid10[i] = 0; /* 2.3 s from 1200.0 s */
    for (size_t i = 0; i < N10; i++)
        measured += valid10[i];
    /* the steps the loop runs: second k (samples 10 k - 9 .. 10 k) measured whole, and the
     * second before it too (the first after a gap only places the car) */
    for (size_t k = 1; k < N1; k++) {
        int ok = 1;
        for (size_t j = k > 1 ? 10 * k - 19 : 0; j <= 10 * k; j++)
            ok &= valid10[j];
        for (size_t j = 10 * k - 9; ok && j <= 10 * k; j++)
            e_kwh += m10.d.power_w[j] * 0.1 / 3.6e6;
    }
    ev_loop_defaults(&o);
    assert_int_equal(ev_loop_analyze(&car, &m10, 1, &o, &r, &p), 0);
    print_message("energy %.4f kWh (by hand %.4f), samples %zu (measured %zu)\n",
                  p.energy_measured_kwh, e_kwh, p.samples, measured);
    assert_int_equal(p.samples, measured);
    assert_true(fabs(p.energy_measured_kwh - e_kwh) <= 1e-3 * fabs(e_kwh));
}

/* 120 s measured in two stretches of 60 s at 0.1 s, from 0.3 s and from 70.3 s: as steps of
 * whole measured seconds (the second ending at k s: samples 10 k - 9 .. 10 k, and sample 10 k)
 * the first holds the steps of 2 .. 60 s, the second 72 .. 130 s: 118 s, under the loop's
 * 120 s; the drive is analysed as sampled, not refused. */
static void short_drive_as_sampled(void **state)
{
    static double sp[1303], el[1303], pw[1303], soc[1303];
    static unsigned char ok[1303];
    struct ev_meas m;
    struct ev_loop_report r;
    struct ev_loop_drive_report p;
    struct ev_loop_opts o;
    (void)state;
    for (size_t i = 0; i < 1303; i++) {
        double t = (double)i * 0.1;
        sp[i] = 10.0 + 3.0 * sin(t / 9.0);
        el[i] = 200.0 + 0.02 * 10.0 * t;
        pw[i] = 15000.0 + 4000.0 * sin(t / 9.0);
        soc[i] = 0.8 - t * 1e-5;
        ok[i] = (i >= 3 && i < 603) || i >= 703; /* 60 s, a 10 s gap, 60 s */
    }
    memset(&m, 0, sizeof(m));
    m.d = (struct ev_drive){1303, 0.1, sp, el, pw, soc, NULL};
    m.valid = ok;
    ev_loop_defaults(&o);
    assert_int_equal(ev_loop_analyze(&car, &m, 1, &o, &r, &p), 0);
    assert_true(r.step_s == 0.1);
    assert_int_equal(p.samples, 1200);
}

/* Only a step that whole samples make a second of is averaged: a drive at 0.25 s is analysed
 * in 1 s steps (four samples a second), one at 0.3 s at its own 0.3 s (three samples make
 * 0.9 s, no second). */
static void only_whole_seconds(void **state)
{
    static double sp[2000], el[2000], pw[2000], soc[2000];
    const double dts[2] = {0.25, 0.3}, want[2] = {1.0, 0.3};
    (void)state;
    for (int c = 0; c < 2; c++) {
        struct ev_meas m;
        struct ev_loop_report r;
        struct ev_loop_drive_report p;
        struct ev_loop_opts o;
        for (size_t i = 0; i < 2000; i++) {
            double t = (double)i * dts[c];
            sp[i] = 10.0 + 3.0 * sin(t / 9.0);
            el[i] = 200.0 + 0.2 * t;
            pw[i] = 15000.0 + 4000.0 * sin(t / 9.0);
            soc[i] = 0.8 - t * 1e-5;
        }
        memset(&m, 0, sizeof(m));
        m.d = (struct ev_drive){2000, dts[c], sp, el, pw, soc, NULL};
        ev_loop_defaults(&o);
        assert_int_equal(ev_loop_analyze(&car, &m, 1, &o, &r, &p), 0);
        print_message("a drive at %g s: analysed in %g s steps\n", dts[c], r.step_s);
        assert_true(fabs(r.step_s - want[c]) < 1e-12);
        assert_int_equal(p.samples, 2000);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ten_hz_as_one),
        cmocka_unit_test(energy_and_gaps),
        cmocka_unit_test(short_drive_as_sampled),
        cmocka_unit_test(only_whole_seconds),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
