/* plot: residual figures as SVG. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "forces.h"
#include "grade.h"
#include "plot.h"

#define W 900
#define H 360
#define M 55 /* margin */

struct axis {
    double lo, hi;
};

static void range(const double *x, size_t n, struct axis *a)
{
    a->lo = INFINITY;
    a->hi = -INFINITY;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            continue;
        a->lo = fmin(a->lo, x[i]);
        a->hi = fmax(a->hi, x[i]);
    }
    if (!(a->hi > a->lo)) {
        a->lo -= 1.0;
        a->hi += 1.0;
    }
}

static double px(double x, struct axis a, double x0, double w)
{
    return x0 + (x - a.lo) / (a.hi - a.lo) * w;
}

static double py(double y, struct axis a, double y0, double h)
{
    return y0 + h - (y - a.lo) / (a.hi - a.lo) * h;
}

static void frame(FILE *f, double x0, double y0, double w, double h, struct axis ax, struct axis ay,
                  const char *xlabel, const char *title)
{
    fprintf(f, "<rect x='%.1f' y='%.1f' width='%.1f' height='%.1f' fill='none' stroke='#444'/>\n",
            x0, y0, w, h);
    if (ay.lo < 0 && ay.hi > 0)
        fprintf(f, "<line x1='%.1f' x2='%.1f' y1='%.1f' y2='%.1f' stroke='#bbb'/>\n", x0, x0 + w,
                py(0, ay, y0, h), py(0, ay, y0, h));
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='12' text-anchor='middle'>%s</text>\n",
            x0 + w / 2, y0 + h + 32, xlabel);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='13' text-anchor='middle'>%s</text>\n",
            x0 + w / 2, y0 - 8, title);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='11' text-anchor='end'>%.3g</text>\n", x0 - 4,
            y0 + 4, ay.hi);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='11' text-anchor='end'>%.3g</text>\n", x0 - 4,
            y0 + h, ay.lo);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='11'>%.3g</text>\n", x0, y0 + h + 16, ax.lo);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='11' text-anchor='end'>%.3g</text>\n", x0 + w,
            y0 + h + 16, ax.hi);
    fprintf(f, "<text x='%.1f' y='%.1f' font-size='12' transform='rotate(-90 %.1f %.1f)' "
               "text-anchor='middle'>residual [kW]</text>\n",
            x0 - 38, y0 + h / 2, x0 - 38, y0 + h / 2);
}

/* The figure from the runs: 10 s means of the residual (power kW, or SOC points without a
 * measured power) before (p0/s0) and after (p1/s1), against time and against the signal the
 * residual correlated with most. */
