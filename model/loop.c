/* loop: the entry, ev_loop_analyze, stage by stage; its defaults; ev_loop_apply (see loop.h). */
/* The stages' parts: loop_obs.c (runs, observations), loop_fit.c (normal equations, the
 * drives' own winds, scores), loop_select.c (selection), loop_guard.c (bounds, guard rails),
 * loop_eval.c (exact runs, report), loop_interval.c (prediction intervals). */
#include <math.h>
#include <stdint.h>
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
    o->climate_set_c = 21.0;
    o->interval_level = 0.8;
    o->prior_interval_pct = (double)NAN;
}

int ev_loop_scope(int effect)
{
    return effect == EV_EFFECT_HEADWIND || effect == EV_EFFECT_CLIMATE ? EV_SCOPE_DRIVE
                                                                        : EV_SCOPE_VEHICLE;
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
    A->fitw = calloc(nd, sizeof(*A->fitw));
    A->r1 = calloc(nd, sizeof(*A->r1));
    A->wind = calloc(nd, sizeof(*A->wind));
    if (!A->vv || !A->w || !A->fit || !A->held || !X->eff_d || !X->k_d || !X->whole0 ||
        !X->whole1 || !A->fitw || !A->r1 || !A->wind)
        return -1;
    for (int c = 0; c < NPE; c++)
        A->neutral[c] = c == EV_EFFECT_REGEN ? v->motor.regen_ratio
                                             : ev_effect_info(loop_effect_of(c))->neutral;
    /* pooled drives carry their own winds unless the vocabulary leaves the wind out */
    A->dw_ok = A->lodo && (!o->effects || (o->effects & (1u << EV_EFFECT_HEADWIND)));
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
        if (m->air_temp_c) { /* the climate's temperature difference, where the air is known */
            w->dT = malloc(n * sizeof(double));
            if (!w->dT)
                return -1;
            if (!loop_climate_dt(m, o->climate_set_c, w->dT)) {
                free(w->dT);
                w->dT = NULL;
            }
        }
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

/* An effect needs a signature (no regen without braking, no climate without temperatures)
 * and a place in the vocabulary. */
static void mark_usable(struct an *A)
{
    const struct ev_loop_opts *o = A->o;
    for (int c = 0; c < NPE; c++)
        A->usable[c] = A->fit_all.G[c][c] > 1e-9 * (A->fit_all.yy + 1.0) &&
                       (!o->effects || (o->effects & (1u << loop_effect_of(c))));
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
        double x = rep->cand[EV_EFFECT_CAPACITY].value;
        rep->cand[EV_EFFECT_CAPACITY].heldout_energy_error_pct = rep->before.energy_error_pct;
        rep->cand[EV_EFFECT_CAPACITY].heldout_power_rmse_kw = rep->before.power_rmse_kw;
        if (!(x >= 0.5 && x <= 1.5))
            snprintf(rep->bound_of[EV_EFFECT_CAPACITY], sizeof(rep->bound_of[0]),
                     "capacity = %.4g presses against its bound: %s (of the declared usable "
                     "capacity)", x, x < 0.5 ? "at least 0.5" : "at most 1.5");
    }
}

/* The normal equations a set is fitted on: every drive's, or with the drives' own winds
 * those with the winds eliminated. */
static void fit_neq(const struct an *A, const struct cand_set *c, struct neq *out)
{
    if (c->dw)
        loop_neq_dw(A, SIZE_MAX, out);
    else
        *out = A->fit_all;
}

/* Gauss-Newton on the full model: relinearise at the estimate twice. eff and the set's theta
 * move together (and the drives' own winds, A->wind); shift is how far they went from the
 * linear values lin. */
