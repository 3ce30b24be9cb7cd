/* evtelemd: the live daemon (issue 5). One thread, one epoll loop: signalfd for SIGTERM,
 * SIGINT and SIGHUP; a 100 ms timerfd that reopens lost sources, runs the pipeline up to now
 * and pings the watchdog; a CLOCK_REALTIME timerfd with TFD_TIMER_CANCEL_ON_SET that reports
 * clock steps; the sources' fds (pipeline/source.h) and the MQTT socket.
 *
 * Everything after the sources is pipeline/pipeline.c, as in `evtelem ingest`. Times are
 * CLOCK_MONOTONIC (stored with the boot id); UTC comes from the GPS after 3 consecutive 3D
 * fixes, else from CLOCK_REALTIME once the kernel says it is synchronized (NTP), else none. */
#define _GNU_SOURCE /* Linux interfaces: epoll, signalfd, timerfd, SocketCAN, cfmakeraw */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/epoll.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <sys/timex.h>
#include <time.h>
#include <unistd.h>

#include "dconf.h"
#include "feed.h"
#include "fileio.h"
#include "notify.h"
#include "output.h"
#include "pipeline.h"
#include "profile.h"
#include "publish.h"
#include "record.h"
#include "residual.h"
#include "residual_in.h"
#include "live.h"
#include "log.h"
#include "store.h"

#ifndef EVTELEMD_CONF
#define EVTELEMD_CONF "/etc/evtelem/evtelemd.conf"
#endif
#define MAX_SOURCES (DCONF_MAX_CAN + 2)
#define TAG_SIGNAL 1u
#define TAG_TICK 2u
#define TAG_CLOCK 3u
#define TAG_MQTT 4u
#define TAG_SOURCE 100u

struct daemon {
    const char *conf_path;
    struct dconf cf;
    struct ev_vehicle veh;
    struct feed feed;
    int feed_open;
    struct store *st;
    struct publisher *pub;
    struct pipeline *pl;
    struct recorder *rec;      /* [record] dir, or NULL */
    struct source *src[MAX_SOURCES];
    int n_src;
    int ep, sfd, tfd, cfd;
    unsigned mqtt_gen;         /* the broker socket watched: its generation and events */
    uint32_t mqtt_events;
    char boot_id[40];
    double last_gps_utc_s;     /* monotonic time of the last trusted GPS UTC */
    double gps_utc_s;          /* that UTC */
    double real_minus_mono;    /* to tell a clock step's size */
    double wd_interval_s, wd_last_s, next_health_s, next_utc_s, next_residual_s;
    long wd_steps, rejected;
    int64_t health_frames;     /* CAN frames at the last health message */
    int stop;
};

/* --- the sink the sources push into ------------------------------------------------------ */

static void sink_push(void *ctx, enum pipe_ch ch, double t_s, double v)
{
    struct daemon *d = ctx;
    if (pipeline_push(d->pl, ch, t_s, v) != 0)
        d->rejected++;
}

static void sink_event(void *ctx, double t_s, const char *name, const char *detail)
{
    struct daemon *d = ctx;
    pipeline_event(d->pl, t_s, NAN, name, detail);
    log_debug("event %s %s", name, detail ? detail : "");
}

static void sink_utc(void *ctx, double t_s, double utc_s)
{
    struct daemon *d = ctx;
    if (isfinite(utc_s) && pipeline_push(d->pl, PIPE_UTC, t_s, utc_s) == 0) {
        d->last_gps_utc_s = t_s;
        d->gps_utc_s = utc_s;
    }
}

static void sink_frame(void *ctx, double t_s, const char *iface, const cd_frame *f)
{
    struct daemon *d = ctx;
    record_frame(d->rec, t_s, iface, f);
}

static void sink_raw(void *ctx, const char *kind, double t_s, const char *line)
{
    struct daemon *d = ctx;
    record_line(d->rec, kind, t_s, line);
}

/* --- sources ------------------------------------------------------------------------------ */

static void epoll_watch(struct daemon *d, int fd, uint32_t tag)
{
    struct epoll_event ev = {.events = EPOLLIN, .data.u32 = tag};
    if (epoll_ctl(d->ep, EPOLL_CTL_ADD, fd, &ev) != 0)
        log_warn("epoll_ctl");
}

