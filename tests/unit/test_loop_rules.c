/* test_loop_rules: the loop's rules of issue 23's list (model/loop*.c), each on a drive made
 * here whose true effect the test sets, with expectations from the rule and a hand
 * calculation, never from the program's output:
 *  - an effect with weak support (a BIC drop under 10) that improves the held-out error by
 *    2 % or more is still refused;
 *  - an effect that worsens only one of the guard's two checks (the held-out blocks, or the
 *    drives' held-out energy) is refused;
 *  - with one or two drives (held out: the last 30 % of each), a fit that makes the held-out
 *    part worse falls back to the declared car;
 *  - a switching load's from_s and to_s exact to the second;
 *  - a drivetrain factor implying more than 100 % efficiency is refused.
 * The car and its physics are test_loop.c's (an independent simulation of the declared road
 * load, efficiencies and Eq. 19's regen); here the noise is the test's own white noise on the
 * battery power, with the speed and elevation exact, so that the test knows the residual the
 * analysis sees: the effect it set plus the noise it drew. */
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

#define N 2400     /* 40 minutes at 1 Hz */
#define N_FIT 1680 /* the fitting part: the first 70 % (ev_loop_defaults' heldout_frac 0.3) */
#define BLOCK 10   /* the power blocks: 10 s */

/* The declared car (test_loop.c's): 1500 kg, F = 150 + 2 v + 0.4 v^2 N, transmission 0.97,
 * motor 0.9, regen 0.3, 300 W of accessories, a 40 kWh pack at 350 V. */
static const char *car =
    "[vehicle]\nname = loop rules car\nmass_unloaded_kg = 1200\nbattery_mass_kg = 300\n"
    "passengers = 0\ntire_radius_m = 0.31\n"
    "[roadload]\na_n = 150\nb_n_per_mps = 2\nc_n_per_mps2 = 0.4\n"
    "[drivetrain]\ngear_ratios = 1\nfinal_drive = 8\nefficiency = 0.97\n"
    "[motor]\nefficiency = 0.9\ncurrent_limit_a = 2000\nregen_ratio = 0.3\n"
    "regen_current_limit_a = 2000\n"
    "[battery]\nusable_kwh = 40\nnominal_v = 350\ninitial_soc_pct = 90\n"
    "[accessories]\ntotal_w = 300\n[environment]\nair_density_kg_m3 = 1.2\n";

/* What the car really had: a mass and a constant load in the fitting part ([0], samples
 * before N_FIT) and in the held-out part ([1]); a heater on over (on, off]; the chain's
 * efficiency battery to wheels (0: the declared 0.97 x 0.9); the power noise per sample. */
struct truth {
    double mass_kg[2], acc_kw[2];
    double heater_kw, heater_on_s, heater_off_s;
    double wheel_eta;
    double noise_w;
};

/* The battery power of step i (over (i-1, i]) of a car of mass m with a wheel efficiency eta:
 * forces at the step's mean speed, grade from the elevation over the distance travelled,
 * wheel power through eta when driving, 0.3 of it back when braking; no accessories. */
static double step_w(const double *v, const double *z, size_t i, double m, double eta)
{
    double vm = 0.5 * (v[i - 1] + v[i]), f = m * (v[i] - v[i - 1]), pw;
    if (vm > 0.0) {
        double th = atan((z[i] - z[i - 1]) / vm);
        f += m * 9.81 * sin(th) + 150.0 * m / 1500.0 * cos(th) + 2.0 * vm;
    }
    f += 0.4 * vm * fabs(vm);
    pw = f * vm;
    return pw >= 0.0 ? pw / eta : 0.3 * pw;
}

/* One measured drive. noise[] is the power noise drawn (kept for the test's own sums). */
struct meas {
    double v[N], z[N], p[N], soc[N], noise[N];
    struct ev_meas m;
};

