/* loop_obs: the shadow run, the road, each drive's observations, noise and metrics. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "forces.h"
#include "grade.h"
#include "loop.h"
#include "loop_int.h"
#include "residual.h"
#include "sim.h"
#include "units.h"

/* --- the shadow run --- */

/* Runs v over the prepared road (sp, el) of m with k effects; p (W, NAN in gaps) and soc. A
 * climate load draws its kW per kelvin of each sample's dT (loop_climate_dt; NULL: none). */
int loop_run(const struct ev_vehicle *v0, struct ev_vehicle *vv, const struct ev_meas *m,
             const double *sp, const double *el, const double *dT,
             const struct ev_loop_effect *eff, int k, double *p, double *soc)
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in base, in;
    struct ev_step_out out;
    size_t n = m->d.n;
    double soc0 = (double)NAN, climate_kw_per_k = 0.0;
    int resume = 1;

    for (int j = 0; dT && j < k; j++)
        if (eff[j].effect == EV_EFFECT_CLIMATE)
            climate_kw_per_k += eff[j].value;

    *vv = *v0;
    for (size_t i = 0; m->d.soc && i < n && !isfinite(soc0); i++)
        if (loop_is_valid(m, i) && isfinite(m->d.soc[i]))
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
        if (!loop_is_valid(m, i)) {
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
        if (dT && climate_kw_per_k != 0.0)
            in.accessory_w += climate_kw_per_k * 1000.0 * dT[i];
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
int loop_prepare(const struct ev_meas *m, double *sp, double *el)
{
    size_t n = m->d.n;
    double *scratch = malloc(2 * n * sizeof(double));
    if (!scratch)
        return -1;
    for (size_t i = 0; i < n; i++)
        sp[i] = loop_is_valid(m, i) && m->d.speed_mps[i] > 0.0 ? m->d.speed_mps[i] : 0.0;
    if (m->road_as_given) {
        memcpy(el, m->d.elevation_m, n * sizeof(double));
    } else {
        /* each stretch between gaps on its own: the car moved on while nothing was logged,
         * and the elevation's jump across a gap is no grade */
        size_t a = 0;
        while (a < n) {
            size_t b = a;
            if (!loop_is_valid(m, a)) {
                el[a] = a > 0 ? el[a - 1] : m->d.elevation_m[a];
                a++;
                continue;
            }
            while (b < n && loop_is_valid(m, b))
                b++;
            ev_grade_condition(sp + a, m->d.elevation_m + a, b - a, m->d.dt_s, el + a, scratch);
            a = b;
        }
    }
    free(scratch);
    return 0;
}

/* The climate's temperature difference of each sample: |cabin - air| where the cabin is
 * logged, else |set_c - air| (heating below the set temperature, cooling above), 0 where the
 * climate is logged off or the air is not known. Returns 1 if any sample has one, else 0. */
int loop_climate_dt(const struct ev_meas *m, double set_c, double *dT)
{
    int any = 0;
    for (size_t i = 0; i < m->d.n; i++) {
        double air = m->air_temp_c ? m->air_temp_c[i] : (double)NAN;
        double cabin = m->cabin_temp_c && isfinite(m->cabin_temp_c[i]) ? m->cabin_temp_c[i] : set_c;
        int on = !m->climate_on || !isfinite(m->climate_on[i]) || m->climate_on[i] != 0.0;
        dT[i] = on && isfinite(air) ? fabs(cabin - air) : 0.0;
        any |= dT[i] > 0.0;
    }
    return any;
}

int ev_loop_shadow(const struct ev_vehicle *v, const struct ev_meas *m,
                   const struct ev_loop_effect *eff, int k, double *p_w, double *soc)
{
    struct ev_loop_opts o;
    size_t n = m->d.n;
    double *buf = malloc(3 * (n ? n : 1) * sizeof(double));
    struct ev_vehicle *vv = malloc(sizeof(*vv));
    int rc = -1;
    ev_loop_defaults(&o);
    if (buf && vv && loop_prepare(m, buf, buf + n) == 0) {
        double *dT = buf + 2 * n;
        rc = loop_run(v, vv, m, buf, buf + n, loop_climate_dt(m, o.climate_set_c, dT) ? dT : NULL,
                      eff, k, p_w, soc);
    }
    free(buf);
    free(vv);
    return rc;
}

/* --- one drive's observations --- */

/* The model's observations from a run. */
void loop_obs_of(const struct dw *w, const double *p, const double *soc, double *out)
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
                if (loop_stepped(w->m, i) && isfinite(w->m->d.power_w[i]) && isfinite(p[i])) {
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
int loop_make_obs(struct dw *w, const struct ev_loop_opts *o, int split)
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
                if (loop_stepped(m, i) && isfinite(m->d.power_w[i])) {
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
        if (loop_is_valid(m, i) && loop_is_valid(m, i - 1) && isfinite(m->d.soc[i]) &&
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
            gap = !loop_stepped(m, i);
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

void loop_metrics_add(const struct dw *w, const double *p, const double *soc, size_t lo,
                      size_t hi, struct acc_m *a)
{
    const struct ev_meas *m = w->m;
    double dt = m->d.dt_s;
    for (size_t i = lo; i < hi; i++) {
        if (!loop_is_valid(m, i))
            continue;
        if (!w->soc_only && loop_stepped(m, i) && isfinite(m->d.power_w[i]) && isfinite(p[i])) {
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
         * without a gap inside the range, against the model's SOC over the same seconds */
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
                    gap = !loop_stepped(m, i);
                if (gap)
                    break;
                l++;
            }
            if (l > f) {
                /* one yardstick: the model's SOC at the same two steps through the same
                 * conversion, so a model whose SOC tracks the log reads about 0 % */
                size_t af = w->anc[f], al = w->anc[l];
                e = -(0.5 * (soc[al - 1] + soc[al]) - 0.5 * (soc[af - 1] + soc[af])) * w->e_ref_kwh;
                a->e_meas += -(w->anc_v[l] - w->anc_v[f]) * w->e_ref_kwh;
                a->e_model += e;
            }
            j = l + 1;
        }
    }
}

struct ev_loop_metrics loop_metrics_of(const struct acc_m *a)
{
    struct ev_loop_metrics r;
    r.energy_error_pct = fabs(a->e_meas) > 1e-9 ? (a->e_model - a->e_meas) / fabs(a->e_meas) * 100.0
                                                : (double)NAN;
    r.power_rmse_kw = a->n_p ? sqrt(a->sse_p / (double)a->n_p) : (double)NAN;
    r.soc_rmse_pct = a->n_s ? sqrt(a->sse_s / (double)a->n_s) : (double)NAN;
    return r;
}

/* The declared run of every drive (p0, s0), its observations and the noise that weighs the
 * drives when they are pooled: one scale per kind of comparison (the median of the drives'
 * own), so that drives of one kind count by their length, not by how steady they were. */
int loop_declare(struct an *A)
{
    double sig[2][1000];
    size_t ns[2] = {0, 0};
    for (size_t d = 0; d < A->nd; d++) {
        struct dw *w = &A->w[d];
        double *r = malloc((w->nobs ? w->nobs : 1) * sizeof(double));
        if (!r || loop_run(A->v, A->vv, w->m, w->sp, w->el, w->dT, NULL, 0, w->p0, w->s0) != 0) {
            free(r);
            return -1;
        }
        loop_obs_of(w, w->p0, w->s0, w->obs0);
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
