/* loop_select: the joint selection of effects by BIC and held-out error (see loop.h). */
#include <math.h>
#include <stdio.h> /* snprintf, for the reason text */
#include <stdlib.h>
#include <string.h>

#include "loop.h"
#include "loop_int.h"
#include "residual.h"

/* Does c predict the held-out part better than b? By the 2 % of RMS the options ask, or, for
 * an effect small beside the noise, by positive evidence on the held-out blocks themselves
 * (their SSE ratio over the effective count, as the BIC weighs it, below -2). */
static int held_better(const struct an *A, const struct cand_set *c, const struct cand_set *b)
{
    if (!(b->sse_held > 0.0))
        return 0;
    if (sqrt(c->sse_held) < (1.0 - A->o->min_improvement) * sqrt(b->sse_held))
        return 1;
    return c->n_eff_held * log(c->sse_held / b->sse_held) < -2.0 * (double)(c->params - b->params);
}

/* Whether two of c's signatures are nearly collinear (the options' |cosine|). */
static int collinear_in(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++)
        for (int j = i + 1; j < c->k; j++)
            if (fabs(loop_cosine(&A->fit_all, c->cols[i], c->cols[j])) >= A->o->collinear)
                return 1;
    return 0;
}

/* The switching scan's work: prefix sums over drive 0's fitting part of the accessory's
 * signature squared (pj2), times the residual (pjy) and times each base column (pjx). */
struct sw_scan {
    const struct an *A;
    const struct cand_set *base;
    size_t nf, K;
    const double *pj2, *pjy, *pjx[MAX_SET];
};

/* The fitting part's SSE with the base set and the switching load on from observation lo to
 * hi (hi = nf + 1: on to the end of the drive), O(1) by the prefix sums. Returns 1 and *sse
 * for a pair that fits with a positive load, 0 for one that is skipped or does not. */
static int sw_pair(const struct sw_scan *c, size_t lo, size_t hi, double *sse)
{
    const struct an *A = c->A;
    const struct cand_set *base = c->base;
    size_t nf = c->nf, h = hi > nf ? c->K : hi, e = hi > nf ? nf : h;
    int m = base->k, k = m + 1;
    double Am[(MAX_SET + 1) * (MAX_SET + 1)], b[MAX_SET + 1], th[MAX_SET + 1], s;

    if ((lo == 0 && h == c->K) || hi == nf)
        return 0; /* the whole drive is the constant accessory; off exactly where the fitting
                     part ends is "on to the end" as far as the fit can tell */
    for (int i = 0; i < m; i++) {
        for (int j = 0; j < m; j++)
            Am[i * k + j] = A->fit_all.G[base->cols[i]][base->cols[j]];
        Am[i * k + m] = Am[m * k + i] = c->pjx[i][e] - c->pjx[i][lo];
        b[i] = A->fit_all.g[base->cols[i]];
    }
    Am[m * k + m] = c->pj2[e] - c->pj2[lo];
    b[m] = c->pjy[e] - c->pjy[lo];
    if (!(Am[m * k + m] > 0.0) || loop_solve(Am, b, k, th, NULL) != 0)
        return 0;
    s = A->fit_all.yy;
    for (int i = 0; i < k; i++) {
        s -= 2.0 * th[i] * b[i];
        for (int j = 0; j < k; j++)
            s += th[i] * th[j] * Am[i * k + j];
    }
    *sse = s;
    return th[m] > 0.0;
}

/* Offers the pair (lo, hi) to the scan's best (strictly lower SSE wins: the first of equals). */
static void sw_offer(const struct sw_scan *c, size_t lo, size_t hi, double *best_sse,
                     size_t *bl, size_t *bh)
{
    double s;
    if (hi < lo + 3 || hi > c->nf + 1)
        return;
    if (sw_pair(c, lo, hi, &s) && s < *best_sse) {
        *best_sse = s;
        *bl = lo;
        *bh = hi;
    }
}

/* The best switching range for drive 0 on top of the set base (its columns fixed): the on/off
 * pair of observation boundaries of the fitting part (and "on to the end") with the lowest
 * SSE. Every pair is scanned when the fitting part has at most SW_EXACT observations (a
 * drive of up to 2.4 h of 10 s blocks); beyond, the pairs of a grid of SW_GRID boundaries
 * are scanned and the best is refined one observation at a time, each end within two grid
 * steps, until it stays: the cost is linear in the drive's length instead of quadratic
 * (issue 20), and the times are still those of an observation boundary. Fills c and
 * returns 0, or -1 if none fits. */
