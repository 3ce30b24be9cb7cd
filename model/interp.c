/* interp: table lookups for torque curves, efficiency maps and voltage maps. */
#include <math.h>

#include "interp.h"

/* Index i of the interval [a[i], a[i+1]] holding v, for v inside the axis. */
static int interval(const double *a, int n, double v)
{
    int lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (a[mid] <= v)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

/* Position of v on axis a: interval index and fraction in [0, 1], clamped. */
static void locate(const double *a, int n, double v, int *i, double *f)
{
    if (n < 2 || v <= a[0]) {
        *i = 0;
        *f = 0.0;
        return;
    }
    if (v >= a[n - 1]) {
        *i = n - 2;
        *f = 1.0;
        return;
    }
    *i = interval(a, n, v);
    *f = (v - a[*i]) / (a[*i + 1] - a[*i]);
}

double ev_table1_eval(const struct ev_table1 *t, double x)
{
    int i;
    double f;

    if (t->n <= 0)
        return 0.0;
    if (t->n == 1)
        return t->y[0];
    locate(t->x, t->n, x, &i, &f);
    return t->y[i] + f * (t->y[i + 1] - t->y[i]);
}

double ev_table2_eval(const struct ev_table2 *m, double x, double y)
{
    int ix, iy, ix1, iy1;
    double fx, fy, z0, z1;

    if (m->nx <= 0 || m->ny <= 0)
        return 0.0;
    locate(m->x, m->nx, x, &ix, &fx);
    locate(m->y, m->ny, y, &iy, &fy);
    ix1 = m->nx > 1 ? ix + 1 : ix;
    iy1 = m->ny > 1 ? iy + 1 : iy;
    z0 = m->z[iy][ix] + fx * (m->z[iy][ix1] - m->z[iy][ix]);
    z1 = m->z[iy1][ix] + fx * (m->z[iy1][ix1] - m->z[iy1][ix]);
    return z0 + fy * (z1 - z0);
}

static int axis_valid(const double *a, int n, int max)
{
    if (n < 1 || n > max)
        return 0;
    for (int i = 0; i < n; i++) {
        if (!isfinite(a[i]))
            return 0;
        if (i > 0 && !(a[i] > a[i - 1]))
            return 0;
    }
    return 1;
}

int ev_table1_valid(const struct ev_table1 *t)
{
    if (!axis_valid(t->x, t->n, EV_TABLE1_MAX))
        return 0;
    for (int i = 0; i < t->n; i++)
        if (!isfinite(t->y[i]))
            return 0;
    return 1;
}

int ev_table2_valid(const struct ev_table2 *m)
{
    if (!axis_valid(m->x, m->nx, EV_TABLE2_MAX) || !axis_valid(m->y, m->ny, EV_TABLE2_MAX))
        return 0;
    for (int iy = 0; iy < m->ny; iy++)
        for (int ix = 0; ix < m->nx; ix++)
            if (!isfinite(m->z[iy][ix]))
                return 0;
    return 1;
}