static void measure(struct meas *d, uint64_t seed, const struct truth *t)
{
    struct rng r = {seed * 0xD1B54A32D192ED03ULL + 7};
    double soc = 0.9, eta = t->wheel_eta > 0.0 ? t->wheel_eta : 0.97 * 0.9;
    loop_route(seed, N, d->v, d->z);
    d->p[0] = 0.0;
    d->noise[0] = 0.0;
    d->soc[0] = soc;
    for (size_t i = 1; i < N; i++) {
        int part = i >= N_FIT;
        double pb = step_w(d->v, d->z, i, 1500.0 + t->mass_kg[part], eta);
        pb += (0.3 + t->acc_kw[part]) * 1000.0;
        if (t->heater_kw > 0.0 && (double)i > t->heater_on_s && (double)i <= t->heater_off_s)
            pb += t->heater_kw * 1000.0;
        soc -= pb / (40.0 * 3.6e6);
        d->noise[i] = t->noise_w * gauss(&r);
        d->p[i] = pb + d->noise[i];
        d->soc[i] = floor(soc * 1000.0 + 0.5) / 1000.0; /* 0.1 % steps */
    }
    memset(&d->m, 0, sizeof(d->m));
    d->m.d = (struct ev_drive){N, 1.0, d->v, d->z, d->p, d->soc, NULL};
}

static struct ev_vehicle *load_car(const char *set)
{
    static struct ev_vehicle v;
    const char *sets[1] = {set};
    char err[512];
    if (profile_load_text(&v, car, "car.ini", set ? sets : NULL, set ? 1 : 0, err, sizeof(err)) !=
        0)
        fail_msg("%s", err);
    return &v;
}

static const struct ev_loop_effect *find(const struct ev_loop_report *r, int effect)
{
    for (int i = 0; i < r->n_effects; i++)
        if (r->effects[i].effect == effect)
            return &r->effects[i];
    return NULL;
}

static void show(const char *what, const struct ev_loop_report *r)
{
    print_message("%s: %d effects:", what, r->n_effects);
    for (int i = 0; i < r->n_effects; i++)
        print_message(" %s %.4g (from %g to %g)", ev_effect_info(r->effects[i].effect)->name,
                      r->effects[i].value, r->effects[i].from_s, r->effects[i].to_s);
    print_message("; E%% %.2f -> %.2f; %s\n", r->before.energy_error_pct, r->after.energy_error_pct,
                  r->reason);
}

static void analyze_with(const struct ev_vehicle *v, struct meas **d, size_t n,
                         const struct ev_loop_opts *o, struct ev_loop_report *rep,
                         struct ev_loop_drive_report *per)
{
    struct ev_meas ms[6];
    for (size_t i = 0; i < n; i++)
        ms[i] = d[i]->m;
    assert_int_equal(ev_loop_analyze(v, ms, n, o, rep, per), 0);
}

static void analyze(const struct ev_vehicle *v, struct meas **d, size_t n,
                    struct ev_loop_report *rep, struct ev_loop_drive_report *per)
{
    struct ev_loop_opts o;
    ev_loop_defaults(&o);
    analyze_with(v, d, n, &o, rep, per);
}

/* Nothing named, and the figures after are those before (the declared car's). */
static void falls_back(const struct ev_loop_report *rep, const struct ev_loop_drive_report *per,
                       size_t n)
{
    assert_int_equal(rep->n_effects, 0);
    assert_int_equal(rep->chosen, EV_EFFECT_NONE);
    assert_true(rep->reason[0] != '\0');
    assert_near(rep->after.energy_error_pct, rep->before.energy_error_pct, 0.0);
    for (size_t i = 0; i < n; i++)
        assert_near(per[i].after.energy_error_pct, per[i].before.energy_error_pct, 0.0);
}

/* The test's own block means of the residual it set, over samples [lo, hi) in 10 s blocks from
 * sample 1 (each block the steps (i-1, i] of its samples): r[b] = extra[i] + noise[i], averaged.
 * Returns the block count. */
