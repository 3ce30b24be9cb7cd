/* src_file: recorded logs behind the same ops table as the live sources (source.h): a candump
 * -l log, GPS NMEA and the anemometer's NMEA, streamed 1 MiB at a time. Bad lines are counted
 * with the first kept as "file:line: why"; NUL bytes (the zero-filled tail of a log cut by a
 * power loss) make a line bad. Times are the file's own (the receive-time prefix, or for GPS
 * lines without one the sentences' UTC with the RMC date or gpsfake's "# Date:" comment). */
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "civil.h"
#include "feed.h"
#include "fileio.h"
#include "nmea.h"
#include "source.h"

struct file_priv {
    char path[PATH_MAX];
    enum src_file_kind kind;
    const struct feed *feed;
    struct fileio_lines lines;
    int is_open;
    nmea_utc date;   /* NMEA: the last date seen */
    double last_utc;
    struct obdpoll *obd; /* CAN: OBD-II replies decoded passively; NULL when off */
    size_t chunk_bytes;  /* read per ready(); 0: fileio's default */
};

int source_obd_apply(const struct sink *k, double t_s, const struct obdpoll_out *o)
{
    for (int i = 0; i < o->n_push; i++)
        k->push(k->ctx, o->push[i].ch, t_s, o->push[i].value);
    for (int i = 0; i < o->n_events; i++)
        k->event(k->ctx, t_s, o->ev[i].name, o->ev[i].detail);
    return o->n_push;
}

static void bad(struct source *s, long line, const char *why)
{
    struct file_priv *c = s->priv;
    s->st.errors++;
    if (!s->first_error[0])
        snprintf(s->first_error, sizeof(s->first_error), "%.200s:%ld: %.100s", c->path, line, why);
}

static double utc_epoch(const nmea_utc *u, const nmea_utc *date)
{
    if (!u->has_time || !date || !date->has_date)
        return NAN;
    return (double)civil_days(date->year, date->month, date->day) * 86400.0 +
           u->hour * 3600.0 + u->minute * 60.0 + u->second;
}

/* The day after date (a time of day that fell back by over 12 h crossed midnight). */
static void next_day(nmea_utc *date)
{
    int64_t y;
    unsigned m, d;
    civil_from_days(civil_days(date->year, date->month, date->day) + 1, &y, &m, &d);
    date->year = (uint16_t)y;
    date->month = (uint8_t)m;
    date->day = (uint8_t)d;
}

/* "(1700000000.123456) rest": the prefix time *t (NAN without one) and the rest of the line.
 * Returns 0, or -1 for a prefix that is not "(digits[.digits])" below CD_MAX_SEC (as in a
 * candump log: a larger time would stall the grid, which steps in doubles). */
static int line_prefix(const char *line, const char **rest, double *t)
{
    const char *p = line + 1;
    size_t digits = 0;
    *rest = line;
    *t = NAN;
    if (line[0] != '(')
        return 0;
    for (; *p >= '0' && *p <= '9'; p++)
        digits++;
    if (*p == '.')
        for (p++; *p >= '0' && *p <= '9'; p++)
            ;
    if (digits == 0 || *p != ')')
        return -1;
    *t = strtod(line + 1, NULL);
    if (!(*t < (double)CD_MAX_SEC))
        return -1;
    p++;
    while (*p == ' ')
        p++;
    *rest = p;
    return 0;
}

/* The signal map's values, noted for the OBD-II decoder (see src_can.c). ctx is the source. */
static void map_push(void *ctx, enum pipe_ch ch, double t_s, double value)
{
    struct source *s = ctx;
    obdpoll_note_channel(((struct file_priv *)s->priv)->obd, ch, t_s);
    s->sink.push(s->sink.ctx, ch, t_s, value);
}

