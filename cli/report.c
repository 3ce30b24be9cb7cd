/* report: the HTML report writer shared by `evtelem report` and `evtelem sim --report`. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "embedded.h"
#include "output.h"
#include "perf.h"
#include "report.h"
#include "units.h"

#define MARKER "@EVTELEM_REPORT_DATA@"

#ifdef EVTELEM_HAVE_REPORT
extern const struct embedded_file report_files[]; /* the template, embed_report.c */
#endif

static const char *template_text(void)
{
#ifdef EVTELEM_HAVE_REPORT
    for (const struct embedded_file *e = report_files; e->name; e++)
        if (strcmp(e->name, "report-shell") == 0)
            return e->data;
#endif
    return NULL;
}

int rj_open(struct rjson *j, const char *path, char *err, size_t len)
{
    const char *t = template_text(), *m;

    memset(j, 0, sizeof(*j));
    if (!t || !(m = strstr(t, MARKER))) {
        snprintf(err, len, "this evtelem was built without the dashboard's JavaScript "
                           "(node_modules was missing when CMake ran): run `npm ci` in the source "
                           "folder, configure and build again; no report written");
        return -1;
    }
    if (strlen(path) >= sizeof(j->path)) {
        snprintf(err, len, "%.200s...: path too long", path); /* (its start: it is too long) */
        return -1;
    }
    snprintf(j->path, sizeof(j->path), "%s", path);
    snprintf(j->tmp, sizeof(j->tmp), "%s.tmp", path);
    j->f = fopen(j->tmp, "w");
    if (!j->f) {
        snprintf(err, len, "%s: %s", j->tmp, strerror(errno));
        return -1;
    }
    fwrite(t, 1, (size_t)(m - t), j->f);
    j->tail = m + strlen(MARKER);
    j->depth = 0;
    j->first[0] = 1;
    fputc('{', j->f);
    return 0;
}

int rj_close(struct rjson *j, char *err, size_t len)
{
    int bad;
    fputs("}\n", j->f);
    fputs(j->tail, j->f);
    bad = ferror(j->f);
    if (fclose(j->f) != 0 || bad) {
        snprintf(err, len, "%s: write failed: %s", j->tmp, strerror(errno));
        j->f = NULL;
        unlink(j->tmp);
        return -1;
    }
    j->f = NULL;
    if (rename(j->tmp, j->path) != 0) {
        snprintf(err, len, "%s: %s", j->path, strerror(errno));
        unlink(j->tmp);
        return -1;
    }
    return 0;
}

void rj_abort(struct rjson *j)
{
    if (j->f) {
        fclose(j->f);
        j->f = NULL;
        unlink(j->tmp);
    }
}

/* A JSON string, escaped so that it is also safe inside an HTML <script> element. */
static void put_str(FILE *f, const char *s)
{
    out_json_str_html(f, s); /* the one JSON writer's, with <, > and & escaped for the page */
}

/* The comma before a member or element, and the member's key. */
static void sep(struct rjson *j, const char *key)
{
    if (!j->first[j->depth])
        fputc(',', j->f);
    j->first[j->depth] = 0;
    if (key) {
        put_str(j->f, key);
        fputc(':', j->f);
    }
}

static void open_level(struct rjson *j, const char *key, int c)
{
    sep(j, key);
    fputc(c, j->f);
    if (j->depth + 1 < RJ_DEPTH)
        j->depth++;
    j->first[j->depth] = 1;
}

void rj_begin_obj(struct rjson *j, const char *key) { open_level(j, key, '{'); }
void rj_begin_arr(struct rjson *j, const char *key) { open_level(j, key, '['); }

void rj_end_obj(struct rjson *j)
{
    fputc('}', j->f);
    if (j->depth > 0)
        j->depth--;
}

void rj_end_arr(struct rjson *j)
{
    fputc(']', j->f);
    if (j->depth > 0)
        j->depth--;
}

void rj_num(struct rjson *j, const char *key, double x, int prec)
{
    sep(j, key);
    if (isfinite(x))
        fprintf(j->f, "%.*g", prec, x);
    else
        fputs("null", j->f);
}

void rj_str(struct rjson *j, const char *key, const char *s)
{
    sep(j, key);
    if (s)
        put_str(j->f, s);
    else
        fputs("null", j->f);
}

void rj_raw(struct rjson *j, const char *key, const char *json)
{
    sep(j, key);
    if (!json || !*json) {
        fputs("null", j->f);
        return;
    }
    for (const char *c = json; *c; c++) {
        if (*c == '<')
            fputs("\\u003c", j->f); /* valid JSON has '<' only inside strings */
        else
            fputc(*c, j->f);
    }
}

void rj_row(struct rjson *j, const char *label, double value, const char *field, int decimals)
{
    rj_begin_arr(j, NULL);
    rj_str(j, NULL, label);
    rj_num(j, NULL, value, 17);
    rj_str(j, NULL, field);
    rj_num(j, NULL, decimals, 3);
    rj_end_arr(j);
}