static size_t blocks_of(const struct meas *d, const double *extra, size_t lo, size_t hi, double *r)
{
    size_t nb = 0;
    for (size_t b = 1; b + BLOCK <= N; b += BLOCK) {
        double s = 0.0;
        if (b < lo || b + BLOCK > hi)
            continue;
        for (size_t i = b; i < b + BLOCK; i++)
            s += extra[i] + d->noise[i];
        r[nb++] = s / BLOCK;
    }
    return nb;
}

/* Rule 1: a BIC drop of more than 10 on the fitting part, and a better held-out part. A
 * constant load of a = 80 W under white noise of 1000 W a sample (316 W in a 10 s block): on
 * the 168 blocks of the fitting part the block SSE is 168 (316^2 + 80^2) without it and
 * 168 x 316^2 with it, so the BIC (n ln(SSE1 / SSE0) + ln n) is about
 * -168 ln(1 + (80 / 316)^2) + ln 168 = -10.4 + 5.1 = -5.3: weak support; and on the 72
 * held-out blocks it lowers the RMS by an expected 1 - 1 / sqrt(1 + 0.064) = 3.0 %, more
 * than the 2 % asked. On each drive the test works out
 * both from the noise it drew (the load's least-squares size the fitting blocks' mean): where
 * its BIC is between -7.5 and -1.5 and its held-out gain 2 % or more, nothing is named, for
 * the BIC forbids it; and the test needs at least four such drives. */
static void weak_support_refused(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    const double a = 80.0;
    int cases = 0;
    (void)state;
    for (uint64_t seed = 1; seed <= 40; seed++) {
        struct truth t = {{0, 0}, {a / 1000.0, a / 1000.0}, 0, 0, 0, 0, 1000.0};
        struct meas *d = calloc(1, sizeof(*d));
        static double extra[N], rf[N / BLOCK], rh[N / BLOCK];
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        double ahat = 0.0, s0 = 0.0, s1 = 0.0, h0 = 0.0, h1 = 0.0, bic, gain;
        size_t nf, nh;
        measure(d, seed, &t);
        for (size_t i = 0; i < N; i++)
            extra[i] = a;
        nf = blocks_of(d, extra, 1, N_FIT, rf);
        nh = blocks_of(d, extra, N_FIT, N, rh);
        for (size_t b = 0; b < nf; b++)
            ahat += rf[b] / (double)nf;
        for (size_t b = 0; b < nf; b++) {
            s0 += rf[b] * rf[b];
            s1 += (rf[b] - ahat) * (rf[b] - ahat);
        }
        for (size_t b = 0; b < nh; b++) {
            h0 += rh[b] * rh[b];
            h1 += (rh[b] - ahat) * (rh[b] - ahat);
        }
        bic = (double)nf * log(s1 / s0) + log((double)nf);
        gain = 1.0 - sqrt(h1 / h0);
        if (bic > -7.5 && bic < -1.5 && gain >= 0.02) {
            print_message("seed %d: the test's BIC %.1f, held-out gain %.1f %%\n", (int)seed, bic,
                          gain * 100.0);
            analyze(v, &d, 1, &rep, per);
            show("80 W, weak support", &rep);
            falls_back(&rep, per, 1);
            cases++;
        }
        free(d);
    }
    assert_true(cases >= 4);
}

/* The mean power [W] a mass dm more adds over samples [lo, hi) (the test's physics), and per
 * sample into out (when not NULL). */
static double mass_w(const struct meas *d, double dm, size_t lo, size_t hi, double *out)
{
    double s = 0.0;
    for (size_t i = lo; i < hi; i++) {
        double x = step_w(d->v, d->z, i, 1500.0 + dm, 0.97 * 0.9) -
                   step_w(d->v, d->z, i, 1500.0, 0.97 * 0.9);
        if (out)
            out[i] = x;
        s += x;
    }
    return s / (double)(hi - lo);
}

