/* ingest: a recorded bundle through decode, offsets, alignment, shadow model, archive. */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include "align.h"
#include "battery.h"
#include "candump.h"
#include "feed.h"
#include "frames.h"
#include "fileio.h"
#include "ingest.h"
#include "ini.h"
#include "nmea.h"
#include "output.h"
#include "pipeline.h"
#include "powertrain.h"
#include "profile.h"
#include "sim.h"
#include "source.h"
#include "units.h"

#include <time.h>

#define MAX_SETS 64

struct series {
    size_t n, cap;
    double *t, *v;
};

static int series_push(struct series *s, double t, double v)
{
    if (s->n == s->cap) {
        size_t nc = s->cap ? s->cap * 2 : 1024;
        double *a = realloc(s->t, nc * sizeof(double)), *b;
        if (!a)
            return -1;
        s->t = a;
        b = realloc(s->v, nc * sizeof(double));
        if (!b)
            return -1;
        s->v = b;
        s->cap = nc;
    }
    s->t[s->n] = t;
    s->v[s->n] = v;
    s->n++;
    return 0;
}

static void series_free(struct series *s)
{
    free(s->t);
    free(s->v);
    memset(s, 0, sizeof(*s));
}

struct cfg {
    char vehicle[512], dbc[512], map[512], name[256];
    double gps_offset_s, wind_offset_s;
    char *sets[MAX_SETS];
    int set_line[MAX_SETS];    /* bundle.ini's line of each [set] override */
    int n_sets;
    int key_line[6];           /* [bundle] key -> its line, for duplicates (0 = not seen) */
    char err[512];
};

static int cfg_key(void *ctx, int line, const char *section, const char *key, const char *value)
{
    static const char *const bundle_keys[6] = {"vehicle", "dbc", "signal_map", "name",
                                               "gps_offset_s", "wind_offset_s"};
    struct cfg *c = ctx;

    if (strcmp(section, "bundle") == 0) {
        char *end;
        /* a key given twice is an error: which one was meant is not ours to guess */
        for (int k = 0; k < 6; k++)
            if (strcmp(key, bundle_keys[k]) == 0) {
                if (c->key_line[k]) {
                    snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [bundle] %s given again "
                             "(first on line %d)", line, key, c->key_line[k]);
                    return 1;
                }
                c->key_line[k] = line;
            }
        if (strcmp(key, "vehicle") == 0)
            snprintf(c->vehicle, sizeof(c->vehicle), "%s", value);
        else if (strcmp(key, "dbc") == 0)
            snprintf(c->dbc, sizeof(c->dbc), "%s", value);
        else if (strcmp(key, "signal_map") == 0)
            snprintf(c->map, sizeof(c->map), "%s", value);
        else if (strcmp(key, "name") == 0) {
            size_t bad;
            /* a name goes out in JSON and to terminals: refused here, where it can be mended */
            if (!out_utf8_valid(value, strlen(value), &bad)) {
                snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [bundle] name: byte %zu is not "
                         "UTF-8 (the name must be UTF-8 text)", line, bad + 1);
                return 1;
            }
            for (const unsigned char *u = (const unsigned char *)value; *u; u++)
                if (*u < 0x20 || *u == 0x7f) {
                    snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [bundle] name: a control "
                             "character (byte %zu): the name must be text", line,
                             (size_t)(u - (const unsigned char *)value) + 1);
                    return 1;
                }
            snprintf(c->name, sizeof(c->name), "%s", value);
        }
        else if (strcmp(key, "gps_offset_s") == 0 || strcmp(key, "wind_offset_s") == 0) {
            double x = strtod(value, &end);
            if (end == value || *end || !isfinite(x) || fabs(x) > 86400.0) {
                snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [bundle] %s: '%s' is not an "
                         "offset in seconds", line, key, value);
                return 1;
            }
            *(key[0] == 'g' ? &c->gps_offset_s : &c->wind_offset_s) = x;
        } else {
            snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [bundle] %s: unknown key", line, key);
            return 1;
        }
        return 0;
    }
    if (strcmp(section, "set") == 0) {
        size_t n = strlen(key) + strlen(value) + 2, kl = strlen(key);
        for (int i = 0; i < c->n_sets; i++)
            if (strncmp(c->sets[i], key, kl) == 0 && c->sets[i][kl] == '=') {
                snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [set] %.200s given again "
                         "(first on line %d)", line, key, c->set_line[i]);
                return 1;
            }
        if (c->n_sets == MAX_SETS || !(c->sets[c->n_sets] = malloc(n))) {
            snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [set] too many overrides", line);
            return 1;
        }
        c->set_line[c->n_sets] = line;
        snprintf(c->sets[c->n_sets++], n, "%s=%s", key, value);
        return 0;
    }
    snprintf(c->err, sizeof(c->err), "bundle.ini:%d: [%s]: unknown section", line, section);
    return 1;
}

static char *read_whole(const char *path, size_t *len)
{
    return fileio_read(path, (size_t)1 << 20, len); /* bundle.ini */
}

/* BUNDLE/NAME into out, or -1 with a message when it does not fit (a cut path would name
 * another file: a missing gps.nmea is allowed, so it would be dropped without a word). */
static int bundle_path(char *out, size_t n, const char *bundle, const char *name, char *err,
                       size_t len)
{
    /* an absolute path in bundle.ini (dbc = /usr/share/...) is itself, not inside the bundle */
    int w = name[0] == '/' ? snprintf(out, n, "%s", name) : snprintf(out, n, "%s/%s", bundle, name);
    if (w < 0 || (size_t)w >= n) {
        snprintf(err, len, "%.200s...: the path of %.100s in the bundle is %d bytes, longer "
                 "than the system's limit (%zu)", bundle, name, w, n - 1);
        return -1;
    }
    return 0;
}

/* A log of the bundle: NAME, or NAME.zst (a compressed recording) when only that is there. */
static int log_path(char *out, size_t n, const char *bundle, const char *name, char *err,
                    size_t len)
{
    char plain[PATH_MAX];
    if (bundle_path(plain, sizeof(plain), bundle, name, err, len) != 0)
        return -1;
    if (strlen(plain) + 5 > n) {
        snprintf(err, len, "%.200s...: the path is too long", plain);
        return -1;
    }
    fileio_or_zst(plain, out, n);
    return 0;
}

struct rec_event {
    double t;
    char name[24], detail[160];
};

enum { LOG_CAN, LOG_GPS, LOG_WIND, LOG_COUNT };

/* What the first read saw of a channel (after alignment: its samples on the CAN clock). */
struct chan_scan {
    long n;
    double first, last;        /* in read order */
    int disordered;            /* a sample earlier than the one before it */
    unsigned logs;             /* bit k: fed by log k (LOG_*) */
};

/* The GPS clock is correlated with the CAN clock over a bounded window: from the first motion
 * the rpm shows, XC_WINDOW_S of both speeds, thinned to at most one sample per half grid step.
 * A window with under XC_MOVING_S of motion (a stray frame, then a long stop) is begun again
 * at the next motion. Half an hour of driving fixes a lag of up to 30 s to 0.1 s as well as a
 * day does, in about 1 MB. */
#define XC_STEP_S 0.1
#define XC_LAG_S 30.0
#define XC_WINDOW_S 1800.0
#define XC_MOVING_S 300.0