void rj_row_text(struct rjson *j, const char *label, const char *value, const char *field)
{
    rj_begin_arr(j, NULL);
    rj_str(j, NULL, label);
    rj_str(j, NULL, value);
    rj_str(j, NULL, field);
    rj_num(j, NULL, NAN, 3);
    rj_end_arr(j);
}

/* --- columns ------------------------------------------------------------------------------ */

int rc_add(struct rcols *t, const char *name, int prec, int is_model)
{
    if (t->ncol >= RC_MAX || t->n > 0)
        return -1;
    t->name[t->ncol] = name;
    t->prec[t->ncol] = prec;
    t->model[t->ncol] = is_model;
    t->v[t->ncol] = NULL;
    return t->ncol++;
}

long rc_row(struct rcols *t)
{
    if (t->n == t->cap) {
        size_t nc = t->cap ? 2 * t->cap : 1024;
        for (int k = 0; k < t->ncol; k++) {
            double *a = realloc(t->v[k], nc * sizeof(*a));
            if (!a)
                return -1;
            t->v[k] = a;
        }
        t->cap = nc;
    }
    for (int k = 0; k < t->ncol; k++)
        t->v[k][t->n] = NAN;
    return (long)t->n++;
}

void rc_halve(struct rcols *t)
{
    size_t m = 0;
    for (size_t i = 0; i < t->n; i += 2, m++)
        for (int k = 0; k < t->ncol; k++)
            t->v[k][m] = t->v[k][i];
    t->n = m;
}

void rc_write(struct rjson *j, const struct rcols *t, size_t stride)
{
    if (stride < 1)
        stride = 1;
    rj_begin_obj(j, "cols");
    for (int k = 0; k < t->ncol; k++) {
        rj_begin_arr(j, t->name[k]);
        for (size_t i = 0; i < t->n; i += stride)
            rj_num(j, NULL, t->v[k][i], t->prec[k]);
        rj_end_arr(j);
    }
    rj_end_obj(j);
    rj_begin_arr(j, "model_cols");
    for (int k = 0; k < t->ncol; k++)
        if (t->model[k])
            rj_str(j, NULL, t->name[k]);
    rj_end_arr(j);
}

void rc_free(struct rcols *t)
{
    for (int k = 0; k < t->ncol; k++)
        free(t->v[k]);
    memset(t, 0, sizeof(*t));
}

/* --- the acceleration runs ---------------------------------------------------------------- */

#define ACCEL_SPEEDS 240   /* every 0.5 mph up to 120 mph */
#define ACCEL_MAX_S 120.0  /* the thesis's default run length */
#define ACCEL_DT_S 0.5     /* the curve's time step (the runs integrate at 0.01 s) */

void report_accel(struct rjson *j, const struct ev_vehicle *v, int metric)
{
    static const double grades[] = {0.0, 4.0, 6.0};
    static const char *labels[] = {"0 % grade", "4 % grade", "6 % grade"};
    double speeds[ACCEL_SPEEDS], t_to[3][ACCEL_SPEEDS], t_end = 0.0;
    long n_t;
    double k = metric ? 3.6 : 1.0 / EV_MPH_TO_MPS;

    for (int i = 0; i < ACCEL_SPEEDS; i++)
        speeds[i] = (i + 1) * 0.5 * EV_MPH_TO_MPS;
    for (int g = 0; g < 3; g++) {
        ev_perf_accel_run(v, grades[g], 0.01, ACCEL_MAX_S, speeds, t_to[g], ACCEL_SPEEDS);
        for (int i = 0; i < ACCEL_SPEEDS; i++)
            if (isfinite(t_to[g][i]) && t_to[g][i] > t_end)
                t_end = t_to[g][i];
    }
    if (!(t_end > 0.0))
        return;
    n_t = (long)floor((t_end + 1e-9) / ACCEL_DT_S);
    rj_begin_obj(j, "accel");
    rj_begin_arr(j, "t_s");
    for (long step = 0; step <= n_t; step++) /* (integer steps: a float counter can stall) */
        rj_num(j, NULL, (double)step * ACCEL_DT_S, 6);
    rj_end_arr(j);
    rj_begin_arr(j, "series");
    for (int g = 0; g < 3; g++) {
        rj_begin_obj(j, NULL);
        rj_str(j, "label", labels[g]);
        rj_begin_arr(j, "v");
        /* speed at t: the inverse of the monotonic time-to-speed table; null past the last
         * speed the run reached (its top speed on that grade) */
        for (long step = 0; step <= n_t; step++) {
            double t = (double)step * ACCEL_DT_S, vt = NAN, t_prev = 0.0, v_prev = 0.0;
            for (int i = 0; i < ACCEL_SPEEDS && isfinite(t_to[g][i]); i++) {
                if (t_to[g][i] >= t) {
                    double f = t_to[g][i] > t_prev ? (t - t_prev) / (t_to[g][i] - t_prev) : 1.0;
                    vt = v_prev + f * (speeds[i] - v_prev);
                    break;
                }
                t_prev = t_to[g][i];
                v_prev = speeds[i];
            }
            rj_num(j, NULL, vt * k, 5);
        }
        rj_end_arr(j);
        rj_end_obj(j);
    }
    rj_end_arr(j);
    rj_end_obj(j);
}