static void source_lost(struct daemon *d, int i, double now)
{
    struct source *s = d->src[i];
    char det[1200], why[640], name[480];
    out_json_escape(why, sizeof(why), s->last_error);
    out_json_escape(name, sizeof(name), s->name);
    if (s->fd >= 0)
        epoll_ctl(d->ep, EPOLL_CTL_DEL, s->fd, NULL);
    s->ops->close(s);
    s->fd = -1;
    s->backoff_s = s->backoff_s > 0.0 ? fmin(2.0 * s->backoff_s, s->backoff_max_s) : 0.25;
    s->retry_at_s = now + s->backoff_s;
    snprintf(det, sizeof(det), "{\"source\": \"%s\", \"error\": \"%s\"}", name, why);
    sink_event(d, now, "source_lost", det);
    log_warnx("%s lost: %s; retrying", s->name, s->last_error);
}

static void source_try_open(struct daemon *d, int i, double now)
{
    struct source *s = d->src[i];
    char err[200];
    int fd = s->ops->open(s, err, sizeof(err));
    if (fd < 0) {
        if (strcmp(err, s->last_error) != 0) { /* say it once, not at every retry */
            log_warnx("%s: %s (retrying)", s->name, err);
            snprintf(s->last_error, sizeof(s->last_error), "%s", err);
        }
        s->backoff_s = s->backoff_s > 0.0 ? fmin(2.0 * s->backoff_s, s->backoff_max_s) : 0.25;
        s->retry_at_s = now + s->backoff_s;
        return;
    }
    s->st.reopens++;
    s->backoff_s = 0.0;
    s->last_error[0] = '\0';
    epoll_watch(d, fd, TAG_SOURCE + (uint32_t)i);
    {
        char det[520], name[480];
        snprintf(det, sizeof(det), "{\"source\": \"%s\"}",
                 out_json_escape(name, sizeof(name), s->name));
        sink_event(d, now, "source_open", det);
    }
}

static int make_sources(struct daemon *d)
{
    struct sink k = {sink_push, sink_event, d->rec ? sink_frame : NULL, d->rec ? sink_raw : NULL,
                     sink_utc, d};
    int have[PIPE_COUNT] = {0};
    d->feed.obd = d->cf.src.obd;
    d->feed.obd.speed_to_pipeline = !d->cf.src.gpsd_enabled; /* else the GPS has the channel */
    snprintf(d->feed.obd_iface, sizeof(d->feed.obd_iface), "%s", d->cf.src.obd_if);
    /* grid points wait (up to max_wait) only for channels a configured source provides */
    if (d->cf.src.n_can > 0)
        feed_channels(&d->feed, have);
    for (int i = 0; d->cf.src.n_can > 0 && d->cf.src.obd.mode == OBDPOLL_POLL && i < d->cf.src.obd.n_pids;
         i++) { /* passive: another tool's PIDs are not known, so nothing waits for them */
        uint8_t pid = d->cf.src.obd.pid[i];
        have[PIPE_RPM] |= pid == 0x0C;
        have[PIPE_SOC] |= pid == 0x5B;
        have[PIPE_SPEED] |= pid == 0x0D && d->feed.obd.speed_to_pipeline;
    }
    if (d->cf.src.gpsd_enabled)
        for (int ch = PIPE_SPEED; ch <= PIPE_UTC; ch++)
            have[ch] = 1;
    if (d->cf.src.serial_path[0])
        have[PIPE_WIND_ANGLE] = have[PIPE_WIND_SPEED] = 1;
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_channel_absent(d->pl, (enum pipe_ch)ch, !have[ch]);
    for (int i = 0; i < d->cf.src.n_can; i++)
        if (!(d->src[d->n_src] = src_can_create(d->cf.src.can_if[i], &d->feed,
                                                d->cf.src.rcvbuf_kb * 1024, &k)))
            return -1;
        else
            d->n_src++;
    if (d->cf.src.gpsd_enabled) {
        if (!(d->src[d->n_src] = src_gpsd_create(d->cf.src.gpsd_host, d->cf.src.gpsd_port, &k)))
            return -1;
        d->n_src++;
    }
    if (d->cf.src.serial_path[0]) {
        if (!(d->src[d->n_src] = src_serial_create(d->cf.src.serial_path, d->cf.src.serial_baud, &k)))
            return -1;
        d->n_src++;
    }
    return 0;
}

