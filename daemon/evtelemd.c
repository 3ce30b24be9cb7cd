/* evtelemd: the live daemon (issue 5). One thread, one epoll loop in the shape of Redis's ae.c
 * and chrony's scheduler:
 *
 *   setup()          configuration, archive, publisher, pipeline, recorder, sources, timers
 *   loop_once()      one epoll_wait; the clocks read once (every handler of this wakeup uses
 *                    that time); the events dispatched: signalfd (SIGTERM, SIGINT stop; SIGHUP
 *                    reloads), the tick timerfd (at 10 Hz or on the grid: sources opened and
 *                    ticked, UTC, health, the live residual, the watchdog), a CLOCK_REALTIME
 *                    timerfd with TFD_TIMER_CANCEL_ON_SET (clock steps), the sources' fds
 *                    (daemon/sources.c) and the broker's socket
 *   before_sleep()   the batched work: the pipeline up to now (rows whose channels have all
 *                    arrived go out in this wakeup), then MQTT (acknowledged rows deleted,
 *                    the outbox trimmed, rows handed over, keepalive) and the broker socket's
 *                    watch (EPOLLOUT while libmosquitto has bytes to send)
 *   shutdown()       the session closed, the outbox drained, "offline" published
 *
 * Everything after the sources is pipeline/pipeline.c, as in `evtelem ingest`. Times are
 * CLOCK_MONOTONIC (stored with the boot id); UTC comes from the GPS after 3 consecutive 3D
 * fixes, else from CLOCK_REALTIME once the kernel says it is synchronized (NTP), else none. */
#define _GNU_SOURCE /* Linux interfaces: epoll, signalfd, timerfd, SocketCAN, cfmakeraw */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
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
#include "drive.h"
#include "export.h"
#include "feed.h"
#include "fileio.h"
#include "live.h"
#include "log.h"
#include "loop.h"
#include "notify.h"
#include "output.h"
#include "pipeline.h"
#include "profile.h"
#include "publish.h"
#include "record.h"
#include "residual.h"
#include "sources.h"
#include "store.h"

#ifndef EVTELEMD_CONF
#define EVTELEMD_CONF "/etc/evtelem/evtelemd.conf"
#endif
/* epoll data.u32 tags */
#define TAG_SIGNAL 1u
#define TAG_TICK 2u
#define TAG_CLOCK 3u
#define TAG_MQTT 4u
#define TAG_SOURCE 100u /* + the source's index (daemon/sources.c) */
#define HEALTH_PERIOD_S 10.0

struct daemon {
    const char *conf_path;
    struct dconf cf;
    struct ev_vehicle veh;
    struct feed feed;
    int feed_open;
    struct store *st;
    struct publisher *pub;     /* NULL without [mqtt] host */
    struct pipeline *pl;
    struct recorder *rec;      /* [record] dir, or NULL */
    struct source_set srcs;
    int ep, sfd, tfd, cfd;     /* epoll, signalfd, the tick's timerfd, the clock watch's */
    struct {
        unsigned gen;          /* the broker socket watched (publish_socket's generation) */
        uint32_t events;       /* and the events it is watched for */
    } mqtt;
    struct {
        double mono_s, real_s; /* the clocks at this wakeup, read once after epoll_wait */
    } now;
    char boot_id[40];
    double last_gps_utc_s;     /* monotonic time of the last trusted GPS UTC */
    double gps_utc_s;          /* that UTC */
    double real_minus_mono;    /* at the last clock watch, to tell a clock step's size */
    double wd_interval_s, wd_last_s, next_health_s, next_utc_s, next_residual_s;
    long wd_steps;
    int64_t health_frames;     /* CAN frames at the last health message */
    double turn_max_s;         /* the loop's longest turn since the last health message */
    double turn_max_all_s;     /* and since the start */
    int stop;
};

static void read_clocks(struct daemon *d)
{
    d->now.mono_s = source_mono_s();
    d->now.real_s = source_real_s();
}

/* --- the sink the sources push into ------------------------------------------------------ */

