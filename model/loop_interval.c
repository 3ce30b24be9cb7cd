/* loop_interval: each drive's predicted energy with an interval from the held-out spread. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_cdf.h>

#include "loop.h"
#include "loop_int.h"

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* What a new drive's |energy error| stays within at the level, from n held-out errors e [%]
 * (overwritten): split conformal, the ceil(level (n + 1))-th smallest |e| (its coverage is at
 * least the level for drives like these, whatever their errors' distribution), when n is
 * large enough for the level (4 for 80 %); else Student's t on their RMS with n degrees of
 * freedom, widened by sqrt(1 + 1/n) for the new drive. NAN under 2 errors. */
static double spread_pct(double *e, size_t n, double level)
{
    size_t k;
    double ss = 0.0;
    if (n < 2)
        return (double)NAN;
    for (size_t i = 0; i < n; i++) {
        e[i] = fabs(e[i]);
        ss += e[i] * e[i];
    }
    qsort(e, n, sizeof(double), cmp_double);
    k = (size_t)ceil(level * (double)(n + 1) - 1e-9);
    if (k >= 1 && k <= n)
        return e[k - 1];
    return gsl_cdf_tdist_Pinv(0.5 + 0.5 * level, (double)n) * sqrt(ss / (double)n) *
           sqrt(1.0 + 1.0 / (double)n);
}

/* One drive's own held-out part (split): the part's energy error as a bias the whole drive
 * may carry, and the spread of the whole drive's energy that its blocks' residuals imply
 * (their standard deviation over the drive's blocks, widened by their lag-1 autocorrelation),
 * together at the level's normal quantile. p, soc: the drive's run as predicted; o: scratch
 * of nobs. NAN without a held-out part or energy. */
static double own_spread_pct(const struct dw *w, const double *p, const double *soc, double *o,
                             double e_whole_kwh, double z)
{
    struct acc_m h;
    double s1 = 0.0, s2 = 0.0, s11 = 0.0, prev = 0.0, dur = 0.0, bias, m, var, rho, f, sd_kwh;
    size_t nh = 0, nlag = 0;
    int have = 0;

    memset(&h, 0, sizeof(h));
    loop_metrics_add(w, p, soc, w->n_fit, w->n, &h);
    bias = loop_metrics_of(&h).energy_error_pct;
    loop_obs_of(w, p, soc, o);
    for (size_t k = 0; k < w->nobs; k++) {
        double r = w->meas[k] - o[k];
        dur += (double)(w->hi[k] - w->lo[k]) * w->m->d.dt_s;
        if (w->part[k] != 1)
            continue;
        s1 += r;
        s2 += r * r;
        if (have) {
            s11 += r * prev;
            nlag++;
        }
        prev = r;
        have = 1;
        nh++;
    }
    if (nh < 3 || !isfinite(bias) || !(fabs(e_whole_kwh) > 1e-9))
        return (double)NAN;
    m = s1 / (double)nh;
    var = fmax(0.0, s2 / (double)nh - m * m);
    rho = var > 0.0 && nlag ? (s11 / (double)nlag - m * m) / var : 0.0;
    rho = fmin(fmax(rho, 0.0), 0.96);
    f = (1.0 + rho) / (1.0 - rho);
    /* the drive's blocks summed: sd sqrt(N f) of one block's kW, over its mean length */
    sd_kwh = sqrt(var * (double)w->nobs * f) * (dur / (double)w->nobs) / 3600.0;
    return z * sqrt(bias * bias + pow(100.0 * sd_kwh / fabs(e_whole_kwh), 2.0));
}

/* Each drive's spread from the other drives' energy errors (m[j], nd of them) into out[d];
 * e: scratch of nd. */
static void others(const struct an *A, double *e, double level,
                   const struct ev_loop_metrics *const *m, double *out)
{
    for (size_t d = 0; d < A->nd; d++) {
        size_t k = 0;
        for (size_t j = 0; j < A->nd; j++)
            if (j != d && isfinite(m[j]->energy_error_pct))
                e[k++] = m[j]->energy_error_pct;
        out[d] = spread_pct(e, k, level);
    }
}

/* The interval of every drive's predictions (per[d].before and after): with three drives or
 * more from the other drives' held-out errors (each drive was itself predicted from the
 * others' fit), and for a profile calibrated on all of them from e_car (each drive as the
 * car's properties alone predicted it; NULL: as after); with fewer, the profile's own
 * calibration for the declared car's prediction where it has one, else the drive's own
 * held-out part. */
void loop_intervals(const struct an *A, const struct exact *X, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per, const double *e_car)
{
    const double level = A->o->interval_level;
    size_t nmax = 2 * A->nd + 1;
    double *e;
    const struct ev_loop_metrics **mb, **ma;

    for (size_t d = 0; d < A->nd; d++)
        nmax = A->w[d].nobs > nmax ? A->w[d].nobs : nmax;
    e = malloc(nmax * sizeof(double));
    mb = malloc(2 * A->nd * sizeof(*mb)); /* NOLINT(bugprone-sizeof-expression): pointers */
    rep->interval_method = EV_INTERVAL_NONE;
    if (!e || !mb || !(level > 0.0 && level < 1.0)) {
        free(e);
        free(mb);
        return;
    }
    ma = mb + A->nd;
    for (size_t d = 0; d < A->nd; d++) {
        mb[d] = &per[d].before;
        ma[d] = &per[d].after;
    }
    if (A->lodo) {
        size_t n = 0;
        others(A, e, level, mb, e + A->nd); /* (scratch past the first nd) */
        for (size_t d = 0; d < A->nd; d++)
            per[d].before_interval_pct = e[A->nd + d];
        others(A, e, level, ma, e + A->nd);
        for (size_t d = 0; d < A->nd; d++)
            per[d].energy_interval_pct = e[A->nd + d];
        for (size_t d = 0; d < A->nd; d++) {
            double x = e_car ? e_car[d] : per[d].after.energy_error_pct;
            if (isfinite(x))
                e[n++] = x;
        }
        rep->calib_interval_pct = spread_pct(e, n, level);
        rep->interval_method = EV_INTERVAL_HELDOUT_DRIVES;
    } else {
        double z = gsl_cdf_ugaussian_Pinv(0.5 + 0.5 * level);
        int prior = isfinite(A->o->prior_interval_pct);
        for (size_t d = 0; d < A->nd; d++) {
            const struct dw *w = &A->w[d];
            int run = X->k_d[d] > 0; /* the guard's last runs are the named effects' */
            per[d].before_interval_pct =
                prior ? A->o->prior_interval_pct
                      : own_spread_pct(w, w->p0, w->s0, e, per[d].energy_measured_kwh, z);
            per[d].energy_interval_pct =
                run ? own_spread_pct(w, w->p, w->s, e, per[d].energy_measured_kwh, z)
                    : per[d].before_interval_pct;
        }
        rep->interval_method = prior ? EV_INTERVAL_PROFILE : EV_INTERVAL_BLOCKS;
    }
    free(e);
    free(mb);
}