/* Bytes read per step from a log (streamed, three are open at once; each also keeps room for
 * a line of up to 64 KiB). */
#define STREAM_CHUNK_B (16u << 10)

/* What the recordings' sources fill (through the sinks below). The logs are read twice: the
 * first read scans them (counts, spans, order, the correlation's speeds, the --raw frames);
 * the second streams them into the pipeline, a little ahead of it, so memory does not grow
 * with the drive. Logs out of time order (or a channel fed by two logs) are read whole into
 * ch[] and sorted instead (tidy), as they must be. */
struct inputs {
    struct series ch[PIPE_COUNT];  /* in memory: every sample; streamed: those read ahead */
    size_t head[PIPE_COUNT];       /* the next sample of ch[] to pass on */
    long passed[PIPE_COUNT];       /* samples passed on so far */
    struct chan_scan scan[PIPE_COUNT];
    struct rec_event *ev;      /* error frames as events, in time order from ev_head on */
    size_t n_ev, cap_ev, ev_head;
    struct ingest_summary *sum;
    struct pipeline_refused refused; /* the first read's: values out of their DBC range */
    struct store *st;          /* --raw: where the frames go, else NULL */
    int64_t session;
    long raw_frames;
    int oom;
    int log;                   /* the log being read (LOG_*) */
    int keep;                  /* keep every sample and event (else only scan them) */
    int streamed;              /* the second read: samples queue onto the CAN clock */
    /* per log: the latest time it gave, how far any of its samples or events fell behind
     * that (the first read's), and how far its channels' shifts move them back */
    double log_max[LOG_COUNT], log_lag[LOG_COUNT], log_lead[LOG_COUNT];
    struct source *src[LOG_COUNT]; /* streamed: the open logs (NULL: none) */
    /* the correlation's two speeds (m/s): rpm-implied and GPS */
    struct series xc_rpm, xc_gps;
    double rpm_to_mps;
    double xc_from, xc_last, xc_moving_s; /* the window's start, last rpm, motion in it */
    int xc_done;               /* the window is whole (it held enough motion) */
    double shift[PIPE_COUNT];  /* s subtracted: the channel onto the CAN clock */
    int dropped[PIPE_COUNT];   /* on a foreign clock: not used */
};

/* The latest time of the log being read, and how far behind it a sample or event fell. */
static void log_time(struct inputs *in, double t_s)
{
    double *mx = &in->log_max[in->log];
    if (!(t_s <= *mx))
        *mx = t_s;
    else if (*mx - t_s > in->log_lag[in->log])
        in->log_lag[in->log] = *mx - t_s;
}

static void xc_reset(struct inputs *in)
{
    series_free(&in->xc_rpm);
    series_free(&in->xc_gps);
    in->xc_from = in->xc_last = NAN;
    in->xc_moving_s = 0.0;
    in->xc_done = 0;
}

/* The correlation's window (XC_*), thinned: a speed sample at least half a step after the last. */
static void xc_keep(struct inputs *in, enum pipe_ch ch, double t_s, double v)
{
    struct series *s;
    if (ch == PIPE_RPM) {
        if (in->log != LOG_CAN || in->xc_done)
            return;
        v *= in->rpm_to_mps;
        if (!isnan(in->xc_from) && t_s > in->xc_from + XC_WINDOW_S) {
            if (in->xc_moving_s >= XC_MOVING_S) {
                in->xc_done = 1;
                return;
            }
            in->xc_rpm.n = 0; /* too little motion: the next motion begins it again */
            in->xc_from = NAN;
            in->xc_moving_s = 0.0;
        }
        if (isnan(in->xc_from)) {
            if (!(fabs(v) > 0.5))
                return;
            in->xc_from = t_s;
            in->xc_last = NAN;
        }
        if (fabs(v) > 0.5 && t_s - in->xc_last < 1.0) /* (false while xc_last is NAN) */
            in->xc_moving_s += t_s - in->xc_last;
        in->xc_last = t_s;
        s = &in->xc_rpm;
    } else {
        if (in->log != LOG_GPS || isnan(in->xc_from) || t_s < in->xc_from - 2.0 * XC_LAG_S ||
            t_s > in->xc_from + XC_WINDOW_S + 2.0 * XC_LAG_S)
            return;
        s = &in->xc_gps;
    }
    if (s->n && !(t_s >= s->t[s->n - 1] + 0.5 * XC_STEP_S))
        return;
    if (series_push(s, t_s, v) != 0)
        in->oom = 1;
}

static void push_series(void *ctx, enum pipe_ch ch, double t_s, double value)
{
    struct inputs *in = ctx;
    struct chan_scan *c = &in->scan[ch];

    log_time(in, t_s);
    if (in->streamed) { /* onto the CAN clock, behind the ones read before */
        if (!in->dropped[ch] && series_push(&in->ch[ch], t_s - in->shift[ch], value) != 0)
            in->oom = 1;
        return;
    }
    if (c->n == 0)
        c->first = t_s;
    else if (t_s < c->last)
        c->disordered = 1;
    c->last = t_s;
    c->n++;
    c->logs |= 1u << in->log;
    if (ch == PIPE_RPM || ch == PIPE_SPEED)
        xc_keep(in, ch, t_s, value);
    if (in->keep && series_push(&in->ch[ch], t_s, value) != 0)
        in->oom = 1;
}

/* A mapped value outside its DBC range, counted once: in the first read (the pipeline has them
 * all at its start; with --split, the first session's summary holds the bundle's). */
static void note_refused(void *ctx, double t_s, const char *what)
{
    struct inputs *in = ctx;
    size_t i;
    (void)t_s;
    for (i = 0; i < in->refused.n; i++)
        if (strcmp(in->refused.e[i].what, what) == 0)
            break;
    if (i == in->refused.n) {
        if (i == PIPE_MAX_REFUSED)
            i--; /* (pipeline_refuse folds the rest into "other") */
        else
            in->refused.n++;
        snprintf(in->refused.e[i].what, sizeof(in->refused.e[i].what), "%s",
                 i == PIPE_MAX_REFUSED - 1 ? "other" : what);
    }
    in->refused.e[i].count++;
}

/* Events of the recordings (error frames), replayed into the pipeline in time order (kept in
 * that order as they come when streamed; sorted after a whole read). */
static void note_event(void *ctx, double t_s, const char *name, const char *detail)
{
    struct inputs *in = ctx;
    size_t at;

    log_time(in, t_s);
    if (!in->keep)
        return;
    if (in->n_ev == in->cap_ev) {
        size_t nc = in->cap_ev ? in->cap_ev * 2 : 64;
        struct rec_event *e = realloc(in->ev, nc * sizeof(*e));
        if (!e) {
            in->oom = 1;
            return;
        }
        in->ev = e;
        in->cap_ev = nc;
    }
    at = in->n_ev;
    if (in->streamed) /* after the pending ones at or before it (stable) */
        for (; at > in->ev_head && in->ev[at - 1].t > t_s; at--)
            ;
    memmove(&in->ev[at + 1], &in->ev[at], (in->n_ev - at) * sizeof(in->ev[0]));
    in->ev[at].t = t_s;
    snprintf(in->ev[at].name, sizeof(in->ev[0].name), "%s", name);
    snprintf(in->ev[at].detail, sizeof(in->ev[0].detail), "%s", detail ? detail : "");
    in->n_ev++;
}

