/* pipeline: alignment, shadow model, sessions, archive and MQTT after the source boundary. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "align.h"
#include "battery.h"
#include "grade.h"
#include "pipeline.h"
#include "powertrain.h"
#include "sim.h"
#include "units.h"

#define HOLD_MAX 36000 /* rows held at most: an hour at 10 Hz (10 MB) */

static const struct align_def channels[PIPE_COUNT] = {
    {"gps speed", ALIGN_LINEAR, 2.0},  {"lat", ALIGN_LINEAR, 2.0},
    {"lon", ALIGN_LINEAR, 2.0},        {"elevation", ALIGN_LINEAR, 5.0},
    {"course", ALIGN_ANGLE, 2.0},      {"utc", ALIGN_LINEAR, 5.0},
    {"pack voltage", ALIGN_LINEAR, 0.5}, {"pack current", ALIGN_LINEAR, 0.5},
    {"motor rpm", ALIGN_LINEAR, 0.5},  {"battery temperature", ALIGN_LINEAR, 10.0},
    {"soc", ALIGN_LINEAR, 10.0},       {"wind angle", ALIGN_ANGLE, 3.0},
    {"wind speed", ALIGN_LINEAR, 3.0},
};

/* One processed grid point, before the session's running sums are added. */
struct row {
    struct store_sample smp;
    struct store_model mdl;
    double dx_m, de_meas_kwh, de_model_kwh;
    double wind_mps, wind_dir_deg;
    int gps_up, active;
};

struct pipeline {
    struct pipeline_opts o;
    char *profile, *source, *name, *boot_id, *summary_extra, *profile_sets;
    struct aligner *al;
    double period_s;
    long snapshot_every;    /* publish every this many rows */
    double utc_offset_s;    /* live, without GPS time: CLOCK_REALTIME - CLOCK_MONOTONIC, or NAN */
    long steps, closed;
    /* the model and the estimates that run across sessions */
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_grade gr;     /* the shared grade conditioning (model/grade.h), causal */
    double x_m, v_prev, cr_meas_ah, c_total_ah, res_mean, res_var;
    /* the open session (cur.id > 0) */
    struct pipeline_session cur;
    long committed;         /* rows of the open session */
    int64_t seq;            /* the open session's next message number (snapshots, events, the
                               summary: "seq", the message's identity with vehicle and session) */
    int gps_up;             /* -1 unknown */
    long inactive_rows;
    /* auto sessions: rows held back until the rules decide (see route_row) */
    struct row *hold;
    size_t hold_n, hold_cap, hold_max, pre_need, stop_rows;
};

static char *dup_or_null(const char *s)
{
    return s ? strdup(s) : NULL;
}

static void json_num(char **p, size_t *left, const char *key, double x)
{
    int n = isfinite(x) ? snprintf(*p, *left, ", \"%s\": %.6g", key, x)
                        : snprintf(*p, *left, ", \"%s\": null", key);
    if (n > 0 && (size_t)n < *left) {
        *p += n;
        *left -= (size_t)n;
    }
}

/* The snapshot of issue 4's contract (one flat JSON object) and the retained plain values.
 * Keep the state/ and model/ topics in step with publish.c's Home Assistant table. */