static int can_line(void *ctx, char *p, size_t ll, long line)
{
    struct source *s = ctx;
    struct file_priv *c = s->priv;
    cd_line l;
    cd_status cs;
    char why[128];

    if (memchr(p, '\0', ll)) {
        bad(s, line, "NUL bytes in the line");
        return 0;
    }
    cs = cd_parse_line(p, ll, &l);
    if (cs == CD_SKIP)
        return 0;
    if (cs != CD_OK) {
        bad(s, line, "not a candump -l line");
        return 0;
    }
    s->st.frames++;
    if (s->sink.frame)
        s->sink.frame(s->sink.ctx, cd_time_s(&l), l.iface, &l.frame, &l);
    if (l.frame.error) {
        char d[160];
        const char *name = feed_error_event(&l.frame, l.iface, d, sizeof(d));
        s->sink.event(s->sink.ctx, cd_time_s(&l), name, d);
        return 0;
    }
    switch (c->obd ? feed_frame(c->feed, &l.frame, cd_time_s(&l), map_push, s, s->sink.refuse,
                                s->sink.ctx, why, sizeof(why))
                   : feed_frame(c->feed, &l.frame, cd_time_s(&l), s->sink.push, s->sink.ctx,
                                s->sink.refuse, s->sink.ctx, why, sizeof(why))) {
    case 1: s->st.decoded++; break;
    case -1: bad(s, line, why); break;
    default:
        if (c->obd) {
            struct obdpoll_out o;
            obdpoll_frame(c->obd, &l.frame, cd_time_s(&l), &o);
            if (source_obd_apply(&s->sink, cd_time_s(&l), &o) > 0)
                s->st.decoded++;
        }
        break;
    }
    return 0;
}

static int nmea_line(void *ctx, char *p, size_t sl, long line)
{
    struct source *s = ctx;
    struct file_priv *c = s->priv;
    const struct sink *k = &s->sink;
    const char *rest;
    double t;
    nmea_msg m;
    nmea_status ns;

    if (memchr(p, '\0', sl)) {
        bad(s, line, "NUL bytes in the line");
        return 0;
    }
    if (sl && p[sl - 1] == '\r')
        p[--sl] = '\0';
    if (sl == 0 || p[0] == '#') {
        unsigned y, mo, d;
        if (!strncmp(p, "# Date:", 7) && sscanf(p + 7, " %u-%u-%u", &y, &mo, &d) == 3) {
            c->date.has_date = true; /* gpsfake's date comment */
            c->date.year = (uint16_t)y;
            c->date.month = (uint8_t)mo;
            c->date.day = (uint8_t)d;
        }
        return 0;
    }
    if (line_prefix(p, &rest, &t) != 0) {
        bad(s, line, "bad receive time: not (seconds) below 2^32");
        return 0;
    }
    ns = nmea_decode(rest, strlen(rest), 0, &m);
    if (ns != NMEA_OK) {
        bad(s, line, nmea_strerror(ns));
        return 0;
    }
    s->st.frames++;
    if (c->kind == SRC_FILE_GPS && m.kind == NMEA_RMC) {
        const nmea_rmc *r = &m.u.rmc;
        double utc;
        if (r->utc.has_date)
            c->date = r->utc;
        utc = utc_epoch(&r->utc, &c->date);
        if (!r->utc.has_date && isfinite(utc) && isfinite(c->last_utc) && utc < c->last_utc - 43200.0) {
            next_day(&c->date);
            utc = utc_epoch(&r->utc, &c->date);
        }
        if (isfinite(utc))
            c->last_utc = utc;
        if (isnan(t))
            t = utc;
        if (!r->valid || isnan(t))
            return 0;
        k->push(k->ctx, PIPE_SPEED, t, r->speed_mps);
        k->push(k->ctx, PIPE_LAT, t, r->lat_deg);
        k->push(k->ctx, PIPE_LON, t, r->lon_deg);
        if (isfinite(r->course_deg))
            k->push(k->ctx, PIPE_COURSE, t, r->course_deg);
        if (isfinite(utc))
            k->push(k->ctx, PIPE_UTC, t, utc);
        s->st.decoded++;
    } else if (c->kind == SRC_FILE_GPS && m.kind == NMEA_GGA) {
        double tg = isnan(t) ? utc_epoch(&m.u.gga.utc, &c->date) : t;
        if (m.u.gga.quality > 0 && isfinite(tg) && isfinite(m.u.gga.alt_msl_m))
            k->push(k->ctx, PIPE_ALT, tg, m.u.gga.alt_msl_m); /* at its own time */
    } else if (c->kind == SRC_FILE_WIND && isnan(t)) {
        bad(s, line, "no receive time (an anemometer line carries no UTC)");
    } else if (c->kind == SRC_FILE_WIND && m.kind == NMEA_MWV && m.u.mwv.valid) {
        /* apparent (R) wind is marked by a negative speed, made true by the pipeline */
        k->push(k->ctx, PIPE_WIND_ANGLE, t, m.u.mwv.angle_deg);
        k->push(k->ctx, PIPE_WIND_SPEED, t, m.u.mwv.relative ? -m.u.mwv.speed_mps : m.u.mwv.speed_mps);
        s->st.decoded++;
    }
    return 0;
}

