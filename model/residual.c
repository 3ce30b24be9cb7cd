/* residual: residual analysis and one-parameter effect identification (see residual.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <gsl/gsl_blas.h>
#include <gsl/gsl_errno.h>
#include <gsl/gsl_matrix.h>
#include <gsl/gsl_multifit_nlinear.h>
#include <gsl/gsl_vector.h>

#include "battery.h"
#include "forces.h"
#include "grade.h"
#include "powertrain.h"
#include "residual.h"
#include "sim.h"
#include "units.h"

static const struct ev_effect_info effects[EV_EFFECT_COUNT] = {
    {"accessory", "kW", 0.0, 1.0, -50.0, 200.0},
    {"mass", "kg", 0.0, 100.0, -5000.0, 20000.0},
    {"headwind", "m/s", 0.0, 2.0, -25.0, 25.0}, /* a wind beyond a gale is not a drive */
    {"rolling", "N", 0.0, 50.0, -2000.0, 5000.0},
    {"drag_area", "m^2", 0.0, 0.1, -5.0, 10.0},
    {"drivetrain", "fraction", 1.0, 0.05, 0.2, 2.0},
    {"regen", "fraction", 0.0, 0.1, 0.0, 1.0},
    {"capacity", "fraction", 1.0, 0.05, 0.2, 2.0},
    {"climate", "kW/K", 0.0, 0.02, 0.0, 1.0}, /* the loop's (loop_run), from temperatures */
};

static const char *signals[EV_SIG_COUNT] = {"speed", "speed^2", "acceleration", "grade",
                                            "elevation", "time", "moving"};

const struct ev_effect_info *ev_effect_info(int effect)
{
    return (effect >= 0 && effect < EV_EFFECT_COUNT) ? &effects[effect] : NULL;
}

int ev_effect_find(const char *name)
{
    for (int i = 0; i < EV_EFFECT_COUNT; i++)
        if (strcmp(effects[i].name, name) == 0)
            return i;
    return EV_EFFECT_NONE;
}

const char *ev_signal_name(int signal)
{
    return (signal >= 0 && signal < EV_SIG_COUNT) ? signals[signal] : "?";
}

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : x > hi ? hi : x;
}

void ev_effect_add(const struct ev_vehicle *v, struct ev_derived *d, struct ev_step_in *in,
                   int effect, double value)
{
    switch (effect) {
    case EV_EFFECT_ACCESSORY:
        in->accessory_w += value * 1000.0;
        break;
    case EV_EFFECT_MASS:
        in->mass_kg += clampd(value, -0.9 * d->mass_kg, effects[EV_EFFECT_MASS].hi);
        break;
    case EV_EFFECT_HEADWIND: {
        /* added to the step's wind along the travel (the thesis's sign: + assists) */
        double along = in->wind_mps * cos(in->wind_angle_rad) - value;
        double cross = in->wind_mps * sin(in->wind_angle_rad);
        in->wind_mps = hypot(along, cross);
        in->wind_angle_rad = cross == 0.0 ? (along < 0.0 ? EV_PI : 0.0) : atan2(cross, along);
        break;
    }
    case EV_EFFECT_ROLLING:
        in->extra_force_n += value;
        break;
    case EV_EFFECT_DRAG_AREA:
        in->extra_cda_m2 += value;
        break;
    case EV_EFFECT_DRIVETRAIN:
        in->drivetrain_delta = clampd(value, effects[EV_EFFECT_DRIVETRAIN].lo,
                                      effects[EV_EFFECT_DRIVETRAIN].hi) - 1.0;
        break;
    case EV_EFFECT_REGEN:
        in->regen_delta = clampd(value, 0.0, 1.0) - v->motor.regen_ratio;
        break;
    case EV_EFFECT_CAPACITY:
        d->c_total_ah *= clampd(value, effects[EV_EFFECT_CAPACITY].lo, effects[EV_EFFECT_CAPACITY].hi);
        break;
    default:
        break;
    }
}