static int stopping(const struct ingest_opts *o)
{
    return o->stop && *o->stop;
}

/* --raw: every frame into the session's blocks of frames (frames.h), as its line was written
 * (the export gives the log back byte for byte); a transaction every 16 blocks */
static void keep_frame(void *ctx, double t_s, const char *iface, const cd_frame *f,
                       const cd_line *line)
{
    struct inputs *in = ctx;
    fb_frame fr;
    if (!in->st)
        return;
    memset(&fr, 0, sizeof(fr));
    fr.t_ns = line ? cd_time_ns(line) : (int64_t)llround(t_s * 1e9);
    snprintf(fr.iface, sizeof(fr.iface), "%s", iface);
    fr.f = *f;
    if (line) {
        fr.frac9 = line->frac_digits == 9;
        fr.direction = line->direction;
        fr.sec_digits = line->sec_digits;
        fr.iface_spaces = line->iface_spaces;
    }
    store_add_frame_rec(in->st, in->session, &fr);
    if (++in->raw_frames % (16L * FRAMES_BLOCK_MAX) == 0 && store_flush(in->st) != 0)
        in->sum->dropped_batches++;
}

static int ev_cmp(const void *a, const void *b)
{
    const struct rec_event *x = a, *y = b;
    return x->t < y->t ? -1 : x->t > y->t;
}

/* Reads one recording through its source (src_file.c) into the scan (and with in->keep the
 * series). A missing file is no error (a bundle may lack the wind or the GPS). frames NULL: a
 * second whole read, which counts nothing and stores no frames. Returns 0, or -1 with errno. */
static int read_log(const struct ingest_opts *o, struct inputs *in, const char *path,
                    enum src_file_kind kind, const struct feed *feed, long *frames, long *decoded)
{
    const struct sink k = {
        .push = push_series,
        .event = note_event,
        .frame = in->st && frames ? keep_frame : NULL,
        .refuse = frames ? note_refused : NULL, /* counted in the first read only */
        .ctx = in,
    };
    struct source *s = src_file_create(path, kind, feed, &k);
    char err[300];
    int rc = 0;

    if (!s) {
        errno = ENOMEM;
        return -1;
    }
    src_file_set_chunk(s, STREAM_CHUNK_B);
    if (s->ops->open(s, err, sizeof(err)) != 0) {
        rc = errno == ENOENT ? 0 : -1;
        s->ops->destroy(s);
        return rc;
    }
    while (!s->ended && rc == 0 && !in->oom && !stopping(o))
        rc = s->ops->ready(s, 0);
    if (frames) {
        *frames += (long)s->st.frames;
        *decoded += (long)s->st.decoded;
        in->sum->parse_errors += (long)s->st.errors;
        if (!in->sum->first_error[0] && s->first_error[0])
            snprintf(in->sum->first_error, sizeof(in->sum->first_error), "%.255s", s->first_error);
    }
    s->ops->destroy(s);
    if (in->oom) {
        errno = ENOMEM;
        return -1;
    }
    return rc;
}

double ingest_xcorr_offset(const double *ta, const double *va, size_t na, const double *tb,
                           const double *vb, size_t nb, double step_s, double max_lag_s,
                           double *corr)
{
    double t0, t1, best = -2.0, best_lag = NAN;
    size_t n, nl = (size_t)(max_lag_s / step_s);
    double *a, *b;

    *corr = NAN;
    if (na < 10 || nb < 10)
        return NAN;
    t0 = fmax(ta[0], tb[0] - max_lag_s);
    t1 = fmin(ta[na - 1], tb[nb - 1] + max_lag_s);
    if (!(t1 - t0 > 4.0 * max_lag_s))
        return NAN;
    n = (size_t)((t1 - t0) / step_s);
    a = malloc(n * sizeof(double));
    b = malloc((n + 2 * nl + 1) * sizeof(double));
    if (!a || !b) {
        free(a);
        free(b);
        return NAN;
    }
    /* a on its grid; b on the same grid shifted by every lag (b(t + lag)) */
    for (size_t i = 0, j = 0; i < n; i++) {
        double t = t0 + (double)i * step_s;
        while (j + 1 < na && ta[j + 1] < t)
            j++;
        a[i] = (j + 1 < na && ta[j + 1] > ta[j])
                   ? va[j] + (va[j + 1] - va[j]) * fmin(1.0, fmax(0.0, (t - ta[j]) / (ta[j + 1] - ta[j])))
                   : va[j];
    }
    for (size_t i = 0, j = 0; i < n + 2 * nl + 1; i++) {
        double t = t0 - max_lag_s + (double)i * step_s;
        while (j + 1 < nb && tb[j + 1] < t)
            j++;
        b[i] = (j + 1 < nb && tb[j + 1] > tb[j])
                   ? vb[j] + (vb[j + 1] - vb[j]) * fmin(1.0, fmax(0.0, (t - tb[j]) / (tb[j + 1] - tb[j])))
                   : vb[j];
    }
    /* every 5th lag first, then every lag around the best of those */
    for (int pass = 0; pass < 2; pass++)
    for (size_t k = pass ? (size_t)fmax(0.0, (best_lag / step_s + (double)nl) - 5.0) : 0;
         k <= (pass ? fmin((double)(2 * nl), best_lag / step_s + (double)nl + 5.0) : (double)(2 * nl));
         k += pass ? 1 : 5) {
        double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0, c;
        for (size_t i = 0; i < n; i++) {
            double x = a[i], y = b[i + k]; // NOLINT(clang-analyzer-core.uninitialized.Assign): i + k < n + 2 nl + 1, all written
            sa += x;
            sb += y;
            saa += x * x;
            sbb += y * y;
            sab += x * y;
        }
        c = (sab - sa * sb / (double)n) /
            sqrt(fmax(1e-12, (saa - sa * sa / (double)n) * (sbb - sb * sb / (double)n)));
        if (c > best) {
            best = c;
            best_lag = ((double)k - (double)nl) * step_s;
        }
    }
    free(a);
    free(b);
    *corr = best;
    return best_lag;
}

struct pair {
    double t, v;
    size_t i;
};

static int pair_cmp(const void *a, const void *b)
{
    const struct pair *x = a, *y = b;
    if (x->t != y->t)
        return x->t < y->t ? -1 : 1;
    return x->i < y->i ? -1 : x->i > y->i;
}

/* Puts a series in time order (stably) and drops samples a day or more from its median: one
 * corrupt time stamp must not stretch the session over years. Returns the backward steps of
 * over a second that were found (clock steps), or -1 without memory. */
