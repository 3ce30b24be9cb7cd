/* loop_fit: the normal equations of the observations, and a candidate set's fit and score. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "loop.h"
#include "loop_int.h"

/* --- small linear algebra --- */

/* Solves A x = b (k x k, row-major, copied) by Gaussian elimination with pivoting; A^-1 into
 * inv when not NULL. Returns 0, or -1 if singular. */
int loop_solve(const double *a_in, const double *b_in, int k, double *x, double *inv)
{
    double a[MAX_SET + 2][2 * (MAX_SET + 2)], b[MAX_SET + 2];
    for (int i = 0; i < k; i++) {
        for (int j = 0; j < k; j++) {
            a[i][j] = a_in[i * k + j];
            a[i][k + j] = i == j ? 1.0 : 0.0;
        }
        b[i] = b_in[i];
    }
    for (int c = 0; c < k; c++) {
        int piv = c;
        for (int r = c + 1; r < k; r++)
            if (fabs(a[r][c]) > fabs(a[piv][c]))
                piv = r;
        if (!(fabs(a[piv][c]) > 1e-12 * (fabs(a[c][c]) + 1e-300)) || fabs(a[piv][c]) < 1e-300)
            return -1;
        if (piv != c) {
            for (int j = 0; j < 2 * k; j++) {
                double t = a[c][j];
                a[c][j] = a[piv][j];
                a[piv][j] = t;
            }
            {
                double t = b[c];
                b[c] = b[piv];
                b[piv] = t;
            }
        }
        for (int r = 0; r < k; r++) {
            double f;
            if (r == c)
                continue;
            f = a[r][c] / a[c][c];
            for (int j = 0; j < 2 * k; j++)
                a[r][j] -= f * a[c][j];
            b[r] -= f * b[c];
        }
    }
    for (int i = 0; i < k; i++) {
        x[i] = b[i] / a[i][i];
        if (inv)
            for (int j = 0; j < k; j++)
                inv[i * k + j] = a[i][k + j] / a[i][i];
    }
    return 0;
}

static void neq_add(struct neq *q, const struct dw *w, int part, const double *sw_col)
{
    for (size_t k = 0; k < w->nobs; k++) {
        double jk[NCOL];
        if (part >= 0 && w->part[k] != part)
            continue;
        for (int c = 0; c < NPE; c++)
            jk[c] = w->J[(size_t)c * w->nobs + k];
        jk[SW] = sw_col ? sw_col[k] : 0.0;
        for (int a = 0; a < NCOL; a++) {
            for (int b = 0; b < NCOL; b++)
                q->G[a][b] += jk[a] * jk[b];
            q->g[a] += jk[a] * w->y[k];
            q->s_j[a] += jk[a] * w->sigma;
        }
        q->yy += w->y[k] * w->y[k];
        q->s_y += w->y[k] * w->sigma;
        q->s_m += w->meas[k];
        q->n++;
    }
}

void loop_neq_sum(struct neq *out, const struct neq *a, const struct neq *b, double sign)
{
    for (int i = 0; i < NCOL; i++) {
        for (int j = 0; j < NCOL; j++)
            out->G[i][j] = a->G[i][j] + sign * b->G[i][j];
        out->g[i] = a->g[i] + sign * b->g[i];
        out->s_j[i] = a->s_j[i] + sign * b->s_j[i];
    }
    out->yy = a->yy + sign * b->yy;
    out->s_y = a->s_y + sign * b->s_y;
    out->s_m = a->s_m + sign * b->s_m;
    out->n = sign > 0 ? a->n + b->n : a->n - b->n;
}

/* Fits the columns cols[k] on q: theta, SSE; -1 if singular. */
int loop_neq_fit(const struct neq *q, const int *cols, int k, double *theta, double *sse,
                 double *inv)
{
    double A[(MAX_SET + 1) * (MAX_SET + 1)] = {0}, b[MAX_SET + 1] = {0}, s;
    if (k == 0 || k > MAX_SET + 1) {
        *sse = q->yy;
        return 0;
    }
    for (int i = 0; i < k; i++) {
        for (int j = 0; j < k; j++)
            A[i * k + j] = q->G[cols[i]][cols[j]];
        b[i] = q->g[cols[i]];
    }
    if (loop_solve(A, b, k, theta, inv) != 0)
        return -1;
    s = q->yy;
    for (int i = 0; i < k; i++) {
        s -= 2.0 * theta[i] * q->g[cols[i]];
        for (int j = 0; j < k; j++)
            s += theta[i] * theta[j] * q->G[cols[i]][cols[j]];
    }
    *sse = s > 0.0 ? s : 0.0;
    return 0;
}

static double neq_sse(const struct neq *q, const int *cols, int k, const double *theta)
{
    double s = q->yy;
    for (int i = 0; i < k; i++) {
        s -= 2.0 * theta[i] * q->g[cols[i]];
        for (int j = 0; j < k; j++)
            s += theta[i] * theta[j] * q->G[cols[i]][cols[j]];
    }
    return s > 0.0 ? s : 0.0;
}