/* The shadow run with k effects added; any output pointer may be NULL. */
static int shadow(const struct ev_vehicle *v, const double *speed_mps, const double *elev_m,
                  size_t n, double dt_s, const int *eff, const double *val, int k, double *p_w,
                  double *soc, double *i_a)
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_step_out out;

    if (ev_derive(v, &d) != 0)
        return -1;
    memset(&in, 0, sizeof(in));
    in.dt_s = dt_s;
    in.mass_kg = d.mass_kg;
    in.accessory_w = v->accessory_w;
    in.wind_mps = v->env.wind_mps;
    in.wind_angle_rad = v->env.wind_angle_deg * EV_PI / 180.0;
    in.air_density_kg_m3 = v->env.air_density_kg_m3;
    for (int j = 0; j < k; j++)
        ev_effect_add(v, &d, &in, eff[j], val[j]);
    ev_state_init(v, &d, &s);
    s.v_mps = n > 0 ? speed_mps[0] : 0.0;
    if (n > 0) {
        if (p_w)
            p_w[0] = 0.0;
        if (soc)
            soc[0] = s.soc;
        if (i_a)
            i_a[0] = 0.0;
    }
    for (size_t i = 1; i < n; i++) {
        in.v_target_mps = speed_mps[i];
        in.theta_rad = ev_road_angle_rad(elev_m[i - 1], elev_m[i], speed_mps[i - 1], speed_mps[i],
                                         dt_s);
        ev_step(v, &d, &s, &in, &out);
        if (p_w)
            p_w[i] = out.p_batt_w;
        if (soc)
            soc[i] = s.soc;
        if (i_a)
            i_a[i] = out.i_batt_a;
    }
    return 0;
}

int ev_shadow_run(const struct ev_vehicle *v, const double *speed_mps, const double *elev_m,
                  size_t n, double dt_s, int effect, double value, double *p_w, double *soc)
{
    return shadow(v, speed_mps, elev_m, n, dt_s, &effect, &value, effect >= 0, p_w, soc, NULL);
}

int ev_shadow_current(const struct ev_vehicle *v, const double *speed_mps, const double *elev_m,
                      size_t n, double dt_s, int effect, double value, double *i_a)
{
    return shadow(v, speed_mps, elev_m, n, dt_s, &effect, &value, effect >= 0, NULL, NULL, i_a);
}

void ev_smooth(const double *in, double *out, size_t n, int half)
{
    double sum = 0.0;
    size_t lo = 0, hi = 0; /* window [lo, hi) */

    if (half <= 0) {
        memmove(out, in, n * sizeof(double));
        return;
    }
    for (size_t i = 0; i < n; i++) {
        size_t want_lo = i >= (size_t)half ? i - (size_t)half : 0;
        size_t want_hi = i + (size_t)half + 1 < n ? i + (size_t)half + 1 : n;
        while (hi < want_hi)
            sum += in[hi++];
        while (lo < want_lo)
            sum -= in[lo++];
        out[i] = sum / (double)(hi - lo);
    }
}

void ev_residual_defaults(struct ev_residual_opts *o)
{
    o->heldout_frac = 0.3;
    o->smooth_speed_half = 0;
    o->block_s = 10.0;
    o->smooth_elev_m = 100.0;
    o->bic_threshold = 10.0;
    o->min_improvement = 0.02;
    o->ambiguity = 0.9;
}

void ev_residual_prepare(const struct ev_drive *d, const struct ev_residual_opts *o,
                         double *speed_mps, double *elev_m, double *scratch)
{
    ev_smooth(d->speed_mps, speed_mps, d->n, o->smooth_speed_half);
    for (size_t i = 0; i < d->n; i++)
        if (d->speed_mps[i] <= 0.0)
            speed_mps[i] = 0.0; /* a stop stays a stop: no creeping from the smoothing */
    if (o->smooth_elev_m > 0.0) /* the one grade conditioning of every command (grade.h) */
        ev_grade_condition(speed_mps, d->elevation_m, d->n, d->dt_s, elev_m, scratch);
    else
        memmove(elev_m, d->elevation_m, d->n * sizeof(double));
}

void ev_smooth_by_distance(const double *speed_mps, const double *elev_m, double *out,
                           double *dist, size_t n, double dt_s, double half_m)
{
    double x = 0.0, sum = 0.0;
    size_t lo = 0, hi = 0;

    if (!(half_m > 0.0)) {
        memmove(out, elev_m, n * sizeof(double));
        return;
    }
    for (size_t i = 0; i < n; i++) {
        if (i > 0)
            x += 0.5 * (speed_mps[i - 1] + speed_mps[i]) * dt_s;
        dist[i] = x;
    }
    for (size_t i = 0; i < n; i++) {
        while (hi < n && dist[hi] <= dist[i] + half_m)
            sum += elev_m[hi++];
        while (dist[lo] < dist[i] - half_m)
            sum -= elev_m[lo++];
        out[i] = sum / (double)(hi - lo);
    }
}