static long tidy(struct series *s, struct ingest_summary *sum)
{
    struct pair *p;
    long steps = 0;
    size_t k = 0;
    double mid;

    for (size_t i = 1; i < s->n; i++)
        if (s->t[i] < s->t[i - 1] - 1.0)
            steps++;
    if (s->n < 2)
        return steps;
    if (steps == 0) {
        size_t i = 1;
        while (i < s->n && s->t[i] >= s->t[i - 1])
            i++;
        if (i == s->n)
            return 0; /* in order: nothing to sort or drop, whatever its span (a week-long
                       * recording is not a stray sample a day away) */
    }
    p = malloc(s->n * sizeof(*p));
    if (!p)
        return -1;
    for (size_t i = 0; i < s->n; i++)
        p[i] = (struct pair){s->t[i], s->v[i], i};
    qsort(p, s->n, sizeof(*p), pair_cmp);
    mid = p[s->n / 2].t;
    for (size_t i = 0; i < s->n; i++) {
        if (fabs(p[i].t - mid) >= 86400.0) {
            sum->out_of_window++;
            continue;
        }
        s->t[k] = p[i].t;
        s->v[k] = p[i].v;
        k++;
    }
    s->n = k;
    free(p);
    return steps;
}

static void shift(struct series *s, double by)
{
    for (size_t i = 0; i < s->n; i++)
        s->t[i] -= by;
}

static double mono_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

/* Replay pacing on an absolute monotonic schedule (no drift), serving MQTT while it waits. */
static void pace(const struct ingest_opts *o, double wall0, double drive_s)
{
    double due = wall0 + drive_s / o->speed;
    for (;;) {
        double left = due - mono_now_s();
        if (left <= 0.0 || stopping(o))
            return;
        if (o->pub)
            publish_service(o->pub, (int)(left * 1000.0) + 1);
        else {
            struct timespec ts = {(time_t)left, (long)((left - floor(left)) * 1e9)};
            nanosleep(&ts, NULL);
        }
    }
}

/* health: QoS 0, not retained, every 10 s of data. In a replay the whole log is read before
 * alignment, so frames_per_s is the bundle's mean CAN rate, not a live count. */
static void publish_health(struct publisher *pub, struct store *st,
                           const struct ingest_summary *sum, const struct pipeline *pl,
                           double ts, double span_s)
{
    struct publish_stats ps;
    struct store_stats ss;
    const char *q = sum->gps_offset_rejected ? "offset_rejected"
                    : sum->gps_offset_estimated ? "offset_estimated" : "offset_configured";
    char js[3072], refused[2048];
    struct jbuf b;

    publish_get_stats(pub, &ps);
    store_get_stats(st, &ss);
    jb_init(&b, js, sizeof(js));
    jb_begin(&b, NULL);
    jb_num(&b, "ts", ts, 3);
    jb_int(&b, "session", pipeline_session(pl));
    jb_num(&b, "frames_per_s", span_s > 0.0 ? (double)sum->can_frames / span_s : 0.0, 1);
    jb_int(&b, "can_frames", sum->can_frames);
    jb_int(&b, "decoded", sum->can_decoded);
    jb_int(&b, "parse_errors", sum->parse_errors);
    jb_int(&b, "drops", ss.dropped_rows + ps.dropped);
    jb_int(&b, "archive_rows_dropped", ss.dropped_rows);
    jb_int(&b, "mqtt_dropped", ps.dropped);
    jb_int(&b, "outbox_backlog", ps.backlog);
    jb_int(&b, "mqtt_connects", ps.reconnects);
    jb_begin(&b, "clock");
    jb_str(&b, "source", sum->gps_fixes > 0 ? "gps" : "monotonic");
    jb_str(&b, "quality", sum->gps_fixes > 0 ? q : "unsynced");
    jb_num(&b, "gps_offset_s", sum->gps_offset_s, 2);
    jb_end(&b);
    jb_str(&b, "speed_source", pipeline_speed_source(pl));
    jb_raw(&b, "out_of_range", pipeline_refused_json(pipeline_refusals(pl), refused,
                                                     sizeof(refused)));
    jb_end(&b);
    publish_now(pub, "health", js, 0);
}

/* What the pipeline's callbacks need. */
struct run_ctx {
    const struct ingest_opts *o;
    struct store *st;
    struct ingest_summary *sum;
    double span_s, wall0, t_start;
    long seconds;
    double last_pct;
    struct pipeline *pl;
};

/* After each second of data: pacing, MQTT, health every 10 s, the progress bar. */
static void on_second(void *ctx, double t_s, double utc_s)
{
    struct run_ctx *r = ctx;
    const struct ingest_opts *o = r->o;

    if (o->pub && r->seconds % 10 == 0)
        publish_health(o->pub, r->st, r->sum, r->pl, isfinite(utc_s) ? utc_s : t_s, r->span_s);
    r->seconds++;
    if (o->speed > 0.0)
        pace(o, r->wall0, t_s - r->t_start);
    else if (o->pub)
        publish_service(o->pub, 0);
    if (o->progress && r->span_s > 0.0) {
        double pct = floor(100.0 * (t_s - r->t_start) / r->span_s);
        if (pct >= r->last_pct + 2) {
            int bar = (int)(fmin(pct, 100.0) / 4);
            fprintf(stderr, "\ringest [%.*s%*s] %3.0f%%", bar, "#########################",
                    25 - bar, "", pct);
            r->last_pct = pct;
        }
    }
}

static void on_session_end(void *ctx, const struct pipeline_session *s)
{
    struct run_ctx *r = ctx;
    struct ingest_summary *sum = r->sum;

    if (sum->session == 0 || r->o->split)
        sum->session = s->id; /* with --split: the last one */
    if (r->o->split) /* (one session: set when it began) */
        store_session_set_hash(r->st, s->id, sum->bundle_hash);
    sum->duration_s = s->t_end_s - s->t_start_s;
    sum->start_utc_s = s->start_utc_s;
    sum->distance_km = s->distance_km;
    sum->energy_measured_kwh = s->energy_measured_kwh;
    sum->energy_model_kwh = s->energy_model_kwh;
    sum->energy_error_pct = s->energy_error_pct;
    sum->soc_start_pct = s->soc_start_pct;
    sum->soc_end_pct = s->soc_end_pct;
    sum->soc_source = s->soc_source;
    sum->soc_estimate_start_pct = s->soc_estimate_start_pct;
    sum->soc_estimate_end_pct = s->soc_estimate_end_pct;
    sum->model_soc_end_pct = s->model_soc_end_pct;
    sum->speed_source = s->speed_source;
    if (r->o->on_session)
        r->o->on_session(r->o->ctx, s);
}

/* bundle.ini (optional) and the vehicle profile it, or o->vehicle, names (a file of the
 * bundle, or a preset). Returns 0, or -1 with a message in err. */