static void publish_step(struct publisher *pub, int64_t session, int64_t seq, const struct row *r)
{
    const struct store_sample *smp = &r->smp;
    const struct store_model *mdl = &r->mdl;
    int utc_known = isfinite(smp->utc_s);
    char js[1024], *p = js, val[64];
    size_t left = sizeof(js);
    int n = snprintf(p, left, "{\"ts\": %.3f, \"session\": %lld, \"seq\": %lld",
                     utc_known ? smp->utc_s : (double)smp->mono_ns / 1e9, (long long)session,
                     (long long)seq);
    p += n;
    left -= (size_t)n;
    json_num(&p, &left, "speed_mps", smp->speed_mps);
    json_num(&p, &left, "lat", smp->lat);
    json_num(&p, &left, "lon", smp->lon);
    json_num(&p, &left, "elevation_m", smp->elevation_m);
    json_num(&p, &left, "heading_deg", smp->heading_deg);
    json_num(&p, &left, "wind_mps", r->wind_mps);
    json_num(&p, &left, "wind_dir_deg", r->wind_dir_deg);
    json_num(&p, &left, "pack_v", smp->pack_v);
    json_num(&p, &left, "pack_a", smp->pack_a);
    json_num(&p, &left, "power_kw", smp->power_kw);
    json_num(&p, &left, "energy_kwh", smp->energy_kwh);
    json_num(&p, &left, "soc_pct", isfinite(smp->soc_pct) ? smp->soc_pct : mdl->soc_measured_current_pct);
    json_num(&p, &left, "model_power_kw", mdl->power_kw);
    json_num(&p, &left, "model_energy_kwh", mdl->energy_kwh);
    json_num(&p, &left, "model_soc_pct", mdl->soc_pct);
    json_num(&p, &left, "model_range_km", mdl->range_km);
    json_num(&p, &left, "residual_kw", mdl->residual_kw);
    /* an extension: the grid time on the session's monotonic clock (with the session, a key
     * that names the archive row, so a consumer can drop the duplicates of at-least-once) */
    n = snprintf(p, left, ", \"mono_s\": %.3f", (double)smp->mono_ns / 1e9);
    if (n > 0 && (size_t)n < left) {
        p += n;
        left -= (size_t)n;
    }
    snprintf(p, left, ", \"clock\": {\"source\": \"%s\", \"quality\": \"%s\"}}",
             utc_known ? "gps" : "monotonic", utc_known ? "gps" : "unsynced");
    publish_reliable(pub, "snapshot", js, 0);
    snprintf(val, sizeof(val), "%.3f", smp->speed_mps);
    publish_now(pub, "state/speed_mps", val, 1);
    snprintf(val, sizeof(val), "%.2f", smp->power_kw);
    publish_now(pub, "state/power_kw", val, 1);
    snprintf(val, sizeof(val), "%.2f", mdl->soc_measured_current_pct);
    publish_now(pub, "state/soc_pct", val, 1);
    snprintf(val, sizeof(val), "%.2f", mdl->power_kw);
    publish_now(pub, "model/power_kw", val, 1);
    snprintf(val, sizeof(val), "%.2f", mdl->soc_pct);
    publish_now(pub, "model/soc_pct", val, 1);
    snprintf(val, sizeof(val), "%.1f", mdl->range_km);
    publish_now(pub, "model/range_km", val, 1);
}

/* event/<name> of the open session: the detail object (NULL or not an object: {}) with the
 * message's identity in front: "seq", and "session" and "ts" unless the detail has its own
 * (the daemon's effect event does). ts: UTC epoch seconds, else monotonic seconds. */
static void publish_event(struct pipeline *p, const char *name, const char *detail, double ts)
{
    const char *body = "}";
    char topic[128], *js;
    size_t n;
    int k;

    if (!p->o.pub)
        return;
    if (detail) {
        while (*detail == ' ')
            detail++;
        if (*detail == '{')
            body = detail + 1;
    }
    while (*body == ' ')
        body++;
    n = strlen(body) + 128;
    if (!(js = malloc(n)))
        return; /* (it would not fit in the outbox either) */
    k = snprintf(js, n, "{\"seq\": %lld", (long long)p->seq++);
    if (!strstr(body, "\"session\""))
        k += snprintf(js + k, n - (size_t)k, ", \"session\": %lld", (long long)p->cur.id);
    if (!strstr(body, "\"ts\""))
        k += snprintf(js + k, n - (size_t)k, ", \"ts\": %.3f", ts);
    snprintf(js + k, n - (size_t)k, "%s%s", *body == '}' ? "" : ", ", body);
    snprintf(topic, sizeof(topic), "event/%s", name);
    publish_reliable(p->o.pub, topic, js, 0);
    free(js);
}