/* Work shared by the fits of one analysis. */
struct work {
    const struct ev_vehicle *v;
    const struct ev_drive *d;
    const double *sp, *el;  /* prepared inputs */
    double *p, *soc;        /* scratch run outputs, n each */
    size_t n, n_fit;
    int k;                  /* parameters being fitted: 1, or 2 for the pair check */
    int eff[2];             /* their effects */
    double x0[2], scale[2]; /* value = x0 + scale u */
    int on_soc;             /* fit the SOC residual instead of power */
    const double *i_meas;   /* measured current, n (for the capacity fit) */
    size_t block;           /* samples per block */
    size_t n_blocks;        /* blocks in the fitting part */
    double *blk;            /* n_blocks scratch */
};

/* The ch. 3 SOC estimate driven by the measured current with the usable capacity scaled by
 * factor, into w->soc (n_run samples); the power prediction is left alone. */
static void soc_from_current(struct work *w, size_t n_run, double factor)
{
    struct ev_derived dd;
    double c, cr;

    if (ev_derive(w->v, &dd) != 0)
        return;
    c = dd.c_total_ah * clampd(factor, effects[EV_EFFECT_CAPACITY].lo, effects[EV_EFFECT_CAPACITY].hi);
    cr = (1.0 - w->d->soc[0]) * c;
    w->soc[0] = w->d->soc[0];
    for (size_t i = 1; i < n_run; i++) {
        cr += ev_pack_dcr_ah(&w->v->pack, w->v->battery_model, w->i_meas[i], w->d->dt_s);
        w->soc[i] = 1.0 - cr / c;
    }
}

/* Block means of the residual over [lo, hi): the fit works on B-second block means, in which
 * the speed noise's differenced acceleration terms cancel (they telescope into the change of
 * kinetic energy), so that an effect's signature is not drowned in it. */
static size_t block_residuals(const struct work *w, int on_soc, size_t lo, size_t hi, double *out)
{
    size_t nb = 0, b = w->block;

    for (size_t start = lo; start + b <= hi; start += b) {
        double sum = 0.0;
        for (size_t i = start; i < start + b; i++)
            sum += on_soc ? (w->d->soc[i] - w->soc[i]) * 100.0 : (w->d->power_w[i] - w->p[i]) / 1000.0;
        out[nb++] = sum / (double)b;
    }
    return nb;
}

static int fit_f(const gsl_vector *u, void *params, gsl_vector *f)
{
    struct work *w = params;
    double val[2] = {0.0, 0.0};
    size_t nb;

    for (int j = 0; j < w->k; j++)
        val[j] = w->x0[j] + w->scale[j] * gsl_vector_get(u, (size_t)j);
    if (w->eff[0] == EV_EFFECT_CAPACITY)
        soc_from_current(w, w->n_fit, val[0]);
    else if (shadow(w->v, w->sp, w->el, w->n_fit, w->d->dt_s, w->eff, val, w->k, w->p, w->soc,
                    NULL) != 0)
        return GSL_EDOM;
    nb = block_residuals(w, w->on_soc, 1, w->n_fit, w->blk);
    for (size_t k = 0; k < nb; k++)
        gsl_vector_set(f, k, w->blk[k]);
    return GSL_SUCCESS;
}

/* Fits one effect; returns 0 with the value and its standard error, -1 on failure. */
/* Effective / actual block count from the lag-1 autocorrelation rho of the block residuals
 * of the run in w: (1 - rho) / (1 + rho), rho clamped to [0, 0.95]. */
static double neff_ratio(const struct work *w, int on_soc)
{
    size_t nb = block_residuals(w, on_soc, 1, w->n_fit, w->blk);
    double m = 0.0, num = 0.0, den = 0.0, rho;

    if (nb < 3)
        return 1.0;
    for (size_t k = 0; k < nb; k++)
        m += w->blk[k];
    m /= (double)nb;
    for (size_t k = 0; k < nb; k++) {
        den += (w->blk[k] - m) * (w->blk[k] - m);
        if (k > 0)
            num += (w->blk[k] - m) * (w->blk[k - 1] - m);
    }
    rho = den > 0.0 ? clampd(num / den, 0.0, 0.95) : 0.0;
    return (1.0 - rho) / (1.0 + rho);
}

