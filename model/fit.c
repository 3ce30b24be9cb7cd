/* fit: bounded least squares (GSL), the coastdown fit (ch. 2) and the battery fit (ch. 3). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>

#include "fit.h"
#include "forces.h"
#include "units.h"

/* The solver works on free, unbounded u: x = mid + half tanh(u). */
struct bounded {
    const struct ev_fit_problem *pb;
    int free_idx[EV_FIT_MAX_PARAMS];
    int n_free;
    double *r; /* m */
};

static void to_x(const struct bounded *b, const gsl_vector *u, double *x)
{
    const struct ev_fit_problem *pb = b->pb;
    for (int j = 0; j < pb->p; j++)
        x[j] = pb->lo[j]; /* fixed ones: lo == hi */
    for (int k = 0; k < b->n_free; k++) {
        int j = b->free_idx[k];
        double mid = 0.5 * (pb->lo[j] + pb->hi[j]), half = 0.5 * (pb->hi[j] - pb->lo[j]);
        x[j] = mid + half * tanh(gsl_vector_get(u, (size_t)k));
    }
}

static int bounded_f(const gsl_vector *u, void *params, gsl_vector *f)
{
    struct bounded *b = params;
    double x[EV_FIT_MAX_PARAMS];

    to_x(b, u, x);
    if (b->pb->fn(x, b->r, b->pb->ctx) != 0)
        return GSL_EDOM;
    for (size_t i = 0; i < b->pb->m; i++) {
        if (!isfinite(b->r[i]))
            return GSL_EDOM;
        gsl_vector_set(f, i, b->r[i]);
    }
    return GSL_SUCCESS;
}

int ev_fit_least_squares(const struct ev_fit_problem *pb, struct ev_fit_result *res)
{
    struct bounded b;
    gsl_multifit_nlinear_fdf fdf;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    gsl_multifit_nlinear_workspace *ws = NULL;
    gsl_vector *u0 = NULL;
    gsl_matrix *cov = NULL;
    gsl_error_handler_t *old;
    int info = 0, rc = -1, status;

    memset(res, 0, sizeof(*res));
    if (pb->p < 1 || pb->p > EV_FIT_MAX_PARAMS || !pb->fn)
        return -1;
    memset(&b, 0, sizeof(b));
    b.pb = pb;
    for (int j = 0; j < pb->p; j++) {
        if (!(pb->hi[j] >= pb->lo[j]))
            return -1;
        if (pb->hi[j] > pb->lo[j])
            b.free_idx[b.n_free++] = j;
    }
    if (b.n_free == 0 || pb->m <= (size_t)b.n_free)
        return -1;
    b.r = malloc(pb->m * sizeof(double));
    u0 = gsl_vector_alloc((size_t)b.n_free);
    cov = gsl_matrix_alloc((size_t)b.n_free, (size_t)b.n_free);
    old = gsl_set_error_handler_off();
    if (!b.r || !u0 || !cov)
        goto out;
    for (int k = 0; k < b.n_free; k++) {
        int j = b.free_idx[k];
        double mid = 0.5 * (pb->lo[j] + pb->hi[j]), half = 0.5 * (pb->hi[j] - pb->lo[j]);
        double s = (pb->x0[j] - mid) / half;
        s = s > 0.999 ? 0.999 : s < -0.999 ? -0.999 : s;
        gsl_vector_set(u0, (size_t)k, atanh(s));
    }
    memset(&fdf, 0, sizeof(fdf));
    fdf.f = bounded_f;
    fdf.n = pb->m;
    fdf.p = (size_t)b.n_free;
    fdf.params = &b;
    fp.h_df = 1e-6;
    ws = gsl_multifit_nlinear_alloc(gsl_multifit_nlinear_trust, &fp, pb->m, (size_t)b.n_free);
    if (!ws || gsl_multifit_nlinear_init(u0, &fdf, ws) != GSL_SUCCESS)
        goto out;
    status = gsl_multifit_nlinear_driver(200, 1e-10, 1e-10, 1e-10, NULL, NULL, &info, ws);
    if (status != GSL_SUCCESS && status != GSL_EMAXITER && status != GSL_ENOPROG)
        goto out;
    {
        gsl_vector *u = gsl_multifit_nlinear_position(ws);
        gsl_vector *f = gsl_multifit_nlinear_residual(ws);
        double chi2, s2;
        to_x(&b, u, res->x);
        gsl_blas_ddot(f, f, &chi2);
        res->rms = sqrt(chi2 / (double)pb->m);
        s2 = chi2 / (double)(pb->m - (size_t)b.n_free);
        gsl_multifit_nlinear_covar(gsl_multifit_nlinear_jac(ws), 0.0, cov);
        for (int k = 0; k < b.n_free; k++) {
            int j = b.free_idx[k];
            double half = 0.5 * (pb->hi[j] - pb->lo[j]), t = tanh(gsl_vector_get(u, (size_t)k));
            res->se[j] = half * (1.0 - t * t) * sqrt(fabs(gsl_matrix_get(cov, (size_t)k, (size_t)k)) * s2);
            res->at_bound[j] = fabs(t) > 0.999;
        }
        res->iterations = (int)gsl_multifit_nlinear_niter(ws);
    }
    rc = 0;
out:
    gsl_multifit_nlinear_free(ws);
    gsl_vector_free(u0);
    gsl_matrix_free(cov);
    free(b.r);
    gsl_set_error_handler(old);
    return rc;
}