/* The held-out part's block SSE and energy error (W summed over its blocks) of the residual
 * res[] (W a sample) before and after an effect that adds eff[] to the prediction: the
 * test's own sums. */
static void held_sums(const struct meas *d, const double *res, const double *eff, double *sse0,
                      double *sse1, double *e0, double *e1)
{
    static double diff[N], r0[N / BLOCK], r1[N / BLOCK];
    size_t nb;
    for (size_t i = 0; i < N; i++)
        diff[i] = res[i] - eff[i];
    nb = blocks_of(d, res, N_FIT, N, r0);
    blocks_of(d, diff, N_FIT, N, r1);
    *sse0 = *sse1 = *e0 = *e1 = 0.0;
    for (size_t b = 0; b < nb; b++) {
        *sse0 += r0[b] * r0[b];
        *sse1 += r1[b] * r1[b];
        *e0 += r0[b];
        *e1 += r1[b];
    }
    *e0 = fabs(*e0);
    *e1 = fabs(*e1);
}

/* Rule 2, the guard's two checks, each alone. 300 kg more in the fitting part; in the held-out
 * part, (blocks) no mass but a constant load of the power the 300 kg would take there, so that
 * the mass predicts the held-out energy exactly but puts the climbs' and accelerations' shape
 * where there is none: the blocks worse, the energy better; (energy) the 300 kg and a load
 * lower by the same power, so that the mass explains the shape but adds energy that is not
 * there: the blocks better, the energy worse (by the mass's whole share, several percent, over
 * the half percent allowed). The test checks with its own sums that each is so, then that the
 * mass is not named: with the vocabulary the mass alone (rolling would take the constant load's
 * share), and, for the blocks, also with the selection's own held-out gain waived
 * (min_improvement -3: the set's held-out RMS may be up to 4 times the declared's), so that
 * the guard rail on the exact runs is what refuses. */
static void one_check_worse_refused(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    (void)state;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        static double res[N], eff[N];
        struct meas *d = calloc(1, sizeof(*d));
        struct truth t = {{300, 0}, {0, 0}, 0, 0, 0, 0, 100.0};
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        struct ev_loop_opts o;
        double mm, sse0, sse1, e0, e1;

        measure(d, seed, &t);
        mm = mass_w(d, 300.0, N_FIT, N, eff);
        /* blocks: the held-out residual is the constant mm, the mass would predict eff */
        t.acc_kw[1] = mm / 1000.0;
        measure(d, seed, &t);
        for (size_t i = 0; i < N; i++)
            res[i] = mm;
        held_sums(d, res, eff, &sse0, &sse1, &e0, &e1);
        print_message("seed %d, blocks: SSE %.3g -> %.3g, energy %.3g -> %.3g W blocks\n",
                      (int)seed, sse0, sse1, e0, e1);
        assert_true(sse1 > 1.5 * sse0 && e1 < e0);
        ev_loop_defaults(&o);
        o.effects = 1u << EV_EFFECT_MASS;
        analyze_with(v, &d, 1, &o, &rep, per);
        show("held-out blocks worse, energy better", &rep);
        falls_back(&rep, per, 1);
        o.min_improvement = -3.0;
        analyze_with(v, &d, 1, &o, &rep, per);
        show("the same, the selection's held-out gain waived", &rep);
        falls_back(&rep, per, 1);

        /* energy: the held-out residual is the mass's eff less its mean mm */
        t.mass_kg[1] = 300.0;
        t.acc_kw[1] = -mm / 1000.0;
        measure(d, seed, &t);
        for (size_t i = 0; i < N; i++)
            res[i] = eff[i] - mm;
        held_sums(d, res, eff, &sse0, &sse1, &e0, &e1);
        {
            double meas = 0.0; /* the held-out part's measured energy, in the same W blocks */
            for (size_t i = N_FIT + 1; i < N; i++)
                meas += d->p[i] / BLOCK;
            print_message("seed %d, energy: SSE %.3g -> %.3g, energy %.3g -> %.3g of %.3g W "
                          "blocks\n",
                          (int)seed, sse0, sse1, e0, e1, meas);
            assert_true(sse1 < 0.8 * sse0 && e1 > e0 + 0.01 * meas); /* twice the 0.5 % */
        }
        ev_loop_defaults(&o);
        o.effects = 1u << EV_EFFECT_MASS;
        analyze_with(v, &d, 1, &o, &rep, per);
        show("held-out blocks better, energy worse", &rep);
        falls_back(&rep, per, 1);
        analyze(v, &d, 1, &rep, per);
        show("the same, every effect", &rep);
        assert_null(find(&rep, EV_EFFECT_MASS));

        free(d);
    }
}

