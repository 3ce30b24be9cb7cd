/* loop: the entry, ev_loop_analyze, stage by stage; its defaults; ev_loop_apply (see loop.h). */
/* The stages' parts: loop_obs.c (runs, observations), loop_fit.c (normal equations, scores),
 * loop_select.c (selection), loop_guard.c (guard rails), loop_eval.c (exact runs, report). */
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

/* The analysis's work arrays, once per call, and the effects' neutral values. */
static int alloc_work(struct an *A, struct exact *X, const struct ev_vehicle *v,
                      const struct ev_loop_opts *o, size_t nd)
{
    A->v = v;
    A->o = o;
    A->nd = nd;
    A->lodo = nd >= 3;
    A->vv = malloc(sizeof(*A->vv));
    A->w = calloc(nd, sizeof(*A->w));
    A->fit = calloc(nd, sizeof(*A->fit));
    A->held = calloc(nd, sizeof(*A->held));
    X->eff_d = calloc(nd, sizeof(*X->eff_d));
    X->k_d = calloc(nd, sizeof(*X->k_d));
    X->whole0 = calloc(nd, sizeof(*X->whole0));
    X->whole1 = calloc(nd, sizeof(*X->whole1));
    if (!A->vv || !A->w || !A->fit || !A->held || !X->eff_d || !X->k_d || !X->whole0 ||
        !X->whole1)
        return -1;
    for (int e = 0; e < NPE; e++)
        A->neutral[e] = e == EV_EFFECT_REGEN ? v->motor.regen_ratio : ev_effect_info(e)->neutral;
    return 0;
}

/* Each drive: the road, the run's buffers, its observations and their split, counted into
 * the report; v_mean, the mean speed moving over all (for the bounds). -1 for a drive that
 * cannot be compared, or out of memory. */
static int observe(struct an *A, const struct ev_meas *drives, struct ev_loop_report *rep,
                   struct ev_loop_drive_report *per, double *v_mean)
{
    const struct ev_vehicle *v = A->v;
    const struct ev_loop_opts *o = A->o;
    double v_sum = 0.0, v_n = 0.0;

    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        const struct ev_meas *m = &drives[d];
        size_t n = m->d.n;
        w->m = m;
        w->n = n;
        if (!m->d.speed_mps || !m->d.elevation_m || !(m->d.dt_s > 0.0) || n < 2)
            return -1;
        for (size_t i = 0; i < n; i++)
            if (loop_is_valid(m, i)) {
                w->n_meas++;
                if (m->d.speed_mps[i] > 0.5) {
                    v_sum += m->d.speed_mps[i];
                    v_n += 1.0;
                }
            }
        if ((double)w->n_meas * m->d.dt_s < MIN_S || (!m->d.power_w && !m->d.soc))
            return -1;
        w->soc_only = !m->d.power_w;
        w->n_fit = (size_t)((double)n * (1.0 - o->heldout_frac));
        w->e_ref_kwh = ev_pack_energy_kwh(&v->pack) *
                       (v->pack.capacity_factor > 0.0 ? v->pack.capacity_factor : 1.0);
        w->sp = malloc(6 * n * sizeof(double));
        if (!w->sp || loop_prepare(m, w->sp, w->sp + n) != 0)
            return -1;
        w->el = w->sp + n;
        w->p0 = w->el + n;
        w->s0 = w->p0 + n;
        w->p = w->s0 + n;
        w->s = w->p + n;
        rep->grade_clamped += ev_grade_clamped(w->sp, w->el, n, m->d.dt_s);
        if (loop_make_obs(w, o, !A->lodo) != 0)
            return -1;
        w->y = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
        w->J = malloc((size_t)NCOL * (w->nobs ? w->nobs : 1) * sizeof(double));
        w->y0 = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
        w->J0 = malloc((size_t)NCOL * (w->nobs ? w->nobs : 1) * sizeof(double));
        if (!w->y || !w->J || !w->y0 || !w->J0)
            return -1;
        rep->n_samples += w->n_meas;
        per[d].samples = w->n_meas;
        per[d].soc_only = w->soc_only;
    }
    rep->soc_only = 1;
    for (size_t d = 0; d < A->nd; d++)
        rep->soc_only &= A->w[d].soc_only;
    *v_mean = v_n > 0 ? v_sum / v_n : 10.0;
    return 0;
}