static void sink_push(void *ctx, enum pipe_ch ch, double t_s, double v)
{
    struct daemon *d = ctx;
    pipeline_push(d->pl, ch, t_s, v); /* a rejected sample is counted there (pipeline_rejected) */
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

static void sink_frame(void *ctx, double t_s, const char *iface, const cd_frame *f,
                       const cd_line *line)
{
    struct daemon *d = ctx;
    int64_t session;
    (void)line;
    record_frame(d->rec, t_s, iface, f);
    /* [record] frames: into the open session's blocks (frames between sessions have none) */
    if (d->cf.record_frames && (session = pipeline_session(d->pl)) > 0) {
        fb_frame fr;
        memset(&fr, 0, sizeof(fr));
        fr.t_ns = (int64_t)llround(t_s * 1e6) * 1000; /* microseconds, as the recording's */
        snprintf(fr.iface, sizeof(fr.iface), "%s", iface);
        fr.f = *f;
        store_add_frame_rec(d->st, session, &fr);
    }
}

static void sink_raw(void *ctx, const char *kind, double t_s, const char *line)
{
    struct daemon *d = ctx;
    record_line(d->rec, kind, t_s, line);
}

static void sink_refuse(void *ctx, double t_s, const char *what)
{
    struct daemon *d = ctx;
    (void)t_s;
    pipeline_refuse(d->pl, what, 1);
}

/* --- sources ------------------------------------------------------------------------------ */

/* The feed's OBD-II side, and the channels grid points wait for (up to max_wait): only those a
 * configured source provides. */
static void plan_channels(struct daemon *d)
{
    const struct dconf_sources *s = &d->cf.src;
    int have[PIPE_COUNT] = {0};

    d->feed.obd = s->obd;
    snprintf(d->feed.obd_iface, sizeof(d->feed.obd_iface), "%s", s->obd_if);
    if (s->n_can > 0)
        feed_channels(&d->feed, have);
    for (int i = 0; s->n_can > 0 && s->obd.mode == OBDPOLL_POLL && i < s->obd.n_pids;
         i++) { /* passive: another tool's PIDs are not known, so nothing waits for them */
        uint8_t pid = s->obd.pid[i];
        have[PIPE_RPM] |= pid == 0x0C;
        have[PIPE_SOC] |= pid == 0x5B;
        have[PIPE_BUS_SPEED] |= pid == 0x0D;
    }
    if (s->gpsd_enabled)
        for (int ch = PIPE_SPEED; ch <= PIPE_GPS_LAST; ch++)
            have[ch] = 1;
    if (s->serial_path[0])
        have[PIPE_WIND_ANGLE] = have[PIPE_WIND_SPEED] = 1;
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_channel_absent(d->pl, (enum pipe_ch)ch, !have[ch]);
}

/* The sources of the configuration, closed (the next tick opens them). Returns 0, or -1
 * without memory. */
static int make_sources(struct daemon *d)
{
    const struct dconf_sources *s = &d->cf.src;
    const struct sink k = {
        .push = sink_push,
        .event = sink_event,
        .frame = d->rec || d->cf.record_frames ? sink_frame : NULL,
        .raw = d->rec ? sink_raw : NULL,
        .utc = sink_utc,
        .refuse = sink_refuse,
        .ctx = d,
    };

    plan_channels(d);
    for (int i = 0; i < s->n_can; i++)
        if (sources_add(&d->srcs, src_can_create(s->can_if[i], &d->feed, s->rcvbuf_kb * 1024,
                                                 &k)) != 0)
            return -1;
    if (s->gpsd_enabled &&
        sources_add(&d->srcs, src_gpsd_create(s->gpsd_host, s->gpsd_port, &k)) != 0)
        return -1;
    if (s->serial_path[0] &&
        sources_add(&d->srcs, src_serial_create(s->serial_path, s->serial_baud, &k)) != 0)
        return -1;
    return 0;
}

/* --- the clock ---------------------------------------------------------------------------- */

static int clock_synced(void)
{
    struct timex tx;
    memset(&tx, 0, sizeof(tx));
    return adjtimex(&tx) >= 0 && !(tx.status & STA_UNSYNC);
}

/* Arms a CLOCK_REALTIME timer far ahead that is cancelled when the clock is set; notes the
 * clocks' difference at this wakeup, to tell the size of the next step. */
static int arm_clock_watch(struct daemon *d)
{
    struct itimerspec its = {{0, 0}, {0, 0}};
    its.it_value.tv_sec = (time_t)d->now.real_s + 10L * 366 * 86400;
    d->real_minus_mono = d->now.real_s - d->now.mono_s;
    return timerfd_settime(d->cfd, TFD_TIMER_ABSTIME | TFD_TIMER_CANCEL_ON_SET, &its, NULL);
}

static void on_clock_step(struct daemon *d)
{
    uint64_t x;
    double before = d->real_minus_mono;
    char det[96];
    if (read(d->cfd, &x, sizeof(x)) < 0 && errno != ECANCELED)
        return;
    if (arm_clock_watch(d) != 0)
        log_warn("timerfd_settime (clock watch): further clock steps go unreported");
    {
        struct jbuf b;
        jb_init(&b, det, sizeof(det));
        jb_begin(&b, NULL);
        jb_num(&b, "step_s", d->real_minus_mono - before, 3);
        jb_end(&b);
    }
    sink_event(d, d->now.mono_s, "clock_step", det); /* the aligned rows run on CLOCK_MONOTONIC */
}

/* UTC at this wakeup: the GPS's (carried forward on the monotonic clock), else the system
 * clock once NTP has set it, else NAN (a Pi without a real-time clock before either). */
static double utc_now(const struct daemon *d)
{
    double now = d->now.mono_s;
    if (now - d->last_gps_utc_s < 5.0)
        return d->gps_utc_s + (now - d->last_gps_utc_s);
    return clock_synced() ? d->now.real_s : (double)NAN;
}

/* --- health ------------------------------------------------------------------------------- */

static void publish_health(struct daemon *d)
{
    double now = d->now.mono_s;
    struct source_stats tot = {0};
    struct publish_stats ps = {0};
    struct store_stats ss;
    char js[8192], refused[2048];
    struct jbuf b;
    int utc = now - d->last_gps_utc_s < 5.0, synced = clock_synced();
    double ts = utc_now(d);

    if (!d->pub)
        return;
    for (int i = 0; i < d->srcs.n; i++) {
        const struct source_stats *s = &d->srcs.src[i]->st;
        if (strcmp(d->srcs.src[i]->ops->kind, "can") == 0) {
            tot.frames += s->frames;
            tot.decoded += s->decoded;
            tot.drops += s->drops;
        }
        tot.errors += s->errors;
    }
    publish_get_stats(d->pub, &ps);
    store_get_stats(d->st, &ss);
    jb_init(&b, js, sizeof(js));
    jb_begin(&b, NULL);
    jb_num(&b, "ts", isfinite(ts) ? ts : now, 3);
    jb_int(&b, "session", pipeline_session(d->pl));
    jb_num(&b, "frames_per_s", (double)(tot.frames - d->health_frames) / 10.0, 1);
    jb_int(&b, "can_frames", tot.frames);
    jb_int(&b, "decoded", tot.decoded);
    jb_int(&b, "parse_errors", tot.errors);
    jb_int(&b, "drops", tot.drops + ss.dropped_rows + ps.dropped);
    jb_int(&b, "can_drops", tot.drops);
    jb_int(&b, "archive_rows_dropped", ss.dropped_rows);
    jb_int(&b, "mqtt_dropped", ps.dropped);
    jb_int(&b, "outbox_backlog", ps.backlog);
    jb_int(&b, "mqtt_connects", ps.reconnects);
    jb_begin(&b, "clock");
    jb_str(&b, "source", utc ? "gps" : synced ? "system" : "monotonic");
    jb_str(&b, "quality", utc ? "gps" : synced ? "ntp" : "unsynced");
    jb_end(&b);
    d->health_frames = tot.frames;
    jb_abegin(&b, "sources");
    for (int i = 0; i < d->srcs.n; i++) {
        const struct source *s = d->srcs.src[i];
        jb_begin(&b, NULL);
        jb_str(&b, "name", s->name);
        jb_bool(&b, "open", sources_is_open(s));
        jb_int(&b, "frames", s->st.frames);
        jb_int(&b, "errors", s->st.errors);
        jb_int(&b, "drops", s->st.drops);
        jb_int(&b, "opens", s->st.reopens);
        if (s->st.obd) {
            jb_begin(&b, "obd");
            jb_int(&b, "requests", s->st.obd_requests);
            jb_int(&b, "replies", s->st.obd_replies);
            jb_int(&b, "timeouts", s->st.obd_timeouts);
            jb_int(&b, "yields", s->st.obd_yields);
            jb_end(&b);
        }
        jb_end(&b);
    }
    jb_aend(&b);
    jb_num(&b, "loop_max_ms", d->turn_max_s * 1000.0, 1);
    d->turn_max_s = 0.0;
    /* issue 19: what gave the speed, and what was refused on the way in */
    jb_str(&b, "speed_source", pipeline_speed_source(d->pl));
    jb_raw(&b, "out_of_range", pipeline_refused_json(pipeline_refusals(d->pl), refused,
                                                     sizeof(refused)));
    jb_end(&b);
    if (!jb_ok(&b)) {
        log_warnx("health: the message does not fit %zu bytes; not published", sizeof(js));
        return;
    }
    publish_now(d->pub, "health", js, 0);
}

/* --- the residual loop, live (issue 6) ---------------------------------------------------- */

/* "key": {energy_error_pct, power_rmse_kw, soc_rmse_pct} (NaN is null). */
static void effect_metrics(struct jbuf *b, const char *key, const struct ev_loop_metrics *m)
{
    jb_begin(b, key);
    jb_num(b, "energy_error_pct", m->energy_error_pct, 3);
    jb_num(b, "power_rmse_kw", m->power_rmse_kw, 4);
    jb_num(b, "soc_rmse_pct", m->soc_rmse_pct, 3);
    jb_end(b);
}

/* Runs the residual loop (model/loop.h, as `evtelem residual --db F --session N`) on the open
 * session's committed rows, read on the archive's own grid, and publishes what it finds as
 * model/effect (retained) and an "effect" event: the strongest effect as before (effect,
 * value, unit, ambiguous_with), every named one in "effects", and the reason when none is.
 * The analysis blocks the loop (bench/bench_loop: about 0.02 s per 30 min of drive); the CAN
 * receive buffer (1 MiB) holds seconds of a full bus. */
static void live_effect(struct daemon *d)
{
    const struct pipeline_session *cur = pipeline_current(d->pl);
    double now = d->now.mono_s, ts = isfinite(utc_now(d)) ? utc_now(d) : now;
    struct drive dr;
    struct ev_loop_opts lo;
    static struct ev_loop_report rep;
    struct ev_loop_drive_report per;
    char err[700], js[4096];
    struct jbuf b;
    double t0 = source_mono_s(); /* to say how long it blocked the loop */

    if (!cur || cur->t_end_s - cur->t_start_s < d->cf.residual_min_s)
        return;
    if (store_flush(d->st) != 0) /* the rows it could not write are counted as dropped */
        log_warnx("residual: %s", store_error(d->st));
    /* the session's last window_s (0: all): the analysis's cost follows the rows it reads, and
     * it runs in this loop, which the watchdog times */
    if (drive_read_db_from(&dr, d->cf.database, cur->id,
                           d->cf.residual_window_s > 0.0 &&
                                   cur->t_end_s - cur->t_start_s > d->cf.residual_window_s
                               ? (int64_t)llround((cur->t_end_s - d->cf.residual_window_s) * 1e9)
                               : INT64_MIN,
                           1, err, sizeof(err)) != 0 ||
        drive_finish(&dr, 120.0, err, sizeof(err)) != 0) {
        log_warnx("residual: %s", err);
        drive_free(&dr);
        return;
    }
    ev_loop_defaults(&lo);
    if (ev_loop_analyze(&d->veh, &dr.m, 1, &lo, &rep, &per) != 0) {
        log_warnx("residual: session %lld: the analysis failed", (long long)cur->id);
        drive_free(&dr);
        return;
    }
    jb_init(&b, js, sizeof(js));
    jb_begin(&b, NULL);
    jb_num(&b, "ts", ts, 3);
    jb_int(&b, "session", cur->id);
    if (rep.chosen >= 0) {
        const struct ev_loop_effect *e = &rep.effects[0];
        jb_str(&b, "effect", ev_effect_info(e->effect)->name);
        /* null, not 0, when not finite: a retained zero would say "none of it", measured */
        jb_num(&b, "value", e->value, -1);
        jb_str(&b, "unit", ev_effect_info(e->effect)->unit);
        jb_str(&b, "ambiguous_with",
               e->ambiguous_with >= 0 ? ev_effect_info(e->ambiguous_with)->name : NULL);
    } else {
        jb_null(&b, "effect");
        jb_null(&b, "value");
        jb_null(&b, "unit");
        jb_null(&b, "ambiguous_with");
        jb_str(&b, "reason", rep.reason);
    }
    jb_abegin(&b, "effects");
    for (int i = 0; i < rep.n_effects; i++) {
        const struct ev_loop_effect *e = &rep.effects[i];
        jb_begin(&b, NULL);
        jb_str(&b, "effect", ev_effect_info(e->effect)->name);
        jb_num(&b, "value", e->value, 6);
        jb_str(&b, "unit", ev_effect_info(e->effect)->unit);
        jb_num(&b, "plus_minus", e->plus_minus, 6);
        jb_num(&b, "from_s", e->from_s, 1);
        jb_num(&b, "to_s", e->to_s, 1);
        jb_end(&b);
    }
    jb_aend(&b);
    effect_metrics(&b, "before", &rep.before);
    effect_metrics(&b, "after", &rep.after);
    jb_int(&b, "samples", (int64_t)rep.n_samples);
    jb_str(&b, "evaluation", "fit on the first 70 %, scored on the last 30 %");
    jb_end(&b);
    if (d->pub)
        publish_now(d->pub, "model/effect", js, 1);
    pipeline_event(d->pl, now, NAN, "effect", js);
    log_info("residual: session %lld, %zu samples: %s (%.2f s)", (long long)cur->id,
             rep.n_samples, rep.chosen >= 0 ? ev_effect_info(rep.chosen)->name : "none",
             source_mono_s() - t0);
    drive_free(&dr);
}

/* --- the loop ----------------------------------------------------------------------------- */

/* Watches fd for EPOLLIN with tag. Returns 0, or -1 with errno. */
static int epoll_watch(struct daemon *d, int fd, uint32_t tag)
{
    struct epoll_event ev = {.events = EPOLLIN, .data.u32 = tag};
    return epoll_ctl(d->ep, EPOLL_CTL_ADD, fd, &ev);
}

static void reload(struct daemon *d);

static void on_signal(struct daemon *d)
{
    struct signalfd_siginfo si;
    while (read(d->sfd, &si, sizeof(si)) == (ssize_t)sizeof(si)) {
        if (si.ssi_signo == SIGHUP)
            reload(d);
        else
            d->stop = 1;
    }
}

/* The tick: the sources' lifecycle, then the slow periodic work. */
static void on_tick(struct daemon *d)
{
    double now = d->now.mono_s;
    uint64_t x;
    long steps;

    if (read(d->tfd, &x, sizeof(x)) < 0)
        return;
    sources_tick(&d->srcs, now);
    /* UTC from the system clock when the GPS has none and NTP has set the clock */
    if (now >= d->next_utc_s) {
        d->next_utc_s = now + 1.0;
        record_flush(d->rec);
        pipeline_set_utc_offset(d->pl, now - d->last_gps_utc_s > 5.0 && clock_synced()
                                           ? d->now.real_s - d->now.mono_s
                                           : (double)NAN);
    }
    if (now >= d->next_health_s) {
        d->next_health_s = now + HEALTH_PERIOD_S;
        publish_health(d);
    }
    if (d->cf.residual_interval_s > 0.0 && now >= d->next_residual_s) {
        d->next_residual_s = now + d->cf.residual_interval_s;
        live_effect(d);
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

/* One wakeup: wait, read the clocks once, dispatch. Returns 0, or -1 when the loop cannot go
 * on (epoll_wait failed). */
static int loop_once(struct daemon *d)
{
    struct epoll_event ev[16];
    int n = epoll_wait(d->ep, ev, 16, -1); /* every timer is a timerfd in the set */

    if (n < 0 && errno != EINTR) {
        log_warn("epoll_wait");
        return -1;
    }
    read_clocks(d);
    for (int i = 0; i < n; i++) {
        uint32_t tag = ev[i].data.u32, events = ev[i].events;
        if (tag == TAG_SIGNAL)
            on_signal(d);
        else if (tag == TAG_TICK)
            on_tick(d);
        else if (tag == TAG_CLOCK)
            on_clock_step(d);
        else if (tag == TAG_MQTT && d->pub)
            publish_io(d->pub, (events & (EPOLLIN | EPOLLERR | EPOLLHUP)) != 0,
                       (events & EPOLLOUT) != 0, d->now.mono_s);
        else
            sources_ready(&d->srcs, tag, events, d->now.mono_s);
    }
    return 0;
}

/* The broker socket in the epoll set: a new socket (a new generation, even under a reused
 * number) is added, a change of interest modified; one the loop cannot watch is dropped by
 * the publisher (said, dialled again after its backoff) rather than left unread. */
static void watch_mqtt(struct daemon *d)
{
    unsigned gen;
    int fd = publish_socket(d->pub, &gen);
    uint32_t want = EPOLLIN | (publish_want_write(d->pub) ? EPOLLOUT : 0);
    struct epoll_event ev = {.events = want, .data.u32 = TAG_MQTT};
    int op = gen != d->mqtt.gen ? EPOLL_CTL_ADD : EPOLL_CTL_MOD;

    if (fd < 0 || (op == EPOLL_CTL_MOD && want == d->mqtt.events))
        return; /* a closed socket left the set with its close */
    if (epoll_ctl(d->ep, op, fd, &ev) != 0) {
        char why[160];
        snprintf(why, sizeof(why), "the loop cannot watch the socket (epoll_ctl: %s)",
                 strerror(errno));
        publish_drop(d->pub, why, d->now.mono_s);
        return;
    }
    d->mqtt.gen = gen;
    d->mqtt.events = want;
}

/* Before sleeping: the work of this wakeup's inputs, batched. */
/* How long this turn of the loop took, from its wakeup to the next epoll_wait: the longest
 * (the health topic's loop_max_ms since the last health message, and the whole run's at the
 * stop) says how close the loop came to its watchdog (WatchdogSec). */
static void note_turn(struct daemon *d)
{
    double t = source_mono_s() - d->now.mono_s;
    if (d->now.mono_s <= 0.0)
        return; /* before the first wakeup */
    if (t > d->turn_max_s)
        d->turn_max_s = t;
    if (t > d->turn_max_all_s)
        d->turn_max_all_s = t;
}

static void before_sleep(struct daemon *d)
{
    /* rows whose every channel has arrived go out now, not at the next tick */
    pipeline_run(d->pl, d->now.mono_s, HUGE_VAL);
    if (d->pub) {
        publish_work(d->pub, d->now.mono_s);
        watch_mqtt(d);
    }
}

/* --- setup and shutdown ------------------------------------------------------------------- */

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
"              check the configuration (profile, DBC, map, values, at least one\n"
"              source) and exit\n"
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
    sources_clear(&d->srcs);
    d->cf.src = nc.src;
    dconf_free(&nc);
    if (make_sources(d) != 0)
        log_warnx("SIGHUP: out of memory building the sources");
    log_info("SIGHUP: %d sources from %s", d->srcs.n, d->conf_path);
}

static void read_boot_id(char *out, size_t len)
{
    size_t n;
    char *t = fileio_read("/proc/sys/kernel/random/boot_id", 4096, &n);
    snprintf(out, len, "%.36s", t ? t : "unknown");
    free(t);
}

static int open_archive(struct daemon *d, char *err, size_t len)
{
    struct store_opts so = {d->cf.database, (int64_t)(d->cf.quota_mb * 1048576.0), 0, 1};
    /* one evtelemd per archive: a second one (the same configuration started twice) is
     * refused here, before it dials the broker with the first one's client id (each kicked
     * the other off every second or two, and both stored the same data) */
    const struct store_writer w = {STORE_DAEMON, 0.0, NULL, NULL};
    int n;
    if (store_open_writer(&d->st, &so, &w, err, len) != 0)
        return -1;
    /* each commit (a second of data) also commits the frames since the last one as a block: a
     * power cut loses at most that */
    store_frames_commit_partial(d->st, 1);
    if (store_note(d->st)[0])
        log_info("%s: %s", so.path, store_note(d->st));
    n = store_close_orphans(d->st);
    if (n < 0)
        log_warnx("closing the sessions an earlier run left open: %s", store_error(d->st));
    else if (n > 0)
        log_info("%d sessions left open by an earlier run closed as interrupted (their rows' extent)", n);
    return 0;
}

static int start_publisher(struct daemon *d, char *err, size_t len)
{
    const struct dconf *c = &d->cf;
    struct publish_opts po = {
        .host = c->mqtt_host,
        .port = c->mqtt_port,
        .root = c->topic_root[0] ? c->topic_root : NULL,
        .vehicle_id = c->vehicle_id,
        .username = c->mqtt_user[0] ? c->mqtt_user : NULL,
        .password = c->mqtt_password[0] ? c->mqtt_password : NULL,
        .cafile = c->mqtt_cafile[0] ? c->mqtt_cafile : NULL,
        .keepalive_s = c->mqtt_keepalive_s,
        .max_inflight = 100,
        .outbox_max = c->outbox_max,
        .ha_prefix = c->ha_prefix[0] ? c->ha_prefix : NULL,
    };
    if (!c->mqtt_host[0])
        return 0;
    return publish_create(&d->pub, d->st, &po, err, len);
}

static int start_pipeline(struct daemon *d, char *err, size_t len)
{
    const struct dconf *c = &d->cf;
    char *sets_text = profile_sets_join((const char *const *)c->sets, c->n_sets);
    struct pipeline_opts po = {
        .veh = &d->veh,
        .profile = c->vehicle,
        .profile_sets = sets_text,
        .source = "live",
        .boot_id = d->boot_id,
        .grid_hz = c->grid_hz,
        .t_start_s = ceil(d->now.mono_s * c->grid_hz) / c->grid_hz,
        .st = d->st,
        .pub = d->pub,
        .auto_sessions = 1,
        .start_after_s = c->start_after_s > 0.0 ? c->start_after_s : 1e-9,
        .stop_after_s = c->stop_after_s,
        .active_speed_mps = c->active_speed_mps,
        .max_wait_s = c->max_wait_s > 0.0 ? c->max_wait_s : 1e-6,
        .snapshot_hz = c->snapshot_hz,
    };
    d->pl = pipeline_create(&po, err, len);
    free(sets_text);
    return d->pl ? 0 : -1;
}

static int start_recording(struct daemon *d, char *err, size_t len)
{
    char name[64], *sets_text;
    if (!d->cf.record_dir[0])
        return 0;
    sets_text = profile_sets_join((const char *const *)d->cf.sets, d->cf.n_sets);
    snprintf(name, sizeof(name), "%.8s-%.0f", d->boot_id, floor(d->now.mono_s));
    d->rec = record_open(d->cf.record_dir, name, d->cf.vehicle, sets_text, d->cf.record_compress,
                         err, len);
    free(sets_text);
    if (!d->rec)
        return -1;
    log_info("recording the raw inputs to %s", record_path(d->rec));
    return 0;
}

/* The tick: at 10 Hz or faster on the grid itself, PIPE_LATE_S after each grid point (when a
 * signal that has not come stops holding the point), so a point is processed (and its
 * snapshot sent) the moment it is decided; slower grids tick every 100 ms. A point waiting
 * for a signal's overdue sample is decided at the next wakeup after that (a source's data or
 * this tick). */
static int arm_tick(struct daemon *d)
{
    double period = 1.0 / d->cf.grid_hz, now = d->now.mono_s;
    struct itimerspec its = {{0, 100000000L}, {0, 100000000L}};
    int flags = 0;
    if (d->cf.grid_hz >= 10.0) {
        double first = ceil(now * d->cf.grid_hz) / d->cf.grid_hz +
                       fmin(PIPE_LATE_S, fmax(d->cf.max_wait_s, 0.0));
        while (first <= now)
            first += period;
        its.it_interval.tv_sec = 0;
        its.it_interval.tv_nsec = (long)llround(period * 1e9);
        its.it_value.tv_sec = (time_t)floor(first);
        its.it_value.tv_nsec = (long)((first - floor(first)) * 1e9);
        flags = TFD_TIMER_ABSTIME;
    }
    return timerfd_settime(d->tfd, flags, &its, NULL);
}

/* Everything before the loop. Returns 0, or -1 having said why. */
static int setup(struct daemon *d)
{
    char err[1024];
    sigset_t mask;

    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGHUP);
    sigprocmask(SIG_BLOCK, &mask, NULL);
    signal(SIGPIPE, SIG_IGN);
    d->ep = epoll_create1(EPOLL_CLOEXEC);
    d->sfd = signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC);
    d->tfd = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
    d->cfd = timerfd_create(CLOCK_REALTIME, TFD_NONBLOCK | TFD_CLOEXEC);
    if (d->ep < 0 || d->sfd < 0 || d->tfd < 0 || d->cfd < 0)
        fatal("epoll/signalfd/timerfd"); /* nothing is open yet that needs closing */
    sources_init(&d->srcs, d->ep, TAG_SOURCE);
    read_boot_id(d->boot_id, sizeof(d->boot_id));
    read_clocks(d);
    if (open_archive(d, err, sizeof(err)) != 0 || start_publisher(d, err, sizeof(err)) != 0 ||
        start_pipeline(d, err, sizeof(err)) != 0 || start_recording(d, err, sizeof(err)) != 0) {
        log_warnx("%s", err);
        return -1;
    }
    if (make_sources(d) != 0) {
        log_warnx("out of memory");
        return -1;
    }
    /* the loop's own fds: without any of them it would be deaf, so it does not start */
    if (arm_tick(d) != 0 || arm_clock_watch(d) != 0) {
        log_warn("timerfd_settime");
        return -1;
    }
    if (epoll_watch(d, d->sfd, TAG_SIGNAL) != 0 || epoll_watch(d, d->tfd, TAG_TICK) != 0 ||
        epoll_watch(d, d->cfd, TAG_CLOCK) != 0) {
        log_warn("epoll_ctl");
        return -1;
    }
    sources_tick(&d->srcs, d->now.mono_s); /* the first opens, not 100 ms later */
    d->wd_interval_s = notify_watchdog_s();
    d->next_residual_s = d->now.mono_s + d->cf.residual_interval_s;
    notify_send("READY=1\nSTATUS=archive open, sources armed");
    log_info("running: %s, %d sources, archive %s", d->veh.name, d->srcs.n, d->cf.database);
    return 0;
}