/* Rule 2's energy check, where only it can tell: beside a real load. 300 kg and 2 kW more in
 * both parts; the held-out part's load set so that the load alone, as the fitting part gives
 * it (2 kW and the mass's mean power there, mm_f, which it takes in), predicts the held-out
 * energy exactly: the load there is 2 kW + mm_f - mm_h. The mass on top of the load then
 * puts the held-out energy off by mm_f - mm_h, the mass's means differing between the parts
 * (the test's physics; on the drives used, over 3 % of the held-out power), though its shape
 * makes the blocks better and against the declared car (2 kW + mm_f short) the pair is still
 * far better. Each effect must earn its place over the set before it, the drives' held-out
 * energy included: the load is named (as 2 kW + mm_f), the mass not. (The vocabulary the two,
 * the load constant: a drivetrain factor would take the mass's energy, a load switching off
 * before the held-out part its fitting part's.) */
static void energy_worse_beside_a_load(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    int cases = 0;
    (void)state;
    for (uint64_t seed = 1; seed <= 12; seed++) {
        static double res[N], eff[N];
        struct meas *d = calloc(1, sizeof(*d));
        struct truth t = {{300, 300}, {2.0, 2.0}, 0, 0, 0, 0, 100.0};
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        struct ev_loop_opts o;
        const struct ev_loop_effect *a;
        double mm_f, mm_h, pm = 0.0, sse0, sse1, e0, e1;

        measure(d, seed, &t);
        mm_f = mass_w(d, 300.0, 1, N_FIT, NULL);
        mm_h = mass_w(d, 300.0, N_FIT, N, eff);
        for (size_t i = N_FIT; i < N; i++)
            pm += d->p[i] / (double)(N - N_FIT);
        if (!(fabs(mm_f - mm_h) > 0.03 * pm)) {
            free(d);
            continue;
        }
        t.acc_kw[1] = 2.0 + (mm_f - mm_h) / 1000.0;
        measure(d, seed, &t);
        /* after the load alone (2 kW + mm_f), the held-out residual is the mass's shape less
         * its mean; the pair (2 kW and the mass) adds the shape less mm_f to that prediction,
         * and leaves the constant mm_f - mm_h */
        for (size_t i = 0; i < N; i++) {
            res[i] = eff[i] - mm_h;
            eff[i] -= mm_f;
        }
        held_sums(d, res, eff, &sse0, &sse1, &e0, &e1);
        print_message("seed %d: mm_f %.0f W, mm_h %.0f W; the mass on the load: SSE %.3g -> "
                      "%.3g, energy %.3g -> %.3g W blocks\n",
                      (int)seed, mm_f, mm_h, sse0, sse1, e0, e1);
        assert_true(sse1 < 0.5 * sse0 && e1 > e0 + 0.02 * pm * (double)(N - N_FIT) / BLOCK);
        ev_loop_defaults(&o);
        o.effects = 1u << EV_EFFECT_MASS | 1u << EV_EFFECT_ACCESSORY;
        o.switching = 0;
        analyze_with(v, &d, 1, &o, &rep, per);
        show("2 kW, and a mass that worsens the held-out energy on top of it", &rep);
        a = find(&rep, EV_EFFECT_ACCESSORY);
        assert_non_null(a);
        assert_near(a->value, 2.0 + mm_f / 1000.0, 0.2);
        assert_null(find(&rep, EV_EFFECT_MASS));
        cases++;
        free(d);
    }
    assert_true(cases >= 2);
}