/* --- coastdown --- */

void ev_coast_simulate(const struct ev_coast_run *run, const struct ev_coast_coeffs *c,
                       double *v_model)
{
    double v;

    if (run->n == 0)
        return;
    v = run->v_mps[0];
    v_model[0] = v;
    for (size_t i = 1; i < run->n; i++) {
        double dt = run->t_s[i] - run->t_s[i - 1];
        double th = run->elev_m ? ev_road_angle_rad(run->elev_m[i - 1], run->elev_m[i],
                                                    run->v_mps[i - 1], run->v_mps[i], dt)
                                : 0.0;
        struct ev_airflow air = ev_airflow(v, run->wind_mps ? run->wind_mps[i - 1] : 0.0,
                                           run->wind_angle_rad ? run->wind_angle_rad[i - 1] : 0.0);
        double z = ev_normal_load_n(run->mass_kg, th, 0.0);
        double f = ev_force_drag_advanced_n(run->air_density_kg_m3, run->frontal_area_m2, c->a_d,
                                            c->b_d, 0.0, air) +
                   ev_force_rolling_grover_n(run->tire_pressure_kpa, z, c->a_rr, c->b_rr, c->d_rr,
                                             c->alpha, c->beta, v) +
                   ev_force_grade_n(run->mass_kg, th);
        v -= f / run->mass_kg * dt; /* ch. 2 Eq. 21, explicit Euler */
        if (v < 0.0)
            v = 0.0;
        v_model[i] = v;
    }
}

struct coast_ctx {
    const struct ev_coast_run *runs;
    int n_runs;
};

static int coast_residuals(const double *x, double *r, void *ctx)
{
    const struct coast_ctx *c = ctx;
    struct ev_coast_coeffs k = {x[0], x[1], x[2], x[3], x[4], x[5], x[6]};
    size_t off = 0;

    for (int j = 0; j < c->n_runs; j++) {
        const struct ev_coast_run *run = &c->runs[j];
        ev_coast_simulate(run, &k, r + off);
        for (size_t i = 0; i < run->n; i++)
            r[off + i] = run->v_mps[i] - r[off + i];
        off += run->n;
    }
    return 0;
}