static int load_config(const struct ingest_opts *o, struct cfg *c, struct ev_vehicle *veh,
                       char *err, size_t len)
{
    char path[PATH_MAX], perr[640], *text;
    size_t tlen;

    memset(c, 0, sizeof(*c));
    c->gps_offset_s = c->wind_offset_s = NAN;
    snprintf(c->vehicle, sizeof(c->vehicle), "vw-beetle");
    if (bundle_path(path, sizeof(path), o->bundle, "bundle.ini", err, len) != 0)
        return -1;
    if (!(text = read_whole(path, &tlen)) && errno != ENOENT) {
        /* a bundle.ini too big, a directory or a FIFO is not a bundle without one */
        snprintf(err, len, "%s: %s%s", path, fileio_strerror(errno),
                 errno == EFBIG ? " (over 1 MiB)" : "");
        return -1;
    }
    if (text) {
        int bad = 0, rc = ini_parse(text, tlen, cfg_key, c, &bad);
        free(text);
        if (rc != 0) {
            if (c->err[0])
                snprintf(err, len, "%s/%s", o->bundle, c->err);
            else
                snprintf(err, len, "%s/bundle.ini:%d: syntax error", o->bundle, bad);
            return -1;
        }
    }
    if (o->vehicle)
        snprintf(c->vehicle, sizeof(c->vehicle), "%s", o->vehicle);
    if (bundle_path(path, sizeof(path), o->bundle, c->vehicle, err, len) != 0)
        return -1;
    if (profile_load(veh, access(path, R_OK) == 0 && !o->vehicle ? path : c->vehicle,
                     (const char *const *)c->sets, c->n_sets, perr, sizeof(perr)) != 0) {
        /* "--set KEY=VALUE: why" names the override the way the command line does; one of
         * bundle.ini's gets its file and line instead */
        for (int i = 0; i < c->n_sets; i++) {
            size_t n = strlen(c->sets[i]);
            const char *p = perr;
            if (strncmp(p, "--set ", 6) != 0)
                break;
            p += 6 + (p[6] == '\'');
            if (strncmp(p, c->sets[i], n) == 0 && (p[n] == ':' || p[n] == '\'')) {
                p += n + (p[n] == '\'');
                snprintf(err, len, "%s/bundle.ini:%d: [set] %s%s", o->bundle, c->set_line[i],
                         c->sets[i], p);
                return -1;
            }
        }
        snprintf(err, len, "%s", perr);
        return -1;
    }
    return 0;
}

/* The DBC and its map: files of the bundle, or the NetGain pair compiled in. Returns 0, or -1
 * with a message in err. */
static int open_feed(const struct ingest_opts *o, const struct cfg *c, struct feed *feed,
                     char *err, size_t len)
{
    char dpath[PATH_MAX], mpath[PATH_MAX], gpath[PATH_MAX];
    struct stat sb;

    if (bundle_path(dpath, sizeof(dpath), o->bundle, c->dbc, err, len) != 0 ||
        bundle_path(mpath, sizeof(mpath), o->bundle, c->map, err, len) != 0)
        return -1;
    /* the logs are checked here, before a session is begun: a FIFO or a folder named can.log
     * is refused without leaving an empty session behind (the reader refuses them too) */
    for (int k = 0; k < 3; k++) {
        static const char *const logs[3] = {"wind.nmea", "can.log", "gps.nmea"};
        if (log_path(gpath, sizeof(gpath), o->bundle, logs[k], err, len) != 0)
            return -1;
        if (stat(gpath, &sb) == 0 && !S_ISREG(sb.st_mode)) {
            snprintf(err, len, "%s: %s", gpath, fileio_strerror(S_ISDIR(sb.st_mode) ? EISDIR : EINVAL));
            return -1;
        }
    }
    if (feed_open(feed, c->dbc[0] ? dpath : NULL, c->map[0] ? mpath : NULL, err, len) != 0)
        return -1;
    return 0;
}

static const char *const log_names[LOG_COUNT] = {"can.log", "gps.nmea", "wind.nmea"};
static const enum src_file_kind log_kinds[LOG_COUNT] = {SRC_FILE_CAN, SRC_FILE_GPS, SRC_FILE_WIND};

/* Whether the logs can be streamed as they lie: every channel in time order (what tidy()
 * leaves as it is), whatever its span, and fed by one log only. (A channel spanning a day was
 * read whole into memory, 142 MB for a day-long drive, although it was in order.) */
static int streamable(const struct inputs *in)
{
    for (int ch = 0; ch < PIPE_COUNT; ch++) {
        const struct chan_scan *c = &in->scan[ch];
        if (c->n && (c->disordered || (c->logs & (c->logs - 1))))
            return 0;
    }
    return 1;
}

/* The three logs scanned (and, in memory or out of order, read whole into the series); the
 * events in time order. Returns 0, or -1 with a message in err. */
static int read_inputs(const struct ingest_opts *o, struct inputs *in, const struct feed *feed,
                       char *err, size_t len)
{
    struct ingest_summary *sum = in->sum;
    long gps_lines = 0, wind_lines = 0;
    long *counts[LOG_COUNT][2] = {{&sum->can_frames, &sum->can_decoded},
                                  {&gps_lines, &sum->gps_fixes},
                                  {&wind_lines, &sum->wind_samples}};
    char path[PATH_MAX];

    in->keep = o->in_memory;
    for (int pass = 0; pass < 2; pass++) {
        for (int k = 0; k < LOG_COUNT; k++) {
            if (log_path(path, sizeof(path), o->bundle, log_names[k], err, len) != 0)
                return -1;
            in->log = k;
            if (read_log(o, in, path, log_kinds[k], feed, pass ? NULL : counts[k][0],
                         counts[k][1]) != 0) {
                snprintf(err, len, "%s: %s", path, fileio_strerror(errno));
                return -1;
            }
            if (stopping(o))
                return 0;
        }
        if (in->keep || streamable(in))
            break;
        in->keep = 1; /* out of order: read again, whole, to be sorted */
        memset(in->scan, 0, sizeof(in->scan));
        xc_reset(in);
    }
    sum->read_whole = in->keep;
    if (in->n_ev > 1) /* (in->ev is NULL when there are none) */
        qsort(in->ev, in->n_ev, sizeof(in->ev[0]), ev_cmp);
    if (in->scan[PIPE_PACK_V].n == 0 && in->scan[PIPE_SPEED].n == 0 && in->scan[PIPE_RPM].n == 0 &&
        in->scan[PIPE_BUS_SPEED].n == 0) {
        /* --raw of a log the map decodes nothing of: its frames are stored, and that is all */
        if (in->st && in->raw_frames > 0 && !o->split)
            return 1;
        snprintf(err, len, "%s: no decodable CAN signals and no GPS fixes", o->bundle);
        return -1;
    }
    return 0;
}

/* Each series in time order; the clock steps found, as clock_step event details (at most 3:
 * CAN, GPS, wind). Returns their count, or -1 without memory. */
static int tidy_inputs(struct inputs *in, char detail[3][96])
{
    int n = 0;
    if (!in->keep)
        return 0; /* streamed: in order, nothing to tidy */
    for (int ch = 0; ch < PIPE_COUNT; ch++) {
        long steps = tidy(&in->ch[ch], in->sum);
        if (steps < 0)
            return -1;
        if (steps > 0 && (ch == PIPE_PACK_V || ch == PIPE_SPEED || ch == PIPE_WIND_SPEED)) {
            snprintf(detail[n++], sizeof(detail[0]), "{\"source\": \"%s\", \"steps\": %ld}",
                     ch == PIPE_PACK_V ? "can" : ch == PIPE_SPEED ? "gps" : "wind", steps);
            in->sum->clock_steps += steps;
        }
    }
    /* the scan of what is left, and the correlation's window from the sorted speeds */
    xc_reset(in);
    for (int ch = 0; ch < PIPE_COUNT; ch++) {
        const struct series *x = &in->ch[ch];
        in->scan[ch].n = (long)x->n;
        if (x->n) {
            in->scan[ch].first = x->t[0];
            in->scan[ch].last = x->t[x->n - 1];
        }
    }
    for (int k = 0; k < 2; k++) {
        enum pipe_ch ch = k ? PIPE_SPEED : PIPE_RPM;
        in->log = k ? LOG_GPS : LOG_CAN;
        for (size_t i = 0; i < in->ch[ch].n; i++)
            xc_keep(in, ch, in->ch[ch].t[i], in->ch[ch].v[i]);
    }
    return in->oom ? -1 : n;
}