static void refine(struct an *A, struct cand_set *chosen, struct ev_loop_effect *eff, int k,
                   const double *lin, double *shift)
{
    unsigned cols = chosen->dw ? 1u << HW : 0u;
    /* only the chosen columns are refitted: only theirs are run (the switching load's is
     * the accessory's, cut to its range) */
    for (int i = 0; i < chosen->k; i++)
        cols |= 1u << (chosen->cols[i] == SW ? EV_EFFECT_ACCESSORY : chosen->cols[i]);
    if (chosen->dw) {
        double mu = loop_wind_mu(A, chosen, chosen->theta);
        for (size_t d = 0; d < A->nd; d++)
            A->wind[d] = loop_wind_of(A, d, chosen, chosen->theta, mu);
    }
    for (int it = 0; it < 2; it++) {
        struct cand_set t = *chosen;
        struct neq q;
        double th[MAX_SET], sse;
        if (loop_linearise(A, eff, k, chosen->dw ? A->wind : NULL, cols) != 0)
            break;
        if (loop_has_col(chosen, SW))
            loop_sw_fill(A, chosen->sw_lo, chosen->sw_hi);
        loop_neq_build(A);
        fit_neq(A, chosen, &q);
        if (loop_neq_fit(&q, t.cols, t.k, th, &sse, NULL) != 0)
            break;
        if (chosen->dw) { /* the winds' steps with the properties' */
            double mu = loop_wind_mu(A, chosen, th);
            for (size_t d = 0; d < A->nd; d++)
                A->wind[d] += loop_wind_of(A, d, chosen, th, mu);
        }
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
                            struct ev_loop_effect *eff, int k, double *wind_pm, double *wind_dbic)
{
    double inv[MAX_SET * MAX_SET], th[MAX_SET], sse, s2 = 1.0, ratio;
    struct cand_set t = *chosen;
    struct neq q;

    loop_linearise(A, NULL, 0, NULL, LOOP_ALL_COLS);
    if (loop_has_col(chosen, SW))
        loop_sw_fill(A, chosen->sw_lo, chosen->sw_hi);
    loop_neq_build(A);
    loop_score(A, &t);
    fit_neq(A, chosen, &q);
    ratio = (double)q.n / t.n_eff;
    if (loop_neq_fit(&q, t.cols, t.k, th, &sse, inv) == 0) {
        size_t p = (size_t)t.params;
        s2 = sse / (double)(q.n > p ? q.n - p : 1);
        for (int i = 0; i < k; i++)
            eff[i].plus_minus = sqrt(fmax(0.0, inv[i * k + i] * s2 * ratio));
    }
    if (chosen->dw) { /* each own wind's error (the properties held), as their RMS; and what
                         the winds save */
        struct cand_set r = t;
        double sum = 0.0;
        for (size_t d = 0; d < A->nd; d++)
            sum += A->r1[d].c * s2 * ratio;
        *wind_pm = A->nd_w ? sqrt(sum / (double)A->nd_w) : (double)NAN;
        r.dw = 0;
        r.params = t.k;
        *wind_dbic = loop_score(A, &r) == 0 ? -loop_dbic(&t, &r) : 0.0;
    }
    for (int i = 0; i < k; i++) {
        struct cand_set r;
        memset(&r, 0, sizeof(r));
        for (int j = 0; j < k; j++)
            if (j != i)
                r.cols[r.k++] = chosen->cols[j];
        r.dw = chosen->dw;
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
            /* (a switching accessory is the accessory, not its look-alike; one wind for all
             * days is no alternative to the car's property) */
            if (e == col || loop_has_col(chosen, e) || !A->usable[e] ||
                (col == SW && e == EV_EFFECT_ACCESSORY) || (A->dw_ok && e == HW))
                continue;
            c = fabs(loop_cosine(&A->fit_all, col, e));
            if (c >= A->o->collinear && c > bc) {
                bc = c;
                best = e;
            }
        }
        if (best == EV_EFFECT_NONE && k == 1 && col != SW) {
            const struct ev_candidate *cc = rep->cand;
            for (int e = 0; e < NPE; e++) {
                int ee = loop_effect_of(e);
                if (e != col && cc[ee].significant && !(A->dw_ok && e == HW) &&
                    cc[ee].explained >= 0.9 * cc[loop_effect_of(col)].explained &&
                    (best == EV_EFFECT_NONE ||
                     cc[ee].delta_bic < cc[loop_effect_of(best)].delta_bic))
                    best = e;
            }
        }
        eff[i].ambiguous_with = best == EV_EFFECT_NONE ? EV_EFFECT_NONE : loop_effect_of(best);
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
 * figures after; the drives' own winds after the effects. Returns how many effects beside the
 * winds are named (their runs are X's). */
static int name_chosen(struct an *A, struct exact *X, struct cand_set *chosen,
                        struct ev_loop_report *rep, struct ev_loop_drive_report *per)
{
    struct ev_loop_effect eff[EV_LOOP_MAX_EFFECTS];
    double lin[MAX_SET], shift[MAX_SET] = {0}, wind_pm = (double)NAN, wind_dbic = 0.0;
    int k = loop_set_effects(A, chosen, chosen->theta, eff);

    memcpy(lin, chosen->theta, sizeof(lin));
    refine(A, chosen, eff, k, lin, shift);
    standard_errors(A, chosen, eff, k, &wind_pm, &wind_dbic);
    /* guard: still physical after the refinement (the linear fit was; the full model's may
     * go past a bound, and then the set is not the declared car with these effects) */
    if (!loop_physical(A, chosen)) {
        char why[200];
        loop_bound_why(A, chosen, why, sizeof(why));
        snprintf(rep->reason, sizeof(rep->reason),
                 "the refined fit is outside the physical bounds: %.180s", why);
        k = 0;
    }
    ambiguity(A, chosen, eff, k, rep);
    rank(chosen, eff, shift, k);
    k = k > 0 ? loop_guard_exact(A, X, chosen, eff, shift, k, rep) : 0;
    if (k > 0) {
        memcpy(rep->effects, eff, (size_t)k * sizeof(eff[0]));
        rep->n_effects = k;
        rep->after = loop_metrics_of(&X->held1);
        for (size_t d = 0; d < A->nd; d++)
            per[d].after = loop_metrics_of(&X->whole1[d]);
    }
    for (int i = 0; i < k; i++) /* the climate load each drive's weather gave it */
        if (rep->effects[i].effect == EV_EFFECT_CLIMATE)
            for (size_t d = 0; d < A->nd; d++) {
                const struct dw *w = &A->w[d];
                double sum = 0.0, cnt = 0.0;
                for (size_t j = 0; w->dT && j < w->n; j++)
                    if (loop_is_valid(w->m, j)) {
                        sum += w->dT[j];
                        cnt += 1.0;
                    }
                per[d].climate_kw = rep->effects[i].value * (cnt > 0.0 ? sum / cnt : 0.0);
            }
    for (size_t d = 0; chosen->dw && d < A->nd; d++)
        if (!(fabs(A->wind[d]) <= A->hi_b[HW])) /* refined past the bound: not a day's wind */
            chosen->dw = 0;
    if (chosen->dw && rep->n_effects < EV_LOOP_MAX_EFFECTS) {
        /* the days' own winds: a condition of each drive, after the car's properties */
        struct ev_loop_effect *e = &rep->effects[rep->n_effects++];
        double ss = 0.0;
        memset(e, 0, sizeof(*e));
        for (size_t d = 0; d < A->nd; d++)
            if (A->r1[d].c > 0.0) {
                per[d].headwind_mps = A->wind[d];
                ss += A->wind[d] * A->wind[d];
            }
        e->effect = EV_EFFECT_HEADWIND;
        e->value = A->nd_w ? sqrt(ss / (double)A->nd_w) : 0.0;
        e->plus_minus = wind_pm;
        e->from_s = e->to_s = (double)NAN;
        e->ambiguous_with = EV_EFFECT_NONE;
        e->delta_bic = wind_dbic;
        e->scope = EV_SCOPE_DRIVE;
        e->per_drive = 1;
        if (k == 0) /* only the winds: the predictions are the declared car's */
            rep->reason[0] = '\0';
    }
    return k;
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
        c->scope = EV_SCOPE_VEHICLE;
        if (rep->n_effects == 1) {
            rep->after = rep->before;
            rep->after.soc_rmse_pct = rep->cand[EV_EFFECT_CAPACITY].heldout_soc_rmse_pct;
            for (size_t d = 0; d < nd; d++)
                per[d].after = per[d].before;
            rep->reason[0] = '\0';
        }
    }
}

/* Pooled drives as a calibrated profile would predict them: each drive with the car's
 * properties from the others' fit and none of the day's conditions (no climate load; the
 * winds are none already). NULL when that is after itself (no condition among the effects)
 * or without memory; else nd energy errors [%] (NAN where none), which the caller frees. */
static double *car_alone(struct an *A, struct exact *X)
{
    struct ev_loop_effect (*eff)[EV_LOOP_MAX_EFFECTS];
    int *k, cond = 0;
    struct acc_m h, *whole;
    double *e = NULL;
    if (!A->lodo)
        return NULL;
    for (size_t d = 0; d < A->nd; d++)
        for (int i = 0; i < X->k_d[d]; i++)
            cond |= X->eff_d[d][i].scope != EV_SCOPE_VEHICLE;
    if (!cond)
        return NULL;
    eff = calloc(A->nd, sizeof(*eff));
    k = calloc(A->nd, sizeof(*k));
    whole = calloc(A->nd, sizeof(*whole));
    e = malloc(A->nd * sizeof(double));
    if (eff && k && whole && e) {
        for (size_t d = 0; d < A->nd; d++)
            for (int i = 0; i < X->k_d[d]; i++)
                if (X->eff_d[d][i].scope == EV_SCOPE_VEHICLE)
                    eff[d][k[d]++] = X->eff_d[d][i];
        loop_exact_metrics(A, eff, k, &h, whole, NULL, NULL);
        for (size_t d = 0; d < A->nd; d++)
            e[d] = loop_metrics_of(&whole[d]).energy_error_pct;
    } else {
        free(e);
        e = NULL;
    }
    free(eff);
    free(k);
    free(whole);
    return e;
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
        free(w->dT);
    }
    free(A->w);
    free(A->vv);
    free(A->fit);
    free(A->held);
    free(A->sw_col);
    free(A->fitw);
    free(A->r1);
    free(A->wind);
    free(X->eff_d);
    free(X->k_d);
    free(X->whole0);
    free(X->whole1);
}

static int analyze(const struct ev_vehicle *v, const struct ev_meas *drives, size_t nd,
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
    rep->interval_level = o->interval_level;
    rep->calib_interval_pct = (double)NAN;
    for (size_t d = 0; d < nd; d++)
        per[d].energy_interval_pct = per[d].before_interval_pct = per[d].headwind_mps =
            per[d].climate_kw = (double)NAN;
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
    if (loop_declare(&A) != 0 || loop_linearise(&A, NULL, 0, NULL, LOOP_ALL_COLS) != 0)
        goto out;
    too_few = too_few_to_fit(&A, rep);
    loop_neq_build(&A);
    mark_usable(&A);

    /* the declared model's residual: statistics and held-out figures */
    loop_residual_report(&A, rep);
    before(&A, &X, rep, per);
    if (too_few) {
        after_is_before(rep, per, nd);
        loop_intervals(&A, &X, rep, per, NULL);
        rc = 0;
        goto out;
    }

    /* each effect alone (the contract's list), then the joint selection and what it names */
    loop_candidates(&A, rep, X.eff_d, X.k_d);
    capacity(&A, rep, &cap_factor);
    loop_select_set(&A, &chosen, rep->reason, sizeof(rep->reason));
    if (!(chosen.k > 0 || chosen.dw) || name_chosen(&A, &X, &chosen, rep, per) == 0) {
        /* no effect beside the days' winds: the predictions are the declared car's */
        after_is_before(rep, per, nd);
        for (size_t d = 0; d < nd; d++)
            X.k_d[d] = 0;
    }
    name_capacity(cap_factor, rep, per, nd);
    rep->chosen = rep->n_effects > 0 ? rep->effects[0].effect : EV_EFFECT_NONE;
    {
        double *e_car = car_alone(&A, &X);
        loop_intervals(&A, &X, rep, per, e_car);
        free(e_car);
    }
    rc = 0;
out:
    release(&A, &X);
    return rc;
}

/* The analysis at 1 s steps (loop_step.c): drives sampled faster are averaged first, and the
 * counts of samples given back in the drives' own. */
int ev_loop_analyze(const struct ev_vehicle *v, const struct ev_meas *drives, size_t nd,
                    const struct ev_loop_opts *o, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per)
{
    struct loop_steps S;
    int rc;

    if (nd < 1 || nd > 1000)
        return analyze(v, drives, nd, o, rep, per);
    if (loop_steps_make(drives, nd, MIN_S, &S) != 0) {
        memset(rep, 0, sizeof(*rep));
        return -1;
    }
    rc = analyze(v, S.steps, nd, o, rep, per);
    if (rc == 0)
        loop_steps_counts(&S, drives, rep, per);
    loop_steps_free(&S);
    return rc;
}

void ev_loop_apply(struct ev_vehicle *v, const struct ev_loop_report *rep,
                   const struct ev_meas *drives, size_t n)
{
    for (int i = 0; i < rep->n_effects; i++) {
        const struct ev_loop_effect *e = &rep->effects[i];
        double value = e->value;
        if (e->scope != EV_SCOPE_VEHICLE) /* a day's wind or climate is not the car's */
            continue;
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