int ev_coast_fit(const struct ev_coast_run *runs, int n_runs, struct ev_coast_coeffs *out,
                 struct ev_coast_coeffs *se, double *rms_mps)
{
    /* bounds: wide enough for any road vehicle, tight enough to keep the physics */
    static const double lo[7] = {0.05, -2.0, 1e-4, -0.05, -0.001, -1.0, 0.5};
    static const double hi[7] = {2.0, 2.0, 10.0, 0.05, 0.001, 0.5, 1.2};
    struct ev_fit_problem pb;
    struct ev_fit_result r1, r2;
    struct coast_ctx ctx = {runs, n_runs};
    size_t m = 0;

    for (int j = 0; j < n_runs; j++)
        m += runs[j].n;
    if (n_runs < 1 || m < 20)
        return -1;
    memset(&pb, 0, sizeof(pb));
    pb.p = 7;
    pb.m = m;
    pb.fn = coast_residuals;
    pb.ctx = &ctx;
    /* Stage 1 (ch. 2 section 3): constant drag and rolling coefficients, Grover's average
     * exponents held (alpha -0.3, beta 0.9), velocity terms off. */
    for (int j = 0; j < 7; j++) {
        pb.lo[j] = lo[j];
        pb.hi[j] = hi[j];
    }
    pb.lo[1] = pb.hi[1] = 0.0;
    pb.lo[3] = pb.hi[3] = 0.0;
    pb.lo[4] = pb.hi[4] = 0.0;
    pb.lo[5] = pb.hi[5] = -0.3;
    pb.lo[6] = pb.hi[6] = 0.9;
    pb.x0[0] = 0.35;
    pb.x0[2] = 0.1;
    if (ev_fit_least_squares(&pb, &r1) != 0)
        return -1;
    /* Stage 2: everything free, from stage 1. */
    for (int j = 0; j < 7; j++) {
        pb.lo[j] = lo[j];
        pb.hi[j] = hi[j];
    }
    pb.x0[0] = r1.x[0];
    pb.x0[1] = 0.05;
    pb.x0[2] = r1.x[2];
    pb.x0[3] = 0.002;
    pb.x0[4] = 0.00001;
    pb.x0[5] = -0.3;
    pb.x0[6] = 0.9;
    if (ev_fit_least_squares(&pb, &r2) != 0)
        return -1;
    *out = (struct ev_coast_coeffs){r2.x[0], r2.x[1], r2.x[2], r2.x[3], r2.x[4], r2.x[5], r2.x[6]};
    if (se)
        *se = (struct ev_coast_coeffs){r2.se[0], r2.se[1], r2.se[2], r2.se[3], r2.se[4], r2.se[5],
                                       r2.se[6]};
    if (rms_mps)
        *rms_mps = r2.rms;
    return 0;
}

int ev_coast_detect(const double *speed_mps, const double *current_a, size_t n,
                    double current_eps_a, double min_s, double dt_s, size_t (*seg)[2], int max)
{
    int found = 0;
    size_t start = 0;
    int in = 0;

    for (size_t i = 1; i <= n && found < max; i++) {
        int ok = i < n && fabs(current_a[i]) < current_eps_a && speed_mps[i] > 5.0 &&
                 speed_mps[i] <= speed_mps[i - 1] + 0.05;
        if (ok && !in) {
            start = i - 1;
            in = 1;
        } else if (!ok && in) {
            if ((double)(i - start) * dt_s >= min_s) {
                seg[found][0] = start;
                seg[found][1] = i;
                found++;
            }
            in = 0;
        }
    }
    return found;
}

/* --- battery --- */

struct bat_ctx {
    const struct ev_discharge_test *tests;
    int n_tests;
};

static double test_temp_k(const struct ev_discharge_test *t, size_t i)
{
    return (t->temperature_c ? t->temperature_c[i] : t->temperature_const_c) + EV_KELVIN_OFFSET;
}