/* Makes id the open session, its first row at t_s. */
static int session_adopt(struct pipeline *p, int64_t id, double t_s)
{
    memset(&p->cur, 0, sizeof(p->cur));
    p->cur.id = id;
    p->cur.t_start_s = p->cur.t_end_s = t_s;
    p->cur.start_utc_s = NAN;
    p->cur.energy_error_pct = NAN;
    p->cur.soc_start_pct = p->cur.soc_end_pct = 100.0 * (1.0 - p->cr_meas_ah / p->c_total_ah);
    p->cur.model_soc_end_pct = p->s.soc * 100.0;
    p->committed = 0;
    p->seq = 0;
    p->inactive_rows = 0;
    {
        /* a session that already has rows (adopted) goes on numbering where its messages
         * stopped: one snapshot per snapshot_every rows, one message per event */
        int64_t rows = 0, events = 0;
        if (store_session_counts(p->o.st, id, &rows, &events) == 0 && rows + events > 0) {
            p->committed = (long)rows;
            p->seq = (rows + p->snapshot_every - 1) / p->snapshot_every + events;
        }
    }
    if (p->o.pub) {
        char v[32];
        snprintf(v, sizeof(v), "%lld", (long long)p->cur.id);
        publish_reliable(p->o.pub, "session/current", v, 1);
    }
    return 0;
}

static int session_begin(struct pipeline *p, double t_s)
{
    struct store_session ss = {p->name, p->o.veh->name, p->profile, p->source, p->boot_id,
                               p->profile_sets, (int64_t)llround(t_s * 1e9), NAN};
    int64_t id;
    if (store_session_begin(p->o.st, &ss, &id) != 0)
        return -1;
    return session_adopt(p, id, t_s);
}

static int session_end(struct pipeline *p)
{
    struct pipeline_session *c = &p->cur;
    char js[1024], eerr[32];
    int rc = 0;

    if (c->id <= 0)
        return 0;
    c->energy_error_pct = c->energy_measured_kwh > 0.0
                              ? (c->energy_model_kwh - c->energy_measured_kwh) /
                                    c->energy_measured_kwh * 100.0
                              : (double)NAN;
    if (isfinite(c->energy_error_pct))
        snprintf(eerr, sizeof(eerr), "%.2f", c->energy_error_pct);
    else
        snprintf(eerr, sizeof(eerr), "null");
    /* the summary is the session's last message: its seq is one past the last snapshot's or
     * event's, so a consumer that has seq messages of the session has them all */
    snprintf(js, sizeof(js),
             "{\"duration_s\": %.1f, \"distance_km\": %.3f, \"energy_measured_kwh\": %.4f, "
             "\"energy_model_kwh\": %.4f, \"energy_error_pct\": %s, \"soc_start_pct\": %.2f, "
             "\"soc_end_pct\": %.2f, \"samples\": %ld, \"session\": %lld, \"seq\": %lld, "
             "\"ts\": %.3f%s%s}",
             c->t_end_s - c->t_start_s, c->distance_km, c->energy_measured_kwh,
             c->energy_model_kwh, eerr, c->soc_start_pct, c->soc_end_pct, c->samples,
             (long long)c->id, (long long)p->seq,
             isfinite(c->start_utc_s) ? c->start_utc_s + (c->t_end_s - c->t_start_s) : c->t_end_s,
             p->o.summary_extra ? ", " : "", p->o.summary_extra ? p->o.summary_extra : "");
    p->seq++;
    if (p->o.pub) {
        char t[64];
        snprintf(t, sizeof(t), "session/%lld/summary", (long long)c->id);
        publish_reliable(p->o.pub, t, js, 0);
    }
    if (store_session_set_start(p->o.st, c->id, (int64_t)llround(c->t_start_s * 1e9),
                                c->start_utc_s) != 0 ||
        store_session_end(p->o.st, c->id, (int64_t)llround(c->t_end_s * 1e9),
                          isfinite(c->start_utc_s) ? c->start_utc_s + (c->t_end_s - c->t_start_s)
                                                   : (double)NAN,
                          js) != 0)
        rc = -1;
    p->closed++;
    if (p->o.on_session_end)
        p->o.on_session_end(p->o.ctx, c);
    c->id = 0;
    return rc;
}