/* The GPS clock against the CAN clock: bundle.ini's, or estimated from GPS speed against the
 * speed the rpm implies (not trusted at the edge of the search or with a weak correlation:
 * then 0, said so in the summary). The GPS and wind series are moved onto the CAN's clock. */
static void align_clocks(struct inputs *in, const struct cfg *c)
{
    struct ingest_summary *sum = in->sum;
    double wind_s;

    sum->gps_offset_s = 0.0;
    if (isfinite(c->gps_offset_s)) {
        sum->gps_offset_s = c->gps_offset_s;
    } else if (in->scan[PIPE_RPM].n > 10 && in->scan[PIPE_SPEED].n > 10) {
        sum->gps_offset_s = ingest_xcorr_offset(in->xc_rpm.t, in->xc_rpm.v, in->xc_rpm.n,
                                                in->xc_gps.t, in->xc_gps.v, in->xc_gps.n,
                                                XC_STEP_S, XC_LAG_S, &sum->gps_offset_corr);
        sum->gps_offset_estimated = 1;
        if (!isfinite(sum->gps_offset_s) || fabs(sum->gps_offset_s) >= XC_LAG_S - 0.5 ||
            !(sum->gps_offset_corr >= 0.7)) {
            sum->gps_offset_rejected = 1;
            sum->gps_offset_s = 0.0;
        }
    }
    series_free(&in->xc_rpm);
    series_free(&in->xc_gps);
    wind_s = isfinite(c->wind_offset_s) ? c->wind_offset_s : sum->gps_offset_s;
    for (int ch = 0; ch < PIPE_COUNT; ch++) {
        double by = ch >= PIPE_WIND_ANGLE ? wind_s : ch <= PIPE_UTC ? sum->gps_offset_s : 0.0;
        in->shift[ch] = by;
        if (by == 0.0)
            continue;
        shift(&in->ch[ch], by); /* (streamed: empty; the samples are shifted as they come) */
        in->scan[ch].first -= by;
        in->scan[ch].last -= by;
        for (int k = 0; k < LOG_COUNT; k++)
            if ((in->scan[ch].logs >> k & 1u) && by > in->log_lead[k])
                in->log_lead[k] = by;
    }
}

/* One time window for all: a log on another clock (a day or more from the CAN log's, or the
 * GPS's without CAN) is not used, said so; else the grid would span years of empty rows. */
static void drop_foreign_clocks(const struct ingest_opts *o, struct inputs *in)
{
    struct ingest_summary *sum = in->sum;
    const struct chan_scan *ref = in->scan[PIPE_PACK_V].n ? &in->scan[PIPE_PACK_V]
                                  : in->scan[PIPE_RPM].n  ? &in->scan[PIPE_RPM]
                                                          : &in->scan[PIPE_SPEED];
    double lo = ref->first - 86400.0, hi = ref->last + 86400.0;
    const char *flagged = NULL;

    for (int ch = 0; ch < PIPE_COUNT; ch++) {
        struct chan_scan *x = &in->scan[ch];
        if (x->n && (x->last < lo || x->first > hi)) {
            const char *file = ch >= PIPE_WIND_ANGLE ? "wind.nmea"
                               : ch <= PIPE_UTC      ? "gps.nmea"
                                                     : "can.log";
            char why[200];
            snprintf(why, sizeof(why), "%s/%s: its times are %.0f days from the %s's: not "
                     "used (give its clock offset in bundle.ini)", o->bundle, file,
                     fabs(x->first - ref->first) / 86400.0,
                     ref == &in->scan[PIPE_SPEED] ? "GPS" : "CAN log");
            sum->out_of_window += x->n;
            if (!sum->first_error[0])
                snprintf(sum->first_error, sizeof(sum->first_error), "%s", why);
            if (flagged != file) /* one report per file, not per channel */
                sum->parse_errors++;
            flagged = file;
            x->n = 0;
            in->ch[ch].n = 0;
            in->dropped[ch] = 1;
        }
    }
}

/* Streamed: the logs opened again for the second read, each read STREAM_CHUNK_B at a time. A
 * log missing now was missing before (else its channels' counts tell). Returns 0, or -1 with a
 * message in err. */
static int open_stream(const struct ingest_opts *o, struct inputs *in, const struct feed *feed,
                       char *err, size_t len)
{
    const struct sink k = {.push = push_series, .event = note_event, .ctx = in};
    char path[PATH_MAX], why[300];

    in->streamed = in->keep = 1;
    for (int j = 0; j < LOG_COUNT; j++) {
        struct source *s;
        in->log_max[j] = -HUGE_VAL;
        if (log_path(path, sizeof(path), o->bundle, log_names[j], err, len) != 0)
            return -1;
        if (!(s = src_file_create(path, log_kinds[j], feed, &k))) {
            snprintf(err, len, "out of memory");
            return -1;
        }
        src_file_set_chunk(s, STREAM_CHUNK_B);
        if (s->ops->open(s, why, sizeof(why)) != 0) {
            int gone = errno == ENOENT;
            s->ops->destroy(s);
            if (gone)
                continue;
            snprintf(err, len, "%s", why);
            return -1;
        }
        in->src[j] = s;
    }
    return 0;
}

/* Streamed: each log read on until the earliest sample it can still give lies after target on
 * the CAN clock (its latest time, less how far its samples fell behind that in the first read
 * and the largest shift of its channels), so that everything up to target is queued. Returns
 * 0, or -1 with a message in err. */
static int read_ahead(struct inputs *in, const struct ingest_opts *o, double target, char *err,
                      size_t len)
{
    for (int k = 0; k < LOG_COUNT; k++) {
        struct source *s = in->src[k];
        if (!s)
            continue;
        in->log = k;
        while (!s->ended && !(in->log_max[k] - in->log_lag[k] - in->log_lead[k] > target)) {
            if (s->ops->ready(s, 0) != 0) {
                snprintf(err, len, "%s", s->last_error);
                return -1;
            }
            if (in->oom) {
                snprintf(err, len, "out of memory");
                return -1;
            }
            if (stopping(o))
                return 0;
        }
    }
    return 0;
}

/* The samples of ch up to target into the pipeline (no more than the first read counted);
 * the channel ended after its last. Streamed, what was passed on is dropped from the queue. */
static void pass_on(struct inputs *in, struct pipeline *pl, int ch, double target)
{
    struct series *x = &in->ch[ch];
    size_t h = in->head[ch];

    for (; h < x->n && x->t[h] <= target && in->passed[ch] < in->scan[ch].n; h++) {
        pipeline_push(pl, (enum pipe_ch)ch, x->t[h], x->v[h]);
        in->passed[ch]++;
    }
    if (in->passed[ch] >= in->scan[ch].n)
        pipeline_end_channel(pl, (enum pipe_ch)ch); /* it holds the grid back no longer */
    if (in->streamed && h > 0 && (h == x->n || h >= 4096)) {
        memmove(x->t, x->t + h, (x->n - h) * sizeof(double));
        memmove(x->v, x->v + h, (x->n - h) * sizeof(double));
        x->n -= h;
        h = 0;
    }
    in->head[ch] = h;
}