#define SW_EXACT 512
#define SW_GRID 256
static int best_switch(struct an *A, const struct cand_set *base, struct cand_set *best)
{
    const struct dw *w = &A->w[0];
    size_t nf = 0, K = w->nobs, bl = 0, bh = 0;
    double *pj2, *pjy, *pjx[MAX_SET];
    int m = base->k;
    double best_sse = HUGE_VAL;
    struct sw_scan c;

    if (A->nd != 1 || m >= MAX_SET)
        return -1;
    for (size_t k = 0; k < K; k++)
        nf += w->part[k] == 0;
    pj2 = calloc((K + 1) * (3 + MAX_SET), sizeof(double));
    if (!pj2)
        return -1;
    pjy = pj2 + (K + 1);
    for (int i = 0; i < MAX_SET; i++)
        pjx[i] = pjy + (K + 1) * (size_t)(i + 1);
    for (size_t k = 0; k < K; k++) {
        double ja = w->J[(size_t)EV_EFFECT_ACCESSORY * K + k], f = w->part[k] == 0 ? 1.0 : 0.0;
        pj2[k + 1] = pj2[k] + f * ja * ja;
        pjy[k + 1] = pjy[k] + f * ja * w->y[k];
        for (int i = 0; i < m; i++)
            pjx[i][k + 1] = pjx[i][k] + f * ja * w->J[(size_t)base->cols[i] * K + k];
    }
    c = (struct sw_scan){A, base, nf, K, pj2, pjy, {pjx[0], pjx[1], pjx[2]}};
    /* observation indices of the fitting part are 0 .. nf-1 (split: they come first) */
    if (nf <= SW_EXACT) {
        for (size_t lo = 0; lo < nf; lo++)
            for (size_t hi = lo + 3; hi <= nf + 1; hi++)
                sw_offer(&c, lo, hi, &best_sse, &bl, &bh);
    } else {
        size_t step = (nf + SW_GRID - 1) / SW_GRID, pl = 0, ph = 0;
        for (size_t lo = 0; lo < nf; lo += step) {
            for (size_t hi = lo + step; hi < nf; hi += step)
                sw_offer(&c, lo, hi, &best_sse, &bl, &bh);
            sw_offer(&c, lo, nf + 1, &best_sse, &bl, &bh);
        }
        for (int it = 0; it < 16 && isfinite(best_sse) && (it == 0 || pl != bl || ph != bh);
             it++) {
            size_t l0, h0, lb;
            pl = bl;
            ph = bh;
            l0 = pl > 2 * step ? pl - 2 * step : 0;
            for (size_t lo = l0; lo <= pl + 2 * step && lo < nf; lo++)
                sw_offer(&c, lo, ph, &best_sse, &bl, &bh);
            lb = bl; /* the off time around the old one, with the new on time */
            h0 = ph > 2 * step ? ph - 2 * step : 0;
            for (size_t hi = h0; hi <= ph + 2 * step && hi <= nf; hi++)
                sw_offer(&c, lb, hi, &best_sse, &bl, &bh);
            sw_offer(&c, lb, nf + 1, &best_sse, &bl, &bh);
        }
    }
    free(pj2);
    if (!isfinite(best_sse))
        return -1;
    bh = bh > nf ? K : bh;
    *best = *base;
    best->cols[m] = SW;
    best->k = m + 1;
    best->sw_lo = bl;
    best->sw_hi = bh;
    best->params = base->params + 1 + (bl > 0) + (bh < K);
    loop_sw_fill(A, bl, bh);
    loop_neq_build(A);
    return loop_score(A, best);
}

/* Whether c holds the column col. */
int loop_has_col(const struct cand_set *c, int col)
{
    for (int i = 0; i < c->k; i++)
        if (c->cols[i] == col)
            return 1;
    return 0;
}

/* A plain set whose effects all have signatures and none is collinear with another; with the
 * drives' own winds allowed, never one wind for every day (a condition is not shared). */
static int allowed(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++)
        if (!A->usable[c->cols[i]] || (A->dw_ok && c->cols[i] == HW))
            return 0;
    return !collinear_in(A, c);
}

