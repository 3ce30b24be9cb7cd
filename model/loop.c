/* loop: the entry, ev_loop_analyze; its defaults; ev_loop_apply (see loop.h). */
/* Its parts: loop_obs.c (runs, observations), loop_fit.c (normal equations, scores),
 * loop_select.c (selection), loop_guard.c (guard rails), loop_eval.c (exact runs). */
#include <math.h>
#include <stdio.h> /* snprintf, for the reason text */
#include <stdlib.h>
#include <string.h>

#include "battery.h"
#include "grade.h"
#include "loop.h"
#include "loop_int.h"
#include "residual.h"
#include "sim.h"

#define MIN_S 120.0 /* seconds of measured drive */

void ev_loop_defaults(struct ev_loop_opts *o)
{
    o->heldout_frac = 0.3;
    o->block_s = 10.0;
    o->soc_window_s = 120.0;
    o->bic_threshold = 10.0;
    o->min_improvement = 0.02;
    o->collinear = 0.95;
    o->max_effects = 3;
    o->switching = 1;
    o->effects = 0;
}

int ev_loop_analyze(const struct ev_vehicle *v, const struct ev_meas *drives, size_t nd,
                    const struct ev_loop_opts *o, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per)
{
    struct an A;
    struct cand_set chosen;
    struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS] = NULL;
    int *k_d = NULL, rc = -1, too_few = 0;
    struct acc_m held0, held1, *whole0 = NULL, *whole1 = NULL;
    double v_sum = 0.0, v_n = 0.0, blk0 = 0.0, blk1 = 0.0, abs0 = 0.0, abs1 = 0.0, cap_factor;
    struct ev_derived d0;

    memset(rep, 0, sizeof(*rep));
    memset(&A, 0, sizeof(A));
    rep->chosen = EV_EFFECT_NONE;
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        rep->cand[e].effect = e;
        rep->cand[e].heldout_soc_rmse_pct = (double)NAN;
    }
    if (nd < 1 || nd > 1000 || ev_derive(v, &d0) != 0)
        return -1;
    A.v = v;
    A.o = o;
    A.nd = nd;
    A.lodo = nd >= 3;
    A.vv = malloc(sizeof(*A.vv));
    A.w = calloc(nd, sizeof(*A.w));
    A.fit = calloc(nd, sizeof(*A.fit));
    A.held = calloc(nd, sizeof(*A.held));
    eff_d = calloc(nd, sizeof(*eff_d));
    k_d = calloc(nd, sizeof(*k_d));
    whole0 = calloc(nd, sizeof(*whole0));
    whole1 = calloc(nd, sizeof(*whole1));
    if (!A.vv || !A.w || !A.fit || !A.held || !eff_d || !k_d || !whole0 || !whole1)
        goto out;
    for (int e = 0; e < NPE; e++)
        A.neutral[e] = e == EV_EFFECT_REGEN ? v->motor.regen_ratio : ev_effect_info(e)->neutral;
    rep->n_drives = nd;
    rep->leave_one_out = A.lodo;

    /* each drive: the road, the declared run, its observations */
    for (size_t d = 0; d < nd; d++) {
        struct dw *w = &A.w[d];
        const struct ev_meas *m = &drives[d];
        size_t n = m->d.n;
        w->m = m;
        w->n = n;
        if (!m->d.speed_mps || !m->d.elevation_m || !(m->d.dt_s > 0.0) || n < 2)
            goto out;
        for (size_t i = 0; i < n; i++)
            if (loop_is_valid(m, i)) {
                w->n_meas++;
                if (m->d.speed_mps[i] > 0.5) {
                    v_sum += m->d.speed_mps[i];
                    v_n += 1.0;
                }
            }
        if ((double)w->n_meas * m->d.dt_s < MIN_S || (!m->d.power_w && !m->d.soc))
            goto out;
        w->soc_only = !m->d.power_w;
        w->n_fit = (size_t)((double)n * (1.0 - o->heldout_frac));
        w->e_ref_kwh = ev_pack_energy_kwh(&v->pack) *
                       (v->pack.capacity_factor > 0.0 ? v->pack.capacity_factor : 1.0);
        w->sp = malloc(6 * n * sizeof(double));
        if (!w->sp || loop_prepare(m, w->sp, w->sp + n) != 0)
            goto out;
        w->el = w->sp + n;
        w->p0 = w->el + n;
        w->s0 = w->p0 + n;
        w->p = w->s0 + n;
        w->s = w->p + n;
        rep->grade_clamped += ev_grade_clamped(w->sp, w->el, n, m->d.dt_s);
        if (loop_make_obs(w, o, !A.lodo) != 0)
            goto out;
        w->y = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
        w->J = malloc((size_t)NCOL * (w->nobs ? w->nobs : 1) * sizeof(double));
        if (!w->y || !w->J)
            goto out;
        rep->n_samples += w->n_meas;
        per[d].samples = w->n_meas;
        per[d].soc_only = w->soc_only;
    }
    rep->soc_only = 1;
    for (size_t d = 0; d < nd; d++)
        rep->soc_only &= A.w[d].soc_only;
    A.sw_col = calloc(A.w[0].nobs ? A.w[0].nobs : 1, sizeof(double));
    if (!A.sw_col)
        goto out;
    loop_bounds(&A, v_n > 0 ? v_sum / v_n : 10.0);
    if (loop_declare(&A) != 0 || loop_linearise(&A, NULL, 0) != 0)
        goto out;
    {
        /* too few observations to fit anything: the figures before, and why nothing more */
        size_t nfit = 0;
        for (size_t d = 0; d < nd; d++)
            for (size_t k = 0; k < A.w[d].nobs; k++)
                nfit += A.w[d].part[k] == 0;
        if (nfit < (rep->soc_only ? 4u : 10u)) {
            snprintf(rep->reason, sizeof(rep->reason),
                     "too few %s to fit an effect (%zu in the fitting part; %s)",
                     rep->soc_only ? "SOC windows" : "power blocks", nfit,
                     rep->soc_only ? "the SOC must step at least 4 times, 120 s apart"
                                   : "10 blocks of 10 s are needed");
            too_few = 1;
        }
    }
    loop_neq_build(&A);
    /* an effect needs a signature (no regen without braking) and a place in the vocabulary */
    for (int e = 0; e < NPE; e++)
        A.usable[e] = A.fit_all.G[e][e] > 1e-9 * (A.fit_all.yy + 1.0) &&
                      (!o->effects || (o->effects & (1u << e)));
    A.usable[SW] = !o->effects || (o->effects & (1u << EV_EFFECT_ACCESSORY));

    /* the declared model's residual: statistics and held-out figures */
    {
        double sum = 0, sum2 = 0, cnt = 0;
        for (size_t d = 0; d < nd; d++) {
            const struct dw *w = &A.w[d];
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
        if (!A.w[0].soc_only) {
            const struct dw *w = &A.w[0];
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
    loop_exact_metrics(&A, eff_d, k_d, &held0, whole0, &blk0, &abs0);
    rep->before = loop_metrics_of(&held0);
    for (size_t d = 0; d < nd; d++) {
        per[d].before = loop_metrics_of(&whole0[d]);
        per[d].energy_measured_kwh = whole0[d].e_meas;
        per[d].energy_model_kwh = whole0[d].e_model;
        per[d].heldout = 0;
        for (size_t i = A.lodo ? 0 : A.w[d].n_fit; i < A.w[d].n; i++)
            per[d].heldout += loop_is_valid(A.w[d].m, i);
        rep->n_heldout += per[d].heldout;
    }
    rep->n_fit = A.lodo ? rep->n_samples : rep->n_samples - rep->n_heldout;
    if (too_few) {
        rep->after = rep->before;
        for (size_t d = 0; d < nd; d++)
            per[d].after = per[d].before;
        rc = 0;
        goto out;
    }

    /* each effect alone: the candidates (the contract's list) */
    {
        struct cand_set none;
        memset(&none, 0, sizeof(none));
        loop_sw_fill(&A, 0, 0);
        loop_neq_build(&A);
        loop_score(&A, &none);
        for (int e = 0; e < NPE; e++) {
            struct ev_candidate *c = &rep->cand[e];
            struct cand_set t;
            double inv[1], s2;
            struct acc_m h;
            memset(&t, 0, sizeof(t));
            t.k = 1;
            t.cols[0] = e;
            t.params = 1;
            if (!A.usable[e] || loop_score(&A, &t) != 0 ||
                loop_neq_fit(&A.fit_all, t.cols, 1, t.theta, &s2, inv) != 0)
                continue;
            c->fitted = 1;
            c->value = loop_value_of(&A, e, t.theta[0]);
            s2 = t.sse_fit / (double)(A.fit_all.n > 2 ? A.fit_all.n - 1 : 1);
            c->stderr_value = sqrt(inv[0] * s2 * (double)A.fit_all.n / t.n_eff);
            c->delta_bic = loop_dbic(&t, &none);
            c->explained = none.sse_fit > 0.0 ? 1.0 - t.sse_fit / none.sse_fit : 0.0;
            for (size_t d = 0; d < nd; d++) {
                double th = t.theta[0];
                if (A.lodo) {
                    struct neq rest;
                    double s;
                    loop_neq_sum(&rest, &A.fit_all, &A.fit[d], -1.0);
                    if (loop_neq_fit(&rest, t.cols, 1, &th, &s, NULL) != 0)
                        th = t.theta[0];
                }
                memset(&eff_d[d][0], 0, sizeof(eff_d[d][0]));
                eff_d[d][0].effect = e;
                eff_d[d][0].value = loop_value_of(&A, e, th);
                eff_d[d][0].from_s = eff_d[d][0].to_s = (double)NAN;
                k_d[d] = 1;
            }
            loop_exact_metrics(&A, eff_d, k_d, &h, NULL, NULL, NULL);
            {
                struct ev_loop_metrics mm = loop_metrics_of(&h);
                c->heldout_energy_error_pct = mm.energy_error_pct;
                c->heldout_power_rmse_kw = mm.power_rmse_kw;
                c->heldout_soc_rmse_pct = mm.soc_rmse_pct;
            }
            c->significant = c->delta_bic < -o->bic_threshold &&
                             sqrt(t.sse_held) < (1.0 - o->min_improvement) * sqrt(none.sse_held) &&
                             loop_physical(&A, &t);
        }
        for (size_t d = 0; d < nd; d++)
            k_d[d] = 0;
    }
    cap_factor = (double)NAN;
    if (!o->effects || (o->effects & (1u << EV_EFFECT_CAPACITY)))
        loop_capacity_candidate(&A, &rep->cand[EV_EFFECT_CAPACITY], &cap_factor);
    if (rep->cand[EV_EFFECT_CAPACITY].fitted) {
        rep->cand[EV_EFFECT_CAPACITY].heldout_energy_error_pct = rep->before.energy_error_pct;
        rep->cand[EV_EFFECT_CAPACITY].heldout_power_rmse_kw = rep->before.power_rmse_kw;
    }

    /* the joint selection */
    loop_select_set(&A, &chosen, rep->reason, sizeof(rep->reason));
    if (chosen.k > 0) {
        struct ev_loop_effect eff[EV_LOOP_MAX_EFFECTS];
        double lin[MAX_SET], shift[MAX_SET] = {0};
        int k = loop_set_effects(&A, &chosen, chosen.theta, eff);
        memcpy(lin, chosen.theta, sizeof(lin));
        /* Gauss-Newton on the full model: relinearise at the estimate twice */
        for (int it = 0; it < 2; it++) {
            struct cand_set t = chosen;
            double th[MAX_SET], sse;
            if (loop_linearise(&A, eff, k) != 0)
                break;
            if (loop_has_col(&chosen, SW))
                loop_sw_fill(&A, chosen.sw_lo, chosen.sw_hi);
            loop_neq_build(&A);
            if (loop_neq_fit(&A.fit_all, t.cols, t.k, th, &sse, NULL) != 0)
                break;
            for (int i = 0; i < k; i++) {
                eff[i].value += th[i];
                chosen.theta[i] += th[i];
            }
        }
        for (int i = 0; i < k; i++)
            shift[i] = chosen.theta[i] - lin[i];
        /* back to the declared linearisation for the standard errors and the folds */
        loop_linearise(&A, NULL, 0);
        if (loop_has_col(&chosen, SW))
            loop_sw_fill(&A, chosen.sw_lo, chosen.sw_hi);
        loop_neq_build(&A);
        {
            double inv[MAX_SET * MAX_SET], th[MAX_SET], sse, s2, ratio;
            struct cand_set t = chosen;
            loop_score(&A, &t);
            ratio = (double)A.fit_all.n / t.n_eff;
            if (loop_neq_fit(&A.fit_all, t.cols, t.k, th, &sse, inv) == 0) {
                s2 = sse / (double)(A.fit_all.n > (size_t)k ? A.fit_all.n - (size_t)k : 1);
                for (int i = 0; i < k; i++)
                    eff[i].plus_minus = sqrt(fmax(0.0, inv[i * k + i] * s2 * ratio));
            }
            /* what each effect saves: the set without it */
            for (int i = 0; i < k; i++) {
                struct cand_set r;
                memset(&r, 0, sizeof(r));
                for (int j = 0; j < k; j++)
                    if (j != i)
                        r.cols[r.k++] = chosen.cols[j];
                r.params = chosen.params - (chosen.cols[i] == SW ? chosen.params - r.k : 1);
                if (loop_score(&A, &r) == 0)
                    eff[i].delta_bic = -loop_dbic(&t, &r);
            }
        }
        /* guard: still physical after the refinement */
        {
            struct cand_set t = chosen;
            if (!loop_physical(&A, &t)) {
                for (int i = 0; i < k; i++) /* fall back to the linear values */
                    eff[i].value = loop_value_of(&A, chosen.cols[i], lin[i]);
            }
        }
        /* ambiguity: a left-out effect whose signature is nearly the chosen one's */
        for (int i = 0; i < k; i++) {
            int col = chosen.cols[i], best = EV_EFFECT_NONE;
            double bc = 0.0;
            for (int e = 0; e < NPE; e++) {
                double c;
                if (e == col || loop_has_col(&chosen, e) || !A.usable[e])
                    continue;
                c = fabs(loop_cosine(&A.fit_all, col, e));
                if (c >= o->collinear && c > bc) {
                    bc = c;
                    best = e;
                }
            }
            if (best == EV_EFFECT_NONE && k == 1 && col != SW) {
                /* or a runner-up alone that explains nearly as much */
                for (int e = 0; e < NPE; e++)
                    if (e != col && rep->cand[e].significant &&
                        rep->cand[e].explained >= 0.9 * rep->cand[col].explained &&
                        (best == EV_EFFECT_NONE || rep->cand[e].delta_bic < rep->cand[best].delta_bic))
                        best = e;
            }
            eff[i].ambiguous_with = best;
        }
        /* the strongest first (the set's columns and shifts move with their effects) */
        for (int i = 0; i < k; i++)
            for (int j = i + 1; j < k; j++)
                if (eff[j].delta_bic > eff[i].delta_bic) {
                    struct ev_loop_effect t = eff[i];
                    int c = chosen.cols[i];
                    double sh = shift[i];
                    eff[i] = eff[j];
                    eff[j] = t;
                    chosen.cols[i] = chosen.cols[j];
                    chosen.cols[j] = c;
                    shift[i] = shift[j];
                    shift[j] = sh;
                }
        /* the guard rails on exact runs: the held-out blocks no worse and no drive's held-out
         * energy worse (half a percent); otherwise the weakest effect goes and the rest are
         * refitted, until none is left */
        for (;;) {
            for (size_t d = 0; d < nd; d++) {
                memcpy(eff_d[d], eff, (size_t)k * sizeof(eff[0]));
                k_d[d] = k;
                if (A.lodo) { /* each drive predicted from the others' fit */
                    struct neq rest;
                    double th[MAX_SET], sse;
                    loop_neq_sum(&rest, &A.fit_all, &A.fit[d], -1.0);
                    if (loop_neq_fit(&rest, chosen.cols, k, th, &sse, NULL) == 0)
                        for (int i = 0; i < k; i++)
                            eff_d[d][i].value = loop_value_of(&A, chosen.cols[i], th[i] + shift[i]);
                }
            }
            loop_exact_metrics(&A, eff_d, k_d, &held1, whole1, &blk1, &abs1);
            if (blk1 <= blk0 * (1.0 + 1e-9) && abs1 <= abs0 + 0.005 * fabs(held0.e_meas))
                break;
            if (k == 1) {
                snprintf(rep->reason, sizeof(rep->reason),
                         "the fitted %s made the held-out error worse (blocks %+.1f %%, "
                         "energy %+.2f kWh over the drives) and is not named",
                         ev_effect_info(eff[0].effect)->name, (sqrt(blk1 / blk0) - 1.0) * 100.0,
                         abs1 - abs0);
                k = 0;
                for (size_t d = 0; d < nd; d++)
                    k_d[d] = 0;
                break;
            }
            k--;
            {
                double th[MAX_SET], sse;
                if (loop_neq_fit(&A.fit_all, chosen.cols, k, th, &sse, NULL) == 0)
                    for (int i = 0; i < k; i++) {
                        eff[i].value = loop_value_of(&A, chosen.cols[i], th[i]);
                        shift[i] = 0.0;
                    }
            }
        }
        if (k > 0) {
            memcpy(rep->effects, eff, (size_t)k * sizeof(eff[0]));
            rep->n_effects = k;
            rep->after = loop_metrics_of(&held1);
            for (size_t d = 0; d < nd; d++)
                per[d].after = loop_metrics_of(&whole1[d]);
        }
    }
    /* the capacity stands apart (it is judged on the SOC of the measured current) */
    if (rep->cand[EV_EFFECT_CAPACITY].significant && rep->n_effects < EV_LOOP_MAX_EFFECTS) {
        struct ev_loop_effect *c = &rep->effects[rep->n_effects++];
        memset(c, 0, sizeof(*c));
        c->effect = EV_EFFECT_CAPACITY;
        c->value = cap_factor;
        c->plus_minus = rep->cand[EV_EFFECT_CAPACITY].stderr_value;
        c->from_s = c->to_s = (double)NAN;
        c->ambiguous_with = EV_EFFECT_NONE;
        c->delta_bic = -rep->cand[EV_EFFECT_CAPACITY].delta_bic;
        if (rep->n_effects == 1) {
            rep->after = rep->before;
            rep->after.soc_rmse_pct = rep->cand[EV_EFFECT_CAPACITY].heldout_soc_rmse_pct;
            for (size_t d = 0; d < nd; d++)
                per[d].after = per[d].before;
            rep->reason[0] = '\0';
        }
    }
    if (rep->n_effects == 0) {
        rep->after = rep->before;
        for (size_t d = 0; d < nd; d++)
            per[d].after = per[d].before;
    }
    rep->chosen = rep->n_effects > 0 ? rep->effects[0].effect : EV_EFFECT_NONE;
    rc = 0;
out:
    for (size_t d = 0; A.w && d < nd; d++) {
        struct dw *w = &A.w[d];
        free(w->sp);
        free(w->lo);
        free(w->hi);
        free(w->part);
        free(w->meas);
        free(w->obs0);
        free(w->y);
        free(w->J);
        free(w->anc);
        free(w->anc_v);
    }
    free(A.w);
    free(A.vv);
    free(A.fit);
    free(A.held);
    free(A.sw_col);
    free(eff_d);
    free(k_d);
    free(whole0);
    free(whole1);
    return rc;
}

void ev_loop_apply(struct ev_vehicle *v, const struct ev_loop_report *rep,
                   const struct ev_meas *drives, size_t n)
{
    for (int i = 0; i < rep->n_effects; i++) {
        const struct ev_loop_effect *e = &rep->effects[i];
        double value = e->value;
        if (isfinite(e->from_s) || isfinite(e->to_s)) {
            /* a switching load as its share of the drive it was found on */
            const struct ev_meas *m = e->drive < n ? &drives[e->drive] : NULL;
            double len = m ? (double)m->d.n * m->d.dt_s : 0.0;
            double from = isfinite(e->from_s) ? e->from_s : 0.0;
            double to = isfinite(e->to_s) ? e->to_s : len;
            value = len > 0.0 ? e->value * fmax(0.0, to - from) / len : 0.0;
        }
        ev_effect_apply(v, e->effect, value);
    }
}