/* Fits w->k effects; returns 0 with their values and standard errors, -1 on failure. */
static int fit_one(struct work *w, double *value, double *se)
{
    const gsl_multifit_nlinear_type *T = gsl_multifit_nlinear_trust;
    gsl_multifit_nlinear_parameters fp = gsl_multifit_nlinear_default_parameters();
    gsl_multifit_nlinear_fdf fdf;
    gsl_multifit_nlinear_workspace *ws;
    size_t p = (size_t)w->k, m = w->n_blocks;
    gsl_vector *u0 = gsl_vector_alloc(p);
    gsl_matrix *cov = gsl_matrix_alloc(p, p);
    int info = 0, rc = -1;

    if (!u0 || !cov)
        goto out_free;
    memset(&fdf, 0, sizeof(fdf));
    fdf.f = fit_f;
    fdf.n = m;
    fdf.p = p;
    fdf.params = w;
    fp.h_df = 1e-4; /* finite-difference step on the scaled parameters */
    ws = gsl_multifit_nlinear_alloc(T, &fp, m, p);
    if (!ws)
        goto out_free;
    gsl_vector_set_zero(u0);
    if (gsl_multifit_nlinear_init(u0, &fdf, ws) == GSL_SUCCESS) {
        int status = gsl_multifit_nlinear_driver(60, 1e-9, 1e-9, 1e-9, NULL, NULL, &info, ws);
        if (status == GSL_SUCCESS || status == GSL_EMAXITER) {
            double chi2, ratio, dof;
            gsl_vector *f = gsl_multifit_nlinear_residual(ws);
            gsl_matrix *J = gsl_multifit_nlinear_jac(ws);
            gsl_vector *x = gsl_multifit_nlinear_position(ws);
            gsl_blas_ddot(f, f, &chi2);
            gsl_multifit_nlinear_covar(J, 0.0, cov);
            ratio = neff_ratio(w, w->eff[0] == EV_EFFECT_CAPACITY); /* w->p: the last run */
            dof = (double)m * ratio - (double)p;
            for (size_t j = 0; j < p; j++) {
                const struct ev_effect_info *ei = &effects[w->eff[j]];
                value[j] = clampd(w->x0[j] + w->scale[j] * gsl_vector_get(x, j), ei->lo, ei->hi);
                /* standard error with the residual variance over the effective blocks */
                se[j] = w->scale[j] * sqrt(gsl_matrix_get(cov, j, j) * chi2 /
                                           (dof > 1.0 ? dof : 1.0) / ratio);
            }
            rc = 0;
        }
    }
    gsl_multifit_nlinear_free(ws);
out_free:
    gsl_vector_free(u0);
    gsl_matrix_free(cov);
    return rc;
}

/* Held-out metrics of a run in w->p / w->soc over [n_fit, n). */
static void heldout(const struct work *w, double *e_pct, double *rmse_kw, double *soc_rmse)
{
    double em = 0.0, ep = 0.0, sse = 0.0, sse_soc = 0.0;
    size_t k = 0;

    for (size_t i = w->n_fit; i < w->n; i++, k++) {
        double r = (w->d->power_w[i] - w->p[i]) / 1000.0;
        em += w->d->power_w[i] * w->d->dt_s;
        ep += w->p[i] * w->d->dt_s;
        sse += r * r;
        if (w->d->soc) {
            double rs = (w->d->soc[i] - w->soc[i]) * 100.0;
            sse_soc += rs * rs;
        }
    }
    *e_pct = fabs(em) > 0.0 ? (ep - em) / fabs(em) * 100.0 : (double)NAN;
    *rmse_kw = k ? sqrt(sse / (double)k) : (double)NAN;
    *soc_rmse = (w->d->soc && k) ? sqrt(sse_soc / (double)k) : (double)NAN;
}

