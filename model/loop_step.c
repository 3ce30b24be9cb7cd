/* loop_step: the analysis's 1 s step. A drive sampled faster (an archive session's 0.1 s grid)
 * is averaged to whole seconds before the loop sees it: the loop compares 10 s blocks of power
 * and SOC windows of minutes, the thesis's drive-cycle simulation steps by 1 s (ch. 4), and a
 * GPS speed is a 1 Hz measurement the grid only interpolates; at 0.1 s the same answer cost ten
 * times the runs (issue 20: a 24 h session 2.9 s, now under 0.5 s). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "loop.h"
#include "loop_int.h"

/* The samples a step averages: ratio r when dt_s is 1/r s (r = 2 .. 1000), else 1. */
static size_t step_ratio(double dt_s)
{
    double r;
    if (!(dt_s > 0.0) || dt_s >= 1.0)
        return 1;
    r = round(1.0 / dt_s);
    if (r < 2.0 || r > 1000.0 || fabs(r * dt_s - 1.0) > 1e-9)
        return 1;
    return (size_t)r;
}

/* A channel over step k's window of samples lo .. hi-1: NAN unless each sample has the value
 * (whole: power, current, accessories, energies not to be made up from part of a second), or
 * the mean of those that have one (the conditions: air, temperatures). */
static double mean_of(const double *x, size_t lo, size_t hi, int whole)
{
    double s = 0.0;
    size_t k = 0;
    for (size_t j = lo; j < hi; j++)
        if (isfinite(x[j])) {
            s += x[j];
            k++;
        }
    return k > 0 && (!whole || k == hi - lo) ? s / (double)k : (double)NAN;
}

static int average(const struct ev_meas *m, size_t r, struct ev_meas *out, double **buf)
{
    /* Step k is what a 1 s drive's sample k is (ch. 4's discretisation, and a drive table's):
     * the speed, elevation and SOC at k seconds (sample k r), and the power, current, loads and
     * conditions of the second that ends there (the mean of samples k r - r + 1 .. k r). */
    enum { POINT, WHOLE, ANY };
    size_t n = m->d.n, ns = (n - 1) / r + 1, nch = 0;
    const double *in[16];
    double **to[16];
    int how[16];
    double *b;
    unsigned char *valid;
    double *speed, *elev, *power, *soc, *cur, *wind, *angle, *rho, *tbat, *acc, *air, *cabin,
        *clim;

    *out = *m;
    *buf = NULL;
#define CH(src, dst, h) \
    do { \
        in[nch] = (src); \
        to[nch] = &(dst); \
        how[nch] = (h); \
        (dst) = NULL; \
        nch++; \
    } while (0)
    CH(m->d.speed_mps, speed, POINT);
    CH(m->d.elevation_m, elev, POINT);
    CH(m->d.soc, soc, POINT);
    CH(m->d.power_w, power, WHOLE);
    CH(m->d.current_a, cur, WHOLE);
    CH(m->accessory_w, acc, WHOLE);
    CH(m->wind_mps, wind, ANY);
    CH(m->wind_angle_rad, angle, ANY); /* (set apart below: an angle's mean is a vector's) */
    CH(m->air_density_kg_m3, rho, ANY);
    CH(m->battery_temp_c, tbat, ANY);
    CH(m->air_temp_c, air, ANY);
    CH(m->cabin_temp_c, cabin, ANY);
    CH(m->climate_on, clim, ANY);
#undef CH
    b = malloc(nch * ns * sizeof(double) + ns);
    if (!b)
        return -1;
    valid = (unsigned char *)(b + nch * ns);
    for (size_t c = 0; c < nch; c++)
        if (in[c])
            *to[c] = b + c * ns;
    for (size_t k = 0; k < ns; k++) {
        size_t j = k * r, lo = k > 0 ? j - r + 1 : 0, hi = j + 1;
        int ok = loop_is_valid(m, j);
        /* a step is measured when each sample of its second is (a gap's edge is no step) */
        for (size_t i = lo; ok && i < j; i++)
            ok = loop_is_valid(m, i);
        valid[k] = (unsigned char)ok;
        for (size_t c = 0; c < nch; c++)
            if (in[c])
                (*to[c])[k] = how[c] == POINT ? in[c][j] : mean_of(in[c], lo, hi, how[c] == WHOLE);
        if (angle) {
            double sx = 0.0, sy = 0.0;
            for (size_t i = lo; i < hi; i++)
                if (isfinite(m->wind_angle_rad[i])) {
                    sx += cos(m->wind_angle_rad[i]);
                    sy += sin(m->wind_angle_rad[i]);
                }
            angle[k] = sx != 0.0 || sy != 0.0 ? atan2(sy, sx) : (double)NAN;
        }
        if (clim && isfinite(clim[k]))
            clim[k] = clim[k] >= 0.5; /* on for most of the second */
        if (!ok)
            speed[k] = (double)NAN;
    }
    out->d = (struct ev_drive){ns, m->d.dt_s * (double)r, speed, elev, power, soc, cur};
    out->valid = valid;
    out->accessory_w = acc;
    out->wind_mps = wind;
    out->wind_angle_rad = angle;
    out->air_density_kg_m3 = rho;
    out->battery_temp_c = tbat;
    out->air_temp_c = air;
    out->cabin_temp_c = cabin;
    out->climate_on = clim;
    *buf = b;
    return 0;
}