/* An effect's value from its fitted shift (the switching load's from no load). */
double loop_value_of(const struct an *A, int col, double theta)
{
    return (col == SW ? 0.0 : A->neutral[col]) + theta;
}

/* Lag-1 autocorrelation of the fitting part's leftover: the share of independent blocks. */
static double neff_ratio(const struct an *A, const struct cand_set *c)
{
    double s0 = 0.0, s1 = 0.0, r, mu = c->dw ? loop_wind_mu(A, c, c->theta) : 0.0;
    for (size_t d = 0; d < A->nd; d++) {
        const struct dw *w = &A->w[d];
        double prev = 0.0, wd = c->dw ? loop_wind_of(A, d, c, c->theta, mu) : 0.0;
        int have = 0;
        for (size_t k = 0; k < w->nobs; k++) {
            double res = w->y[k] - wd * w->J[(size_t)HW * w->nobs + k];
            if (w->part[k] != 0)
                continue;
            for (int i = 0; i < c->k; i++) {
                int col = c->cols[i];
                double j = col == SW ? (d == 0 && k >= c->sw_lo && k < c->sw_hi ? A->sw_col[k] : 0.0)
                                     : w->J[(size_t)col * w->nobs + k];
                res -= c->theta[i] * j;
            }
            s0 += res * res;
            if (have)
                s1 += res * prev;
            prev = res;
            have = 1;
        }
    }
    r = s0 > 0.0 ? s1 / s0 : 0.0;
    if (r < 0.0)
        r = 0.0;
    r = (1.0 - r) / (1.0 + r);
    return r < 0.02 ? 0.02 : r;
}

/* The switching column of drive 0 on [lo, hi): the accessory's signature there. */
void loop_sw_fill(struct an *A, size_t lo, size_t hi)
{
    const struct dw *w = &A->w[0];
    for (size_t k = 0; k < w->nobs; k++)
        A->sw_col[k] = k >= lo && k < hi ? w->J[(size_t)EV_EFFECT_ACCESSORY * w->nobs + k] : 0.0;
    A->sw_lo = lo;
    A->sw_hi = hi;
}

/* A drive's own wind eliminated from q: its Schur complement on column HW into out and what
 * the winds' constraint needs into r (struct r1); q unchanged without a wind signature. */
static void wind_eliminate(const struct neq *q, struct neq *out, struct r1 *r)
{
    double u = q->G[HW][HW];
    *out = *q;
    memset(r, 0, sizeof(*r));
    if (!(u > 1e-12 * (q->yy + 1.0)))
        return;
    for (int a = 0; a < NCOL; a++) {
        for (int b = 0; b < NCOL; b++)
            out->G[a][b] -= q->G[a][HW] * q->G[HW][b] / u;
        out->g[a] -= q->G[a][HW] * q->g[HW] / u;
        r->a[a] = q->G[HW][a] / u;
    }
    out->yy -= q->g[HW] * q->g[HW] / u;
    r->b = q->g[HW] / u;
    r->c = 1.0 / u;
}

/* Rebuilds the normal equations (the switching column changes with its range), and with the
 * drives' own winds each drive's with its wind eliminated. */
void loop_neq_build(struct an *A)
{
    memset(&A->fit_all, 0, sizeof(A->fit_all));
    A->nd_w = 0;
    for (size_t d = 0; d < A->nd; d++) {
        memset(&A->fit[d], 0, sizeof(A->fit[d]));
        memset(&A->held[d], 0, sizeof(A->held[d]));
        neq_add(&A->fit[d], &A->w[d], A->lodo ? -1 : 0, d == 0 ? A->sw_col : NULL);
        if (!A->lodo)
            neq_add(&A->held[d], &A->w[d], 1, d == 0 ? A->sw_col : NULL);
        loop_neq_sum(&A->fit_all, &A->fit_all, &A->fit[d], 1.0);
        if (A->dw_ok) {
            wind_eliminate(&A->fit[d], &A->fitw[d], &A->r1[d]);
            A->nd_w += A->r1[d].c > 0.0;
        }
    }
}

/* The normal equations of every drive but skip (SIZE_MAX: all) with each drive's own wind
 * eliminated under the constraint that the winds average to none (equal weights: each day's
 * wind is one draw of the weather); what they share is left to the car's properties. With
 * r1's sums A = sum a, B = sum b, C = sum c, the constraint adds (B - A.theta)^2 / C to the
 * drives' own-wind SSE: G += A A' / C, g += A B / C, yy += B^2 / C. */
void loop_neq_dw(const struct an *A, size_t skip, struct neq *out)
{
    struct r1 t;
    memset(out, 0, sizeof(*out));
    memset(&t, 0, sizeof(t));
    for (size_t d = 0; d < A->nd; d++) {
        if (d == skip)
            continue;
        loop_neq_sum(out, out, &A->fitw[d], 1.0);
        for (int a = 0; a < NCOL; a++)
            t.a[a] += A->r1[d].a[a];
        t.b += A->r1[d].b;
        t.c += A->r1[d].c;
    }
    if (!(t.c > 0.0))
        return;
    for (int a = 0; a < NCOL; a++) {
        for (int b = 0; b < NCOL; b++)
            out->G[a][b] += t.a[a] * t.a[b] / t.c;
        out->g[a] += t.a[a] * t.b / t.c;
    }
    out->yy += t.b * t.b / t.c;
}