static int draw(const char *path, const struct ev_drive *d, const double *sp, const double *el,
                const double *p0, const double *p1, const double *s0, const double *s1,
                const double *corr, size_t n_fit, const char *after_label, char *err, size_t len)
{
    size_t n = d->n, nb = n / 10;
    double *buf = malloc(sizeof(double) * (n + 4 * nb + 4));
    double *sig, *t, *b0, *b1, *bs;
    struct axis at, ar, as;
    int best = 0, on_soc = !d->power_w;
    FILE *f;

    if (!buf) {
        snprintf(err, len, "%s: out of memory", path);
        return -1;
    }
    sig = buf;
    t = sig + n;
    b0 = t + nb;
    b1 = b0 + nb;
    bs = b1 + nb;
    for (int s = 0; s < EV_SIG_COUNT; s++)
        if (s != EV_SIG_TIME && isfinite(corr[s]) && fabs(corr[s]) > fabs(corr[best]))
            best = s;
    for (size_t i = 0; i < n; i++) {
        double a = i > 0 ? (sp[i] - sp[i - 1]) / d->dt_s : 0.0;
        double th = i > 0 ? ev_road_angle_rad(el[i - 1], el[i], sp[i - 1], sp[i], d->dt_s) : 0.0;
        double vals[EV_SIG_COUNT] = {sp[i], sp[i] * sp[i], a, tan(th), d->elevation_m[i],
                                     (double)i * d->dt_s, sp[i] > 0.5};
        sig[i] = vals[best];
    }
    for (size_t k = 0; k < nb; k++) {
        double s_0 = 0, s_1 = 0, s_s = 0;
        int c = 0;
        for (size_t i = k * 10; i < k * 10 + 10; i++) {
            double r0 = on_soc ? (d->soc[i] - s0[i]) * 100.0 : (d->power_w[i] - p0[i]) / 1000.0;
            double r1 = on_soc ? (d->soc[i] - s1[i]) * 100.0 : (d->power_w[i] - p1[i]) / 1000.0;
            if (!isfinite(r0) || !isfinite(r1))
                continue;
            s_0 += r0;
            s_1 += r1;
            s_s += sig[i];
            c++;
        }
        t[k] = (double)(k * 10 + 5) * d->dt_s / 60.0;
        b0[k] = c ? s_0 / c : (double)NAN;
        b1[k] = c ? s_1 / c : (double)NAN;
        bs[k] = c ? s_s / c : (double)NAN;
    }
    range(t, nb, &at);
    range(b0, nb, &ar);
    {
        struct axis a2;
        range(b1, nb, &a2);
        ar.lo = fmin(ar.lo, a2.lo);
        ar.hi = fmax(ar.hi, a2.hi);
    }
    range(bs, nb, &as);

    f = fopen(path, "w");
    if (!f) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        free(buf);
        return -1;
    }
    fprintf(f, "<svg xmlns='http://www.w3.org/2000/svg' width='%d' height='%d' "
               "font-family='sans-serif'>\n<rect width='100%%' height='100%%' fill='white'/>\n",
            W, H);
    {
        double x0 = M, y0 = 40, w = W * 0.58 - M, h = H - 100;
        double xs0 = W * 0.58 + M, ws = W - xs0 - 15;
        char title[160];
        frame(f, x0, y0, w, h, at, ar, "time [min] (10 s means; held-out part right of the line)",
              on_soc ? "SOC residual [points] against time" : "residual against time");
        fprintf(f, "<line x1='%.1f' x2='%.1f' y1='%.1f' y2='%.1f' stroke='#c33' "
                   "stroke-dasharray='4 3'/>\n",
                px((double)n_fit * d->dt_s / 60.0, at, x0, w),
                px((double)n_fit * d->dt_s / 60.0, at, x0, w), y0, y0 + h);
        for (int pass = 0; pass < 2; pass++) {
            const double *b = pass ? b1 : b0;
            fprintf(f, "<polyline fill='none' stroke='%s' stroke-width='1.2' points='",
                    pass ? "#1f5fbf" : "#999");
            for (size_t k = 0; k < nb; k++)
                if (isfinite(b[k]))
                    fprintf(f, "%.1f,%.1f ", px(t[k], at, x0, w), py(b[k], ar, y0, h));
            fputs("'/>\n", f);
        }
        snprintf(title, sizeof(title), "residual against %s (r = %+.2f before)",
                 ev_signal_name(best), corr[best]);
        frame(f, xs0, y0, ws, h, as, ar, ev_signal_name(best), title);
        for (int pass = 0; pass < 2; pass++) {
            const double *b = pass ? b1 : b0;
            for (size_t k = 0; k < nb; k++)
                if (isfinite(b[k]) && isfinite(bs[k]))
                    fprintf(f, "<circle cx='%.1f' cy='%.1f' r='1.8' fill='%s' fill-opacity='0.6'/>\n",
                            px(bs[k], as, xs0, ws), py(b[k], ar, y0, h), pass ? "#1f5fbf" : "#999");
        }
        fprintf(f, "<text x='%d' y='%d' font-size='12' fill='#999'>before: declared model</text>\n",
                M, H - 12);
        fprintf(f, "<text x='%d' y='%d' font-size='12' fill='#1f5fbf'>after: %s</text>\n",
                M + 200, H - 12, after_label);
    }
    fputs("</svg>\n", f);
    free(buf);
    if (ferror(f) | (fclose(f) != 0)) {
        snprintf(err, len, "%s: write failed: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}

int plot_residual_svg(const char *path, const struct ev_vehicle *v, const struct ev_drive *d,
                      const struct ev_residual_opts *o, const struct ev_residual_report *r,
                      char *err, size_t len)
{
    size_t n = d->n;
    double *buf = malloc(sizeof(double) * (7 * n + 1)), *sp, *el, *scr, *p0, *p1, *s0;
    struct ev_vehicle *vv = malloc(sizeof(*vv));
    char label[160];
    int rc;

    if (!buf || !vv) {
        free(buf);
        free(vv);
        snprintf(err, len, "%s: out of memory", path);
        return -1;
    }
    *vv = *v;
    if (d->soc)
        vv->pack.initial_soc_pct = d->soc[0] * 100.0;
    sp = buf;
    el = sp + n;
    scr = el + n; /* 2 n */
    p0 = scr + 2 * n;
    p1 = p0 + n;
    s0 = p1 + n;
    ev_residual_prepare(d, o, sp, el, scr);
    ev_shadow_run(vv, sp, el, n, d->dt_s, EV_EFFECT_NONE, 0.0, p0, s0);
    if (r->chosen >= 0 && r->chosen != EV_EFFECT_CAPACITY)
        ev_shadow_run(vv, sp, el, n, d->dt_s, r->chosen, r->cand[r->chosen].value, p1, s0);
    else
        memcpy(p1, p0, n * sizeof(double));
    snprintf(label, sizeof(label), "+ %s %.4g %s",
             r->chosen >= 0 ? ev_effect_info(r->chosen)->name : "none",
             r->chosen >= 0 ? r->cand[r->chosen].value : 0.0,
             r->chosen >= 0 ? ev_effect_info(r->chosen)->unit : "");
    rc = draw(path, d, sp, el, p0, p1, s0, s0, r->corr, r->n_fit, label, err, len);
    free(buf);
    free(vv);
    return rc;
}

int plot_loop_svg(const char *path, const struct ev_vehicle *v, const struct ev_meas *m,
                  const struct ev_loop_report *r, size_t n_fit, char *err, size_t len)
{
    size_t n = m->d.n;
    double *buf = malloc(sizeof(double) * (7 * n + 1)), *sp, *el, *scr, *p0, *p1, *s0, *s1;
    char label[400] = "";
    int rc;

    if (!buf) {
        snprintf(err, len, "%s: out of memory", path);
        return -1;
    }
    sp = buf;
    el = sp + n;
    scr = el + n;
    p0 = scr + n;
    p1 = p0 + n;
    s0 = p1 + n;
    s1 = s0 + n;
    for (size_t i = 0; i < n; i++)
        sp[i] = (!m->valid || m->valid[i]) && m->d.speed_mps[i] > 0.0 ? m->d.speed_mps[i] : 0.0;
    {
        double *scr2 = malloc(2 * n * sizeof(double) + 1);
        if (!scr2) {
            free(buf);
            snprintf(err, len, "%s: out of memory", path);
            return -1;
        }
        if (m->road_as_given)
            memcpy(el, m->d.elevation_m, n * sizeof(double));
        else
            ev_grade_condition(sp, m->d.elevation_m, n, m->d.dt_s, el, scr2);
        free(scr2);
    }
    if (ev_loop_shadow(v, m, NULL, 0, p0, s0) != 0 ||
        ev_loop_shadow(v, m, r->effects, r->n_effects, p1, s1) != 0) {
        free(buf);
        snprintf(err, len, "%s: the vehicle cannot be simulated", path);
        return -1;
    }
    for (int i = 0; i < r->n_effects; i++) {
        size_t k = strlen(label);
        snprintf(label + k, sizeof(label) - k, "%s+ %s %.4g %s", i ? " " : "",
                 ev_effect_info(r->effects[i].effect)->name, r->effects[i].value,
                 ev_effect_info(r->effects[i].effect)->unit);
    }
    if (!label[0])
        snprintf(label, sizeof(label), "nothing identified");
    rc = draw(path, &m->d, sp, el, p0, p1, s0, s1, r->corr, n_fit, label, err, len);
    free(buf);
    return rc;
}