/* Rule 3: with one or two drives the held-out part is the last 30 % of each. 300 kg more in the
 * fitting part only, the held-out part the declared car (plus noise): whatever is fitted on the
 * fitting part can only make the held-out part worse, so the analysis falls back to the
 * declared car, with one drive (the switching load left out: one that switched off before the
 * held-out part would be allowed, rightly) and with two. */
static void few_drives_fall_back(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    struct truth t = {{300, 0}, {0, 0}, 0, 0, 0, 0, 100.0};
    struct meas *d[2];
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[2];
    struct ev_loop_opts o;
    (void)state;
    ev_loop_defaults(&o);
    o.switching = 0;
    for (int i = 0; i < 2; i++) {
        d[i] = calloc(1, sizeof(*d[i]));
        measure(d[i], 50 + (uint64_t)i, &t);
    }
    analyze_with(v, d, 1, &o, &rep, per);
    show("one drive, 300 kg in its first 70 %", &rep);
    assert_false(rep.leave_one_out);
    falls_back(&rep, per, 1);
    analyze(v, d, 2, &rep, per);
    show("two drives, 300 kg in their first 70 %", &rep);
    assert_false(rep.leave_one_out);
    falls_back(&rep, per, 2);
    for (int i = 0; i < 2; i++)
        free(d[i]);
}

/* Rule 4: a heater of 2.5 kW on over (300 s, 1200 s], both times block boundaries: from_s and
 * to_s to the second (half a second allowed; a block early or late is 10 s). */
static void switching_times_exact(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    (void)state;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        struct truth t = {{0, 0}, {0, 0}, 2.5, 300.0, 1200.0, 0, 100.0};
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        const struct ev_loop_effect *e;
        measure(d, seed, &t);
        analyze(v, &d, 1, &rep, per);
        show("heater 300-1200 s", &rep);
        e = find(&rep, EV_EFFECT_ACCESSORY);
        assert_non_null(e);
        assert_near(e->from_s, 300.0, 0.5);
        assert_near(e->to_s, 1200.0, 0.5);
        assert_near(e->value, 2.5, 0.1);
        free(d);
    }
}

/* Rule 5: no drivetrain factor that makes the chain pass more than 100 % (the bound: 0.98 at
 * the chain's best, battery to wheels). (constant) The declared 0.97 x 0.9 = 0.873 chain, and
 * a battery that gives 6 % less than the wheels take (pb = pw / 1.06 when driving): a factor
 * of 1.06 / 0.873 = 1.214 would be needed, over 1 / 0.873 = 1.146 (100 %) and the bound
 * 0.98 / 0.873 = 1.123. (map) A motor with an efficiency map: 0.9 wherever this drive runs it
 * (under 8000 rpm and 100 N m), 0.96 at its best corner (16000 rpm, 600 N m), and a chain that
 * really passes 0.97 x 0.9 x 1.10 = 0.960 when driving: a factor of 1.10, which at the map's
 * best point would pass 0.97 x 0.96 x 1.10 = 1.024, over 100 % (its bound: 0.98 / (0.97 x
 * 0.96) = 1.052). Neither is named; any drivetrain named stays within its bound. */
