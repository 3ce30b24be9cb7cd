/* loop_eval: the signatures at a point, exact runs of the full model, the report's figures. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "loop.h"
#include "loop_int.h"
#include "residual.h"

/* Finite-difference steps of the linearisation, in each column's unit (CL: kW/K). */
static const double step_of[NPE] = {1.0, 100.0, 1.0, 30.0, 0.05, -0.05, 0.1, 0.05};

/* Observations y (measured - model at the effects eff, k of them, and each drive's own wind
 * wind[d] when wind is not NULL) and the signatures J of every drive there: one run per
 * column of cols (a bit per column; the others keep their signatures), each effect nudged by
 * its step (a column without a signature on the drive, the climate's without temperatures,
 * is 0 and not run). The declared point (k = 0, no wind) is linearised once per analysis
 * and kept (y0, J0): later calls there copy it instead of running again. */
int loop_linearise(struct an *A, const struct ev_loop_effect *eff0, int k0, const double *wind,
                   unsigned cols)
{
    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        double *base, *alt;
        struct ev_loop_effect e2[EV_LOOP_MAX_EFFECTS + 2], eff[EV_LOOP_MAX_EFFECTS + 1];
        int k = k0;
        if (k0 > 0)
            memcpy(eff, eff0, (size_t)k0 * sizeof(*eff));
        if (wind && wind[d] != 0.0) { /* the drive's own wind, as one more effect */
            memset(&eff[k], 0, sizeof(eff[k]));
            eff[k].effect = EV_EFFECT_HEADWIND;
            eff[k].value = wind[d];
            eff[k].from_s = eff[k].to_s = (double)NAN;
            k++;
        }
        if (k0 == 0 && !wind && A->lin0) {
            memcpy(w->y, w->y0, w->nobs * sizeof(double));
            memcpy(w->J, w->J0, (size_t)NCOL * w->nobs * sizeof(double));
            continue;
        }
        base = malloc(2 * (w->nobs ? w->nobs : 1) * sizeof(double));
        if (!base)
            return -1;
        alt = base + w->nobs;
        if (k == 0) {
            memcpy(base, w->obs0, w->nobs * sizeof(double));
        } else {
            if (loop_run(A->v, A->vv, w->m, w->sp, w->el, w->dT, eff, k, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            loop_obs_of(w, w->p, w->s, base);
        }
        for (size_t j = 0; j < w->nobs; j++)
            w->y[j] = (w->meas[j] - base[j]) / w->sigma;
        for (int c = 0; c < NPE; c++) {
            int kk = k, found = -1, e = loop_effect_of(c);
            if (!(cols & (1u << c)))
                continue;
            if (c == CL && !w->dT) { /* no temperatures: no climate signature */
                memset(w->J + (size_t)c * w->nobs, 0, w->nobs * sizeof(double));
                continue;
            }
            if (k > 0)
                memcpy(e2, eff, (size_t)k * sizeof(*eff));
            for (int j = 0; j < k; j++)
                if (e2[j].effect == e && !isfinite(e2[j].from_s) && !isfinite(e2[j].to_s))
                    found = j;
            if (found >= 0) {
                e2[found].value += step_of[c];
            } else {
                memset(&e2[kk], 0, sizeof(e2[kk]));
                e2[kk].effect = e;
                e2[kk].value = A->neutral[c] + step_of[c];
                e2[kk].from_s = e2[kk].to_s = (double)NAN;
                kk++;
            }
            if (loop_run(A->v, A->vv, w->m, w->sp, w->el, w->dT, e2, kk, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            loop_obs_of(w, w->p, w->s, alt);
            for (size_t j = 0; j < w->nobs; j++)
                w->J[(size_t)c * w->nobs + j] = (alt[j] - base[j]) / step_of[c] / w->sigma;
        }
        if (k0 == 0 && !wind && cols == LOOP_ALL_COLS) {
            memcpy(w->y0, w->y, w->nobs * sizeof(double));
            memcpy(w->J0, w->J, (size_t)NCOL * w->nobs * sizeof(double));
        }
        free(base);
    }
    if (k0 == 0 && !wind && cols == LOOP_ALL_COLS)
        A->lin0 = 1;
    return 0;
}

/* Exact metrics of every drive for effects eff (per drive: eff_d[d], k each). With the drives'
 * own winds allowed (A->dw_ok), the held-out blocks and energy of each drive are taken after
 * its own wind, fitted on its blocks through the declared wind signature (the guard rails
 * judge the car's properties, not a day's wind); the figures in held and whole_d are the
 * runs' as they are, a prediction without that wind. */
void loop_exact_metrics(struct an *A, struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS],
                        const int *k_d, struct acc_m *held, struct acc_m *whole_d,
                        double *held_block_sse, double *abs_err_kwh)
{
    memset(held, 0, sizeof(*held));
    if (held_block_sse)
        *held_block_sse = 0.0;
    if (abs_err_kwh)
        *abs_err_kwh = 0.0;
    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        size_t lo = A->lodo ? 0 : w->n_fit;
        struct acc_m one;
        const double *p = w->p0, *soc = w->s0; /* the declared run is kept: not run again */
        if (k_d[d] > 0) {
            if (loop_run(A->v, A->vv, w->m, w->sp, w->el, w->dT, eff_d[d], k_d[d], w->p,
                         w->s) != 0)
                continue;
            p = w->p;
            soc = w->s;
        }
        memset(&one, 0, sizeof(one));
        loop_metrics_add(w, p, soc, lo, w->n, &one);
        held->e_model += one.e_model;
        held->e_meas += one.e_meas;
        held->sse_p += one.sse_p;
        held->sse_s += one.sse_s;
        held->n_p += one.n_p;
        held->n_s += one.n_s;
        if (whole_d) {
            memset(&whole_d[d], 0, sizeof(whole_d[d]));
            loop_metrics_add(w, p, soc, 0, w->n, &whole_d[d]);
        }
        if (held_block_sse || abs_err_kwh) {
            double *o = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
            double sse = 0.0, suu = 0.0, sur = 0.0, de = 0.0, wd = 0.0;
            const double *u = A->dw_ok && A->lin0 ? w->J0 + (size_t)HW * w->nobs : NULL;
            if (o) {
                loop_obs_of(w, p, soc, o);
                for (size_t j = 0; j < w->nobs; j++)
                    if (A->lodo || w->part[j] == 1) {
                        double r = (w->meas[j] - o[j]) / w->sigma;
                        sse += r * r;
                        if (u) {
                            suu += u[j] * u[j];
                            sur += u[j] * r;
                            de += u[j] * w->sigma * (double)(w->hi[j] - w->lo[j]) *
                                  w->m->d.dt_s / 3600.0; /* kWh per m/s */
                        }
                    }
                free(o);
            }
            if (suu > 0.0) { /* the drive's own wind: out of the blocks and the energy */
                wd = sur / suu;
                sse -= sur * sur / suu;
            }
            if (held_block_sse)
                *held_block_sse += sse;
            if (abs_err_kwh) /* each drive's held-out energy, not their sum: errors may cancel */
                *abs_err_kwh += fabs(one.e_model + wd * de - one.e_meas);
        }
    }
}

/* The declared model's residual over every drive with power: its mean and spread, and its
 * correlation with the signals of the first drive (none on a SOC-only one). */
void loop_residual_report(const struct an *A, struct ev_loop_report *rep)
{
    double sum = 0, sum2 = 0, cnt = 0;
    for (size_t d = 0; d < A->nd; d++) {
        const struct dw *w = &A->w[d];
        if (w->soc_only)
            continue;
        for (size_t i = 1; i < w->n; i++)
            if (isfinite(w->p0[i]) && isfinite(w->m->d.power_w[i])) {
                double r = (w->m->d.power_w[i] - w->p0[i]) / 1000.0;
                sum += r;
                sum2 += r * r;
                cnt += 1.0;
            }
    }
    rep->residual_mean_kw = cnt > 0 ? sum / cnt : (double)NAN;
    rep->residual_sd_kw = cnt > 1 ? sqrt(fmax(0.0, sum2 / cnt - (sum / cnt) * (sum / cnt)))
                                  : (double)NAN;
    if (!A->w[0].soc_only) {
        const struct dw *w = &A->w[0];
        size_t n = w->n;
        double *sig = malloc((size_t)(EV_SIG_COUNT + 1) * n * sizeof(double)), *r;
        if (sig) {
            r = sig + (size_t)EV_SIG_COUNT * n;
            for (size_t i = 0; i < n; i++)
                r[i] = isfinite(w->p0[i]) && isfinite(w->m->d.power_w[i])
                           ? (w->m->d.power_w[i] - w->p0[i]) / 1000.0 : 0.0;
            ev_residual_signals(&w->m->d, w->sp, w->el, sig);
            for (int s = 0; s < EV_SIG_COUNT; s++)
                rep->corr[s] = ev_pearson(r, sig + (size_t)s * n, 1, n);
            free(sig);
        }
    } else {
        for (int s = 0; s < EV_SIG_COUNT; s++)
            rep->corr[s] = (double)NAN;
    }
}

/* Each effect alone: the candidates (the contract's list), each scored on the held-out
 * parts by exact runs (with 3+ drives, each drive at the others' fit). eff_d and k_d are
 * the caller's work arrays (nd entries); k_d is left all 0. */
void loop_candidates(struct an *A, struct ev_loop_report *rep,
                     struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS], int *k_d)
{
    struct cand_set none;
    memset(&none, 0, sizeof(none));
    loop_sw_fill(A, 0, 0);
    loop_neq_build(A);
    loop_score(A, &none);
    for (int col = 0; col < NPE; col++) {
        int e = loop_effect_of(col);
        struct ev_candidate *c = &rep->cand[e];
        struct cand_set t;
        double inv[1], s2;
        struct acc_m h;
        memset(&t, 0, sizeof(t));
        t.k = 1;
        t.cols[0] = col;
        t.params = 1;
        if (!A->usable[col] || loop_score(A, &t) != 0 ||
            loop_neq_fit(&A->fit_all, t.cols, 1, t.theta, &s2, inv) != 0)
            continue;
        c->fitted = 1;
        c->value = loop_value_of(A, col, t.theta[0]);
        s2 = t.sse_fit / (double)(A->fit_all.n > 2 ? A->fit_all.n - 1 : 1);
        c->stderr_value = sqrt(inv[0] * s2 * (double)A->fit_all.n / t.n_eff);
        c->delta_bic = loop_dbic(&t, &none);
        c->explained = none.sse_fit > 0.0 ? 1.0 - t.sse_fit / none.sse_fit : 0.0;
        for (size_t d = 0; d < A->nd; d++) {
            double th = t.theta[0];
            if (A->lodo) {
                struct neq rest;
                double s;
                loop_neq_sum(&rest, &A->fit_all, &A->fit[d], -1.0);
                if (loop_neq_fit(&rest, t.cols, 1, &th, &s, NULL) != 0)
                    th = t.theta[0];
            }
            memset(&eff_d[d][0], 0, sizeof(eff_d[d][0]));
            eff_d[d][0].effect = e;
            eff_d[d][0].value = loop_value_of(A, col, th);
            eff_d[d][0].from_s = eff_d[d][0].to_s = (double)NAN;
            k_d[d] = 1;
        }
        loop_exact_metrics(A, eff_d, k_d, &h, NULL, NULL, NULL);
        {
            struct ev_loop_metrics mm = loop_metrics_of(&h);
            c->heldout_energy_error_pct = mm.energy_error_pct;
            c->heldout_power_rmse_kw = mm.power_rmse_kw;
            c->heldout_soc_rmse_pct = mm.soc_rmse_pct;
        }
        c->significant = c->delta_bic < -A->o->bic_threshold &&
                         sqrt(t.sse_held) < (1.0 - A->o->min_improvement) * sqrt(none.sse_held) &&
                         loop_physical(A, &t);
        if (!loop_physical(A, &t))
            loop_bound_text(A, col, c->value, rep->bound_of[e], sizeof(rep->bound_of[e]));
    }
    for (size_t d = 0; d < A->nd; d++)
        k_d[d] = 0;
}