/* The parameters of a set with the drives' own winds: one a drive, less the constraint. */
static int wind_params(const struct an *A, const struct cand_set *c)
{
    return c->dw && A->nd_w > 1 ? (int)A->nd_w - 1 : 0;
}

/* Whether t, on top of cur, has earned its place: supported on the fitting part (BIC) and
 * better on the held-out part. A load that switched off before the held-out part cannot show
 * there: a switching set need only not make it worse. */
static int earns(const struct an *A, const struct cand_set *t, const struct cand_set *cur)
{
    if (!(t->bic < -A->o->bic_threshold))
        return 0;
    /* nor may the drives' held-out energies get worse (by half a percent of them) */
    if (t->bias_held > cur->bias_held + 0.005 * t->meas_held)
        return 0;
    if (held_better(A, t, cur))
        return 1;
    return loop_has_col(t, SW) && t->sw_hi < A->w[0].nobs &&
           t->sse_held <= cur->sse_held * (1.0 + 1e-9);
}

/* Keeps t as the round's lowest BIC (top) and, if it earns its place, its best (ok). */
static void offer(const struct an *A, const struct cand_set *t, const struct cand_set *cur,
                  struct cand_set *top, int *have_top, struct cand_set *ok, int *have_ok)
{
    if (!*have_top || t->bic < top->bic) {
        *top = *t;
        *have_top = 1;
    }
    if (earns(A, t, cur) && (!*have_ok || t->bic < ok->bic)) {
        *ok = *t;
        *have_ok = 1;
    }
}

/* The set's first effect, by name, for the reason text. */
static const char *set_name(const struct cand_set *c)
{
    return c->cols[0] == SW ? "a switching accessory"
                            : ev_effect_info(loop_effect_of(c->cols[0]))->name;
}

/* The days' own winds on top of cur, where the fitting part supports them (BIC) and the
 * held-out drives (judged after their own winds anyway) get no worse: they are the drives',
 * so they need not predict, only keep the car's properties from taking the days' weather.
 * Tried before the first round and after each (a wind can show once the rest is explained). */
static void try_winds(struct an *A, struct cand_set *cur)
{
    struct cand_set t = *cur;
    if (!A->dw_ok || A->nd_w < 2 || cur->dw)
        return;
    t.dw = 1;
    t.params = cur->params + wind_params(A, &t);
    if (loop_score(A, &t) != 0 || !loop_physical(A, &t))
        return;
    t.bic = loop_dbic(&t, cur);
    if (t.bic < -A->o->bic_threshold && t.sse_held <= cur->sse_held * (1.0 + 1e-9) &&
        t.bias_held <= cur->bias_held + 0.005 * t.meas_held)
        *cur = t;
}

/* Forward selection over jointly refitted subsets (see loop.h): each round takes, among the
 * sets one effect larger than the current (every subset, not only supersets: two effects can
 * replace the one that was the best compromise alone; and a switching load on top of every
 * smaller one), the one with the lowest BIC that earns its place. Writes the reason when the
 * answer is none. */
