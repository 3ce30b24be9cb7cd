/* loop: joint effect selection on measured drives, pooled, guarded (see loop.h). */
#include <math.h>
#include <stdio.h> /* snprintf, for the reason text */
#include <stdlib.h>
#include <string.h>

#include "battery.h"
#include "forces.h"
#include "grade.h"
#include "loop.h"
#include "powertrain.h"
#include "residual.h"
#include "sim.h"
#include "units.h"

#define NPE 7          /* the power effects, accessory .. regen (EV_EFFECT_* 0..6) */
#define NCOL (NPE + 1) /* and a switching accessory */
#define SW NPE         /* its column */
#define MIN_S 120.0 /* seconds of measured drive */
#define MAX_SET 3

/* Finite-difference steps of the linearisation, in each effect's unit. */
static const double step_of[NPE] = {1.0, 100.0, 1.0, 30.0, 0.05, -0.05, 0.1};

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

/* --- the shadow run --- */

static int is_valid(const struct ev_meas *m, size_t i)
{
    return (!m->valid || m->valid[i]) && isfinite(m->d.speed_mps[i]);
}

/* A sample whose step the model ran: measured, and so was the one before (the first sample
 * after a gap only places the car). */
static int stepped(const struct ev_meas *m, size_t i)
{
    return i > 0 && is_valid(m, i) && is_valid(m, i - 1);
}

/* Runs v over the prepared road (sp, el) of m with k effects; p (W, NAN in gaps) and soc. */
static int run(const struct ev_vehicle *v0, struct ev_vehicle *vv, const struct ev_meas *m,
               const double *sp, const double *el, const struct ev_loop_effect *eff, int k,
               double *p, double *soc)
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in base, in;
    struct ev_step_out out;
    size_t n = m->d.n;
    double soc0 = (double)NAN;
    int resume = 1;

    *vv = *v0;
    for (size_t i = 0; m->d.soc && i < n && !isfinite(soc0); i++)
        if (is_valid(m, i) && isfinite(m->d.soc[i]))
            soc0 = m->d.soc[i];
    if (isfinite(soc0))
        vv->pack.initial_soc_pct = soc0 * 100.0; /* start where the drive started */
    if (ev_derive(vv, &d) != 0)
        return -1;
    memset(&base, 0, sizeof(base));
    base.dt_s = m->d.dt_s;
    base.mass_kg = d.mass_kg;
    base.accessory_w = vv->accessory_w;
    base.wind_mps = vv->env.wind_mps;
    base.wind_angle_rad = vv->env.wind_angle_deg * EV_PI / 180.0;
    base.air_density_kg_m3 = vv->env.air_density_kg_m3;
    /* effects that hold the whole drive act on the base inputs (the capacity on d) */
    for (int j = 0; j < k; j++)
        if (!isfinite(eff[j].from_s) && !isfinite(eff[j].to_s))
            ev_effect_add(vv, &d, &base, eff[j].effect, eff[j].value);
    ev_state_init(vv, &d, &s);
    for (size_t i = 0; i < n; i++) {
        double t = (double)i * m->d.dt_s;
        if (!is_valid(m, i)) {
            p[i] = (double)NAN;
            soc[i] = s.soc;
            resume = 1;
            continue;
        }
        if (resume) {
            /* the start, or after a gap: the car is where the measurement says */
            s.v_mps = sp[i];
            if (m->d.soc && isfinite(m->d.soc[i])) {
                s.soc = m->d.soc[i];
                s.cr_ah = (1.0 - s.soc) * d.c_total_ah;
            }
            p[i] = (double)NAN;
            soc[i] = s.soc;
            resume = 0;
            continue;
        }
        in = base;
        if (m->accessory_w && isfinite(m->accessory_w[i])) /* measured; what it cannot see, and
                                                              any effect, on top */
            in.accessory_w = m->accessory_w[i] + vv->accessory_extra_w +
                             (base.accessory_w - vv->accessory_w);
        if (m->wind_mps && isfinite(m->wind_mps[i]) && isfinite(m->wind_angle_rad[i])) {
            in.wind_mps = m->wind_mps[i];
            in.wind_angle_rad = m->wind_angle_rad[i];
        }
        if (m->air_density_kg_m3 && isfinite(m->air_density_kg_m3[i]))
            in.air_density_kg_m3 = m->air_density_kg_m3[i];
        if (m->battery_temp_c && isfinite(m->battery_temp_c[i]))
            vv->pack.temperature_c = m->battery_temp_c[i];
        for (int j = 0; j < k; j++) {
            double from = isfinite(eff[j].from_s) ? eff[j].from_s : -1.0;
            double to = isfinite(eff[j].to_s) ? eff[j].to_s : HUGE_VAL;
            if ((isfinite(eff[j].from_s) || isfinite(eff[j].to_s)) && t > from && t <= to)
                ev_effect_add(vv, &d, &in, eff[j].effect, eff[j].value);
        }
        in.v_target_mps = sp[i];
        in.theta_rad = ev_road_angle_rad(el[i - 1], el[i], sp[i - 1], sp[i], m->d.dt_s);
        ev_step(vv, &d, &s, &in, &out);
        p[i] = out.p_batt_w;
        soc[i] = s.soc;
    }
    return 0;
}