/* The winds' Lagrange multiplier for the set c at theta (all drives): (B - A.theta) / C. */
double loop_wind_mu(const struct an *A, const struct cand_set *c, const double *theta)
{
    double num = 0.0, den = 0.0;
    for (size_t d = 0; d < A->nd; d++) {
        num += A->r1[d].b;
        for (int i = 0; i < c->k; i++)
            num -= A->r1[d].a[c->cols[i]] * theta[i];
        den += A->r1[d].c;
    }
    return den > 0.0 ? num / den : 0.0;
}

/* Drive d's own wind for the set c at theta [m/s]: its free fit less its share of the
 * constraint (mu = 0: a held-out drive's own, free). */
double loop_wind_of(const struct an *A, size_t d, const struct cand_set *c, const double *theta,
                    double mu)
{
    const struct r1 *r = &A->r1[d];
    double w = r->b - mu * r->c;
    if (!(r->c > 0.0))
        return 0.0;
    for (int i = 0; i < c->k; i++)
        w -= r->a[c->cols[i]] * theta[i];
    return w;
}

/* What theta leaves of the summed residual on q [kW]: the part's bias. */
static double neq_bias(const struct neq *q, const int *cols, int k, const double *theta)
{
    double b = q->s_y;
    for (int i = 0; i < k; i++)
        b -= theta[i] * q->s_j[cols[i]];
    return b;
}

/* Fits and scores a set: theta on the fitting part, SSE there and held out. With the drives'
 * own winds allowed (A->dw_ok), a held-out drive is judged after its own wind: the car's
 * properties from the others must predict it, the day's wind is its own. */
int loop_score(struct an *A, struct cand_set *c)
{
    double sse_held = 0.0;
    struct neq all_w;
    const struct neq *all = &A->fit_all;
    if (c->dw) {
        loop_neq_dw(A, SIZE_MAX, &all_w);
        all = &all_w;
    }
    if (loop_neq_fit(all, c->cols, c->k, c->theta, &c->sse_fit, NULL) != 0)
        return -1;
    c->bias_held = c->meas_held = 0.0;
    for (size_t d = 0; d < A->nd; d++) {
        if (A->lodo) {
            struct neq rest;
            double th[MAX_SET + 1], s;
            if (c->dw)
                loop_neq_dw(A, d, &rest);
            else
                loop_neq_sum(&rest, &A->fit_all, &A->fit[d], -1.0);
            if (loop_neq_fit(&rest, c->cols, c->k, th, &s, NULL) != 0)
                return -1;
            if (A->dw_ok && A->r1[d].c > 0.0) {
                int cw[MAX_SET + 1];
                memcpy(cw, c->cols, (size_t)c->k * sizeof(int));
                cw[c->k] = HW;
                th[c->k] = loop_wind_of(A, d, c, th, 0.0);
                sse_held += neq_sse(&A->fitw[d], c->cols, c->k, th);
                c->bias_held += fabs(neq_bias(&A->fit[d], cw, c->k + 1, th));
            } else {
                sse_held += neq_sse(&A->fit[d], c->cols, c->k, th);
                c->bias_held += fabs(neq_bias(&A->fit[d], c->cols, c->k, th));
            }
            c->meas_held += fabs(A->fit[d].s_m);
        } else {
            sse_held += neq_sse(&A->held[d], c->cols, c->k, c->theta);
            c->bias_held += fabs(neq_bias(&A->held[d], c->cols, c->k, c->theta));
            c->meas_held += fabs(A->held[d].s_m);
        }
    }
    c->sse_held = sse_held;
    {
        double ratio = neff_ratio(A, c);
        size_t nh = 0;
        for (size_t d = 0; d < A->nd; d++)
            nh += A->lodo ? A->fit[d].n : A->held[d].n;
        c->n_eff = (double)all->n * ratio;
        c->n_eff_held = (double)nh * ratio;
    }
    if (c->n_eff < 3.0)
        c->n_eff = 3.0;
    return 0;
}

/* BIC of c against the base set b (both scored): the effective count of the larger. */
double loop_dbic(const struct cand_set *c, const struct cand_set *b)
{
    if (!(c->sse_fit > 0.0) || !(b->sse_fit > 0.0))
        return 0.0;
    return c->n_eff * log(c->sse_fit / b->sse_fit) + (double)(c->params - b->params) * log(c->n_eff);
}

/* The cosine of two signatures on q (1: nearly collinear, the guard rails' ambiguity). */
double loop_cosine(const struct neq *q, int a, int b)
{
    double den = sqrt(q->G[a][a] * q->G[b][b]);
    return den > 0.0 ? q->G[a][b] / den : 0.0;
}
