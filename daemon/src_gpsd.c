/* src_gpsd: fixes from gpsd through libgps (gps_open, gps_stream(WATCH_ENABLE | WATCH_JSON),
 * gps_read), driven by the daemon's epoll loop on gps_fd.
 *
 * libgps does not clear its fix or its `valid` mask between reports, so the set mask is zeroed
 * before every read and a fix is used only when this very report carried it (stale fixes are
 * never reused). GPS time is trusted for UTC only after 3 consecutive 3D fixes (a fix below 3D
 * restarts the count). gpsd absent at start or restarted: the read fails, the loop reopens with
 * backoff (1 s doubling to 8 s). */
#define _GNU_SOURCE /* Linux interfaces: epoll, signalfd, timerfd, SocketCAN, cfmakeraw */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <gps.h>

#include "nmea_out.h"
#include "live.h"

#if GPSD_API_MAJOR_VERSION < 9
#error "libgps API 9 or later (gpsd 3.20+) is needed: gps_read with a buffer, timespec fix times"
#endif

struct gpsd_priv {
    char host[128], port[16];
    struct gps_data_t g;
    int is_open, good_3d;
};

static int gpsd_open(struct source *s, char *err, size_t len)
{
    struct gpsd_priv *c = s->priv;
    if (gps_open(c->host, c->port, &c->g) != 0) {
        snprintf(err, len, "gpsd at %s:%s: %s", c->host, c->port, gps_errstr(errno));
        return -1;
    }
    c->is_open = 1;
    if (gps_stream(&c->g, WATCH_ENABLE | WATCH_JSON, NULL) != 0) {
        snprintf(err, len, "gpsd at %s:%s: cannot start the stream", c->host, c->port);
        gps_close(&c->g);
        c->is_open = 0;
        return -1;
    }
    c->good_3d = 0;
    return (int)c->g.gps_fd;
}

/* One field of a fix: absent (NAN: gpsd does not know it) is skipped; outside the channel's
 * limits it is refused under what. */
static void fix_value(struct source *s, double t, enum pipe_ch ch, double v, const char *what)
{
    if (isnan(v))
        return;
    if (!pipeline_value_ok(ch, v)) {
        if (s->sink.refuse)
            s->sink.refuse(s->sink.ctx, t, what);
        return;
    }
    s->sink.push(s->sink.ctx, ch, t, v);
}

static void report(struct source *s, double t)
{
    struct gpsd_priv *c = s->priv;
    const struct gps_fix_t *f = &c->g.fix;
    gps_mask_t set = c->g.set;

    s->st.frames++;
    if (!(set & MODE_SET))
        return; /* not a TPV report: SKY, VERSION, DEVICES... */
    if (!(set & LATLON_SET)) {
        c->good_3d = 0;
        return;
    }
    /* gpsd passes on what the receiver says: a position without a fix, or garbage (1e308,
     * -1000 degrees) is refused, counted (health, summary), and never becomes a sample */
    if (f->mode < MODE_2D || !pipeline_value_ok(PIPE_LAT, f->latitude) ||
        !pipeline_value_ok(PIPE_LON, f->longitude)) {
        c->good_3d = 0;
        if (s->sink.refuse)
            s->sink.refuse(s->sink.ctx, t, f->mode < MODE_2D ? "gpsd.mode"
                                           : !pipeline_value_ok(PIPE_LAT, f->latitude)
                                               ? "gpsd.latitude"
                                               : "gpsd.longitude");
        s->st.errors++;
        return;
    }
    s->st.decoded++;
    s->sink.push(s->sink.ctx, PIPE_LAT, t, f->latitude);
    s->sink.push(s->sink.ctx, PIPE_LON, t, f->longitude);
    fix_value(s, t, PIPE_SPEED, (set & SPEED_SET) ? f->speed : (double)NAN, "gpsd.speed");
    fix_value(s, t, PIPE_COURSE, (set & TRACK_SET) ? f->track : (double)NAN, "gpsd.track");
    if (f->mode >= MODE_3D)
        fix_value(s, t, PIPE_ALT, (set & ALTITUDE_SET) ? f->altMSL : (double)NAN,
                  "gpsd.altitude");
    if (s->sink.raw && (set & TIME_SET)) { /* recording: the fix as the NMEA a bundle holds */
        char rmc[160], gga[160];
        /* what was refused is not recorded either */
        nmea_out_fix((double)f->time.tv_sec + (double)f->time.tv_nsec * 1e-9, f->latitude,
                     f->longitude,
                     (set & SPEED_SET) && pipeline_value_ok(PIPE_SPEED, f->speed) ? f->speed
                                                                               : (double)NAN,
                     (set & TRACK_SET) && pipeline_value_ok(PIPE_COURSE, f->track) ? f->track
                                                                                : (double)NAN,
                     f->mode >= MODE_3D && (set & ALTITUDE_SET) &&
                             pipeline_value_ok(PIPE_ALT, f->altMSL)
                         ? f->altMSL
                         : (double)NAN,
                     rmc, sizeof(rmc), gga, sizeof(gga));
        s->sink.raw(s->sink.ctx, "gps", t, rmc);
        if (gga[0])
            s->sink.raw(s->sink.ctx, "gps", t, gga);
    }
    c->good_3d = f->mode >= MODE_3D && (set & TIME_SET) ? c->good_3d + 1 : 0;
    if (c->good_3d >= 3 && s->sink.utc)
        s->sink.utc(s->sink.ctx, t, (double)f->time.tv_sec + (double)f->time.tv_nsec * 1e-9);
}

static int gpsd_ready(struct source *s, uint32_t ev)
{
    struct gpsd_priv *c = s->priv;
    (void)ev;
    for (int budget = 0; budget < 64; budget++) {
        int n;
        c->g.set = 0; /* what this report carries, not what an earlier one did */
        n = gps_read(&c->g, NULL, 0);
        if (n < 0) {
            snprintf(s->last_error, sizeof(s->last_error), "gpsd at %.100s:%s: connection lost",
                     c->host, c->port);
            return -1;
        }
        if (n > 0)
            report(s, source_mono_s());
        if (!gps_waiting(&c->g, 0))
            return 0;
    }
    return 0;
}

static void gpsd_close(struct source *s)
{
    struct gpsd_priv *c = s->priv;
    if (c->is_open)
        gps_close(&c->g);
    c->is_open = 0;
}

static void gpsd_destroy(struct source *s)
{
    free(s->priv);
    free(s);
}

static const struct source_ops gpsd_ops = {
    .kind = "gpsd",
    .open = gpsd_open,
    .ready = gpsd_ready,
    .close = gpsd_close,
    .destroy = gpsd_destroy,
};

struct source *src_gpsd_create(const char *host, const char *port, const struct sink *k)
{
    struct source *s = calloc(1, sizeof(*s));
    struct gpsd_priv *c = calloc(1, sizeof(*c));
    if (!s || !c || strlen(host) >= sizeof(c->host) || strlen(port) >= sizeof(c->port)) {
        free(s);
        free(c);
        return NULL;
    }
    snprintf(c->host, sizeof(c->host), "%s", host);
    snprintf(c->port, sizeof(c->port), "%s", port);
    s->ops = &gpsd_ops;
    snprintf(s->name, sizeof(s->name), "gpsd:%.40s:%s", host, port);
    s->loop.fd = -1;
    s->backoff_max_s = 8.0;
    s->sink = *k;
    s->priv = c;
    return s;
}