/* Too few observations to fit anything: the figures before, and why nothing more. Returns 1
 * so (the reason written), 0 otherwise. */
static int too_few_to_fit(const struct an *A, struct ev_loop_report *rep)
{
    size_t nfit = 0;
    for (size_t d = 0; d < A->nd; d++)
        for (size_t k = 0; k < A->w[d].nobs; k++)
            nfit += A->w[d].part[k] == 0;
    if (nfit < (rep->soc_only ? 4u : 10u)) {
        snprintf(rep->reason, sizeof(rep->reason),
                 "too few %s to fit an effect (%zu in the fitting part; %s)",
                 rep->soc_only ? "SOC windows" : "power blocks", nfit,
                 rep->soc_only ? "the SOC must step at least 4 times, 120 s apart"
                               : "10 blocks of 10 s are needed");
        return 1;
    }
    return 0;
}

/* An effect needs a signature (no regen without braking) and a place in the vocabulary. */
static void mark_usable(struct an *A)
{
    const struct ev_loop_opts *o = A->o;
    for (int e = 0; e < NPE; e++)
        A->usable[e] = A->fit_all.G[e][e] > 1e-9 * (A->fit_all.yy + 1.0) &&
                       (!o->effects || (o->effects & (1u << e)));
    A->usable[SW] = !o->effects || (o->effects & (1u << EV_EFFECT_ACCESSORY));
}

/* The declared model's exact figures: the held-out parts pooled, each drive whole, and the
 * counts of samples held out. */
static void before(struct an *A, struct exact *X, struct ev_loop_report *rep,
                   struct ev_loop_drive_report *per)
{
    loop_exact_metrics(A, X->eff_d, X->k_d, &X->held0, X->whole0, &X->blk0, &X->abs0);
    rep->before = loop_metrics_of(&X->held0);
    for (size_t d = 0; d < A->nd; d++) {
        per[d].before = loop_metrics_of(&X->whole0[d]);
        per[d].energy_measured_kwh = X->whole0[d].e_meas;
        per[d].energy_model_kwh = X->whole0[d].e_model;
        per[d].heldout = 0;
        for (size_t i = A->lodo ? 0 : A->w[d].n_fit; i < A->w[d].n; i++)
            per[d].heldout += loop_is_valid(A->w[d].m, i);
        rep->n_heldout += per[d].heldout;
    }
    rep->n_fit = A->lodo ? rep->n_samples : rep->n_samples - rep->n_heldout;
}

/* Nothing named: the figures after are those before. */
static void after_is_before(struct ev_loop_report *rep, struct ev_loop_drive_report *per,
                            size_t nd)
{
    rep->after = rep->before;
    for (size_t d = 0; d < nd; d++)
        per[d].after = per[d].before;
}

/* The capacity's own candidate (loop_guard.c); its power figures are the declared model's. */
static void capacity(struct an *A, struct ev_loop_report *rep, double *cap_factor)
{
    const struct ev_loop_opts *o = A->o;
    *cap_factor = (double)NAN;
    if (!o->effects || (o->effects & (1u << EV_EFFECT_CAPACITY)))
        loop_capacity_candidate(A, &rep->cand[EV_EFFECT_CAPACITY], cap_factor);
    if (rep->cand[EV_EFFECT_CAPACITY].fitted) {
        rep->cand[EV_EFFECT_CAPACITY].heldout_energy_error_pct = rep->before.energy_error_pct;
        rep->cand[EV_EFFECT_CAPACITY].heldout_power_rmse_kw = rep->before.power_rmse_kw;
    }
}

/* Gauss-Newton on the full model: relinearise at the estimate twice. eff and the set's theta
 * move together; shift is how far they went from the linear values lin. */
static void refine(struct an *A, struct cand_set *chosen, struct ev_loop_effect *eff, int k,
                   const double *lin, double *shift)
{
    unsigned cols = 0;
    /* only the chosen columns are refitted: only theirs are run (the switching load's is
     * the accessory's, cut to its range) */
    for (int i = 0; i < chosen->k; i++)
        cols |= 1u << (chosen->cols[i] == SW ? EV_EFFECT_ACCESSORY : chosen->cols[i]);
    for (int it = 0; it < 2; it++) {
        struct cand_set t = *chosen;
        double th[MAX_SET], sse;
        if (loop_linearise(A, eff, k, cols) != 0)
            break;
        if (loop_has_col(chosen, SW))
            loop_sw_fill(A, chosen->sw_lo, chosen->sw_hi);
        loop_neq_build(A);
        if (loop_neq_fit(&A->fit_all, t.cols, t.k, th, &sse, NULL) != 0)
            break;
        for (int i = 0; i < k; i++) {
            eff[i].value += th[i];
            chosen->theta[i] += th[i];
        }
    }
    for (int i = 0; i < k; i++)
        shift[i] = chosen->theta[i] - lin[i];
}