static int file_open(struct source *s, char *err, size_t len)
{
    struct file_priv *c = s->priv;
    if (fileio_lines_open_chunk(&c->lines, c->path, c->chunk_bytes) != 0) {
        int e = errno;
        snprintf(err, len, "%s: %s", c->path, fileio_strerror(e));
        errno = e; /* the caller tells a missing file (ENOENT) from the rest */
        return -1;
    }
    c->is_open = 1;
    c->date = (nmea_utc){0};
    c->last_utc = NAN;
    if (c->obd)
        obdpoll_init(c->obd, &c->feed->obd, 0.0);
    s->ended = 0;
    return 0; /* a regular file: always ready, driven by the caller, not by epoll */
}

/* One chunk of lines. Returns 0 (s->ended at the end of the file) or -1 on a read error. */
static int file_ready(struct source *s, uint32_t ev)
{
    struct file_priv *c = s->priv;
    int rc = fileio_lines_step(&c->lines, c->kind == SRC_FILE_CAN ? can_line : nmea_line, s);
    (void)ev;
    if (rc < 0) {
        snprintf(s->last_error, sizeof(s->last_error), "%.200s: %s", c->path, strerror(errno));
        return -1;
    }
    s->ended = rc == 0;
    return 0;
}

static void file_close(struct source *s)
{
    struct file_priv *c = s->priv;
    if (c->is_open)
        fileio_lines_close(&c->lines);
    c->is_open = 0;
}

static void file_destroy(struct source *s)
{
    file_close(s);
    free(((struct file_priv *)s->priv)->obd);
    free(s->priv);
    free(s);
}

static const struct source_ops file_ops = {
    .kind = "file",
    .open = file_open,
    .ready = file_ready,
    .close = file_close,
    .destroy = file_destroy,
};

struct source *src_file_create(const char *path, enum src_file_kind kind,
                               const struct feed *feed, const struct sink *k)
{
    struct source *s = calloc(1, sizeof(*s));
    struct file_priv *c = calloc(1, sizeof(*c));
    if (!s || !c || strlen(path) >= sizeof(c->path) || (kind == SRC_FILE_CAN && !feed)) {
        free(s);
        free(c);
        return NULL;
    }
    snprintf(c->path, sizeof(c->path), "%s", path);
    c->kind = kind;
    c->feed = feed;
    if (kind == SRC_FILE_CAN && feed->obd.mode != OBDPOLL_OFF) {
        if (!(c->obd = malloc(sizeof(*c->obd)))) {
            free(s);
            free(c);
            return NULL;
        }
        obdpoll_init(c->obd, &feed->obd, 0.0);
    }
    s->ops = &file_ops;
    snprintf(s->name, sizeof(s->name), "file:%.70s", path);
    s->loop.fd = -1;
    s->sink = *k;
    s->priv = c;
    return s;
}

void src_file_set_chunk(struct source *s, size_t bytes)
{
    ((struct file_priv *)s->priv)->chunk_bytes = bytes;
}