static double soc_rmse_heldout(const struct work *w)
{
    double sse = 0.0;
    for (size_t i = w->n_fit; i < w->n; i++) {
        double r = (w->d->soc[i] - w->soc[i]) * 100.0;
        sse += r * r;
    }
    return sqrt(sse / (double)(w->n - w->n_fit));
}

static double fit_sse(const struct work *w, int on_soc)
{
    double sse = 0.0;
    size_t nb = block_residuals(w, on_soc, 1, w->n_fit, w->blk);
    for (size_t k = 0; k < nb; k++)
        sse += w->blk[k] * w->blk[k];
    return sse;
}

/* RMS of the held-out part's block means (power in kW, or SOC in %). */
static double heldout_block_rms(const struct work *w, int on_soc)
{
    double sse = 0.0;
    size_t nb = block_residuals(w, on_soc, w->n_fit, w->n, w->blk);
    for (size_t k = 0; k < nb; k++)
        sse += w->blk[k] * w->blk[k];
    return nb ? sqrt(sse / (double)nb) : (double)NAN;
}

double ev_pearson(const double *a, const double *b, size_t lo, size_t hi)
{
    double ma = 0, mb = 0, saa = 0, sbb = 0, sab = 0, n = (double)(hi - lo);
    if (hi <= lo + 2)
        return (double)NAN;
    for (size_t i = lo; i < hi; i++) {
        ma += a[i];
        mb += b[i];
    }
    ma /= n;
    mb /= n;
    for (size_t i = lo; i < hi; i++) {
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
        sab += (a[i] - ma) * (b[i] - mb);
    }
    return (saa > 0 && sbb > 0) ? sab / sqrt(saa * sbb) : 0.0;
}

/* The candidate signals of the drive, sig[s * n + i]. */
void ev_residual_signals(const struct ev_drive *d, const double *sp, const double *el, double *sig)
{
    size_t n = d->n;
    for (size_t i = 0; i < n; i++) {
        double a = i > 0 ? (sp[i] - sp[i - 1]) / d->dt_s : 0.0;
        double th = i > 0 ? ev_road_angle_rad(el[i - 1], el[i], sp[i - 1], sp[i], d->dt_s) : 0.0;
        sig[EV_SIG_SPEED * n + i] = sp[i];
        sig[EV_SIG_SPEED2 * n + i] = sp[i] * sp[i];
        sig[EV_SIG_ACCEL * n + i] = a;
        sig[EV_SIG_GRADE * n + i] = tan(th);
        sig[EV_SIG_ELEVATION * n + i] = d->elevation_m[i];
        sig[EV_SIG_TIME * n + i] = (double)i * d->dt_s;
        sig[EV_SIG_MOVING * n + i] = sp[i] > 0.5 ? 1.0 : 0.0;
    }
}

