/* grade: elevation to grade by least squares over distance (see grade.h). */
#include <math.h>

#include "forces.h"
#include "grade.h"

/* Least-squares slope of z on x over k points of the ring from start, about the first point
 * (so that long drives lose no digits). */
static double slope_of(const double *x, const double *z, size_t k, size_t mask, size_t start)
{
    double sx = 0, sz = 0, sxx = 0, sxz = 0, x0, m = (double)k, den;
    x0 = x[start & mask];
    for (size_t j = 0; j < k; j++) {
        double xi = x[(start + j) & mask] - x0, zi = z[(start + j) & mask];
        sx += xi;
        sz += zi;
        sxx += xi * xi;
        sxz += xi * zi;
    }
    den = sxx - sx * sx / m;
    return den > 1e-9 ? (sxz - sx * sz / m) / den : 0.0;
}

double ev_grade_push(struct ev_grade *g, double x_m, double z_m)
{
    const size_t mask = EV_GRADE_RING - 1;
    if (!isfinite(z_m))
        return (double)NAN;
    while (g->n > 0 && (g->n == EV_GRADE_RING || x_m - g->x[g->head] > EV_GRADE_WINDOW_M)) {
        g->head = (g->head + 1) & mask;
        g->n--;
    }
    if (g->n == 0 || x_m - g->x[(g->head + g->n - 1) & mask] >= EV_GRADE_POINT_M) {
        g->x[(g->head + g->n) & mask] = x_m;
        g->z[(g->head + g->n) & mask] = z_m;
        g->n++;
    }
    if (g->n < 5 || x_m - g->x[g->head] < 0.5 * EV_GRADE_WINDOW_M)
        return 0.0;
    return slope_of(g->x, g->z, g->n, mask, g->head);
}

/* Distances with the kept points marked in place: a kept point's distance as it is, a
 * skipped one's as -x - 1 (distances are never negative), so no flag array is needed. */
static double dist_of(double enc)
{
    return enc >= 0.0 ? enc : -enc - 1.0;
}

/* The batch conditioning on encoded distances xe (see dist_of); writes out as it goes. */
static void condition(double *xe, const double *elev_m, size_t n, double *out)
{
    const double half = 0.5 * EV_GRADE_WINDOW_M;
    size_t lo = 0, hi = 0;
    double last = 0.0, z = (double)NAN, s_prev = 0.0;
    int any = 0;

    /* the kept points: a finite elevation 2 m of travel after the last kept one */
    for (size_t i = 0; i < n; i++) {
        if (isfinite(elev_m[i]) && (!any || xe[i] - last >= EV_GRADE_POINT_M)) {
            if (!any)
                z = elev_m[i];
            last = xe[i];
            any = 1;
        } else {
            xe[i] = -xe[i] - 1.0;
        }
    }
    if (!any)
        z = 0.0;
    for (size_t i = 0; i < n; i++) {
        double sx = 0, sz = 0, sxx = 0, sxz = 0, m = 0, den, s, x0 = dist_of(xe[i]);
        while (lo < n && dist_of(xe[lo]) < x0 - half)
            lo++;
        if (hi < lo)
            hi = lo;
        while (hi < n && dist_of(xe[hi]) <= x0 + half)
            hi++;
        /* the least-squares slope of the kept points within +-half, about x0 */
        for (size_t j = lo; j < hi; j++) {
            double xi, zi;
            if (xe[j] < 0.0)
                continue;
            xi = xe[j] - x0;
            zi = elev_m[j];
            sx += xi;
            sz += zi;
            sxx += xi * xi;
            sxz += xi * zi;
            m += 1.0;
        }
        den = m >= 3.0 ? sxx - sx * sx / m : 0.0;
        if (den > 1e-9 && dist_of(xe[hi - 1]) - dist_of(xe[lo]) >= 0.25 * EV_GRADE_WINDOW_M)
            s = (sxz - sx * sz / m) / den;
        else /* too little road in the window: keep the last grade (0 at the start) */
            s = s_prev;
        /* the slopes as an elevation profile from the first elevation; Eq. 3 reads it back */
        if (i > 0)
            z += 0.5 * (s_prev + s) * (x0 - dist_of(xe[i - 1]));
        s_prev = s;
        out[i] = z;
    }
}

void ev_grade_condition_x(const double *x_m, const double *elev_m, size_t n, double *out,
                          double *scratch)
{
    for (size_t i = 0; i < n; i++)
        scratch[i] = x_m[i] > 0.0 ? x_m[i] : 0.0;
    condition(scratch, elev_m, n, out);
}

void ev_grade_condition(const double *speed_mps, const double *elev_m, size_t n, double dt_s,
                        double *out, double *scratch)
{
    double x = 0.0;
    for (size_t i = 0; i < n; i++) {
        if (i > 0)
            x += 0.5 * (fmax(speed_mps[i - 1], 0.0) + fmax(speed_mps[i], 0.0)) * dt_s;
        scratch[i] = x;
    }
    condition(scratch, elev_m, n, out);
}

size_t ev_grade_clamped(const double *speed_mps, const double *elev_m, size_t n, double dt_s)
{
    size_t k = 0;
    for (size_t i = 1; i < n; i++) {
        double run = 0.5 * (speed_mps[i - 1] + speed_mps[i]) * dt_s;
        if (run > 1e-9 && isfinite(elev_m[i]) && isfinite(elev_m[i - 1]) &&
            fabs(elev_m[i] - elev_m[i - 1]) / run > EV_MAX_SLOPE)
            k++;
    }
    return k;
}