void loop_select_set(struct an *A, struct cand_set *cur, char *reason, size_t rlen)
{
    struct cand_set none;
    const double thr = A->o->bic_threshold;
    char first_why[256] = "";

    memset(&none, 0, sizeof(none));
    loop_sw_fill(A, 0, 0);
    loop_neq_build(A);
    loop_score(A, &none);
    *cur = none;
    try_winds(A, cur);
    for (int size = 1; size <= A->o->max_effects && size <= MAX_SET; size++) {
        struct cand_set ok, top, t, unphys_c;
        int have_ok = 0, have_top = 0, unphys = 0;
        memset(&unphys_c, 0, sizeof(unphys_c));
        memset(&ok, 0, sizeof(ok));
        memset(&top, 0, sizeof(top));
        for (unsigned mask = 1; mask < (1u << NPE); mask++) {
            if (__builtin_popcount(mask) != size)
                continue;
            memset(&t, 0, sizeof(t));
            for (int e = 0; e < NPE; e++)
                if (mask & (1u << e))
                    t.cols[t.k++] = e;
            t.dw = cur->dw;
            t.params = t.k + wind_params(A, &t);
            loop_sw_fill(A, 0, 0);
            if (!allowed(A, &t) || loop_score(A, &t) != 0)
                continue;
            if (!loop_physical(A, &t)) {
                if (!unphys || t.sse_fit < unphys_c.sse_fit) {
                    unphys_c = t;
                    unphys_c.bic = loop_dbic(&t, cur);
                    unphys = 1;
                }
                continue;
            }
            t.bic = loop_dbic(&t, cur);
            offer(A, &t, cur, &top, &have_top, &ok, &have_ok);
        }
        /* a load that switches partway (single drive): the scan's freedom costs the BIC
         * threshold once more */
        if (A->o->switching && A->nd == 1 && A->usable[SW]) {
            for (unsigned mask = 0; mask < (1u << NPE); mask++) {
                struct cand_set base;
                if (__builtin_popcount(mask) != size - 1)
                    continue;
                memset(&base, 0, sizeof(base));
                for (int e = 0; e < NPE; e++)
                    if (mask & (1u << e))
                        base.cols[base.k++] = e;
                base.params = base.k;
                if (base.k > 0 && !allowed(A, &base))
                    continue;
                if (best_switch(A, &base, &t) != 0 || collinear_in(A, &t) || !loop_physical(A, &t))
                    continue;
                t.bic = loop_dbic(&t, cur) + thr;
                offer(A, &t, cur, &top, &have_top, &ok, &have_ok);
            }
        }
        if (!have_ok) {
            if (size == 1 && unphys && (!have_top || (unphys_c.bic < -thr &&
                                                      unphys_c.sse_fit < top.sse_fit))) {
                /* the best fit is not the declared car with an effect: say which bound */
                char why[200];
                loop_bound_why(A, &unphys_c, why, sizeof(why));
                snprintf(first_why, sizeof(first_why),
                         "the best fit is outside the physical bounds: %s", why);
            } else if (size == 1 && have_top && !(top.bic < -thr)) {
                snprintf(first_why, sizeof(first_why),
                         "no effect is supported by the data (best: %s, BIC %.1f, needs below "
                         "-%g)", set_name(&top), top.bic, thr);
            } else if (size == 1 && have_top) {
                snprintf(first_why, sizeof(first_why),
                         "no effect improves the held-out error (best: %s, held-out error "
                         "%+.1f %%)", set_name(&top),
                         (sqrt(top.sse_held / cur->sse_held) - 1.0) * 100.0);
            }
            break;
        }
        if (ok.sw_hi > ok.sw_lo) {
            loop_sw_fill(A, ok.sw_lo, ok.sw_hi);
            loop_neq_build(A);
            loop_score(A, &ok);
            ok.bic = loop_dbic(&ok, cur) + thr;
        }
        *cur = ok;
        try_winds(A, cur);
    }
    if (cur->k == 0)
        snprintf(reason, rlen, "%s", first_why[0] ? first_why : "no effect is supported");
    /* leave the switching column as the chosen set has it */
    if (loop_has_col(cur, SW))
        loop_sw_fill(A, cur->sw_lo, cur->sw_hi);
    else
        loop_sw_fill(A, 0, 0);
    loop_neq_build(A);
}

/* The effects of a set as ev_loop_effect entries (values from theta). */
int loop_set_effects(const struct an *A, const struct cand_set *c, const double *theta,
                     struct ev_loop_effect *out)
{
    const struct dw *w = &A->w[0];
    for (int i = 0; i < c->k; i++) {
        int col = c->cols[i];
        memset(&out[i], 0, sizeof(out[i]));
        out[i].effect = loop_effect_of(col);
        out[i].scope = ev_loop_scope(out[i].effect);
        out[i].value = loop_value_of(A, col, theta[i]);
        out[i].from_s = out[i].to_s = (double)NAN;
        out[i].ambiguous_with = EV_EFFECT_NONE;
        if (col == SW) {
            /* on through the observations [sw_lo, sw_hi): from the first one's start */
            if (c->sw_lo > 0)
                out[i].from_s = (double)(w->lo[c->sw_lo] - 1) * w->m->d.dt_s;
            if (c->sw_hi < w->nobs)
                out[i].to_s = (double)(w->lo[c->sw_hi] - 1) * w->m->d.dt_s;
            if (!isfinite(out[i].from_s))
                out[i].from_s = 0.0;
        }
    }
    return c->k;
}