/* What run_pipeline needs besides the inputs. */
struct run_spec {
    const struct cfg *c;
    const struct ev_vehicle *veh;
    const char *source, *name, *sets_text;
    char (*step_detail)[96];
    int n_step_details;
    double t_start, t_end;
};

/* The series through the pipeline a second of data at a time, the events in between, up to the
 * end; the session(s) closed. Returns 0, or -1 with a message in err; *plp gets the pipeline
 * (the caller destroys it). */
static int run_pipeline(struct store *st, const struct ingest_opts *o, struct inputs *in,
                        const struct feed *feed, const struct run_spec *r, struct pipeline **plp,
                        char *err, size_t len)
{
    struct ingest_summary *sum = in->sum;
    struct run_ctx rc_ctx = {o, st, sum, r->t_end - r->t_start, mono_now_s(), r->t_start, 0, -1,
                             NULL};
    char extra[128];
    struct pipeline *pl;
    struct jbuf b;

    jb_init(&b, extra, sizeof(extra)); /* members of the summary: no braces */
    jb_num(&b, "gps_offset_s", sum->gps_offset_s, 2);
    jb_int(&b, "parse_errors", sum->parse_errors);
    {
        struct pipeline_opts po = {
            .veh = r->veh,
            .profile = r->c->vehicle,
            .profile_sets = r->sets_text,
            .source = r->source,
            .name = r->name,
            .grid_hz = o->grid_hz > 0 ? o->grid_hz : 10.0,
            .t_start_s = r->t_start,
            .st = st,
            .pub = o->pub,
            .auto_sessions = o->split,
            .start_after_s = o->start_after_s,
            .stop_after_s = o->stop_after_s,
            .session = sum->session,
            .summary_extra = extra,
            .on_second = on_second,
            .on_session_end = on_session_end,
            .ctx = &rc_ctx,
        };
        *plp = pl = pipeline_create(&po, err, len);
    }
    if (!pl)
        return -1;
    if (!in->keep && open_stream(o, in, feed, err, len) != 0)
        return -1;
    rc_ctx.pl = pl;
    for (size_t k = 0; k < in->refused.n; k++)
        pipeline_refuse(pl, in->refused.e[k].what, in->refused.e[k].count);
    for (int k = 0; k < r->n_step_details; k++)
        pipeline_event(pl, r->t_start, NAN, "clock_step", r->step_detail[k]);
    /* an integer count of seconds: a float counter stops advancing where += 1.0 rounds away
     * (the receive times are bounded far below that, CD_MAX_SEC, but the loop need not care) */
    for (long step = 0;; step++) {
        double target = r->t_start + (double)step;
        if (target > r->t_end + 20.0)
            break;
        if (in->streamed && read_ahead(in, o, target, err, len) != 0)
            return -1;
        /* (after the read-ahead, which a stop cuts short: no step on half its data) */
        if (stopping(o)) { /* the batches so far are stored; the caller closes the session */
            sum->interrupted = (int)*o->stop;
            sum->session = pipeline_session(pl);
            store_flush(st);
            return 0;
        }
        for (int ch = 0; ch < PIPE_COUNT; ch++)
            pass_on(in, pl, ch, target);
        /* error frames, in time order with the rows, so they land in their session */
        for (; in->ev_head < in->n_ev && in->ev[in->ev_head].t <= target; in->ev_head++)
            pipeline_event(pl, in->ev[in->ev_head].t, NAN, in->ev[in->ev_head].name,
                           in->ev[in->ev_head].detail);
        if (in->streamed && in->ev_head > 0 && (in->ev_head == in->n_ev || in->ev_head >= 256)) {
            memmove(in->ev, in->ev + in->ev_head, (in->n_ev - in->ev_head) * sizeof(in->ev[0]));
            in->n_ev -= in->ev_head;
            in->ev_head = 0;
        }
        pipeline_run(pl, target >= r->t_end ? HUGE_VAL : target, r->t_end);
    }
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        if (in->passed[ch] != in->scan[ch].n || (in->streamed && in->ch[ch].n > in->head[ch])) {
            snprintf(err, len, "%s: the logs changed while they were read (the second read "
                     "differs from the first)", o->bundle);
            return -1;
        }
    if (o->progress)
        fputs("\n", stderr);
    if (pipeline_finish(pl) != 0) {
        snprintf(err, len, "%s", store_error(st));
        return -1;
    }
    sum->samples = pipeline_steps(pl);
    sum->sessions = pipeline_sessions_closed(pl);
    sum->refused = *pipeline_refusals(pl);
    return 0;
}