/* After the loop: the run's counts, the last rows, the open session closed. */
static void stop_daemon(struct daemon *d)
{
    notify_send("STOPPING=1");
    log_info("stopping");
    for (int k = 0; k < d->srcs.n; k++) { /* the run's counts, for the operator (and bench/) */
        const struct source *s = d->srcs.src[k];
        const struct source_stats *t = &s->st;
        log_info("%s: %lld frames, %lld decoded, %lld errors, %lld drops, %lld reopens", s->name,
                 (long long)t->frames, (long long)t->decoded, (long long)t->errors,
                 (long long)t->drops, (long long)t->reopens);
    }
    log_info("the loop's longest turn: %.1f ms", d->turn_max_all_s * 1000.0);
    /* the sources are done: the points still waiting for a signal's next sample take their
     * last samples, as at the end of a recording */
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_end_channel(d->pl, (enum pipe_ch)ch);
    pipeline_run(d->pl, source_mono_s(), HUGE_VAL);
    if (pipeline_finish(d->pl) != 0)
        log_warnx("closing the session: %s", store_error(d->st));
}

/* Frees what setup made, in reverse; the publisher first drains the outbox (2 s), then says
 * offline (up to 1.5 s more). */
static void cleanup(struct daemon *d)
{
    sources_clear(&d->srcs);
    if (d->pub) {
        publish_drain(d->pub, 2000);
        publish_destroy(d->pub, 500);
    }
    pipeline_destroy(d->pl);
    record_close(d->rec);
    store_close(d->st);
    if (d->feed_open)
        feed_close(&d->feed);
    dconf_free(&d->cf);
    if (d->ep >= 0)
        close(d->ep);
    if (d->sfd >= 0)
        close(d->sfd);
    if (d->tfd >= 0)
        close(d->tfd);
    if (d->cfd >= 0)
        close(d->cfd);
}

