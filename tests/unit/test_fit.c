/* test_fit: the calibration loops recover known coefficients: the coastdown fit from runs
 * generated with ch. 2 Table 3's coefficients, the battery fit from discharges generated with
 * ch. 3 Table 4's, and the battery fit on real Nissan Leaf cell discharges (ORNL). */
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

#include "fit.h"
#include "forces.h"
#include "units.h"

/* y = a x + b within bounds, then with b pinned at a bound. */
struct line_ctx {
    double x[20], y[20];
};

static int line_res(const double *p, double *r, void *ctx)
{
    const struct line_ctx *c = ctx;
    for (int i = 0; i < 20; i++)
        r[i] = c->y[i] - (p[0] * c->x[i] + p[1]);
    return 0;
}

static void bounded_least_squares(void **state)
{
    struct line_ctx c;
    struct ev_fit_problem pb = {0};
    struct ev_fit_result r;
    (void)state;
    for (int i = 0; i < 20; i++) {
        c.x[i] = i;
        c.y[i] = 2.5 * i + 1.0 + (i % 2 ? 0.01 : -0.01);
    }
    pb.p = 2;
    pb.m = 20;
    pb.fn = line_res;
    pb.ctx = &c;
    pb.lo[0] = -10;
    pb.hi[0] = 10;
    pb.lo[1] = -10;
    pb.hi[1] = 10;
    assert_int_equal(ev_fit_least_squares(&pb, &r), 0);
    assert_near(r.x[0], 2.5, 1e-3);
    assert_near(r.x[1], 1.0, 1e-2);
    assert_true(r.se[0] > 0.0 && r.se[0] < 0.01);
    /* a bound that excludes the optimum holds */
    pb.hi[1] = 0.5;
    assert_int_equal(ev_fit_least_squares(&pb, &r), 0);
    assert_true(r.x[1] <= 0.5);
    /* fixed parameter (lo == hi) */
    pb.lo[1] = pb.hi[1] = 1.0;
    assert_int_equal(ev_fit_least_squares(&pb, &r), 0);
    assert_near(r.x[1], 1.0, 0.0);
    assert_near(r.x[0], 2.5, 1e-3);
}

/* ch. 2: 4 loads (1622..1831 kg) x 4 tire pressures (138..345 kPa), coasting from 27 m/s to
 * under 10 m/s at 2 Hz (the DashDyno's rate), on a road with small elevation changes and a
 * steady light wind, speed noise 0.02 m/s: the fit recovers Table 3's coefficients. */