static int name_cmp(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

#define FNV64_OFFSET 0xcbf29ce484222325ull
#define FNV64_PRIME 0x100000001b3ull

static uint64_t fnv1a(uint64_t h, const void *p, size_t n)
{
    const unsigned char *b = p;
    for (size_t i = 0; i < n; i++)
        h = (h ^ b[i]) * FNV64_PRIME;
    return h;
}

int ingest_bundle_hash(const char *dir, char *out, size_t len, char *err, size_t elen)
{
    DIR *d = opendir(dir);
    struct dirent *e;
    char **names = NULL, path[4200];
    size_t n = 0, cap = 0;
    uint64_t h = FNV64_OFFSET, total = 0;
    int rc = -1;
    static unsigned char buf[1 << 16];

    if (!d) {
        snprintf(err, elen, "%s: %s", dir, strerror(errno));
        return -1;
    }
    while ((e = readdir(d))) {
        if (e->d_name[0] == '.')
            continue;
        if (n == cap) {
            size_t nc = cap ? 2 * cap : 16;
            char **a = realloc(names, nc * sizeof(*a));
            if (!a)
                goto oom;
            names = a;
            cap = nc;
        }
        if (!(names[n] = strdup(e->d_name)))
            goto oom;
        n++;
    }
    if (n > 1)
        qsort(names, n, sizeof(*names), name_cmp);
    for (size_t i = 0; i < n; i++) {
        struct stat sb;
        FILE *f;
        size_t got;
        uint64_t size;
        snprintf(path, sizeof(path), "%s/%s", dir, names[i]);
        if (stat(path, &sb) != 0 || !S_ISREG(sb.st_mode))
            continue; /* (a FIFO or a folder is not content: the ingest says what it is) */
        if (!(f = fopen(path, "rb"))) {
            snprintf(err, elen, "%s: %s", path, strerror(errno));
            goto out;
        }
        size = (uint64_t)sb.st_size;
        h = fnv1a(h, names[i], strlen(names[i]) + 1);
        h = fnv1a(h, &size, sizeof(size));
        while ((got = fread(buf, 1, sizeof(buf), f)) > 0) {
            h = fnv1a(h, buf, got);
            total += got;
        }
        if (ferror(f)) {
            snprintf(err, elen, "%s: %s", path, strerror(errno));
            fclose(f);
            goto out;
        }
        fclose(f);
    }
    snprintf(out, len, "fnv1a64:%016llx:%llu", (unsigned long long)h, (unsigned long long)total);
    rc = 0;
    goto out;
oom:
    snprintf(err, elen, "%s: out of memory", dir);
out:
    closedir(d);
    for (size_t i = 0; i < n; i++)
        free(names[i]);
    free(names);
    return rc;
}

int ingest_bundle(struct store *st, const struct ingest_opts *o, struct ingest_summary *sum,
                  char *err, size_t len)
{
    static struct ev_vehicle veh;
    struct cfg c;
    struct inputs in;
    struct pipeline *pl = NULL;
    struct feed feed;
    int feed_is_open = 0, rc = -1;
    char src[PATH_MAX + 8], step_detail[3][96];
    char *sets_text = NULL;
    double period = 1.0 / (o->grid_hz > 0 ? o->grid_hz : 10.0);
    struct run_spec run = {&c, &veh, src, NULL, NULL, step_detail, 0, HUGE_VAL, -HUGE_VAL};

    memset(&in, 0, sizeof(in));
    memset(sum, 0, sizeof(*sum));
    if (o->name) {
        size_t bad = 0;
        int ctl = 0;
        for (const unsigned char *u = (const unsigned char *)o->name; *u && !ctl; u++)
            if (*u < 0x20 || *u == 0x7f) {
                ctl = 1;
                bad = (size_t)(u - (const unsigned char *)o->name);
            }
        if (ctl || !out_utf8_valid(o->name, strlen(o->name), &bad)) {
            snprintf(err, len, "the session name: byte %zu is %s: the name must be UTF-8 text",
                     bad + 1, ctl ? "a control character" : "not UTF-8");
            return -1;
        }
    }
    in.sum = sum;
    xc_reset(&in);
    for (int k = 0; k < LOG_COUNT; k++)
        in.log_max[k] = -HUGE_VAL;
    if (load_config(o, &c, &veh, err, len) != 0)
        goto out;
    in.rpm_to_mps = veh.body.tire_radius_m / ev_overall_ratio(&veh.drivetrain, 0) * EV_RPM_TO_RADPS;
    if (open_feed(o, &c, &feed, err, len) != 0)
        goto out;
    feed_is_open = 1;
    if (o->split && o->keep_raw) {
        snprintf(err, len, "--raw with --split is not supported yet: the frames are stored as "
                           "they are read, before the sessions are known");
        goto out;
    }
    snprintf(src, sizeof(src), "bundle:%s", o->bundle);
    if (ingest_bundle_hash(o->bundle, sum->bundle_hash, sizeof(sum->bundle_hash), err, len) != 0)
        goto out;
    if (!o->force) { /* stored completely already: not again (idempotent) */
        int64_t partial;
        if (store_bundle_find(st, sum->bundle_hash, &sum->already, &partial) != 0) {
            snprintf(err, len, "%s", store_error(st));
            goto out;
        }
        if (sum->already > 0) {
            rc = 0;
            goto out;
        }
    }
    sets_text = profile_sets_join((const char *const *)c.sets, c.n_sets);
    run.sets_text = sets_text;
    run.name = o->name ? o->name : c.name[0] ? c.name : NULL;
    if (!o->split) { /* one session, begun now: the raw frames are stored into it as read */
        struct store_session ss = {run.name, veh.name, c.vehicle, src, NULL, sets_text, 0, NAN};
        if (store_session_begin_bundle(st, &ss, sum->bundle_hash, !o->force, &sum->session,
                                       &sum->already) != 0) {
            snprintf(err, len, "%s", store_error(st));
            goto out;
        }
        if (sum->already > 0) { /* stored meanwhile by another ingest: not again */
            rc = 0;
            goto out;
        }
    }
    if (o->keep_raw) {
        in.st = st;
        in.session = sum->session;
    }
    {
        int k = read_inputs(o, &in, &feed, err, len);
        if (k < 0)
            goto out;
        if (k == 1 && !stopping(o)) {
            /* frames only: the session is its frames, closed complete (export --format candump
             * gives the log back) */
            sum->raw_only = in.raw_frames;
            if (store_session_end_frames(st, sum->session, "raw frames only: no signal of the "
                                         "DBC and map, and no GPS") != 0) {
                snprintf(err, len, "%s", store_error(st));
                goto out;
            }
            sum->sessions = 1;
            rc = 0;
            goto out;
        }
    }
    if (stopping(o)) {
        sum->interrupted = (int)*o->stop;
        rc = 0;
        goto out;
    }
    if ((run.n_step_details = tidy_inputs(&in, step_detail)) < 0) {
        snprintf(err, len, "out of memory");
        goto out;
    }
    align_clocks(&in, &c);
    drop_foreign_clocks(o, &in);
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        if (in.scan[ch].n) {
            run.t_start = fmin(run.t_start, in.scan[ch].first);
            run.t_end = fmax(run.t_end, in.scan[ch].last);
        }
    run.t_start = ceil(run.t_start / period) * period;
    if (run_pipeline(st, o, &in, &feed, &run, &pl, err, len) != 0)
        goto out;
    {
        struct store_stats ss2;
        store_get_stats(st, &ss2);
        sum->rows_dropped = (long)ss2.dropped_rows;
        snprintf(sum->drop_reason, sizeof(sum->drop_reason), "%s", store_drop_reason(st));
        sum->dropped_batches = (long)(ss2.dropped_rows > 0); /* the store counts rows */
    }
    rc = 0;
    if (!sum->interrupted && !o->force && sum->rows_dropped == 0) {
        /* stored whole: an interrupted or truncated ingest of the same bundle is replaced */
        int n = store_bundle_drop_partial(st, sum->bundle_hash, sum->session);
        if (n < 0) {
            snprintf(err, len, "%s", store_error(st));
            rc = -1;
        } else
            sum->replaced = n;
    }
out:
    if (rc == 0 && sum->interrupted) {
        /* SIGINT or SIGTERM before the end: the open session (if any) closed as interrupted,
         * from its rows (a signal after the last batch cut nothing: the ingest is complete) */
        char why[64];
        snprintf(why, sizeof(why), "stopped by signal %d (%s)", sum->interrupted,
                 sum->interrupted == SIGINT ? "SIGINT" : sum->interrupted == SIGTERM ? "SIGTERM"
                                                                                : "signal");
        if (pl && pipeline_session(pl) > 0)
            sum->session = pipeline_session(pl);
        else if (pl || o->split)
            sum->session = 0; /* between sessions: the closed ones are complete */
        if (sum->session > 0 && (store_session_set_hash(st, sum->session, sum->bundle_hash) != 0 ||
                                 store_session_interrupt(st, sum->session, why) != 0)) {
            snprintf(err, len, "%s", store_error(st));
            rc = -1;
        }
    } else if (rc != 0 && (pl ? pipeline_session(pl) : sum->session) > 0) {
        /* closed, so that retention can delete it; state and summary say it is short */
        store_session_interrupt(st, pl ? pipeline_session(pl) : sum->session,
                                "the ingest failed (its error message says why)");
    }
    pipeline_destroy(pl);
    free(sets_text);
    for (int i = 0; i < c.n_sets; i++)
        free(c.sets[i]);
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        series_free(&in.ch[ch]);
    series_free(&in.xc_rpm);
    series_free(&in.xc_gps);
    for (int k = 0; k < LOG_COUNT; k++)
        if (in.src[k])
            in.src[k]->ops->destroy(in.src[k]);
    free(in.ev);
    if (feed_is_open)
        feed_close(&feed);
    return rc;
}