static void destroy_sources(struct daemon *d)
{
    for (int i = 0; i < d->n_src; i++) {
        if (d->src[i]->fd >= 0) {
            epoll_ctl(d->ep, EPOLL_CTL_DEL, d->src[i]->fd, NULL);
            d->src[i]->ops->close(d->src[i]);
        }
        d->src[i]->ops->destroy(d->src[i]);
        d->src[i] = NULL;
    }
    d->n_src = 0;
}

/* --- the clock ---------------------------------------------------------------------------- */

static int clock_synced(void)
{
    struct timex tx;
    memset(&tx, 0, sizeof(tx));
    return adjtimex(&tx) >= 0 && !(tx.status & STA_UNSYNC);
}

/* Arms a CLOCK_REALTIME timer far ahead that is cancelled when the clock is set. */
static int arm_clock_watch(struct daemon *d)
{
    struct itimerspec its = {{0, 0}, {0, 0}};
    struct timespec now;
    clock_gettime(CLOCK_REALTIME, &now);
    its.it_value.tv_sec = now.tv_sec + 10L * 366 * 86400;
    d->real_minus_mono = source_real_s() - source_mono_s();
    return timerfd_settime(d->cfd, TFD_TIMER_ABSTIME | TFD_TIMER_CANCEL_ON_SET, &its, NULL);
}

static void clock_event(struct daemon *d)
{
    uint64_t x;
    double before = d->real_minus_mono, now = source_mono_s();
    char det[96];
    if (read(d->cfd, &x, sizeof(x)) < 0 && errno != ECANCELED)
        return;
    arm_clock_watch(d);
    snprintf(det, sizeof(det), "{\"step_s\": %.3f}", d->real_minus_mono - before);
    sink_event(d, now, "clock_step", det); /* the aligned rows run on CLOCK_MONOTONIC */
}

/* UTC now: the GPS's (carried forward on the monotonic clock), else the system clock once NTP
 * has set it, else NAN (a Pi without a real-time clock before either). */
static double utc_now(const struct daemon *d, double now)
{
    if (now - d->last_gps_utc_s < 5.0)
        return d->gps_utc_s + (now - d->last_gps_utc_s);
    return clock_synced() ? source_real_s() : (double)NAN;
}

/* --- health, watchdog --------------------------------------------------------------------- */

static void publish_health(struct daemon *d, double now)
{
    struct source_stats tot = {0};
    struct publish_stats ps = {0};
    struct store_stats ss;
    char js[2048], *p = js;
    size_t left = sizeof(js);
    int n, utc = now - d->last_gps_utc_s < 5.0;

    for (int i = 0; i < d->n_src; i++) {
        const struct source_stats *s = &d->src[i]->st;
        if (strcmp(d->src[i]->ops->kind, "can") == 0) {
            tot.frames += s->frames;
            tot.decoded += s->decoded;
            tot.drops += s->drops;
        }
        tot.errors += s->errors;
    }
    if (!d->pub)
        return;
    publish_get_stats(d->pub, &ps);
    store_get_stats(d->st, &ss);
    n = snprintf(p, left,
                 "{\"ts\": %.3f, \"session\": %lld, \"frames_per_s\": %.1f, \"can_frames\": %lld, "
                 "\"decoded\": %lld, \"parse_errors\": %lld, \"drops\": %lld, \"can_drops\": %lld, "
                 "\"archive_rows_dropped\": %lld, \"mqtt_dropped\": %lld, \"outbox_backlog\": %lld, "
                 "\"mqtt_connects\": %lld, \"clock\": {\"source\": \"%s\", \"quality\": \"%s\"}, "
                 "\"sources\": [",
                 isfinite(utc_now(d, now)) ? utc_now(d, now) : now, (long long)pipeline_session(d->pl),
                 (double)(tot.frames - d->health_frames) / 10.0, (long long)tot.frames,
                 (long long)tot.decoded, (long long)tot.errors,
                 (long long)(tot.drops + ss.dropped_rows + ps.dropped), (long long)tot.drops,
                 (long long)ss.dropped_rows, (long long)ps.dropped, (long long)ps.backlog,
                 (long long)ps.reconnects, utc ? "gps" : clock_synced() ? "system" : "monotonic",
                 utc ? "gps" : clock_synced() ? "ntp" : "unsynced");
    d->health_frames = tot.frames;
    p += n;
    left -= (size_t)n;
    for (int i = 0; i < d->n_src && left > 200; i++) {
        const struct source *s = d->src[i];
        char name[480];
        out_json_escape(name, sizeof(name), s->name);
        n = snprintf(p, left,
                     "%s{\"name\": \"%s\", \"open\": %s, \"frames\": %lld, \"errors\": %lld, "
                     "\"drops\": %lld, \"opens\": %lld}",
                     i ? ", " : "", name, s->fd >= 0 ? "true" : "false",
                     (long long)s->st.frames, (long long)s->st.errors, (long long)s->st.drops,
                     (long long)s->st.reopens);
        if (n < 0 || (size_t)n >= left - 2) /* keep room for the closing "]}" */
            break;
        if (s->st.obd) { /* inside the source's object: its closing brace moves after */
            int m = snprintf(p + n - 1, left - (size_t)n + 1,
                             ", \"obd\": {\"requests\": %lld, \"replies\": %lld, "
                             "\"timeouts\": %lld, \"yields\": %lld}}",
                             (long long)s->st.obd_requests, (long long)s->st.obd_replies,
                             (long long)s->st.obd_timeouts, (long long)s->st.obd_yields);
            if (m < 0 || (size_t)m >= left - (size_t)n + 1 - 2)
                break;
            n += m - 1;
        }
        p += n;
        left -= (size_t)n;
    }
    snprintf(p, left, "]}");
    publish_now(d->pub, "health", js, 0);
}