#define COAST_N 120
static void coastdown_recovers_table3(void **state)
{
    static const struct ev_coast_coeffs truth = {0.283, 0.0891, 0.119, 0.00388, 0.0000204,
                                                 -0.292, 0.895};
    static double t[16][COAST_N], v[16][COAST_N], e[16][COAST_N], w[16][COAST_N], wa[16][COAST_N];
    struct ev_coast_run runs[16];
    struct ev_coast_coeffs got, se;
    double rms;
    unsigned seed = 99;
    (void)state;
    for (int k = 0; k < 16; k++) {
        double mass = 1622.0 + (1831.0 - 1622.0) * (k / 4) / 3.0;
        double p = 138.0 + (345.0 - 138.0) * (k % 4) / 3.0;
        double vm[COAST_N];
        for (int i = 0; i < COAST_N; i++) {
            t[k][i] = 0.5 * i;
            e[k][i] = 300.0 + 0.8 * sin(0.02 * i + k);
            w[k][i] = (k % 2 ? 1.5 : -1.5); /* north and south runs in a 1.5 m/s wind */
            wa[k][i] = 0.0;
            v[k][i] = 27.0; /* placeholder for the grade of the first step */
        }
        runs[k] = (struct ev_coast_run){COAST_N, t[k], v[k], e[k], w[k], wa[k], mass, p, 1.225,
                                        0.85 * 1.3 * 1.8};
        /* the truth, integrated with its own speeds for the grade: iterate twice */
        for (int it = 0; it < 3; it++) {
            ev_coast_simulate(&runs[k], &truth, vm);
            memcpy(v[k], vm, sizeof(vm));
        }
        for (int i = 1; i < COAST_N; i++) {
            seed = seed * 1103515245u + 12345u;
            v[k][i] += 0.02 * (((double)(seed >> 16 & 0x7fff) / 32767.0) - 0.5) * 3.46;
        }
    }
    assert_true(v[0][COAST_N - 1] < 12.0);
    assert_int_equal(ev_coast_fit(runs, 16, &got, &se, &rms), 0);
    print_message("coastdown fit: a_d %.4f b_d %.4f a_rr %.4f b_rr %.5f d_rr %.7f alpha %.3f "
                  "beta %.3f, rms %.4f m/s\n",
                  got.a_d, got.b_d, got.a_rr, got.b_rr, got.d_rr, got.alpha, got.beta, rms);
    assert_true(rms < 0.03);
    /* The road load at the reference condition is what the data determine tightly; the
     * speed-linear terms of drag (b_d) and rolling (b_rr) trade off against each other, as
     * only the load and pressure dependence of rolling tells them apart. */
    for (double vv = 10.0; vv <= 27.0; vv += 8.5) {
        struct ev_airflow a = {vv, 0.0};
        double area = 0.85 * 1.3 * 1.8, z = 1700 * 9.81;
        double f_t = ev_force_drag_advanced_n(1.225, area, truth.a_d, truth.b_d, 0, a) +
                     ev_force_rolling_grover_n(207, z, truth.a_rr, truth.b_rr, truth.d_rr,
                                               truth.alpha, truth.beta, vv);
        double f_g = ev_force_drag_advanced_n(1.225, area, got.a_d, got.b_d, 0, a) +
                     ev_force_rolling_grover_n(207, z, got.a_rr, got.b_rr, got.d_rr, got.alpha,
                                               got.beta, vv);
        assert_true(fabs(f_g - f_t) / f_t < 0.02);
    }
    assert_near(got.a_d, truth.a_d, 0.02);
    assert_near(got.alpha, truth.alpha, 0.1);
    assert_near(got.beta, truth.beta, 0.1);
}

/* Segments with no current and falling speed inside a drive. */
static void coastdown_detection(void **state)
{
    double v[100], cur[100];
    size_t seg[4][2];
    (void)state;
    for (int i = 0; i < 100; i++) {
        v[i] = 20.0;
        cur[i] = 50.0;
    }
    for (int i = 30; i < 60; i++) {
        v[i] = 20.0 - 0.2 * (i - 30);
        cur[i] = 0.3;
    }
    assert_int_equal(ev_coast_detect(v, cur, 100, 1.0, 15.0, 1.0, seg, 4), 1);
    assert_int_equal((int)seg[0][0], 29);
    assert_int_equal((int)seg[0][1], 60);
    assert_int_equal(ev_coast_detect(v, cur, 100, 1.0, 40.0, 1.0, seg, 4), 0);
}

/* ch. 3's test matrix with Table 4's coefficients: 0.5C, 1C, 3C at chilled, room and hot
 * temperatures with self-heating, constant current until C_r^0 is used. */
static int make_test(double c_rate, double t0_c, double cap_ah, double alpha, double beta,
                     double gamma, double cr0_pct, double *t, double *i_a, double *temp, int max)
{
    double cr0 = cr0_pct / 100.0 * cap_ah, cr = 0.0, cur = c_rate * cap_ah, tc = t0_c;
    int n = 0;
    while (cr < cr0 && n < max) {
        t[n] = 2.0 * n;
        i_a[n] = cur;
        temp[n] = tc;
        if (n > 0)
            cr += gamma * pow(cur, alpha) * pow(EV_T_REF_K / (tc + EV_KELVIN_OFFSET), beta) * 2.0 / 3600.0;
        tc += 0.0004 * c_rate * c_rate; /* self-heating */
        n++;
    }
    return n;
}