static const char *map_car =
    "[vehicle]\nname = loop rules map car\nmass_unloaded_kg = 1200\nbattery_mass_kg = 300\n"
    "passengers = 0\ntire_radius_m = 0.31\n"
    "[roadload]\na_n = 150\nb_n_per_mps = 2\nc_n_per_mps2 = 0.4\n"
    "[drivetrain]\ngear_ratios = 1\nfinal_drive = 8\nefficiency = 0.97\n"
    "[motor]\ncurrent_limit_a = 2000\nregen_ratio = 0.3\nregen_current_limit_a = 2000\n"
    "[efficiency_map]\nspeed_rpm = 0, 15000, 16000\ntorque_nm = 0, 500, 600\n"
    "efficiency = 0.9, 0.9, 0.9\nefficiency = 0.9, 0.9, 0.9\nefficiency = 0.9, 0.9, 0.96\n"
    "[battery]\nusable_kwh = 40\nnominal_v = 350\ninitial_soc_pct = 90\n"
    "[accessories]\ntotal_w = 300\n[environment]\nair_density_kg_m3 = 1.2\n";

static void no_chain_over_100(void **state)
{
    static struct ev_vehicle mv;
    struct ev_vehicle *v = load_car(NULL);
    char err[512];
    (void)state;
    if (profile_load_text(&mv, map_car, "map.ini", NULL, 0, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    assert_true(mv.motor.use_map);
    for (uint64_t seed = 1; seed <= 3; seed++) {
        struct meas *d = calloc(1, sizeof(*d));
        struct ev_loop_report rep;
        struct ev_loop_drive_report per[1];
        const struct ev_loop_effect *e;
        struct truth t = {{0, 0}, {0, 0}, 0, 0, 0, 1.06, 100.0};
        measure(d, seed, &t);
        analyze(v, &d, 1, &rep, per);
        show("a chain of 1.06", &rep);
        print_message("  the drivetrain alone: %g (%s)\n", rep.cand[EV_EFFECT_DRIVETRAIN].value,
                      rep.bound_of[EV_EFFECT_DRIVETRAIN]);
        e = find(&rep, EV_EFFECT_DRIVETRAIN);
        if (e)
            assert_true(e->value <= 0.98 / (0.97 * 0.9) + 1e-9);
        t.wheel_eta = 0.97 * 0.9 * 1.10;
        measure(d, seed, &t);
        analyze(&mv, &d, 1, &rep, per);
        show("map car, a factor of 1.10", &rep);
        print_message("  the drivetrain alone: %g (%s)\n", rep.cand[EV_EFFECT_DRIVETRAIN].value,
                      rep.bound_of[EV_EFFECT_DRIVETRAIN]);
        e = find(&rep, EV_EFFECT_DRIVETRAIN);
        if (e)
            assert_true(e->value <= 0.98 / (0.97 * 0.96) + 1e-9);
        free(d);
    }
}

/* The candidates' BIC and the drives' intervals, by hand.
 * (BIC) Each effect alone is scored by the BIC on the fitting part: for the constant load of
 * rule 1 the test's own figure from the noise it drew (above); the analysis's candidate agrees
 * within 4 and a quarter of it (the analysis counts its blocks its own way and weighs them by
 * the lag-1 correlation of what is left, about 1 for white noise) on each of the 40 drives,
 * and with the sign: a load that is there lowers it.
 * (intervals) Pooled drives: each drive's interval is the spread of the OTHER drives' errors
 * (docs/residual.md): with 4 drives, 3 others, too few for the 80 % split-conformal rank
 * (ceil(0.8 x 4) = 4 > 3), so Student's t at 0.9 with 3 degrees of freedom (1.637744) on their
 * RMS, widened by sqrt(1 + 1/3); with 6 drives, 5 others: the ceil(0.8 x 6) = 5th smallest of
 * their |errors|, their largest. Worked here from the drives' reported errors. */
static double rms_others(const struct ev_loop_drive_report *per, size_t n, size_t d, int after)
{
    double ss = 0.0;
    for (size_t j = 0; j < n; j++)
        if (j != d) {
            double e = after ? per[j].after.energy_error_pct : per[j].before.energy_error_pct;
            ss += e * e;
        }
    return sqrt(ss / (double)(n - 1));
}

static double max_others(const struct ev_loop_drive_report *per, size_t n, size_t d, int after)
{
    double m = 0.0;
    for (size_t j = 0; j < n; j++)
        if (j != d) {
            double e = after ? per[j].after.energy_error_pct : per[j].before.energy_error_pct;
            m = fmax(m, fabs(e));
        }
    return m;
}

static void candidates_and_intervals(void **state)
{
    struct ev_vehicle *v = load_car(NULL);
    struct meas *d[6];
    struct ev_loop_report rep;
    struct ev_loop_drive_report per[6];
    (void)state;
    for (uint64_t seed = 1; seed <= 40; seed++) {
        struct truth t = {{0, 0}, {0.08, 0.08}, 0, 0, 0, 0, 1000.0};
        static double extra[N], rf[N / BLOCK];
        struct meas *m = calloc(1, sizeof(*m));
        double ahat = 0.0, s0 = 0.0, s1 = 0.0, bic;
        size_t nf;
        measure(m, seed, &t);
        for (size_t i = 0; i < N; i++)
            extra[i] = 80.0;
        nf = blocks_of(m, extra, 1, N_FIT, rf);
        for (size_t b = 0; b < nf; b++)
            ahat += rf[b] / (double)nf;
        for (size_t b = 0; b < nf; b++) {
            s0 += rf[b] * rf[b];
            s1 += (rf[b] - ahat) * (rf[b] - ahat);
        }
        bic = (double)nf * log(s1 / s0) + log((double)nf);
        analyze(v, &m, 1, &rep, per);
        assert_true(rep.cand[EV_EFFECT_ACCESSORY].fitted);
        if (!(fabs(rep.cand[EV_EFFECT_ACCESSORY].delta_bic - bic) < 4.0 + 0.25 * fabs(bic)))
            fail_msg("seed %d: the accessory's BIC %.2f, the test's %.2f", (int)seed,
                     rep.cand[EV_EFFECT_ACCESSORY].delta_bic, bic);
        free(m);
    }
    for (int i = 0; i < 6; i++) {
        struct truth t = {{250, 250}, {0, 0}, 0, 0, 0, 0, 100.0};
        d[i] = calloc(1, sizeof(*d[i]));
        measure(d[i], 20 + (uint64_t)i, &t);
    }
    analyze(v, d, 4, &rep, per);
    show("4 drives, 250 kg", &rep);
    assert_true(rep.leave_one_out);
    assert_int_equal(rep.interval_method, EV_INTERVAL_HELDOUT_DRIVES);
    for (size_t i = 0; i < 4; i++) {
        const double f = 1.637744 * sqrt(1.0 + 1.0 / 3.0);
        assert_near(per[i].energy_interval_pct, f * rms_others(per, 4, i, 1), 1e-4);
        assert_near(per[i].before_interval_pct, f * rms_others(per, 4, i, 0), 1e-4);
    }
    analyze(v, d, 6, &rep, per);
    show("6 drives, 250 kg", &rep);
    for (size_t i = 0; i < 6; i++) {
        assert_near(per[i].energy_interval_pct, max_others(per, 6, i, 1), 1e-9);
        assert_near(per[i].before_interval_pct, max_others(per, 6, i, 0), 1e-9);
    }
    for (int i = 0; i < 6; i++)
        free(d[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(weak_support_refused),       cmocka_unit_test(one_check_worse_refused),
        cmocka_unit_test(energy_worse_beside_a_load), cmocka_unit_test(few_drives_fall_back),
        cmocka_unit_test(switching_times_exact),      cmocka_unit_test(no_chain_over_100),
        cmocka_unit_test(candidates_and_intervals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