/* --- the residual loop, live (issue 6) ---------------------------------------------------- */

/* Runs the residual analysis on the open session's committed rows (1 Hz, as `evtelem residual
 * --db`) and publishes what it finds as model/effect (retained) and an "effect" event. The
 * analysis blocks the loop: about 0.2 s per hour of session here; the CAN receive buffer
 * (1 MiB) holds seconds of a full bus. */
static void live_effect(struct daemon *d, double now)
{
    const struct pipeline_session *cur = pipeline_current(d->pl);
    double ts = isfinite(utc_now(d, now)) ? utc_now(d, now) : now;
    struct residual_in in;
    struct ev_residual_opts ro;
    static struct ev_residual_report rep;
    char err[700], js[768];
    double t0 = source_mono_s();

    if (!cur || cur->t_end_s - cur->t_start_s < d->cf.residual_min_s)
        return;
    store_flush(d->st);
    if (residual_in_db(&in, d->cf.database, cur->id, err, sizeof(err)) != 0) {
        log_warnx("residual: %s", err);
        residual_in_free(&in);
        return;
    }
    ev_residual_defaults(&ro);
    if (ev_residual_analyze(&d->veh, &in.d, &ro, &rep) != 0) {
        log_warnx("residual: session %lld: the analysis failed", (long long)cur->id);
        residual_in_free(&in);
        return;
    }
    if (rep.chosen >= 0) {
        const struct ev_effect_info *e = ev_effect_info(rep.chosen);
        snprintf(js, sizeof(js),
                 "{\"ts\": %.3f, \"session\": %lld, \"effect\": \"%s\", \"value\": %.6g, "
                 "\"unit\": \"%s\", \"ambiguous_with\": %s%s%s, ", ts, (long long)cur->id,
                 e->name, isfinite(rep.cand[rep.chosen].value) ? rep.cand[rep.chosen].value : 0.0, e->unit,
                 rep.ambiguous_with >= 0 ? "\"" : "",
                 rep.ambiguous_with >= 0 ? ev_effect_info(rep.ambiguous_with)->name : "null",
                 rep.ambiguous_with >= 0 ? "\"" : "");
    } else {
        snprintf(js, sizeof(js), "{\"ts\": %.3f, \"session\": %lld, \"effect\": null, "
                 "\"value\": null, \"unit\": null, \"ambiguous_with\": null, ", ts,
                 (long long)cur->id);
    }
    {
        char b1[32], b2[32], a1[32], a2[32]; /* NaN (no energy, no held-out part) is null */
        snprintf(js + strlen(js), sizeof(js) - strlen(js),
                 "\"before\": {\"energy_error_pct\": %s, \"power_rmse_kw\": %s}, "
                 "\"after\": {\"energy_error_pct\": %s, \"power_rmse_kw\": %s}, "
                 "\"samples\": %zu, \"evaluation\": \"fit on the first 70 %%, scored on the last 30 %%\"}",
                 out_json_fmt(b1, sizeof(b1), rep.before_energy_error_pct, 3),
                 out_json_fmt(b2, sizeof(b2), rep.before_power_rmse_kw, 4),
                 out_json_fmt(a1, sizeof(a1), rep.after_energy_error_pct, 3),
                 out_json_fmt(a2, sizeof(a2), rep.after_power_rmse_kw, 4), rep.n);
    }
    if (d->pub)
        publish_now(d->pub, "model/effect", js, 1);
    pipeline_event(d->pl, now, NAN, "effect", js);
    log_info("residual: session %lld, %zu s: %s (%.2f s)", (long long)cur->id, rep.n,
           rep.chosen >= 0 ? ev_effect_info(rep.chosen)->name : "none", source_mono_s() - t0);
    residual_in_free(&in);
}