/* Back to the declared linearisation for the standard errors (and the folds after), and
 * what each effect saves: the set without it. */
static void standard_errors(struct an *A, const struct cand_set *chosen,
                            struct ev_loop_effect *eff, int k)
{
    double inv[MAX_SET * MAX_SET], th[MAX_SET], sse, s2, ratio;
    struct cand_set t = *chosen;

    loop_linearise(A, NULL, 0, LOOP_ALL_COLS);
    if (loop_has_col(chosen, SW))
        loop_sw_fill(A, chosen->sw_lo, chosen->sw_hi);
    loop_neq_build(A);
    loop_score(A, &t);
    ratio = (double)A->fit_all.n / t.n_eff;
    if (loop_neq_fit(&A->fit_all, t.cols, t.k, th, &sse, inv) == 0) {
        s2 = sse / (double)(A->fit_all.n > (size_t)k ? A->fit_all.n - (size_t)k : 1);
        for (int i = 0; i < k; i++)
            eff[i].plus_minus = sqrt(fmax(0.0, inv[i * k + i] * s2 * ratio));
    }
    for (int i = 0; i < k; i++) {
        struct cand_set r;
        memset(&r, 0, sizeof(r));
        for (int j = 0; j < k; j++)
            if (j != i)
                r.cols[r.k++] = chosen->cols[j];
        r.params = chosen->params - (chosen->cols[i] == SW ? chosen->params - r.k : 1);
        if (loop_score(A, &r) == 0)
            eff[i].delta_bic = -loop_dbic(&t, &r);
    }
}

/* Ambiguity: a left-out effect whose signature is nearly the chosen one's, or for a single
 * effect a runner-up alone that explains nearly as much. */
static void ambiguity(const struct an *A, const struct cand_set *chosen,
                      struct ev_loop_effect *eff, int k, const struct ev_loop_report *rep)
{
    for (int i = 0; i < k; i++) {
        int col = chosen->cols[i], best = EV_EFFECT_NONE;
        double bc = 0.0;
        for (int e = 0; e < NPE; e++) {
            double c;
            if (e == col || loop_has_col(chosen, e) || !A->usable[e])
                continue;
            c = fabs(loop_cosine(&A->fit_all, col, e));
            if (c >= A->o->collinear && c > bc) {
                bc = c;
                best = e;
            }
        }
        if (best == EV_EFFECT_NONE && k == 1 && col != SW) {
            for (int e = 0; e < NPE; e++)
                if (e != col && rep->cand[e].significant &&
                    rep->cand[e].explained >= 0.9 * rep->cand[col].explained &&
                    (best == EV_EFFECT_NONE ||
                     rep->cand[e].delta_bic < rep->cand[best].delta_bic))
                    best = e;
        }
        eff[i].ambiguous_with = best;
    }
}

/* The strongest first (the set's columns and shifts move with their effects). */
static void rank(struct cand_set *chosen, struct ev_loop_effect *eff, double *shift, int k)
{
    for (int i = 0; i < k; i++)
        for (int j = i + 1; j < k; j++)
            if (eff[j].delta_bic > eff[i].delta_bic) {
                struct ev_loop_effect t = eff[i];
                int c = chosen->cols[i];
                double sh = shift[i];
                eff[i] = eff[j];
                eff[j] = t;
                chosen->cols[i] = chosen->cols[j];
                chosen->cols[j] = c;
                shift[i] = shift[j];
                shift[j] = sh;
            }
}

/* The selected set, refined on the full model, guarded and ranked, into the report with its
 * figures after. */
static void name_chosen(struct an *A, struct exact *X, struct cand_set *chosen,
                        struct ev_loop_report *rep, struct ev_loop_drive_report *per)
{
    struct ev_loop_effect eff[EV_LOOP_MAX_EFFECTS];
    double lin[MAX_SET], shift[MAX_SET] = {0};
    int k = loop_set_effects(A, chosen, chosen->theta, eff);