/* The road as the model drives it: speed as measured (0 in gaps), elevation conditioned. */
static int prepare(const struct ev_meas *m, double *sp, double *el)
{
    size_t n = m->d.n;
    double *scratch = malloc(2 * n * sizeof(double));
    if (!scratch)
        return -1;
    for (size_t i = 0; i < n; i++)
        sp[i] = is_valid(m, i) && m->d.speed_mps[i] > 0.0 ? m->d.speed_mps[i] : 0.0;
    if (m->road_as_given) {
        memcpy(el, m->d.elevation_m, n * sizeof(double));
    } else {
        /* each stretch between gaps on its own: the car moved on while nothing was logged,
         * and the elevation's jump across a gap is no grade */
        size_t a = 0;
        while (a < n) {
            size_t b = a;
            if (!is_valid(m, a)) {
                el[a] = a > 0 ? el[a - 1] : m->d.elevation_m[a];
                a++;
                continue;
            }
            while (b < n && is_valid(m, b))
                b++;
            ev_grade_condition(sp + a, m->d.elevation_m + a, b - a, m->d.dt_s, el + a, scratch);
            a = b;
        }
    }
    free(scratch);
    return 0;
}

int ev_loop_shadow(const struct ev_vehicle *v, const struct ev_meas *m,
                   const struct ev_loop_effect *eff, int k, double *p_w, double *soc)
{
    size_t n = m->d.n;
    double *buf = malloc(2 * (n ? n : 1) * sizeof(double));
    struct ev_vehicle *vv = malloc(sizeof(*vv));
    int rc = -1;
    if (buf && vv && prepare(m, buf, buf + n) == 0)
        rc = run(v, vv, m, buf, buf + n, eff, k, p_w, soc);
    free(buf);
    free(vv);
    return rc;
}

/* --- one drive's observations --- */

struct dw {
    const struct ev_meas *m;
    size_t n, n_fit;        /* samples; the split (split mode) */
    size_t n_meas;          /* measured samples */
    double *sp, *el, *p0, *s0, *p, *s;
    int soc_only;
    double e_ref_kwh;       /* what a whole SOC is worth */
    size_t *anc;            /* SOC anchors: the SOC reading changes between anc-1 and anc */
    double *anc_v;          /* the crossing: the mean of the two readings */
    size_t n_anc;
    size_t nobs;
    size_t *lo, *hi;        /* observation k spans samples [lo, hi) (SOC: anchors lo, hi) */
    int *part;              /* 0 fitting part, 1 held out */
    double *meas;           /* measured observation [kW] */
    double *obs0;           /* the declared model's */
    double *y;              /* (meas - declared) / sigma */
    double *J;              /* J[c * nobs + k]: d(model obs)/d(value) / sigma, NCOL columns */
    double sigma;
};