static void tick(struct daemon *d)
{
    uint64_t x;
    double now = source_mono_s();
    long steps;

    if (read(d->tfd, &x, sizeof(x)) < 0)
        return;
    for (int i = 0; i < d->n_src; i++) {
        struct source *s = d->src[i];
        if (s->fd < 0 && now >= s->retry_at_s)
            source_try_open(d, i, now);
        else if (s->fd >= 0 && s->ops->tick && s->ops->tick(s, now) != 0)
            source_lost(d, i, now);
    }
    /* UTC from the system clock when the GPS has none and NTP has set the clock */
    if (now >= d->next_utc_s) {
        d->next_utc_s = now + 1.0;
        record_flush(d->rec);
        pipeline_set_utc_offset(d->pl, now - d->last_gps_utc_s > 5.0 && clock_synced()
                                           ? source_real_s() - source_mono_s()
                                           : (double)NAN);
    }
    pipeline_run(d->pl, now, HUGE_VAL);
    if (now >= d->next_health_s) {
        d->next_health_s = now + 10.0;
        publish_health(d, now);
    }
    if (d->cf.residual_interval_s > 0.0 && now >= d->next_residual_s) {
        d->next_residual_s = now + d->cf.residual_interval_s;
        live_effect(d, now);
    }
    /* the watchdog is pinged only when the pipeline has made progress since the last ping */
    steps = pipeline_steps(d->pl);
    if (d->wd_interval_s > 0.0 && now - d->wd_last_s >= d->wd_interval_s / 2.0 &&
        steps > d->wd_steps) {
        notify_send("WATCHDOG=1");
        d->wd_last_s = now;
        d->wd_steps = steps;
    }
}

/* --- setup -------------------------------------------------------------------------------- */

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelemd - the evtelem telemetry daemon: CAN, GPS and wind into SQLite and MQTT\n"
"\n"
"SYNOPSIS\n"
"    evtelemd [-c FILE] [-n] [-v]\n"
"    evtelemd --help\n"
"\n"
"DESCRIPTION\n"
"    Reads the CAN bus (SocketCAN), gpsd and the anemometer's serial port, aligns them onto\n"
"    one grid (10 Hz), runs the vehicle model in shadow mode beside the measurements, stores\n"
"    sessions in the SQLite archive and publishes over MQTT, exactly as `evtelem ingest` does\n"
"    for a recorded drive. Sessions start and stop by themselves (docs/pipeline.md). Lost\n"
"    devices (CAN interface down or removed, gpsd restarted, USB serial unplugged) are\n"
"    reopened with backoff; the broker being away loses nothing (the archive's outbox).\n"
"    With [obd] mode = poll it asks the car's ECUs for OBD-II PIDs at their own rates\n"
"    (backing off while nobody answers, pausing while another tester is on the bus); with\n"
"    mode = passive it only decodes the answers to another tool's requests.\n"
"    Under systemd (Type=notify) READY=1 is sent once the archive is open and the sources are\n"
"    armed, and the watchdog is pinged only while the pipeline makes progress.\n"
"\n"
"OPTIONS\n"
"    -c, --config FILE\n"
"              configuration (default " EVTELEMD_CONF "); keys: docs/evtelemd.conf.md\n"
"    -n, --check\n"
"              check the configuration (profile, DBC, map, values) and exit\n"
"    -v, --verbose\n"
"              log every event to stderr\n"
"\n"
"SIGNALS\n"
"    SIGTERM, SIGINT  close the open session, flush, publish \"offline\", exit 0\n"
"    SIGHUP           re-read the configuration: the sources ([can], [obd], [gpsd], [serial])\n"
"                     are rebuilt from it; the other sections need a restart (said in the log)\n"
"\n"
"EXIT STATUS\n"
"    0 clean stop or a good configuration, 1 failure, 2 usage.\n",
        f);
}