/* Adds the session's running sums to a row and stores (and publishes) it. */
static void commit(struct pipeline *p, struct row *r)
{
    struct pipeline_session *c = &p->cur;
    double t = (double)r->smp.mono_ns / 1e9;

    c->distance_km += r->dx_m / 1000.0;
    c->energy_measured_kwh += r->de_meas_kwh;
    c->energy_model_kwh += r->de_model_kwh;
    r->smp.energy_kwh = c->energy_measured_kwh;
    if (isfinite(r->mdl.power_kw))
        r->mdl.energy_kwh = c->energy_model_kwh;
    if (c->distance_km > 1.0 && c->energy_measured_kwh > 0.0) /* range from consumption so far */
        r->mdl.range_km = r->mdl.soc_measured_current_pct / 100.0 *
                          ev_pack_energy_kwh(&p->o.veh->pack) /
                          (c->energy_measured_kwh / c->distance_km);
    if (isnan(c->start_utc_s) && isfinite(r->smp.utc_s))
        c->start_utc_s = r->smp.utc_s - (t - c->t_start_s);
    c->t_end_s = t;
    c->soc_end_pct = r->mdl.soc_measured_current_pct;
    c->model_soc_end_pct = r->mdl.soc_pct;
    c->samples++;
    store_add_sample(p->o.st, c->id, &r->smp);
    store_add_model(p->o.st, c->id, &r->mdl);
    if (p->gps_up != r->gps_up) { /* GPS lost / regained: an event */
        if (p->gps_up >= 0) {
            const char *ev = r->gps_up ? "gps_regained" : "gps_lost";
            store_add_event(p->o.st, c->id, r->smp.mono_ns, r->smp.utc_s, ev, NULL);
            publish_event(p, ev, NULL, isfinite(r->smp.utc_s) ? r->smp.utc_s : t);
        }
        p->gps_up = r->gps_up;
    }
    if (p->o.pub && p->committed % p->snapshot_every == 0) {
        publish_step(p->o.pub, c->id, p->seq++, r);
        /* live, the snapshot leaves now: the publisher reads the outbox from the archive, which
         * rows reach with the batch, up to a second later (bench/live_uml.sh measured p50
         * 0.5 s before this flush) */
        if (p->o.max_wait_s > 0.0)
            store_flush(p->o.st);
    }
    p->committed++;
}

/* The measurement and the model at one grid point (the model runs whether or not a session
 * is open, so that its SOC follows the pack). */