/* -n: what the configuration amounts to, on stdout. */
static void print_check(const struct daemon *d)
{
    static const char *const obd_mode[] = {"off", "poll", "passive"};
    const struct dconf_sources *s = &d->cf.src;
    printf("%s: ok (vehicle %s; %d CAN interfaces; obd %s%s%s; gpsd %s; serial %s; mqtt %s)\n",
           d->conf_path, d->veh.name, s->n_can, obd_mode[s->obd.mode],
           s->obd.mode != OBDPOLL_OFF ? " on " : "", s->obd.mode != OBDPOLL_OFF ? s->obd_if : "",
           s->gpsd_enabled ? "on" : "off", s->serial_path[0] ? s->serial_path : "off",
           d->cf.mqtt_host[0] ? d->cf.mqtt_host : "off");
}

int main(int argc, char **argv)
{
    static struct daemon d;
    static const struct option longopts[] = {
        {"config", required_argument, NULL, 'c'}, {"check", no_argument, NULL, 'n'},
        {"verbose", no_argument, NULL, 'v'},      {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    char err[1024];
    int c, check = 0, rc = 1;

    d.conf_path = EVTELEMD_CONF;
    d.ep = d.sfd = d.tfd = d.cfd = -1;
    d.mqtt.gen = ~0u;
    d.last_gps_utc_s = -HUGE_VAL;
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
    } else if (check) {
        print_check(&d);
        rc = 0;
    } else if (setup(&d) == 0) {
        while (!d.stop) {
            before_sleep(&d);
            note_turn(&d);
            if (loop_once(&d) != 0)
                break;
        }
        stop_daemon(&d);
        rc = d.stop ? 0 : 1;
    }
    cleanup(&d);
    return rc;
}