static int load(struct daemon *d, char *err, size_t len)
{
    char perr[640];
    if (dconf_load(&d->cf, d->conf_path, err, len) != 0)
        return -1;
    if (profile_load(&d->veh, d->cf.vehicle, (const char *const *)d->cf.sets, d->cf.n_sets, perr,
                     sizeof(perr)) != 0) {
        snprintf(err, len, "%s: [daemon] vehicle: %s", d->conf_path, perr);
        return -1;
    }
    if (feed_open(&d->feed, d->cf.dbc[0] ? d->cf.dbc : NULL,
                  d->cf.signal_map[0] ? d->cf.signal_map : NULL, err, len) != 0)
        return -1;
    d->feed_open = 1;
    return 0;
}

/* SIGHUP: the sources are rebuilt from the file; a change to any other key is named, and
 * waits for a restart. A file that does not load changes nothing. */
static void reload(struct daemon *d)
{
    struct dconf nc;
    char err[1024], restart[512];
    if (dconf_load(&nc, d->conf_path, err, sizeof(err)) != 0) {
        log_warnx("SIGHUP: %s; keeping the running configuration", err);
        return;
    }
    if (dconf_restart_keys(&d->cf, &nc, restart, sizeof(restart)) > 0)
        log_warnx("SIGHUP: %s change only at a restart", restart);
    destroy_sources(d);
    d->cf.src = nc.src;
    dconf_free(&nc);
    if (make_sources(d) != 0)
        log_warnx("SIGHUP: out of memory building the sources");
    log_info("SIGHUP: %d sources from %s", d->n_src, d->conf_path);
}

static void read_boot_id(char *out, size_t len)
{
    size_t n;
    char *t = fileio_read("/proc/sys/kernel/random/boot_id", 4096, &n);
    snprintf(out, len, "%.36s", t ? t : "unknown");
    free(t);
}