static void compute(struct pipeline *p, double tg, const double *vals, struct row *r)
{
    const struct ev_vehicle *veh = p->o.veh;
    double k_rpm = EV_RPM_TO_RADPS * veh->body.tire_radius_m / ev_overall_ratio(&veh->drivetrain, 0);
    double v_meas = isfinite(vals[PIPE_SPEED]) ? vals[PIPE_SPEED]
                    : isfinite(vals[PIPE_RPM]) ? vals[PIPE_RPM] * k_rpm
                                               : (double)NAN;
    double theta, p_meas, i_meas, wind_from = NAN, wind_speed = NAN;

    memset(r, 0, sizeof(*r));
    r->dx_m = 0.0;
    if (isfinite(v_meas))
        r->dx_m = 0.5 * (v_meas + (isfinite(p->v_prev) ? p->v_prev : v_meas)) * p->period_s;
    p->x_m += r->dx_m;
    p->v_prev = v_meas;
    r->smp = (struct store_sample){(int64_t)llround(tg * 1e9),
                                   isfinite(vals[PIPE_UTC])       ? vals[PIPE_UTC]
                                   : isfinite(p->utc_offset_s) ? tg + p->utc_offset_s
                                                               : (double)NAN,
                                   v_meas,
                                   vals[PIPE_LAT], vals[PIPE_LON], vals[PIPE_ALT], NAN,
                                   vals[PIPE_COURSE], NAN, NAN, NAN, NAN, vals[PIPE_PACK_V],
                                   vals[PIPE_PACK_A], NAN, NAN, vals[PIPE_SOC], vals[PIPE_RPM],
                                   vals[PIPE_BATT_T]};
    r->smp.grade = ev_grade_push(&p->gr, p->x_m, vals[PIPE_ALT]);
    theta = isfinite(r->smp.grade) ? atan(r->smp.grade) : 0.0;
    /* wind: MWV angle from the bow; apparent (negative speed here) made true */
    if (isfinite(vals[PIPE_WIND_ANGLE]) && isfinite(vals[PIPE_WIND_SPEED])) {
        double w = fabs(vals[PIPE_WIND_SPEED]), a = vals[PIPE_WIND_ANGLE] * EV_PI / 180.0;
        if (vals[PIPE_WIND_SPEED] < 0.0 && isfinite(v_meas)) {
            double wx = v_meas - w * cos(a), wy = -w * sin(a);
            w = hypot(wx, wy);
            a = atan2(-wy, -wx);
        }
        wind_from = a;
        wind_speed = w;
        if (isfinite(vals[PIPE_COURSE])) {
            double to = vals[PIPE_COURSE] * EV_PI / 180.0 + a + EV_PI; /* blows toward */
            r->smp.wind_u_mps = w * sin(to);
            r->smp.wind_v_mps = w * cos(to);
        }
    }
    r->wind_mps = wind_speed;
    r->wind_dir_deg = isfinite(wind_from) && isfinite(vals[PIPE_COURSE])
                          ? fmod(vals[PIPE_COURSE] + wind_from * 180.0 / EV_PI + 720.0, 360.0)
                          : (double)NAN;
    i_meas = vals[PIPE_PACK_A];
    p_meas = vals[PIPE_PACK_V] * i_meas;
    r->smp.power_kw = p_meas / 1000.0;
    r->de_meas_kwh = isfinite(p_meas) ? p_meas * p->period_s / 3.6e6 : 0.0;
    /* shadow mode: the model on the measured speed, grade and wind */
    r->mdl = (struct store_model){r->smp.mono_ns, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
    if (isfinite(v_meas)) {
        struct ev_step_out out;
        p->in.v_target_mps = v_meas;
        p->in.theta_rad = theta;
        p->in.wind_mps = isfinite(wind_speed) ? wind_speed : veh->env.wind_mps;
        p->in.wind_angle_rad = isfinite(wind_from) ? wind_from + EV_PI
                                                   : veh->env.wind_angle_deg * EV_PI / 180.0;
        ev_step(veh, &p->d, &p->s, &p->in, &out);
        r->de_model_kwh = out.p_batt_w * p->period_s / 3.6e6;
        r->mdl.power_kw = out.p_batt_w / 1000.0;
        r->mdl.current_a = out.i_batt_a;
        r->mdl.soc_pct = p->s.soc * 100.0;
    }
    if (isfinite(i_meas))
        p->cr_meas_ah += ev_pack_dcr_ah(&veh->pack, veh->battery_model, i_meas, p->period_s);
    r->mdl.soc_measured_current_pct = 100.0 * (1.0 - p->cr_meas_ah / p->c_total_ah);
    if (isfinite(p_meas) && isfinite(r->mdl.power_kw)) {
        double res = p_meas / 1000.0 - r->mdl.power_kw, k = p->period_s / 60.0; /* 1 min */
        r->mdl.residual_kw = res;
        p->res_mean += k * (res - p->res_mean);
        p->res_var += k * ((res - p->res_mean) * (res - p->res_mean) - p->res_var);
        r->mdl.residual_mean_kw = p->res_mean;
        r->mdl.residual_sd_kw = sqrt(p->res_var);
    }
    r->gps_up = isfinite(vals[PIPE_SPEED]);
    r->active = (isfinite(v_meas) && v_meas > p->o.active_speed_mps) ||
                isfinite(vals[PIPE_PACK_V]) || isfinite(vals[PIPE_PACK_A]) ||
                isfinite(vals[PIPE_RPM]);
}

/* The held rows (a starting session's first rows, or an open session's inactive ones). */
static int hold_push(struct pipeline *p, const struct row *r)
{
    if (p->hold_n == p->hold_cap) {
        size_t nc = p->hold_cap ? 2 * p->hold_cap : 64;
        struct row *a;
        if (nc > p->hold_max)
            nc = p->hold_max;
        if (nc <= p->hold_cap || !(a = realloc(p->hold, nc * sizeof(*a))))
            return -1;
        p->hold = a;
        p->hold_cap = nc;
    }
    p->hold[p->hold_n++] = *r;
    return 0;
}

static void hold_commit(struct pipeline *p)
{
    for (size_t i = 0; i < p->hold_n; i++)
        commit(p, &p->hold[i]);
    p->hold_n = 0;
}

/* The session rules for one processed row. A session runs from its first active row to its
 * last: an inactive stretch is held back and stored only if activity resumes within
 * stop_after_s; a starting session's first start_after_s of active rows are held until the
 * start is certain. */
static void route_row(struct pipeline *p, struct row *r)
{
    if (!p->o.auto_sessions) {
        if (p->cur.id > 0)
            commit(p, r);
        return;
    }
    if (p->cur.id > 0) {
        if (r->active) {
            hold_commit(p);
            commit(p, r);
        } else if (hold_push(p, r) != 0 || p->hold_n >= p->stop_rows) {
            p->hold_n = 0; /* the car stopped at its last active row */
            session_end(p);
        }
        return;
    }
    if (!r->active) {
        p->hold_n = 0; /* rows outside sessions are not kept */
        return;
    }
    if (hold_push(p, r) != 0)
        p->hold_n = 0;
    if (p->hold_n >= p->pre_need && session_begin(p, (double)p->hold[0].smp.mono_ns / 1e9) == 0)
        hold_commit(p); /* (if the archive refused the session, try again on the next row) */
}

struct pipeline *pipeline_create(const struct pipeline_opts *o, char *err, size_t len)
{
    struct pipeline *p;

    if (!o->veh || !o->st || !o->source || !(o->grid_hz >= 1.0 && o->grid_hz <= 100.0) ||
        !isfinite(o->t_start_s)) {
        snprintf(err, len, "pipeline: bad options");
        return NULL;
    }
    p = calloc(1, sizeof(*p));
    if (!p) {
        snprintf(err, len, "out of memory");
        return NULL;
    }
    p->o = *o;
    if (p->o.auto_sessions) {
        if (!(p->o.start_after_s >= 0.0))
            p->o.start_after_s = 3.0;
        if (!(p->o.stop_after_s > 0.0))
            p->o.stop_after_s = 300.0;
        if (!(p->o.active_speed_mps > 0.0))
            p->o.active_speed_mps = 0.5;
    }
    p->period_s = 1.0 / o->grid_hz;
    p->pre_need = (size_t)fmax(1.0, ceil(p->o.start_after_s * o->grid_hz));
    p->stop_rows = (size_t)fmax(1.0, ceil(p->o.stop_after_s * o->grid_hz));
    p->profile = dup_or_null(o->profile);
    p->source = dup_or_null(o->source);
    p->name = dup_or_null(o->name);
    p->boot_id = dup_or_null(o->boot_id);
    p->summary_extra = dup_or_null(o->summary_extra);
    p->profile_sets = dup_or_null(o->profile_sets);
    p->o.summary_extra = p->summary_extra;
    p->al = align_create(channels, PIPE_COUNT, p->period_s, o->t_start_s);
    /* live: a point waits for each signal's next sample while it can still come in time (a
     * 5 Hz GPS up to ~200 ms), so that live rows are offline's rows (align.h) */
    if (p->al && o->max_wait_s > 0.0)
        align_set_max_wait(p->al, o->max_wait_s, fmin(PIPE_LATE_S, o->max_wait_s));
    p->hold_max = p->pre_need > p->stop_rows ? p->pre_need : p->stop_rows;
    if (p->o.auto_sessions && p->hold_max > HOLD_MAX) {
        snprintf(err, len, "session start/stop hysteresis: at most %.0f s at this grid",
                 HOLD_MAX / o->grid_hz);
        goto fail;
    }
    if (!p->al || (o->source && !p->source)) {
        snprintf(err, len, "out of memory");
        goto fail;
    }
    if (ev_derive(o->veh, &p->d) != 0) {
        snprintf(err, len, "%s: the vehicle cannot be simulated", o->veh->name);
        goto fail;
    }
    ev_state_init(o->veh, &p->d, &p->s);
    p->c_total_ah = p->d.c_total_ah;
    p->cr_meas_ah = (1.0 - o->veh->pack.initial_soc_pct / 100.0) * p->c_total_ah;
    p->in.dt_s = p->period_s;
    p->in.mass_kg = p->d.mass_kg;
    p->in.accessory_w = o->veh->accessory_w;
    p->in.air_density_kg_m3 = o->veh->env.air_density_kg_m3;
    p->v_prev = NAN;
    p->utc_offset_s = NAN;
    p->snapshot_every = (long)llround(o->grid_hz / (o->snapshot_hz > 0.0 ? o->snapshot_hz : 1.0));
    if (p->snapshot_every < 1)
        p->snapshot_every = 1;
    p->gps_up = -1;
    if (!p->o.auto_sessions && o->session > 0) {
        if (session_adopt(p, o->session, o->t_start_s) != 0)
            goto fail;
    } else if (!p->o.auto_sessions && session_begin(p, o->t_start_s) != 0) {
        snprintf(err, len, "%s", store_error(o->st));
        goto fail;
    }
    return p;
fail:
    pipeline_destroy(p);
    return NULL;
}

int pipeline_finish(struct pipeline *p)
{
    int rc;
    if (!p)
        return 0;
    store_flush(p->o.st); /* a failed batch is counted by the store as dropped rows */
    rc = session_end(p);
    return rc;
}

void pipeline_destroy(struct pipeline *p)
{
    if (!p)
        return;
    align_destroy(p->al);
    free(p->hold);
    free(p->profile);
    free(p->source);
    free(p->name);
    free(p->boot_id);
    free(p->summary_extra);
    free(p->profile_sets);
    free(p);
}

int pipeline_push(struct pipeline *p, enum pipe_ch ch, double t_s, double value)
{
    return align_push(p->al, (int)ch, t_s, value);
}

void pipeline_end_channel(struct pipeline *p, enum pipe_ch ch)
{
    align_end(p->al, (int)ch);
}

void pipeline_channel_absent(struct pipeline *p, enum pipe_ch ch, int absent)
{
    align_set_absent(p->al, (int)ch, absent);
}

void pipeline_set_utc_offset(struct pipeline *p, double real_minus_mono_s)
{
    p->utc_offset_s = real_minus_mono_s;
}

long pipeline_run(struct pipeline *p, double watermark_s, double t_last_s)
{
    double vals[PIPE_COUNT], tg;
    long n = 0;
    long per_s = (long)llround(p->o.grid_hz);
    /* offline without MQTT nothing waits for a batch: ten seconds of data per transaction
     * (a tenth of the commits, each of which rewrites the tables' last pages; bench/raw.sh) */
    long flush_every = per_s * (p->o.pub || p->o.max_wait_s > 0.0 ? 1 : 10);

    /* (a point after t_last_s stays for the next call: taking it to look would lose it) */
    while (align_next_time(p->al) <= t_last_s && align_next(p->al, watermark_s, &tg, vals)) {
        struct row r;
        compute(p, tg, vals, &r);
        route_row(p, &r);
        n++;
        if (++p->steps % per_s == 0) {
            if (p->steps % flush_every == 0)
                store_flush(p->o.st); /* one transaction per second of data (live) */
            if (p->o.on_second)
                p->o.on_second(p->o.ctx, tg, r.smp.utc_s);
        }
    }
    return n;
}

void pipeline_event(struct pipeline *p, double t_s, double utc_s, const char *name,
                    const char *detail)
{
    store_add_event(p->o.st, p->cur.id, (int64_t)llround(t_s * 1e9), utc_s, name, detail);
    if (p->cur.id > 0)
        publish_event(p, name, detail,
                      isfinite(utc_s)             ? utc_s
                      : isfinite(p->utc_offset_s) ? t_s + p->utc_offset_s
                      : isfinite(p->cur.start_utc_s) ? p->cur.start_utc_s + (t_s - p->cur.t_start_s)
                                                     : t_s);
}

int64_t pipeline_session(const struct pipeline *p)
{
    return p->cur.id;
}

long pipeline_sessions_closed(const struct pipeline *p)
{
    return p->closed;
}

long pipeline_steps(const struct pipeline *p)
{
    return p->steps;
}

long pipeline_rejected(const struct pipeline *p)
{
    return align_rejected(p->al);
}

const struct pipeline_session *pipeline_current(const struct pipeline *p)
{
    return p->cur.id > 0 ? &p->cur : NULL;
}
