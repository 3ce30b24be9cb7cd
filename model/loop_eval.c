/* loop_eval: the signatures at a point, and exact runs of the full model. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "loop.h"
#include "loop_int.h"
#include "residual.h"

/* Finite-difference steps of the linearisation, in each effect's unit. */
static const double step_of[NPE] = {1.0, 100.0, 1.0, 30.0, 0.05, -0.05, 0.1};

/* Observations y (measured - model at the effects eff, k of them) and the signatures J of
 * every drive there: one run per column, each effect nudged by its step. */
int loop_linearise(struct an *A, const struct ev_loop_effect *eff, int k)
{
    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        double *base = malloc(2 * (w->nobs ? w->nobs : 1) * sizeof(double)), *alt;
        struct ev_loop_effect e2[EV_LOOP_MAX_EFFECTS + 1];
        if (!base)
            return -1;
        alt = base + w->nobs;
        if (k == 0) {
            memcpy(base, w->obs0, w->nobs * sizeof(double));
        } else {
            if (loop_run(A->v, A->vv, w->m, w->sp, w->el, eff, k, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            loop_obs_of(w, w->p, w->s, base);
        }
        for (size_t j = 0; j < w->nobs; j++)
            w->y[j] = (w->meas[j] - base[j]) / w->sigma;
        for (int c = 0; c < NPE; c++) {
            int kk = k, found = -1;
            if (k > 0)
                memcpy(e2, eff, (size_t)k * sizeof(*eff));
            for (int j = 0; j < k; j++)
                if (e2[j].effect == c && !isfinite(e2[j].from_s) && !isfinite(e2[j].to_s))
                    found = j;
            if (found >= 0) {
                e2[found].value += step_of[c];
            } else {
                memset(&e2[kk], 0, sizeof(e2[kk]));
                e2[kk].effect = c;
                e2[kk].value = A->neutral[c] + step_of[c];
                e2[kk].from_s = e2[kk].to_s = (double)NAN;
                kk++;
            }
            if (loop_run(A->v, A->vv, w->m, w->sp, w->el, e2, kk, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            loop_obs_of(w, w->p, w->s, alt);
            for (size_t j = 0; j < w->nobs; j++)
                w->J[(size_t)c * w->nobs + j] = (alt[j] - base[j]) / step_of[c] / w->sigma;
        }
        free(base);
    }
    return 0;
}

/* Exact metrics of every drive for effects eff (per drive: eff_d[d], k each). */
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
        if (loop_run(A->v, A->vv, w->m, w->sp, w->el, eff_d[d], k_d[d], w->p, w->s) != 0)
            continue;
        memset(&one, 0, sizeof(one));
        loop_metrics_add(w, w->p, w->s, lo, w->n, &one);
        held->e_model += one.e_model;
        held->e_meas += one.e_meas;
        held->sse_p += one.sse_p;
        held->sse_s += one.sse_s;
        held->n_p += one.n_p;
        held->n_s += one.n_s;
        if (abs_err_kwh) /* each drive's held-out energy, not their sum: errors may cancel */
            *abs_err_kwh += fabs(one.e_model - one.e_meas);
        if (whole_d) {
            memset(&whole_d[d], 0, sizeof(whole_d[d]));
            loop_metrics_add(w, w->p, w->s, 0, w->n, &whole_d[d]);
        }
        if (held_block_sse) {
            double *o = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
            if (o) {
                loop_obs_of(w, w->p, w->s, o);
                for (size_t j = 0; j < w->nobs; j++)
                    if (A->lodo || w->part[j] == 1) {
                        double r = (w->meas[j] - o[j]) / w->sigma;
                        *held_block_sse += r * r;
                    }
                free(o);
            }
        }
    }
}