/* The model's observations from a run. */
static void obs_of(const struct dw *w, const double *p, const double *soc, double *out)
{
    for (size_t k = 0; k < w->nobs; k++) {
        if (w->soc_only) {
            size_t a = w->lo[k], b = w->hi[k];
            double dt = (double)(b - a) * w->m->d.dt_s;
            double s_a = 0.5 * (soc[a - 1] + soc[a]), s_b = 0.5 * (soc[b - 1] + soc[b]);
            out[k] = -(s_b - s_a) * w->e_ref_kwh * 3600.0 / dt;
        } else {
            double sum = 0.0;
            int c = 0;
            for (size_t i = w->lo[k]; i < w->hi[k]; i++)
                if (stepped(w->m, i) && isfinite(w->m->d.power_w[i]) && isfinite(p[i])) {
                    sum += p[i];
                    c++;
                }
            out[k] = c ? sum / c / 1000.0 : 0.0;
        }
    }
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Blocks of battery power, or windows between SOC steps; their measured values. */
static int make_obs(struct dw *w, const struct ev_loop_opts *o, int split)
{
    size_t n = w->n, cap, block = (size_t)(o->block_s / w->m->d.dt_s + 0.5);
    const struct ev_meas *m = w->m;

    if (block < 1)
        block = 1;
    cap = n / block + 2;
    w->lo = malloc(cap * sizeof(size_t));
    w->hi = malloc(cap * sizeof(size_t));
    w->part = malloc(cap * sizeof(int));
    w->meas = malloc(cap * sizeof(double));
    w->obs0 = malloc(cap * sizeof(double));
    if (!w->lo || !w->hi || !w->part || !w->meas || !w->obs0)
        return -1;
    w->nobs = 0;
    if (!w->soc_only) {
        for (size_t a = 1; a < n; a += block) {
            size_t b = a + block < n ? a + block : n, c = 0;
            double sum = 0.0;
            for (size_t i = a; i < b; i++)
                if (stepped(m, i) && isfinite(m->d.power_w[i])) {
                    sum += m->d.power_w[i];
                    c++;
                }
            if (2 * c < block || b - a < block)
                continue;
            if (split && a < w->n_fit && b > w->n_fit)
                continue; /* straddles the split */
            w->lo[w->nobs] = a;
            w->hi[w->nobs] = b;
            w->part[w->nobs] = split && a >= w->n_fit;
            w->meas[w->nobs] = sum / (double)c / 1000.0;
            w->nobs++;
        }
        return 0;
    }
    /* SOC: a reading that changes between two measured seconds fixes the SOC at the step */
    w->anc = malloc(n * sizeof(size_t));
    w->anc_v = malloc(n * sizeof(double));
    if (!w->anc || !w->anc_v)
        return -1;
    w->n_anc = 0;
    for (size_t i = 1; i < n; i++)
        if (is_valid(m, i) && is_valid(m, i - 1) && isfinite(m->d.soc[i]) &&
            isfinite(m->d.soc[i - 1]) && m->d.soc[i] != m->d.soc[i - 1]) {
            w->anc[w->n_anc] = i;
            w->anc_v[w->n_anc++] = 0.5 * (m->d.soc[i] + m->d.soc[i - 1]);
        }
    for (size_t j = 0; j + 1 < w->n_anc;) {
        size_t a = w->anc[j], k = j + 1, gap = 0;
        while (k < w->n_anc && (double)(w->anc[k] - a) * m->d.dt_s < o->soc_window_s)
            k++;
        if (k >= w->n_anc)
            break;
        for (size_t i = a; i < w->anc[k] && !gap; i++)
            gap = !stepped(m, i);
        if (gap) { /* a window never spans a gap: start again after it */
            j++;
            continue;
        }
        if (!(split && a < w->n_fit && w->anc[k] > w->n_fit)) {
            double dt = (double)(w->anc[k] - a) * m->d.dt_s;
            w->lo[w->nobs] = a;
            w->hi[w->nobs] = w->anc[k];
            w->part[w->nobs] = split && a >= w->n_fit;
            w->meas[w->nobs] = -(w->anc_v[k] - w->anc_v[j]) * w->e_ref_kwh * 3600.0 / dt;
            w->nobs++;
        }
        j = k;
    }
    return 0;
}

/* The noise of the declared residual from its first differences (robust, blind to slow
 * effects): the drives' weights when they are pooled. */
static double noise_of(const double *r, size_t n)
{
    double *d = malloc((n ? n : 1) * sizeof(double)), s;
    size_t k = 0;
    if (!d)
        return 1.0;
    for (size_t i = 1; i < n; i++)
        d[k++] = fabs(r[i] - r[i - 1]);
    if (k == 0) {
        free(d);
        return 1.0;
    }
    qsort(d, k, sizeof(double), cmp_double);
    s = 1.4826 * d[k / 2] / sqrt(2.0);
    free(d);
    return s > 1e-3 ? s : 1e-3;
}

/* --- metrics over a sample range of a run --- */

struct acc_m {
    double e_model, e_meas, sse_p, sse_s;
    size_t n_p, n_s;
};

static void metrics_add(const struct dw *w, const double *p, const double *soc, size_t lo,
                        size_t hi, struct acc_m *a)
{
    const struct ev_meas *m = w->m;
    double dt = m->d.dt_s;
    for (size_t i = lo; i < hi; i++) {
        if (!is_valid(m, i))
            continue;
        if (!w->soc_only && stepped(m, i) && isfinite(m->d.power_w[i]) && isfinite(p[i])) {
            double r = (m->d.power_w[i] - p[i]) / 1000.0;
            a->e_meas += m->d.power_w[i] * dt / 3.6e6;
            a->e_model += p[i] * dt / 3.6e6;
            a->sse_p += r * r;
            a->n_p++;
        }
        if (m->d.soc && isfinite(m->d.soc[i])) {
            double r = (m->d.soc[i] - soc[i]) * 100.0;
            a->sse_s += r * r;
            a->n_s++;
        }
    }
    if (w->soc_only) {
        /* the SOC-implied energy between the first and the last step of each stretch
         * without a gap inside the range, against the model's over the same seconds */
        size_t j = 0;
        while (j < w->n_anc) {
            size_t f = j, l = j;
            double e = 0.0;
            if (w->anc[j] < lo || w->anc[j] >= hi) {
                j++;
                continue;
            }
            while (l + 1 < w->n_anc && w->anc[l + 1] < hi) {
                int gap = 0;
                for (size_t i = w->anc[l]; i < w->anc[l + 1] && !gap; i++)
                    gap = !stepped(m, i);
                if (gap)
                    break;
                l++;
            }
            if (l > f) {
                for (size_t i = w->anc[f]; i < w->anc[l]; i++)
                    e += p[i] * dt / 3.6e6;
                a->e_meas += -(w->anc_v[l] - w->anc_v[f]) * w->e_ref_kwh;
                a->e_model += e;
            }
            j = l + 1;
        }
    }
}

static struct ev_loop_metrics metrics_of(const struct acc_m *a)
{
    struct ev_loop_metrics r;
    r.energy_error_pct = fabs(a->e_meas) > 1e-9 ? (a->e_model - a->e_meas) / fabs(a->e_meas) * 100.0
                                                : (double)NAN;
    r.power_rmse_kw = a->n_p ? sqrt(a->sse_p / (double)a->n_p) : (double)NAN;
    r.soc_rmse_pct = a->n_s ? sqrt(a->sse_s / (double)a->n_s) : (double)NAN;
    return r;
}

/* --- small linear algebra --- */

/* Solves A x = b (k x k, row-major, copied) by Gaussian elimination with pivoting; A^-1 into
 * inv when not NULL. Returns 0, or -1 if singular. */
static int solve(const double *a_in, const double *b_in, int k, double *x, double *inv)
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

/* Normal equations of one drive's observations of one part: G = J'J, g = J'y, yy = y'y over
 * the columns cols (k of them). */
struct neq {
    double G[NCOL][NCOL], g[NCOL], yy;
    double s_y, s_j[NCOL], s_m; /* unweighted sums [kW]: residual, signatures, measured */
    size_t n;
};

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

static void neq_sum(struct neq *out, const struct neq *a, const struct neq *b, double sign)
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
static int neq_fit(const struct neq *q, const int *cols, int k, double *theta, double *sse,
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
    if (solve(A, b, k, theta, inv) != 0)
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

/* --- the analysis --- */

struct an {
    const struct ev_vehicle *v;
    struct ev_vehicle *vv;       /* scratch copy for runs */
    const struct ev_loop_opts *o;
    struct dw *w;
    size_t nd;
    int lodo;                    /* leave one drive out */
    struct neq *fit, *held;      /* per drive: fitting part, held-out part (split) */
    struct neq fit_all;
    double *sw_col;              /* the switching accessory's column (drive 0), nobs */
    size_t sw_lo, sw_hi;         /* on for observations [sw_lo, sw_hi) (drive 0) */
    double neutral[NPE];
    double lo_b[NPE], hi_b[NPE]; /* physical bounds of the values */
    int usable[NCOL];            /* a column with a signature */
};

/* The set being scored: columns and, for the switching load, its observation range. */
struct cand_set {
    int k;
    int cols[MAX_SET];
    size_t sw_lo, sw_hi;
    double theta[MAX_SET], sse_fit, sse_held, bic, n_eff, n_eff_held;
    double bias_held, meas_held; /* the held-out parts' residual and measurement summed per
                                    drive, then their magnitudes over the drives [kW] */
    int params;                  /* fitted numbers, switching times included */
};

static double value_of(const struct an *A, int col, double theta)
{
    return (col == SW ? 0.0 : A->neutral[col]) + theta;
}

static int physical(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++) {
        int e = c->cols[i] == SW ? EV_EFFECT_ACCESSORY : c->cols[i];
        double x = value_of(A, c->cols[i], c->theta[i]);
        if (!(x >= A->lo_b[e] && x <= A->hi_b[e]))
            return 0;
    }
    return 1;
}

/* Lag-1 autocorrelation of the fitting part's leftover: the share of independent blocks. */
static double neff_ratio(const struct an *A, const struct cand_set *c)
{
    double s0 = 0.0, s1 = 0.0, r;
    for (size_t d = 0; d < A->nd; d++) {
        const struct dw *w = &A->w[d];
        double prev = 0.0;
        int have = 0;
        for (size_t k = 0; k < w->nobs; k++) {
            double res = w->y[k];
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
static void sw_fill(struct an *A, size_t lo, size_t hi)
{
    const struct dw *w = &A->w[0];
    for (size_t k = 0; k < w->nobs; k++)
        A->sw_col[k] = k >= lo && k < hi ? w->J[(size_t)EV_EFFECT_ACCESSORY * w->nobs + k] : 0.0;
    A->sw_lo = lo;
    A->sw_hi = hi;
}

/* Rebuilds the normal equations (the switching column changes with its range). */
static void neq_build(struct an *A)
{
    memset(&A->fit_all, 0, sizeof(A->fit_all));
    for (size_t d = 0; d < A->nd; d++) {
        memset(&A->fit[d], 0, sizeof(A->fit[d]));
        memset(&A->held[d], 0, sizeof(A->held[d]));
        neq_add(&A->fit[d], &A->w[d], A->lodo ? -1 : 0, d == 0 ? A->sw_col : NULL);
        if (!A->lodo)
            neq_add(&A->held[d], &A->w[d], 1, d == 0 ? A->sw_col : NULL);
        neq_sum(&A->fit_all, &A->fit_all, &A->fit[d], 1.0);
    }
}

/* Fits and scores a set: theta on the fitting part, SSE there and held out. */
static double neq_bias(const struct neq *q, const int *cols, int k, const double *theta)
{
    double b = q->s_y;
    for (int i = 0; i < k; i++)
        b -= theta[i] * q->s_j[cols[i]];
    return b;
}

static int score(struct an *A, struct cand_set *c)
{
    double sse_held = 0.0;
    if (neq_fit(&A->fit_all, c->cols, c->k, c->theta, &c->sse_fit, NULL) != 0)
        return -1;
    c->bias_held = c->meas_held = 0.0;
    for (size_t d = 0; d < A->nd; d++) {
        if (A->lodo) {
            struct neq rest;
            double th[MAX_SET], s;
            neq_sum(&rest, &A->fit_all, &A->fit[d], -1.0);
            if (neq_fit(&rest, c->cols, c->k, th, &s, NULL) != 0)
                return -1;
            sse_held += neq_sse(&A->fit[d], c->cols, c->k, th);
            c->bias_held += fabs(neq_bias(&A->fit[d], c->cols, c->k, th));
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
        c->n_eff = (double)A->fit_all.n * ratio;
        c->n_eff_held = (double)nh * ratio;
    }
    if (c->n_eff < 3.0)
        c->n_eff = 3.0;
    return 0;
}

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

/* BIC of c against the base set b (both scored): the effective count of the larger. */
static double dbic(const struct cand_set *c, const struct cand_set *b)
{
    if (!(c->sse_fit > 0.0) || !(b->sse_fit > 0.0))
        return 0.0;
    return c->n_eff * log(c->sse_fit / b->sse_fit) + (double)(c->params - b->params) * log(c->n_eff);
}

static double cosine(const struct neq *q, int a, int b)
{
    double den = sqrt(q->G[a][a] * q->G[b][b]);
    return den > 0.0 ? q->G[a][b] / den : 0.0;
}

static int collinear_in(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++)
        for (int j = i + 1; j < c->k; j++)
            if (fabs(cosine(&A->fit_all, c->cols[i], c->cols[j])) >= A->o->collinear)
                return 1;
    return 0;
}

/* The best switching range for drive 0 on top of the set base (its columns fixed): scans
 * every on/off pair of observation boundaries of the fitting part (and "on to the end")
 * with prefix sums, O(1) per pair. Fills c and returns 0, or -1 if none fits. */
static int best_switch(struct an *A, const struct cand_set *base, struct cand_set *best)
{
    const struct dw *w = &A->w[0];
    size_t nf = 0, K = w->nobs;
    double *pj2, *pjy, *pjx[MAX_SET];
    int m = base->k, found = 0;
    double best_sse = HUGE_VAL;
    size_t bl = 0, bh = 0;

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
    /* observation indices of the fitting part are 0 .. nf-1 (split: they come first) */
    for (size_t lo = 0; lo < nf; lo++) {
        for (size_t hi = lo + 3; hi <= nf + 1; hi++) {
            size_t h = hi > nf ? K : hi; /* nf + 1: on to the end of the drive */
            double Am[(MAX_SET + 1) * (MAX_SET + 1)], b[MAX_SET + 1], th[MAX_SET + 1], s;
            int k = m + 1;
            if ((lo == 0 && h == K) || hi == nf)
                continue; /* the whole drive is the constant accessory; off exactly where the
                             fitting part ends is "on to the end" as far as the fit can tell */
            for (int i = 0; i < m; i++) {
                for (int j = 0; j < m; j++)
                    Am[i * k + j] = A->fit_all.G[base->cols[i]][base->cols[j]];
                Am[i * k + m] = Am[m * k + i] = pjx[i][hi > nf ? nf : h] - pjx[i][lo];
                b[i] = A->fit_all.g[base->cols[i]];
            }
            Am[m * k + m] = pj2[hi > nf ? nf : h] - pj2[lo];
            b[m] = pjy[hi > nf ? nf : h] - pjy[lo];
            if (!(Am[m * k + m] > 0.0) || solve(Am, b, k, th, NULL) != 0)
                continue;
            s = A->fit_all.yy;
            for (int i = 0; i < k; i++) {
                s -= 2.0 * th[i] * b[i];
                for (int j = 0; j < k; j++)
                    s += th[i] * th[j] * Am[i * k + j];
            }
            if (s < best_sse && th[m] > 0.0) {
                best_sse = s;
                bl = lo;
                bh = h;
                found = 1;
            }
        }
    }
    free(pj2);
    if (!found)
        return -1;
    *best = *base;
    best->cols[m] = SW;
    best->k = m + 1;
    best->sw_lo = bl;
    best->sw_hi = bh;
    best->params = base->params + 1 + (bl > 0) + (bh < K);
    sw_fill(A, bl, bh);
    neq_build(A);
    return score(A, best);
}

static int has_col(const struct cand_set *c, int col)
{
    for (int i = 0; i < c->k; i++)
        if (c->cols[i] == col)
            return 1;
    return 0;
}

/* A plain set whose effects all have signatures and none is collinear with another. */
static int allowed(const struct an *A, const struct cand_set *c)
{
    for (int i = 0; i < c->k; i++)
        if (!A->usable[c->cols[i]])
            return 0;
    return !collinear_in(A, c);
}

/* Forward selection over jointly refitted subsets (see loop.h). Writes the reason when the
 * answer is none. */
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
    return has_col(t, SW) && t->sw_hi < A->w[0].nobs && t->sse_held <= cur->sse_held * (1.0 + 1e-9);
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

static const char *set_name(const struct cand_set *c)
{
    return c->cols[0] == SW ? "a switching accessory" : ev_effect_info(c->cols[0])->name;
}

/* Forward selection over jointly refitted subsets (see loop.h): each round takes, among the
 * sets one effect larger than the current (every subset, not only supersets: two effects can
 * replace the one that was the best compromise alone; and a switching load on top of every
 * smaller one), the one with the lowest BIC that earns its place. Writes the reason when the
 * answer is none. */
static void select_set(struct an *A, struct cand_set *cur, char *reason, size_t rlen)
{
    struct cand_set none;
    const double thr = A->o->bic_threshold;
    char first_why[256] = "";

    memset(&none, 0, sizeof(none));
    sw_fill(A, 0, 0);
    neq_build(A);
    score(A, &none);
    *cur = none;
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
            t.params = t.k;
            sw_fill(A, 0, 0);
            if (!allowed(A, &t) || score(A, &t) != 0)
                continue;
            if (!physical(A, &t)) {
                if (!unphys || t.sse_fit < unphys_c.sse_fit) {
                    unphys_c = t;
                    unphys = 1;
                }
                continue;
            }
            t.bic = dbic(&t, cur);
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
                if (best_switch(A, &base, &t) != 0 || collinear_in(A, &t) || !physical(A, &t))
                    continue;
                t.bic = dbic(&t, cur) + thr;
                offer(A, &t, cur, &top, &have_top, &ok, &have_ok);
            }
        }
        if (!have_ok) {
            if (size == 1 && !have_top && unphys) {
                int e = unphys_c.cols[0];
                snprintf(first_why, sizeof(first_why),
                         "the best fit, %s = %.4g %s, is outside the physical bounds (%.4g to "
                         "%.4g)", ev_effect_info(e)->name, value_of(A, e, unphys_c.theta[0]),
                         ev_effect_info(e)->unit, A->lo_b[e], A->hi_b[e]);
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
            sw_fill(A, ok.sw_lo, ok.sw_hi);
            neq_build(A);
            score(A, &ok);
            ok.bic = dbic(&ok, cur) + thr;
        }
        *cur = ok;
    }
    if (cur->k == 0)
        snprintf(reason, rlen, "%s", first_why[0] ? first_why : "no effect is supported");
    /* leave the switching column as the chosen set has it */
    if (has_col(cur, SW))
        sw_fill(A, cur->sw_lo, cur->sw_hi);
    else
        sw_fill(A, 0, 0);
    neq_build(A);
}

/* The effects of a set as ev_loop_effect entries (values from theta). */
static int set_effects(const struct an *A, const struct cand_set *c, const double *theta,
                       struct ev_loop_effect *out)
{
    const struct dw *w = &A->w[0];
    for (int i = 0; i < c->k; i++) {
        int col = c->cols[i];
        memset(&out[i], 0, sizeof(out[i]));
        out[i].effect = col == SW ? EV_EFFECT_ACCESSORY : col;
        out[i].value = value_of(A, col, theta[i]);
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

/* The declared run of every drive (p0, s0), its observations and the noise that weighs the
 * drives when they are pooled: one scale per kind of comparison (the median of the drives'
 * own), so that drives of one kind count by their length, not by how steady they were. */
static int declare(struct an *A)
{
    double sig[2][1000];
    size_t ns[2] = {0, 0};
    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        double *r = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
        if (!r || run(A->v, A->vv, w->m, w->sp, w->el, NULL, 0, w->p0, w->s0) != 0) {
            free(r);
            return -1;
        }
        obs_of(w, w->p0, w->s0, w->obs0);
        for (size_t j = 0; j < w->nobs; j++)
            r[j] = w->meas[j] - w->obs0[j];
        w->sigma = noise_of(r, w->nobs);
        sig[w->soc_only][ns[w->soc_only]++] = w->sigma;
        free(r);
    }
    for (int k = 0; k < 2; k++)
        if (ns[k])
            qsort(sig[k], ns[k], sizeof(double), cmp_double);
    for (size_t d = 0; d < A->nd; d++)
        A->w[d].sigma = sig[A->w[d].soc_only][ns[A->w[d].soc_only] / 2];
    return 0;
}

/* Observations y (measured - model at the effects eff, k of them) and the signatures J of
 * every drive there: one run per column, each effect nudged by its step. */
static int linearise(struct an *A, const struct ev_loop_effect *eff, int k)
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
            if (run(A->v, A->vv, w->m, w->sp, w->el, eff, k, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            obs_of(w, w->p, w->s, base);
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
            if (run(A->v, A->vv, w->m, w->sp, w->el, e2, kk, w->p, w->s) != 0) {
                free(base);
                return -1;
            }
            obs_of(w, w->p, w->s, alt);
            for (size_t j = 0; j < w->nobs; j++)
                w->J[(size_t)c * w->nobs + j] = (alt[j] - base[j]) / step_of[c] / w->sigma;
        }
        free(base);
    }
    return 0;
}

/* Exact metrics of every drive for effects eff (per drive: eff_d[d], k each). */
static void exact_metrics(struct an *A, struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS],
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
        if (run(A->v, A->vv, w->m, w->sp, w->el, eff_d[d], k_d[d], w->p, w->s) != 0)
            continue;
        memset(&one, 0, sizeof(one));
        metrics_add(w, w->p, w->s, lo, w->n, &one);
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
            metrics_add(w, w->p, w->s, 0, w->n, &whole_d[d]);
        }
        if (held_block_sse) {
            double *o = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
            if (o) {
                obs_of(w, w->p, w->s, o);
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

/* Physical bounds of each effect for this vehicle (issue 13's guard rails). */
static void bounds(struct an *A, double v_mean)
{
    const struct ev_vehicle *v = A->v;
    double mass = ev_vehicle_mass_kg(v), f_roll, cda, eta;
    if (v->roadload.enabled) {
        f_roll = v->roadload.a_n + v->roadload.b_n_per_mps * v_mean;
        cda = 2.0 * v->roadload.c_n_per_mps2 / (v->roadload.rho_ref_kg_m3 > 0 ? v->roadload.rho_ref_kg_m3 : 1.225);
    } else {
        f_roll = v->rolling_model == EV_ROLLING_ADVANCED
                     ? ev_force_rolling_grover_n(v->body.tire_pressure_kpa, mass * EV_G_MPS2,
                                                 v->rolling.a_rr, v->rolling.b_rr, v->rolling.d_rr,
                                                 v->rolling.alpha, v->rolling.beta, v_mean)
                     : v->body.crr * mass * EV_G_MPS2;
        cda = (v->aero_model == EV_AERO_ADVANCED ? v->aero.a_d : v->body.cd) * v->body.frontal_area_m2;
    }
    /* the best efficiency anywhere in the chain: a factor may not lift it above 1 */
    eta = ev_drivetrain_efficiency(&v->drivetrain);
    if (v->motor.use_map && v->motor.eff_map.nx > 0) {
        double best = 0.0;
        for (int iy = 0; iy < v->motor.eff_map.ny; iy++)
            for (int ix = 0; ix < v->motor.eff_map.nx; ix++)
                best = fmax(best, v->motor.eff_map.z[iy][ix]);
        eta *= best;
    } else {
        eta *= v->motor.efficiency;
    }
    A->lo_b[EV_EFFECT_ACCESSORY] = -v->accessory_w / 1000.0 - 0.1; /* not below no load */
    A->hi_b[EV_EFFECT_ACCESSORY] = 50.0;
    A->lo_b[EV_EFFECT_MASS] = -0.9 * mass;
    A->hi_b[EV_EFFECT_MASS] = 3.0 * mass;
    A->lo_b[EV_EFFECT_HEADWIND] = -25.0;
    A->hi_b[EV_EFFECT_HEADWIND] = 25.0;
    A->lo_b[EV_EFFECT_ROLLING] = -f_roll;
    A->hi_b[EV_EFFECT_ROLLING] = 10.0 * f_roll + 500.0;
    A->lo_b[EV_EFFECT_DRAG_AREA] = -cda;
    A->hi_b[EV_EFFECT_DRAG_AREA] = 3.0 * cda + 1.0;
    A->lo_b[EV_EFFECT_DRIVETRAIN] = 0.5;
    A->hi_b[EV_EFFECT_DRIVETRAIN] = eta > 0.0 ? fmin(1.5, 1.0 / eta) : 1.5;
    A->lo_b[EV_EFFECT_REGEN] = 0.0;
    A->hi_b[EV_EFFECT_REGEN] = 1.0;
}

/* The capacity (ch. 3): the SOC the measured current implies against the measured SOC; the
 * SOC is linear in 1/factor, fitted on the fitting parts of the drives with power, current
 * and SOC. Fills the candidate; significant as the power effects are judged. */
static void capacity_candidate(struct an *A, struct ev_candidate *c, double *factor_out)
{
    double sxx = 0, sxy = 0, syy = 0, u = 1.0, sse0_h = 0, sse1_h = 0, sse1_f;
    size_t nf = 0, nh = 0;
    struct ev_derived d;
    c->effect = EV_EFFECT_CAPACITY;
    c->heldout_soc_rmse_pct = (double)NAN;
    *factor_out = (double)NAN;
    if (ev_derive(A->v, &d) != 0)
        return;
    /* per drive: soc_meas - soc0 = -u q, q the Peukert charge from the measured current over
     * the declared capacity; x = q, y = soc0 - soc_meas; u = 1 / factor */
    for (int pass = 0; pass < 2; pass++) {
        for (size_t k = 0; k < A->nd; k++) {
            const struct dw *w = &A->w[k];
            const struct ev_meas *m = w->m;
            double q = 0.0, soc0 = (double)NAN;
            if (w->soc_only || !m->d.soc || !m->d.current_a)
                continue;
            for (size_t i = 0; i < w->n; i++) {
                int held = A->lodo ? 0 : i >= w->n_fit;
                if (!stepped(m, i)) {
                    soc0 = (double)NAN; /* after a gap the SOC counts from where it is */
                    q = 0.0;
                }
                if (!is_valid(m, i) || !isfinite(m->d.soc[i]))
                    continue;
                if (!isfinite(soc0)) {
                    soc0 = m->d.soc[i];
                    q = 0.0;
                    continue;
                }
                if (i > 0 && isfinite(m->d.current_a[i]))
                    q += ev_pack_dcr_ah(&A->v->pack, A->v->battery_model, m->d.current_a[i],
                                        m->d.dt_s) / d.c_total_ah;
                if (pass == 0 && !held) {
                    double y = soc0 - m->d.soc[i];
                    sxx += q * q;
                    sxy += q * y;
                    syy += y * y;
                    nf++;
                } else if (pass == 1 && held) {
                    double r0 = (soc0 - q - m->d.soc[i]) * 100.0;
                    double r1 = (soc0 - u * q - m->d.soc[i]) * 100.0;
                    sse0_h += r0 * r0;
                    sse1_h += r1 * r1;
                    nh++;
                }
            }
        }
        if (pass == 0) {
            if (nf < 30 || !(sxx > 0.0))
                return;
            u = sxy / sxx;
        }
    }
    if (!(u > 0.0))
        return;
    c->fitted = 1;
    c->value = 1.0 / u;
    sse1_f = syy - u * sxy;
    {
        double sse0_f = syy - 2.0 * sxy + sxx; /* u = 1 */
        double s2 = sse1_f > 0.0 ? sse1_f / (double)(nf > 1 ? nf - 1 : 1) : 0.0;
        double n_eff = (double)nf / 60.0; /* SOC samples are far from independent: minutes */
        if (n_eff < 3.0)
            n_eff = 3.0;
        c->stderr_value = sqrt(s2 / sxx) / (u * u) * sqrt((double)nf / n_eff);
        c->delta_bic = sse0_f > 0.0 && sse1_f > 0.0 ? n_eff * log(sse1_f / sse0_f) + log(n_eff) : 0.0;
        c->explained = sse0_f > 0.0 ? 1.0 - sse1_f / sse0_f : 0.0;
    }
    if (nh > 0) {
        c->heldout_soc_rmse_pct = sqrt(sse1_h / (double)nh);
        c->significant = c->delta_bic < -A->o->bic_threshold &&
                         sqrt(sse1_h) < (1.0 - A->o->min_improvement) * sqrt(sse0_h) &&
                         sqrt(sse0_h / (double)nh) - sqrt(sse1_h / (double)nh) > 0.1 &&
                         c->value >= 0.5 && c->value <= 1.5;
    }
    *factor_out = c->value;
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
            if (is_valid(m, i)) {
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
        if (!w->sp || prepare(m, w->sp, w->sp + n) != 0)
            goto out;
        w->el = w->sp + n;
        w->p0 = w->el + n;
        w->s0 = w->p0 + n;
        w->p = w->s0 + n;
        w->s = w->p + n;
        rep->grade_clamped += ev_grade_clamped(w->sp, w->el, n, m->d.dt_s);
        if (make_obs(w, o, !A.lodo) != 0)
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
    bounds(&A, v_n > 0 ? v_sum / v_n : 10.0);
    if (declare(&A) != 0 || linearise(&A, NULL, 0) != 0)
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
    neq_build(&A);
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
    exact_metrics(&A, eff_d, k_d, &held0, whole0, &blk0, &abs0);
    rep->before = metrics_of(&held0);
    for (size_t d = 0; d < nd; d++) {
        per[d].before = metrics_of(&whole0[d]);
        per[d].energy_measured_kwh = whole0[d].e_meas;
        per[d].energy_model_kwh = whole0[d].e_model;
        per[d].heldout = 0;
        for (size_t i = A.lodo ? 0 : A.w[d].n_fit; i < A.w[d].n; i++)
            per[d].heldout += is_valid(A.w[d].m, i);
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
        sw_fill(&A, 0, 0);
        neq_build(&A);
        score(&A, &none);
        for (int e = 0; e < NPE; e++) {
            struct ev_candidate *c = &rep->cand[e];
            struct cand_set t;
            double inv[1], s2;
            struct acc_m h;
            memset(&t, 0, sizeof(t));
            t.k = 1;
            t.cols[0] = e;
            t.params = 1;
            if (!A.usable[e] || score(&A, &t) != 0 ||
                neq_fit(&A.fit_all, t.cols, 1, t.theta, &s2, inv) != 0)
                continue;
            c->fitted = 1;
            c->value = value_of(&A, e, t.theta[0]);
            s2 = t.sse_fit / (double)(A.fit_all.n > 2 ? A.fit_all.n - 1 : 1);
            c->stderr_value = sqrt(inv[0] * s2 * (double)A.fit_all.n / t.n_eff);
            c->delta_bic = dbic(&t, &none);
            c->explained = none.sse_fit > 0.0 ? 1.0 - t.sse_fit / none.sse_fit : 0.0;
            for (size_t d = 0; d < nd; d++) {
                double th = t.theta[0];
                if (A.lodo) {
                    struct neq rest;
                    double s;
                    neq_sum(&rest, &A.fit_all, &A.fit[d], -1.0);
                    if (neq_fit(&rest, t.cols, 1, &th, &s, NULL) != 0)
                        th = t.theta[0];
                }
                memset(&eff_d[d][0], 0, sizeof(eff_d[d][0]));
                eff_d[d][0].effect = e;
                eff_d[d][0].value = value_of(&A, e, th);
                eff_d[d][0].from_s = eff_d[d][0].to_s = (double)NAN;
                k_d[d] = 1;
            }
            exact_metrics(&A, eff_d, k_d, &h, NULL, NULL, NULL);
            {
                struct ev_loop_metrics mm = metrics_of(&h);
                c->heldout_energy_error_pct = mm.energy_error_pct;
                c->heldout_power_rmse_kw = mm.power_rmse_kw;
                c->heldout_soc_rmse_pct = mm.soc_rmse_pct;
            }
            c->significant = c->delta_bic < -o->bic_threshold &&
                             sqrt(t.sse_held) < (1.0 - o->min_improvement) * sqrt(none.sse_held) &&
                             physical(&A, &t);
        }
        for (size_t d = 0; d < nd; d++)
            k_d[d] = 0;
    }
    cap_factor = (double)NAN;
    if (!o->effects || (o->effects & (1u << EV_EFFECT_CAPACITY)))
        capacity_candidate(&A, &rep->cand[EV_EFFECT_CAPACITY], &cap_factor);
    if (rep->cand[EV_EFFECT_CAPACITY].fitted) {
        rep->cand[EV_EFFECT_CAPACITY].heldout_energy_error_pct = rep->before.energy_error_pct;
        rep->cand[EV_EFFECT_CAPACITY].heldout_power_rmse_kw = rep->before.power_rmse_kw;
    }

    /* the joint selection */
    select_set(&A, &chosen, rep->reason, sizeof(rep->reason));
    if (chosen.k > 0) {
        struct ev_loop_effect eff[EV_LOOP_MAX_EFFECTS];
        double lin[MAX_SET], shift[MAX_SET] = {0};
        int k = set_effects(&A, &chosen, chosen.theta, eff);
        memcpy(lin, chosen.theta, sizeof(lin));
        /* Gauss-Newton on the full model: relinearise at the estimate twice */
        for (int it = 0; it < 2; it++) {
            struct cand_set t = chosen;
            double th[MAX_SET], sse;
            if (linearise(&A, eff, k) != 0)
                break;
            if (has_col(&chosen, SW))
                sw_fill(&A, chosen.sw_lo, chosen.sw_hi);
            neq_build(&A);
            if (neq_fit(&A.fit_all, t.cols, t.k, th, &sse, NULL) != 0)
                break;
            for (int i = 0; i < k; i++) {
                eff[i].value += th[i];
                chosen.theta[i] += th[i];
            }
        }
        for (int i = 0; i < k; i++)
            shift[i] = chosen.theta[i] - lin[i];
        /* back to the declared linearisation for the standard errors and the folds */
        linearise(&A, NULL, 0);
        if (has_col(&chosen, SW))
            sw_fill(&A, chosen.sw_lo, chosen.sw_hi);
        neq_build(&A);
        {
            double inv[MAX_SET * MAX_SET], th[MAX_SET], sse, s2, ratio;
            struct cand_set t = chosen;
            score(&A, &t);
            ratio = (double)A.fit_all.n / t.n_eff;
            if (neq_fit(&A.fit_all, t.cols, t.k, th, &sse, inv) == 0) {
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
                if (score(&A, &r) == 0)
                    eff[i].delta_bic = -dbic(&t, &r);
            }
        }
        /* guard: still physical after the refinement */
        {
            struct cand_set t = chosen;
            if (!physical(&A, &t)) {
                for (int i = 0; i < k; i++) /* fall back to the linear values */
                    eff[i].value = value_of(&A, chosen.cols[i], lin[i]);
            }
        }
        /* ambiguity: a left-out effect whose signature is nearly the chosen one's */
        for (int i = 0; i < k; i++) {
            int col = chosen.cols[i], best = EV_EFFECT_NONE;
            double bc = 0.0;
            for (int e = 0; e < NPE; e++) {
                double c;
                if (e == col || has_col(&chosen, e) || !A.usable[e])
                    continue;
                c = fabs(cosine(&A.fit_all, col, e));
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
                    neq_sum(&rest, &A.fit_all, &A.fit[d], -1.0);
                    if (neq_fit(&rest, chosen.cols, k, th, &sse, NULL) == 0)
                        for (int i = 0; i < k; i++)
                            eff_d[d][i].value = value_of(&A, chosen.cols[i], th[i] + shift[i]);
                }
            }
            exact_metrics(&A, eff_d, k_d, &held1, whole1, &blk1, &abs1);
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
                if (neq_fit(&A.fit_all, chosen.cols, k, th, &sse, NULL) == 0)
                    for (int i = 0; i < k; i++) {
                        eff[i].value = value_of(&A, chosen.cols[i], th[i]);
                        shift[i] = 0.0;
                    }
            }
        }
        if (k > 0) {
            memcpy(rep->effects, eff, (size_t)k * sizeof(eff[0]));
            rep->n_effects = k;
            rep->after = metrics_of(&held1);
            for (size_t d = 0; d < nd; d++)
                per[d].after = metrics_of(&whole1[d]);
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