int main(int argc, char **argv)
{
    static struct daemon d;
    char err[1024];
    int c, check = 0, rc = 1;
    sigset_t mask;

    d.conf_path = EVTELEMD_CONF;
    d.ep = d.sfd = d.tfd = d.cfd = -1;
    d.mqtt_gen = ~0u;
    d.last_gps_utc_s = -HUGE_VAL;
    static const struct option longopts[] = {
        {"config", required_argument, NULL, 'c'}, {"check", no_argument, NULL, 'n'},
        {"verbose", no_argument, NULL, 'v'},      {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    log_init("evtelemd", 0);
    while ((c = getopt_long(argc, argv, "c:nvh", longopts, NULL)) != -1) {
        switch (c) {
        case 'c': d.conf_path = optarg; break;
        case 'n': check = 1; break;
        case 'v': log_init("evtelemd", 1); break;
        case 'h': usage(stdout); return 0;
        default: usage(stderr); return 2;
        }
    }
    if (optind != argc) {
        log_warnx("unexpected '%s'", argv[optind]);
        return 2;
    }
    if (load(&d, err, sizeof(err)) != 0) {
        log_warnx("%s", err);
        goto out;
    }
    if (check) {
        static const char *const obd_mode[] = {"off", "poll", "passive"};
        printf("%s: ok (vehicle %s; %d CAN interfaces; obd %s%s%s; gpsd %s; serial %s; mqtt %s)\n",
               d.conf_path, d.veh.name, d.cf.src.n_can, obd_mode[d.cf.src.obd.mode],
               d.cf.src.obd.mode != OBDPOLL_OFF ? " on " : "",
               d.cf.src.obd.mode != OBDPOLL_OFF ? d.cf.src.obd_if : "", d.cf.src.gpsd_enabled ? "on" : "off",
               d.cf.src.serial_path[0] ? d.cf.src.serial_path : "off",
               d.cf.mqtt_host[0] ? d.cf.mqtt_host : "off");
        rc = 0;
        goto out;
    }

    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGHUP);
    sigprocmask(SIG_BLOCK, &mask, NULL);
    signal(SIGPIPE, SIG_IGN);
    d.ep = epoll_create1(EPOLL_CLOEXEC);
    d.sfd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    d.tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    d.cfd = timerfd_create(CLOCK_REALTIME, TFD_NONBLOCK | TFD_CLOEXEC);
    if (d.ep < 0 || d.sfd < 0 || d.tfd < 0 || d.cfd < 0) {
        log_warn("epoll/signalfd/timerfd");
        goto out;
    }
    {
        struct store_opts so = {d.cf.database, (int64_t)(d.cf.quota_mb * 1048576.0), 0};
        int n;
        if (store_open(&d.st, &so, err, sizeof(err)) != 0) {
            log_warnx("%s", err);
            goto out;
        }
        n = store_close_orphans(d.st);
        if (n > 0)
            log_info("%d sessions left open by an earlier run closed at their last sample", n);
    }
    if (d.cf.mqtt_host[0]) {
        struct publish_opts po = {d.cf.mqtt_host, d.cf.mqtt_port,
                                  d.cf.topic_root[0] ? d.cf.topic_root : NULL, d.cf.vehicle_id,
                                  d.cf.mqtt_user[0] ? d.cf.mqtt_user : NULL,
                                  d.cf.mqtt_password[0] ? d.cf.mqtt_password : NULL,
                                  d.cf.mqtt_cafile[0] ? d.cf.mqtt_cafile : NULL,
                                  d.cf.mqtt_keepalive_s, 100, d.cf.outbox_max,
                                  d.cf.ha_prefix[0] ? d.cf.ha_prefix : NULL};
        if (publish_create(&d.pub, d.st, &po, err, sizeof(err)) != 0) {
            log_warnx("%s", err);
            goto out;
        }
    }
    read_boot_id(d.boot_id, sizeof(d.boot_id));
    {
        struct pipeline_opts po;
        double now = source_mono_s();
        char *sets_text = profile_sets_join((const char *const *)d.cf.sets, d.cf.n_sets);
        memset(&po, 0, sizeof(po));
        po.veh = &d.veh;
        po.profile = d.cf.vehicle;
        po.profile_sets = sets_text;
        po.source = "live";
        po.boot_id = d.boot_id;
        po.grid_hz = d.cf.grid_hz;
        po.t_start_s = ceil(now * d.cf.grid_hz) / d.cf.grid_hz;
        po.st = d.st;
        po.pub = d.pub;
        po.auto_sessions = 1;
        po.start_after_s = d.cf.start_after_s > 0.0 ? d.cf.start_after_s : 1e-9;
        po.stop_after_s = d.cf.stop_after_s;
        po.active_speed_mps = d.cf.active_speed_mps;
        po.max_wait_s = d.cf.max_wait_s > 0.0 ? d.cf.max_wait_s : 1e-6;
        po.snapshot_hz = d.cf.snapshot_hz;
        d.pl = pipeline_create(&po, err, sizeof(err));
        free(sets_text);
        if (!d.pl) {
            log_warnx("%s", err);
            goto out;
        }
    }
    if (d.cf.record_dir[0]) {
        char name[64], *sets_text = profile_sets_join((const char *const *)d.cf.sets, d.cf.n_sets);
        snprintf(name, sizeof(name), "%.8s-%.0f", d.boot_id, floor(source_mono_s()));
        d.rec = record_open(d.cf.record_dir, name, d.cf.vehicle, sets_text, err, sizeof(err));
        free(sets_text);
        if (!d.rec) {
            log_warnx("%s", err);
            goto out;
        }
        log_info("recording the raw inputs to %s", record_path(d.rec));
    }
    if (make_sources(&d) != 0) {
        log_warnx("out of memory");
        goto out;
    }
    {
        /* the tick: at 10 Hz or faster on the grid itself, max_wait after each grid point, so a
         * point is processed (and its snapshot sent) the moment it is decided; slower grids
         * tick every 100 ms */
        double period = 1.0 / d.cf.grid_hz, now = source_mono_s();
        struct itimerspec its = {{0, 100000000L}, {0, 100000000L}};
        int flags = 0;
        if (d.cf.grid_hz >= 10.0) {
            double first = ceil(now * d.cf.grid_hz) / d.cf.grid_hz + d.cf.max_wait_s;
            while (first <= now)
                first += period;
            its.it_interval.tv_sec = 0;
            its.it_interval.tv_nsec = (long)llround(period * 1e9);
            its.it_value.tv_sec = (time_t)floor(first);
            its.it_value.tv_nsec = (long)((first - floor(first)) * 1e9);
            flags = TFD_TIMER_ABSTIME;
        }
        timerfd_settime(d.tfd, flags, &its, NULL);
        arm_clock_watch(&d);
        epoll_watch(&d, d.sfd, TAG_SIGNAL);
        epoll_watch(&d, d.tfd, TAG_TICK);
        epoll_watch(&d, d.cfd, TAG_CLOCK);
    }
    for (int i = 0; i < d.n_src; i++)
        source_try_open(&d, i, source_mono_s());
    d.wd_interval_s = notify_watchdog_s();
    d.next_residual_s = source_mono_s() + d.cf.residual_interval_s;
    notify_send("READY=1\nSTATUS=archive open, sources armed");
    log_info("running: %s, %d sources, archive %s", d.veh.name, d.n_src, d.cf.database);

    while (!d.stop) {
        struct epoll_event ev[16];
        int n = epoll_wait(d.ep, ev, 16, 100);
        if (n < 0 && errno != EINTR) {
            log_warn("epoll_wait");
            break;
        }
        for (int i = 0; i < n; i++) {
            uint32_t tag = ev[i].data.u32;
            if (tag == TAG_SIGNAL) {
                struct signalfd_siginfo si;
                while (read(d.sfd, &si, sizeof(si)) == (ssize_t)sizeof(si)) {
                    if (si.ssi_signo == SIGHUP)
                        reload(&d);
                    else
                        d.stop = 1;
                }
            } else if (tag == TAG_TICK) {
                tick(&d);
            } else if (tag == TAG_CLOCK) {
                clock_event(&d);
            } else if (tag == TAG_MQTT && d.pub) {
                publish_io(d.pub, (ev[i].events & (EPOLLIN | EPOLLERR | EPOLLHUP)) != 0,
                           (ev[i].events & EPOLLOUT) != 0, source_mono_s());
            } else if (tag >= TAG_SOURCE && tag < TAG_SOURCE + (uint32_t)d.n_src) {
                int k = (int)(tag - TAG_SOURCE);
                struct source *s = d.src[k];
                if (s->fd >= 0 && s->ops->ready(s, ev[i].events) != 0)
                    source_lost(&d, k, source_mono_s());
                /* rows whose every channel has arrived go out now, not at the next tick */
                pipeline_run(d.pl, source_mono_s(), HUGE_VAL);
            }
        }
        if (d.pub) {
            unsigned gen;
            int fd;
            uint32_t want;
            publish_work(d.pub, source_mono_s());
            fd = publish_socket(d.pub, &gen);
            want = EPOLLIN | (publish_want_write(d.pub) ? EPOLLOUT : 0);
            if (fd >= 0 && (gen != d.mqtt_gen || want != d.mqtt_events)) {
                struct epoll_event me = {.events = want, .data.u32 = TAG_MQTT};
                if (epoll_ctl(d.ep, gen != d.mqtt_gen ? EPOLL_CTL_ADD : EPOLL_CTL_MOD, fd, &me) != 0) {
                    char why[160];
                    snprintf(why, sizeof(why), "epoll_ctl: %s", strerror(errno));
                    publish_drop(d.pub, why, source_mono_s());
                } else {
                    d.mqtt_gen = gen;
                    d.mqtt_events = want;
                }
            }
        }
    }
    notify_send("STOPPING=1");
    log_info("stopping");
    for (int k = 0; k < d.n_src; k++) { /* the run's counts, for the operator (and bench/) */
        const struct source_stats *t = &d.src[k]->st;
        log_info("%s: %lld frames, %lld decoded, %lld errors, %lld drops, %lld reopens",
               d.src[k]->name, (long long)t->frames, (long long)t->decoded, (long long)t->errors,
               (long long)t->drops, (long long)t->reopens);
    }
    pipeline_run(d.pl, source_mono_s(), HUGE_VAL);
    if (pipeline_finish(d.pl) != 0)
        log_warnx("closing the session: %s", store_error(d.st));
    rc = 0;
out:
    destroy_sources(&d);
    if (d.pub) {
        publish_drain(d.pub, 2000);
        publish_destroy(d.pub, 500);
    }
    pipeline_destroy(d.pl);
    record_close(d.rec);
    store_close(d.st);
    if (d.feed_open)
        feed_close(&d.feed);
    dconf_free(&d.cf);
    if (d.ep >= 0)
        close(d.ep);
    if (d.sfd >= 0)
        close(d.sfd);
    if (d.tfd >= 0)
        close(d.tfd);
    if (d.cfd >= 0)
        close(d.cfd);
    return rc;
}
