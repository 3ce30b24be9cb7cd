/* align: streaming resampling onto a fixed grid (see align.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "align.h"

#define PI 3.14159265358979323846
#define ALIGN_INTERVALS 8 /* a signal's interval: the longest of its last 8 (one late sample
                             or a report in two parts does not make it look faster) */

struct stream {
    double t[ALIGN_RING], v[ALIGN_RING];
    size_t head, count; /* ring: oldest at head */
    double last_t;
    int ended;
    int absent;         /* no source provides it now (live; may come back) */
    double iv_s[ALIGN_INTERVALS]; /* its last intervals within the staleness limit (ring) */
    int iv_n, iv_i;
    double gap_s;       /* the longest of them: when the next sample is due after the last */
};

struct aligner {
    struct align_def def[ALIGN_MAX_SIGNALS];
    struct stream s[ALIGN_MAX_SIGNALS];
    int n;
    double period_s, start_s;
    double wait_s, late_s;  /* live (align_set_max_wait); HUGE_VAL offline */
    long next_index, rejected;
};

struct aligner *align_create(const struct align_def *defs, int n, double period_s, double start_s)
{
    struct aligner *a;

    if (n < 1 || n > ALIGN_MAX_SIGNALS || !(period_s > 0.0) || !isfinite(start_s))
        return NULL;
    a = calloc(1, sizeof(*a));
    if (!a)
        return NULL;
    memcpy(a->def, defs, sizeof(defs[0]) * (size_t)n);
    a->n = n;
    a->period_s = period_s;
    a->start_s = start_s;
    for (int k = 0; k < n; k++)
        a->s[k].last_t = -HUGE_VAL;
    a->wait_s = a->late_s = HUGE_VAL;
    return a;
}

void align_set_max_wait(struct aligner *a, double max_wait_s, double late_s)
{
    a->wait_s = max_wait_s >= 0.0 ? max_wait_s : HUGE_VAL;
    a->late_s = late_s >= 0.0 ? late_s : HUGE_VAL;
}

void align_destroy(struct aligner *a)
{
    free(a);
}

void align_end(struct aligner *a, int k)
{
    if (k >= 0 && k < a->n)
        a->s[k].ended = 1;
}

void align_set_absent(struct aligner *a, int k, int absent)
{
    if (k >= 0 && k < a->n)
        a->s[k].absent = absent != 0;
}

long align_rejected(const struct aligner *a)
{
    return a->rejected;
}

static double at(const struct stream *s, size_t i, const double *arr)
{
    return arr[(s->head + i) % ALIGN_RING];
}

int align_push(struct aligner *a, int k, double t_s, double value)
{
    struct stream *s;

    if (k < 0 || k >= a->n || !isfinite(t_s) || !isfinite(value) || t_s < a->s[k].last_t) {
        a->rejected++;
        return -1;
    }
    s = &a->s[k];
    if (t_s - s->last_t <= a->def[k].stale_s) { /* an interval, not a gap */
        s->iv_s[s->iv_i] = t_s - s->last_t;
        s->iv_i = (s->iv_i + 1) % ALIGN_INTERVALS;
        if (s->iv_n < ALIGN_INTERVALS)
            s->iv_n++;
        s->gap_s = 0.0;
        for (int i = 0; i < s->iv_n; i++)
            s->gap_s = fmax(s->gap_s, s->iv_s[i]);
    }
    if (s->count == ALIGN_RING) { /* full: the oldest goes, counted as a loss */
        s->head = (s->head + 1) % ALIGN_RING;
        s->count--;
        a->rejected++;
    }
    s->t[(s->head + s->count) % ALIGN_RING] = t_s;
    s->v[(s->head + s->count) % ALIGN_RING] = value;
    s->count++;
    s->last_t = t_s;
    return 0;
}

/* Drops samples that no later grid point can use: all but the last one at or before t. */
static void trim(struct stream *s, double t)
{
    while (s->count >= 2 && at(s, 1, s->t) <= t) {
        s->head = (s->head + 1) % ALIGN_RING;
        s->count--;
    }
}

static double angle_mix(double a_deg, double b_deg, double f)
{
    double ax = cos(a_deg * PI / 180.0), ay = sin(a_deg * PI / 180.0);
    double bx = cos(b_deg * PI / 180.0), by = sin(b_deg * PI / 180.0);
    double x = ax + f * (bx - ax), y = ay + f * (by - ay), d;

    if (fabs(x) < 1e-12 && fabs(y) < 1e-12)
        return f < 0.5 ? a_deg : b_deg; /* opposite directions: the nearer sample */
    d = atan2(y, x) * 180.0 / PI;
    return d < 0.0 ? d + 360.0 : d;
}

static double value_at(const struct align_def *def, const struct stream *s, double t)
{
    double ta = NAN, va = NAN, tb = NAN, vb = NAN;

    for (size_t i = 0; i < s->count; i++) {
        double ti = at(s, i, s->t);
        if (ti <= t) {
            ta = ti;
            va = at(s, i, s->v);
        } else {
            tb = ti;
            vb = at(s, i, s->v);
            break;
        }
    }
    if (def->kind == ALIGN_HOLD)
        return (!isnan(ta) && t - ta <= def->stale_s) ? va : (double)NAN;
    {
        int a_ok = !isnan(ta) && t - ta <= def->stale_s;
        int b_ok = !isnan(tb) && tb - t <= def->stale_s;
        double f;
        if (a_ok && ta == t)
            return va;
        if (a_ok && b_ok) {
            f = (t - ta) / (tb - ta);
            if (def->kind == ALIGN_ANGLE)
                return angle_mix(va, vb, f);
            return va + f * (vb - va);
        }
        if (a_ok)
            return va;
        if (b_ok)
            return vb;
        return NAN;
    }
}

/* Whether signal k no longer holds grid point t back at watermark w (see align.h). */
static int decided(const struct aligner *a, int k, double t, double w)
{
    const struct stream *s = &a->s[k];
    /* 1 ns of slack: a tick scheduled on a limit must not miss it by rounding */
    double waited = w - t + 1e-9;

    if (s->ended || s->absent || s->last_t >= t) /* a sample at or after t has come */
        return 1;
    if (waited >= a->def[k].stale_s || waited >= a->wait_s) /* none within the limit can come */
        return 1;
    /* live: its next sample is overdue (due at its last plus its interval, or at t) */
    return w + 1e-9 >= fmax(t, s->last_t + s->gap_s) + a->late_s;
}

double align_next_time(const struct aligner *a)
{
    return a->start_s + (double)a->next_index * a->period_s;
}

int align_next(struct aligner *a, double watermark_s, double *t_grid_s, double *values)
{
    double t = a->start_s + (double)a->next_index * a->period_s;
    int present = 0;

    /* nothing to align (every signal absent), or a point in the future: none, so that a
     * caller's loop over align_next ends (a daemon without sources must not spin) */
    if (t > watermark_s)
        return 0;
    for (int k = 0; k < a->n; k++) {
        present += !a->s[k].absent;
        if (!decided(a, k, t, watermark_s))
            return 0;
    }
    if (!present)
        return 0;
    for (int k = 0; k < a->n; k++) {
        values[k] = value_at(&a->def[k], &a->s[k], t);
        trim(&a->s[k], t);
    }
    *t_grid_s = t;
    a->next_index++;
    return 1;
}