int ev_residual_analyze(const struct ev_vehicle *v, const struct ev_drive *d,
                        const struct ev_residual_opts *o, struct ev_residual_report *rep)
{
    struct ev_vehicle *vv = NULL;
    struct work w;
    size_t n = d->n;
    double *buf = NULL, *sp, *el, *r0, *sig, *blk, sse0, sse0_soc = 0.0, mean = 0.0, var = 0.0;
    double hold0, hold0_soc;
    double best_explained = 0.0;
    gsl_error_handler_t *old_handler;
    int rc = -1;

    memset(rep, 0, sizeof(*rep));
    rep->chosen = rep->ambiguous_with = rep->second_effect = EV_EFFECT_NONE;
    if (n < 60 || !d->power_w || !d->speed_mps || !d->elevation_m || !(d->dt_s > 0.0))
        return -1;
    buf = malloc(sizeof(double) * n * (7 + EV_SIG_COUNT));
    vv = malloc(sizeof(*vv));
    if (!buf || !vv)
        goto out;
    sp = buf;
    el = sp + n;
    r0 = el + n;
    w.p = r0 + n;
    w.soc = w.p + n;
    sig = w.soc + n;
    blk = sig + (size_t)(EV_SIG_COUNT + 1) * n; /* before it: the smoothing's scratch */
    old_handler = gsl_set_error_handler_off(); /* errors are return codes here */

    *vv = *v;
    if (d->soc)
        vv->pack.initial_soc_pct = d->soc[0] * 100.0; /* start where the drive started */
    ev_residual_prepare(d, o, sp, el, sig + (size_t)EV_SIG_COUNT * n);
    ev_residual_signals(d, sp, el, sig);
    w.v = vv;
    w.d = d;
    w.sp = sp;
    w.el = el;
    w.n = n;
    w.n_fit = (size_t)((double)n * (1.0 - o->heldout_frac));
    if (w.n_fit < 30 || n - w.n_fit < 10)
        goto out_handler;
    rep->n = n;
    rep->n_fit = w.n_fit;

    /* The declared model. */
    if (ev_shadow_run(vv, sp, el, n, d->dt_s, EV_EFFECT_NONE, 0.0, w.p, w.soc) != 0)
        goto out_handler;
    for (size_t i = 0; i < n; i++)
        r0[i] = i > 0 ? (d->power_w[i] - w.p[i]) / 1000.0 : 0.0;
    for (size_t i = 1; i < n; i++)
        mean += r0[i];
    mean /= (double)(n - 1);
    for (size_t i = 1; i < n; i++)
        var += (r0[i] - mean) * (r0[i] - mean);
    rep->residual_mean_kw = mean;
    rep->residual_sd_kw = sqrt(var / (double)(n - 1));
    for (int s = 0; s < EV_SIG_COUNT; s++)
        rep->corr[s] = ev_pearson(r0, sig + (size_t)s * n, 1, n);
    w.block = (size_t)(o->block_s / d->dt_s + 0.5);
    if (w.block < 1)
        w.block = 1;
    w.n_blocks = (w.n_fit - 1) / w.block;
    w.blk = blk;
    if (w.n_blocks < 10)
        goto out_handler;
    sse0 = fit_sse(&w, 0);
    hold0 = heldout_block_rms(&w, 0);
    heldout(&w, &rep->before_energy_error_pct, &rep->before_power_rmse_kw, &rep->before_soc_rmse_pct);
    rep->n_eff_ratio = neff_ratio(&w, 0);
    /* The capacity is judged on the SOC the measured current implies, so that an error in the
     * predicted power cannot pose as a capacity change. */
    if (d->current_a) {
        w.i_meas = d->current_a;
    } else {
        double i_prev = 0.0, *im = r0; /* r0 is free again until the end */
        for (size_t i = 0; i < n; i++) {
            double p = d->power_w[i];
            double volt = ev_pack_map_voltage_v(&vv->pack, d->soc ? d->soc[i] : w.soc[i], i_prev);
            ev_battery_current_a(volt, ev_pack_resistance_ohm(&vv->pack, p), p, &im[i]);
            i_prev = im[i];
        }
        w.i_meas = im;
    }
    hold0_soc = (double)NAN;
    if (d->soc) {
        soc_from_current(&w, n, 1.0);
        sse0_soc = fit_sse(&w, 1);
        hold0_soc = heldout_block_rms(&w, 1);
    }

    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        struct ev_candidate *c = &rep->cand[e];
        double value, se, sse1, n_eff, base, hold;
        c->effect = e;
        c->heldout_soc_rmse_pct = (double)NAN;
        w.k = 1;
        w.eff[0] = e;
        w.on_soc = e == EV_EFFECT_CAPACITY;
        if ((w.on_soc && !d->soc) || e == EV_EFFECT_CLIMATE) /* no temperatures here */
            continue;
        w.x0[0] = e == EV_EFFECT_REGEN ? v->motor.regen_ratio : effects[e].neutral;
        w.scale[0] = effects[e].scale;
        if (fit_one(&w, &value, &se) != 0)
            continue;
        c->fitted = 1;
        c->value = value;
        c->stderr_value = se;
        if (e == EV_EFFECT_CAPACITY) {
            if (ev_shadow_run(vv, sp, el, n, d->dt_s, EV_EFFECT_NONE, 0.0, w.p, w.soc) != 0)
                continue;
            heldout(&w, &c->heldout_energy_error_pct, &c->heldout_power_rmse_kw, &c->heldout_soc_rmse_pct);
            soc_from_current(&w, n, value);
        } else if (ev_shadow_run(vv, sp, el, n, d->dt_s, e, value, w.p, w.soc) != 0) {
            continue;
        }
        sse1 = fit_sse(&w, w.on_soc);
        base = w.on_soc ? sse0_soc : sse0;
        /* Effective block count from this fit's own leftover (autocorrelated residuals
         * carry less information than their count). */
        n_eff = (double)w.n_blocks * neff_ratio(&w, w.on_soc);
        if (n_eff < 2.0)
            n_eff = 2.0;
        c->delta_bic = (base > 0.0 && sse1 > 0.0) ? n_eff * log(sse1 / base) + log(n_eff) : 0.0;
        c->explained = base > 0.0 ? 1.0 - sse1 / base : 0.0;
        if (e != EV_EFFECT_CAPACITY)
            heldout(&w, &c->heldout_energy_error_pct, &c->heldout_power_rmse_kw, &c->heldout_soc_rmse_pct);
        else /* the SOC error after: the capacity-scaled estimate against the measured SOC */
            c->heldout_soc_rmse_pct = soc_rmse_heldout(&w);
        hold = heldout_block_rms(&w, w.on_soc);
        c->significant = c->delta_bic < -o->bic_threshold &&
                         hold < (w.on_soc ? hold0_soc : hold0) * (1.0 - o->min_improvement);
        /* and large enough to matter: 0.1 SOC point on the held-out part */
        if (w.on_soc && !(hold0_soc - hold > 0.1))
            c->significant = 0;
    }

    /* The best-supported power effect; the capacity only when no power effect explains it. */
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        const struct ev_candidate *c = &rep->cand[e];
        if (e == EV_EFFECT_CAPACITY || !c->significant)
            continue;
        if (rep->chosen == EV_EFFECT_NONE || c->delta_bic < rep->cand[rep->chosen].delta_bic)
            rep->chosen = e;
    }
    if (rep->chosen == EV_EFFECT_NONE && rep->cand[EV_EFFECT_CAPACITY].significant)
        rep->chosen = EV_EFFECT_CAPACITY;
    if (rep->chosen != EV_EFFECT_NONE) {
        const struct ev_candidate *best = &rep->cand[rep->chosen];
        best_explained = best->explained;
        for (int e = 0; e < EV_EFFECT_COUNT; e++) {
            const struct ev_candidate *c = &rep->cand[e];
            if (e == rep->chosen || !c->significant || (e == EV_EFFECT_CAPACITY) != (rep->chosen == EV_EFFECT_CAPACITY))
                continue;
            if (c->explained >= o->ambiguity * best_explained &&
                (rep->ambiguous_with == EV_EFFECT_NONE ||
                 c->delta_bic < rep->cand[rep->ambiguous_with].delta_bic))
                rep->ambiguous_with = e;
        }
        /* Does a second effect on top of the best one still help? Then one effect of the
         * vocabulary does not explain the residual, whatever its name: say so. */
        if (rep->chosen != EV_EFFECT_CAPACITY) {
            double sse_b, hold_b, best_dbic = -o->bic_threshold;
            ev_shadow_run(vv, sp, el, n, d->dt_s, rep->chosen, best->value, w.p, w.soc);
            sse_b = fit_sse(&w, 0);
            hold_b = heldout_block_rms(&w, 0);
            for (int e2 = 0; e2 < EV_EFFECT_COUNT; e2++) {
                double val[2], se2[2], sse2, n_eff, dbic;
                if (e2 == rep->chosen || e2 == EV_EFFECT_CAPACITY || !rep->cand[e2].fitted)
                    continue;
                w.k = 2;
                w.eff[0] = rep->chosen;
                w.eff[1] = e2;
                w.x0[0] = best->value;
                w.x0[1] = e2 == EV_EFFECT_REGEN ? v->motor.regen_ratio : effects[e2].neutral;
                w.scale[0] = effects[rep->chosen].scale;
                w.scale[1] = effects[e2].scale;
                w.on_soc = 0;
                if (fit_one(&w, val, se2) != 0 ||
                    shadow(vv, sp, el, n, d->dt_s, w.eff, val, 2, w.p, w.soc, NULL) != 0)
                    continue;
                sse2 = fit_sse(&w, 0);
                n_eff = (double)w.n_blocks * neff_ratio(&w, 0);
                if (n_eff < 3.0)
                    n_eff = 3.0;
                dbic = sse2 > 0.0 && sse_b > 0.0 ? n_eff * log(sse2 / sse_b) + log(n_eff) : 0.0;
                if (dbic < best_dbic &&
                    heldout_block_rms(&w, 0) < hold_b * (1.0 - o->min_improvement)) {
                    best_dbic = dbic;
                    rep->second_effect = e2;
                }
            }
        }
        rep->after_energy_error_pct = best->heldout_energy_error_pct;
        rep->after_power_rmse_kw = best->heldout_power_rmse_kw;
        rep->after_soc_rmse_pct = best->heldout_soc_rmse_pct;
        /* What is left on the held-out part should correlate with nothing. */
        ev_shadow_run(vv, sp, el, n, d->dt_s, rep->chosen, best->value, w.p, w.soc);
        for (size_t i = 0; i < n; i++)
            r0[i] = i > 0 ? (d->power_w[i] - w.p[i]) / 1000.0 : 0.0;
        rep->confident = rep->ambiguous_with == EV_EFFECT_NONE && rep->second_effect == EV_EFFECT_NONE;
        for (int s = 0; s < EV_SIG_COUNT; s++) {
            rep->corr_after[s] = ev_pearson(r0, sig + (size_t)s * n, w.n_fit, n);
            if (rep->chosen != EV_EFFECT_CAPACITY && s != EV_SIG_TIME &&
                s != EV_SIG_ELEVATION && fabs(rep->corr_after[s]) > 0.2)
                rep->confident = 0;
        }
    } else {
        rep->after_energy_error_pct = rep->before_energy_error_pct;
        rep->after_power_rmse_kw = rep->before_power_rmse_kw;
        rep->after_soc_rmse_pct = rep->before_soc_rmse_pct;
        for (int s = 0; s < EV_SIG_COUNT; s++)
            rep->corr_after[s] = (double)NAN;
    }
    rc = 0;