static void battery_recovers_table4(void **state)
{
    /* CALB and Kokam from ch. 3 Table 4 */
    static const struct {
        double cap, alpha, beta, gamma, cr0;
    } cells[] = {{100, 1.0269, 0.3072, 1.0032, 119.80}, {60, 1.0486, 2.9988, 1.0259, 127.33}};
    static double t[9][12000], cur[9][12000], temp[9][12000];
    (void)state;
    for (int c = 0; c < 2; c++) {
        struct ev_discharge_test tests[9];
        struct ev_battery_fit f;
        int k = 0;
        for (int ri = 0; ri < 3; ri++)
            for (int ti = 0; ti < 3; ti++, k++) {
                double rates[3] = {0.5, 1.0, 3.0}, temps[3] = {-20.0, 25.0, 39.0};
                int n = make_test(rates[ri], temps[ti], cells[c].cap, cells[c].alpha, cells[c].beta,
                                  cells[c].gamma, cells[c].cr0, t[k], cur[k], temp[k], 12000);
                tests[k] = (struct ev_discharge_test){(size_t)n, t[k], cur[k], temp[k], 0.0};
            }
        assert_int_equal(ev_battery_fit_tests(tests, 9, &f), 0);
        assert_false(f.beta_fixed);
        assert_near(f.alpha, cells[c].alpha, 0.002);
        assert_near(f.beta, cells[c].beta, 0.01 * cells[c].beta + 0.005);
        /* with gamma fixed at Table 4's value, C_r^0 comes back */
        assert_near(f.cr0_over_gamma_ah * cells[c].gamma / cells[c].cap * 100.0, cells[c].cr0, 0.5);
    }
}

/* Real cells: the 2013 Nissan Leaf cell's 1C, 2C and 3C discharges to 3.0 V at room
 * temperature (ORNL, tests/data/battery/README.md); 30.34, 29.97 and 28.72 Ah delivered.
 * The fitted alpha must lie in ch. 3's physical range, and the model must reproduce each
 * test's delivered capacity within 2 % (one alpha cannot do better: the three capacities are
 * not a power law of the current, their log-log slope is -0.018 from 1C to 2C and -0.105
 * from 2C to 3C). */
static int read_leaf(const char *path, double *t, double *cur, int max)
{
    FILE *f = fopen(path, "r");
    char line[256];
    int n = 0;
    if (!f)
        return -1;
    while (fgets(line, sizeof(line), f) && n < max) {
        double ts, c;
        if (sscanf(line, "%lf,%lf", &ts, &c) == 2) {
            t[n] = ts;
            cur[n] = c;
            n++;
        }
    }
    fclose(f);
    return n;
}

static void battery_fit_on_nissan_leaf(void **state)
{
    static double t[3][4000], cur[3][4000];
    const char *names[3] = {"leaf_1c.csv", "leaf_2c.csv", "leaf_3c.csv"};
    const double delivered[3] = {30.34, 29.97, 28.72};
    struct ev_discharge_test tests[3];
    struct ev_battery_fit f;
    (void)state;
    for (int k = 0; k < 3; k++) {
        char path[512];
        int n;
        snprintf(path, sizeof(path), "%s/battery/%s", TEST_DATA_DIR, names[k]);
        n = read_leaf(path, t[k], cur[k], 4000);
        assert_true(n > 50);
        tests[k] = (struct ev_discharge_test){(size_t)n, t[k], cur[k], NULL, 25.0};
    }
    assert_int_equal(ev_battery_fit_tests(tests, 3, &f), 0);
    print_message("Nissan Leaf cell: alpha %.4f +- %.4f, C_r^0/gamma %.2f Ah, rms DOD %.4f\n",
                  f.alpha, f.se_alpha, f.cr0_over_gamma_ah, f.rms_dod);
    assert_true(f.beta_fixed);
    assert_true(f.alpha > 1.0 && f.alpha < 1.1);
    for (int k = 0; k < 3; k++) {
        double i_mean = 0.0, predicted;
        for (size_t i = 0; i < tests[k].n; i++)
            i_mean += cur[k][i] / (double)tests[k].n;
        /* constant current I empties C_r^0 / gamma in t = q / I^alpha: delivers q I^(1-alpha) */
        predicted = f.cr0_over_gamma_ah / pow(i_mean, f.alpha - 1.0);
        print_message("  %.1f A: predicted %.2f Ah, delivered %.2f Ah\n", i_mean, predicted,
                      delivered[k]);
        assert_true(fabs(predicted - delivered[k]) / delivered[k] < 0.02);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bounded_least_squares),
        cmocka_unit_test(coastdown_recovers_table3),
        cmocka_unit_test(coastdown_detection),
        cmocka_unit_test(battery_recovers_table4),
        cmocka_unit_test(battery_fit_on_nissan_leaf),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