int loop_steps_make(const struct ev_meas *drives, size_t nd, double min_s, struct loop_steps *S)
{
    memset(S, 0, sizeof(*S));
    S->nd = nd;
    S->steps = calloc(nd, sizeof(*S->steps));
    S->bufs = calloc(nd, sizeof(*S->bufs));
    S->ratio = calloc(nd, sizeof(*S->ratio));
    if (!S->steps || !S->bufs || !S->ratio) {
        loop_steps_free(S);
        return -1;
    }
    for (size_t d = 0; d < nd; d++) {
        size_t measured = 0;
        S->ratio[d] = step_ratio(drives[d].d.dt_s);
        S->steps[d] = drives[d];
        if (S->ratio[d] == 1)
            continue;
        if (average(&drives[d], S->ratio[d], &S->steps[d], &S->bufs[d]) != 0) {
            loop_steps_free(S);
            return -1;
        }
        for (size_t i = 0; i < S->steps[d].d.n; i++)
            measured += loop_is_valid(&S->steps[d], i);
        if ((double)measured * S->steps[d].d.dt_s < min_s) { /* short: as sampled (cheap) */
            free(S->bufs[d]);
            S->bufs[d] = NULL;
            S->steps[d] = drives[d];
            S->ratio[d] = 1;
        }
    }
    return 0;
}

void loop_steps_counts(const struct loop_steps *S, const struct ev_meas *drives,
                       struct ev_loop_report *rep, struct ev_loop_drive_report *per)
{
    size_t all = 0, held = 0;
    for (size_t d = 0; d < S->nd; d++) {
        const struct ev_meas *m = &drives[d], *st = &S->steps[d];
        size_t r = S->ratio[d], from = 0, left = per[d].heldout, samples = 0, heldout = 0;
        rep->step_s = fmax(rep->step_s, st->d.dt_s);
        if (r > 1) {
            /* the held-out part is each drive's last steps (or, drive by drive, all of it):
             * the drive's own samples from the first of its first held-out step's second */
            if (!rep->leave_one_out && left > 0) {
                for (from = st->d.n; from > 0 && left > 0; from--)
                    left -= loop_is_valid(st, from - 1);
                from = from > 0 ? from * r - r + 1 : 0;
            }
            for (size_t i = 0; i < m->d.n; i++)
                if (loop_is_valid(m, i)) {
                    samples++;
                    heldout += i >= from && per[d].heldout > 0;
                }
            per[d].samples = samples;
            per[d].heldout = heldout;
        }
        all += per[d].samples;
        held += per[d].heldout;
    }
    rep->n_samples = all;
    rep->n_heldout = held;
    rep->n_fit = rep->leave_one_out ? all : all - held;
}

void loop_steps_free(struct loop_steps *S)
{
    for (size_t d = 0; S->bufs && d < S->nd; d++)
        free(S->bufs[d]);
    free(S->steps);
    free(S->bufs);
    free(S->ratio);
    memset(S, 0, sizeof(*S));
}