out_handler:
    gsl_set_error_handler(old_handler);
out:
    free(buf);
    free(vv);
    return rc;
}

void ev_effect_apply(struct ev_vehicle *v, int effect, double value)
{
    double area = v->body.frontal_area_m2 > 0.0 ? v->body.frontal_area_m2 : 1.0;
    double mg = ev_vehicle_mass_kg(v) * EV_G_MPS2;

    switch (effect) {
    case EV_EFFECT_ACCESSORY:
        v->accessory_w += value * 1000.0;
        break;
    case EV_EFFECT_MASS:
        v->body.payload_kg += value;
        break;
    case EV_EFFECT_HEADWIND:
        v->env.wind_mps = fabs(value);
        v->env.wind_angle_deg = value >= 0.0 ? 180.0 : 0.0;
        break;
    case EV_EFFECT_ROLLING:
        if (v->roadload.enabled) /* the coastdown polynomial's a (at its reference mass) */
            v->roadload.a_n = fmax(0.0, v->roadload.a_n + value);
        else if (v->rolling_model == EV_ROLLING_ADVANCED)
            v->rolling.a_rr += value / (pow(v->body.tire_pressure_kpa, v->rolling.alpha) *
                                        pow(mg, v->rolling.beta));
        else
            v->body.crr += value / mg;
        break;
    case EV_EFFECT_DRAG_AREA:
        if (v->roadload.enabled) /* c = 1/2 rho C_D A at the profile's air */
            v->roadload.c_n_per_mps2 =
                fmax(0.0, v->roadload.c_n_per_mps2 + 0.5 * v->roadload.rho_ref_kg_m3 * value);
        else if (v->aero_model == EV_AERO_ADVANCED)
            v->aero.a_d += value / area;
        else
            v->body.cd += value / area;
        break;
    case EV_EFFECT_DRIVETRAIN:
        if (v->motor.use_map)
            for (int iy = 0; iy < v->motor.eff_map.ny; iy++)
                for (int ix = 0; ix < v->motor.eff_map.nx; ix++)
                    v->motor.eff_map.z[iy][ix] = clampd(v->motor.eff_map.z[iy][ix] * value, 0.0, 1.0);
        else
            v->motor.efficiency = clampd(v->motor.efficiency * value, 0.05, 1.0);
        break;
    case EV_EFFECT_REGEN:
        v->motor.regen_ratio = clampd(value, 0.0, 1.0);
        break;
    case EV_EFFECT_CAPACITY:
        v->pack.capacity_factor *= value; /* the usable capacity, not the mass or the rating */
        break;
    default:
        break;
    }
}