    memcpy(lin, chosen->theta, sizeof(lin));
    refine(A, chosen, eff, k, lin, shift);
    standard_errors(A, chosen, eff, k);
    /* guard: still physical after the refinement */
    if (!loop_physical(A, chosen)) {
        for (int i = 0; i < k; i++) /* fall back to the linear values */
            eff[i].value = loop_value_of(A, chosen->cols[i], lin[i]);
    }
    ambiguity(A, chosen, eff, k, rep);
    rank(chosen, eff, shift, k);
    k = loop_guard_exact(A, X, chosen, eff, shift, k, rep);
    if (k > 0) {
        memcpy(rep->effects, eff, (size_t)k * sizeof(eff[0]));
        rep->n_effects = k;
        rep->after = loop_metrics_of(&X->held1);
        for (size_t d = 0; d < A->nd; d++)
            per[d].after = loop_metrics_of(&X->whole1[d]);
    }
}

/* The capacity stands apart (it is judged on the SOC of the measured current): named after
 * the power effects when its candidate is significant. */
static void name_capacity(double cap_factor, struct ev_loop_report *rep,
                          struct ev_loop_drive_report *per, size_t nd)
{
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
}

/* Frees everything alloc_work and the stages allocated, whichever stage stopped. */
static void release(struct an *A, struct exact *X)
{
    for (size_t d = 0; A->w && d < A->nd; d++) {
        struct dw *w = &A->w[d];
        free(w->sp);
        free(w->lo);
        free(w->hi);
        free(w->part);
        free(w->meas);
        free(w->obs0);
        free(w->y);
        free(w->J);
        free(w->y0);
        free(w->J0);
        free(w->anc);
        free(w->anc_v);
    }
    free(A->w);
    free(A->vv);
    free(A->fit);
    free(A->held);
    free(A->sw_col);
    free(X->eff_d);
    free(X->k_d);
    free(X->whole0);
    free(X->whole1);
}

int ev_loop_analyze(const struct ev_vehicle *v, const struct ev_meas *drives, size_t nd,
                    const struct ev_loop_opts *o, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per)
{
    struct an A;
    struct exact X;
    struct cand_set chosen;
    struct ev_derived d0;
    double v_mean, cap_factor;
    int rc = -1, too_few;

    memset(rep, 0, sizeof(*rep));
    memset(&A, 0, sizeof(A));
    memset(&X, 0, sizeof(X));
    rep->chosen = EV_EFFECT_NONE;
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        rep->cand[e].effect = e;
        rep->cand[e].heldout_soc_rmse_pct = (double)NAN;
    }
    if (nd < 1 || nd > 1000 || ev_derive(v, &d0) != 0)
        return -1;
    if (alloc_work(&A, &X, v, o, nd) != 0)
        goto out;
    rep->n_drives = nd;
    rep->leave_one_out = A.lodo;

    /* each drive: the road, the declared run, its observations, the signatures there */
    if (observe(&A, drives, rep, per, &v_mean) != 0)
        goto out;
    A.sw_col = calloc(A.w[0].nobs ? A.w[0].nobs : 1, sizeof(double));
    if (!A.sw_col)
        goto out;
    loop_bounds(&A, v_mean);
    if (loop_declare(&A) != 0 || loop_linearise(&A, NULL, 0, LOOP_ALL_COLS) != 0)
        goto out;
    too_few = too_few_to_fit(&A, rep);
    loop_neq_build(&A);
    mark_usable(&A);

    /* the declared model's residual: statistics and held-out figures */
    loop_residual_report(&A, rep);
    before(&A, &X, rep, per);
    if (too_few) {
        after_is_before(rep, per, nd);
        rc = 0;
        goto out;
    }

    /* each effect alone (the contract's list), then the joint selection and what it names */
    loop_candidates(&A, rep, X.eff_d, X.k_d);
    capacity(&A, rep, &cap_factor);
    loop_select_set(&A, &chosen, rep->reason, sizeof(rep->reason));
    if (chosen.k > 0)
        name_chosen(&A, &X, &chosen, rep, per);
    name_capacity(cap_factor, rep, per, nd);
    if (rep->n_effects == 0)
        after_is_before(rep, per, nd);
    rep->chosen = rep->n_effects > 0 ? rep->effects[0].effect : EV_EFFECT_NONE;
    rc = 0;
out:
    release(&A, &X);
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