static int bat_residuals(const double *x, double *r, void *ctx)
{
    const struct bat_ctx *c = ctx;
    double alpha = x[0], beta = x[1], q = x[2];
    size_t off = 0;

    for (int j = 0; j < c->n_tests; j++) {
        const struct ev_discharge_test *t = &c->tests[j];
        double q_end = 0.0, qc = 0.0, cr = 0.0;
        for (size_t i = 1; i < t->n; i++) {
            double dt = t->t_s[i] - t->t_s[i - 1], cur = t->current_a[i];
            if (cur > 0.0)
                q_end += cur * dt / 3600.0;
        }
        r[off] = 0.0;
        for (size_t i = 1; i < t->n; i++) {
            double dt = t->t_s[i] - t->t_s[i - 1], cur = t->current_a[i];
            if (cur > 0.0) {
                qc += cur * dt / 3600.0;
                /* ch. 3 Eq. 10 with gamma folded into q = C_r^0 / gamma */
                cr += pow(cur / EV_I_REF_A, alpha) * pow(EV_T_REF_K / test_temp_k(t, i), beta) *
                      dt / 3600.0;
            }
            r[off + i] = qc / q_end - cr / q; /* relative discharge: test - model */
        }
        off += t->n;
    }
    return 0;
}

int ev_battery_fit_tests(const struct ev_discharge_test *tests, int n_tests,
                         struct ev_battery_fit *out)
{
    struct ev_fit_problem pb;
    struct ev_fit_result r;
    struct bat_ctx ctx = {tests, n_tests};
    double tmin = 1e9, tmax = -1e9, qmean = 0.0, imin = 1e300, imax = 0.0;
    size_t m = 0;

    memset(out, 0, sizeof(*out));
    if (n_tests < 1)
        return -1;
    for (int j = 0; j < n_tests; j++) {
        const struct ev_discharge_test *t = &tests[j];
        double q = 0.0;
        if (t->n < 10)
            return -1;
        for (size_t i = 0; i < t->n; i++) {
            double tk = test_temp_k(t, i);
            tmin = fmin(tmin, tk);
            tmax = fmax(tmax, tk);
            if (i > 0 && t->current_a[i] > 0.0)
                q += t->current_a[i] * (t->t_s[i] - t->t_s[i - 1]) / 3600.0;
        }
        if (!(q > 0.0))
            return -1;
        {
            double i_mean = q / ((t->t_s[t->n - 1] - t->t_s[0]) / 3600.0);
            imin = fmin(imin, i_mean);
            imax = fmax(imax, i_mean);
        }
        qmean += q / n_tests;
        m += t->n;
    }
    memset(&pb, 0, sizeof(pb));
    pb.p = 3;
    pb.m = m;
    pb.fn = bat_residuals;
    pb.ctx = &ctx;
    out->alpha_fixed = imax < 1.2 * imin;
    pb.lo[0] = 1.0;
    pb.hi[0] = out->alpha_fixed ? 1.0 : 1.5; /* ch. 3: "cannot drop below 1.0 and is rarely
                                                 more than 1.5" */
    pb.x0[0] = out->alpha_fixed ? 1.0 : 1.03;
    out->beta_fixed = tmax - tmin < 2.0;
    pb.lo[1] = 0.0;
    pb.hi[1] = out->beta_fixed ? 0.0 : 10.0;
    pb.x0[1] = out->beta_fixed ? 0.0 : 0.5;
    pb.lo[2] = 0.3 * qmean;
    pb.hi[2] = 10.0 * qmean;
    pb.x0[2] = 1.2 * qmean;
    if (ev_fit_least_squares(&pb, &r) != 0)
        return -1;
    out->alpha = r.x[0];
    out->beta = r.x[1];
    out->cr0_over_gamma_ah = r.x[2];
    out->se_alpha = r.se[0];
    out->se_beta = r.se[1];
    out->se_cr0_over_gamma_ah = r.se[2];
    out->rms_dod = r.rms;
    return 0;
}
