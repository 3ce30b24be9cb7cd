/* pipeline: alignment, shadow model, sessions, archive and MQTT after the source boundary. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "align.h"
#include "battery.h"
#include "forces.h"
#include "grade.h"
#include "output.h"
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
    {"soc", ALIGN_LINEAR, 10.0},
    {"bus speed", ALIGN_LINEAR, 1.0},  {"air temperature", ALIGN_LINEAR, 10.0},
    {"accessory power", ALIGN_LINEAR, 2.0}, {"motor current", ALIGN_LINEAR, 0.5},
    {"motor voltage", ALIGN_LINEAR, 0.5}, {"motor temperature", ALIGN_LINEAR, 10.0},
    {"controller temperature", ALIGN_LINEAR, 10.0}, {"throttle", ALIGN_LINEAR, 1.0},
    {"regen", ALIGN_HOLD, 2.0},        {"brake", ALIGN_HOLD, 2.0},
    {"reverse", ALIGN_HOLD, 2.0},      {"fault", ALIGN_HOLD, 2.0},
    {"wind angle", ALIGN_ANGLE, 3.0},  {"wind speed", ALIGN_LINEAR, 3.0},
};

/* Each channel's column in the samples and its physical limits: a value outside is a broken
 * sensor, a garbage frame or a DBC that does not fit the car, never a measurement (a 64-bit
 * field declared as 16 bits gave 3e17 rpm; gpsd has sent 1e308 m/s). Wide on purpose: the
 * DBC's declared ranges are the tighter check. */
static const struct {
    const char *col;
    double lo, hi;
} limits[PIPE_COUNT] = {
    [PIPE_SPEED] = {"speed_mps", 0.0, 150.0},          [PIPE_LAT] = {"lat", -90.0, 90.0},
    [PIPE_LON] = {"lon", -180.0, 180.0},              [PIPE_ALT] = {"elevation_m", -1000.0, 10000.0},
    [PIPE_COURSE] = {"heading_deg", 0.0, 360.0},       [PIPE_UTC] = {"utc_s", 0.0, 1e10},
    [PIPE_PACK_V] = {"pack_v", 0.0, 2000.0},           [PIPE_PACK_A] = {"pack_a", -5000.0, 5000.0},
    [PIPE_RPM] = {"motor_rpm", -30000.0, 30000.0},     [PIPE_BATT_T] = {"battery_temp_c", -60.0, 150.0},
    [PIPE_SOC] = {"soc_pct", 0.0, 100.0},              [PIPE_BUS_SPEED] = {"bus_speed_mps", -100.0, 150.0},
    [PIPE_AIR_T] = {"air_temp_c", -70.0, 70.0},        [PIPE_AUX] = {"aux_kw", -100.0, 300.0},
    [PIPE_MOTOR_A] = {"motor_current_a", -5000.0, 5000.0},
    [PIPE_MOTOR_V] = {"motor_voltage_v", -2000.0, 2000.0},
    [PIPE_MOTOR_T] = {"motor_temp_c", -60.0, 300.0},   [PIPE_CTRL_T] = {"controller_temp_c", -60.0, 300.0},
    [PIPE_THROTTLE] = {"throttle_pct", -10.0, 110.0},  [PIPE_REGEN] = {"regen", 0.0, 1.0},
    [PIPE_BRAKE] = {"brake", 0.0, 1.0},                [PIPE_REVERSE] = {"reverse", 0.0, 1.0},
    [PIPE_FAULT] = {"fault", 0.0, 1.0},                [PIPE_WIND_ANGLE] = {"wind_angle_deg", -360.0, 360.0},
    [PIPE_WIND_SPEED] = {"wind_speed_mps", -100.0, 100.0},
};

static const char *const speed_sources[3] = {"bus", "gps", "rpm"};

const char *pipeline_channel_name(enum pipe_ch ch)
{
    return (unsigned)ch < PIPE_COUNT ? limits[ch].col : "?";
}

int pipeline_value_ok(enum pipe_ch ch, double value)
{
    return (unsigned)ch < PIPE_COUNT && value >= limits[ch].lo && value <= limits[ch].hi;
}

static void refused_add(struct pipeline_refused *r, const char *what, int64_t n)
{
    size_t i;
    for (i = 0; i < r->n; i++)
        if (strcmp(r->e[i].what, what) == 0)
            break;
    if (i == r->n) {
        if (r->n == PIPE_MAX_REFUSED - 1 && strcmp(what, "other") != 0) {
            refused_add(r, "other", n); /* the last place is for the rest */
            return;
        }
        snprintf(r->e[i].what, sizeof(r->e[i].what), "%s", what);
        r->e[i].count = 0;
        r->n++;
    }
    r->e[i].count += n;
}

char *pipeline_refused_json(const struct pipeline_refused *r, char *buf, size_t len)
{
    struct jbuf b;
    jb_init(&b, buf, len);
    jb_begin(&b, NULL);
    for (size_t i = 0; i < r->n; i++)
        jb_int(&b, r->e[i].what, r->e[i].count);
    jb_end(&b);
    return buf;
}

/* One processed grid point, before the session's running sums are added. */
struct row {
    struct store_sample smp;
    struct store_model mdl;
    double dx_m, de_meas_kwh, de_model_kwh;
    double wind_mps, wind_dir_deg;
    double soc_pct;         /* the row's SOC: the bus's, else the estimate (NAN: neither) */
    int speed_src;          /* index into speed_sources, -1 none */
    int gps_up, active;
};

struct pipeline {
    struct pipeline_opts o;
    char *profile, *source, *name, *boot_id, *summary_extra, *profile_sets;
    struct aligner *al;
    double period_s;
    int64_t period_ns;      /* the grid's period in whole ns, or 0 when it is not whole */
    long snapshot_every;    /* publish every this many rows */
    double utc_offset_s;    /* live, without GPS time: CLOCK_REALTIME - CLOCK_MONOTONIC, or NAN */
    long steps, closed;
    /* the model and the estimates that run across sessions */
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;
    struct ev_grade gr;     /* the shared grade conditioning (model/grade.h), causal */
    double x_m, v_prev, p_prev_w, cr_meas_ah, c_total_ah, res_mean, res_var;
    int current_seen;       /* a pack current has been measured: the ch. 3 estimate exists */
    int soc_awake;          /* the bus has given a nonzero SOC (a BMS's zeros before are not
                               readings) */
    int soc_anchored;       /* the estimate and the model start from the bus's first SOC */
    struct pipeline_refused refused; /* since the start */
    int speed_src;          /* the latest row's speed source (index; -1 none) */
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

/* A time on the timeline in integer nanoseconds, without a double's rounding: a double near
 * 1.7e9 s holds 0.24 us, and t * 1e9 near 1.7e18 only multiples of 256 ns (a grid point of
 * 1700000000.1 s became 1700000000100000256). A grid point is the grid's index times its
 * period (whole nanoseconds); another time on an epoch-like timeline (a recording's, above
 * 2^53 ns) is taken to the microsecond, candump's resolution. */
static int64_t time_ns(const struct pipeline *p, double t)
{
    double k = nearbyint(t / p->period_s);
    if (p->period_ns > 0 && fabs(t - k * p->period_s) < 1e-6)
        return (int64_t)k * p->period_ns;
    if (fabs(t) >= 9.0e6)
        return (int64_t)llround(t * 1e6) * 1000;
    return (int64_t)llround(t * 1e9);
}

static char *dup_or_null(const char *s)
{
    return s ? strdup(s) : NULL;
}

/* A retained plain value (Home Assistant's state topics): a number, never "nan". A value that
 * is not known is not published (the last known one stays, with its expire_after). */
static void publish_value(struct publisher *pub, const char *topic, double x, int decimals)
{
    char val[64];
    if (!isfinite(x))
        return;
    snprintf(val, sizeof(val), "%.*f", decimals, x == 0.0 ? 0.0 : x);
    publish_now(pub, topic, val, 1);
}

/* The snapshot of issue 4's contract (one flat JSON object) and the retained plain values.
 * Keep the state/ and model/ topics in step with publish.c's Home Assistant table. */
static void publish_step(struct publisher *pub, const struct pipeline_session *c, int64_t seq,
                         const struct row *r)
{
    int64_t session = c->id;
    const struct store_sample *smp = &r->smp;
    const struct store_model *mdl = &r->mdl;
    int utc_known = isfinite(smp->utc_s);
    char js[1536];
    struct jbuf b;

    jb_init(&b, js, sizeof(js));
    jb_begin(&b, NULL);
    jb_num(&b, "ts", utc_known ? smp->utc_s : (double)smp->mono_ns / 1e9, 3);
    jb_int(&b, "session", session);
    jb_int(&b, "seq", seq);
    jb_num(&b, "speed_mps", smp->speed_mps, -1);
    jb_num(&b, "lat", smp->lat, -1);
    jb_num(&b, "lon", smp->lon, -1);
    jb_num(&b, "elevation_m", smp->elevation_m, -1);
    jb_num(&b, "heading_deg", smp->heading_deg, -1);
    jb_num(&b, "wind_mps", r->wind_mps, -1);
    jb_num(&b, "wind_dir_deg", r->wind_dir_deg, -1);
    jb_num(&b, "pack_v", smp->pack_v, -1);
    jb_num(&b, "pack_a", smp->pack_a, -1);
    jb_num(&b, "power_kw", smp->power_kw, -1);
    jb_num(&b, "energy_kwh", smp->energy_kwh, -1);
    jb_num(&b, "soc_pct", r->soc_pct, -1);
    jb_num(&b, "model_power_kw", mdl->power_kw, -1);
    jb_num(&b, "model_energy_kwh", mdl->energy_kwh, -1);
    jb_num(&b, "model_soc_pct", mdl->soc_pct, -1);
    jb_num(&b, "model_range_km", mdl->range_km, -1);
    jb_num(&b, "residual_kw", mdl->residual_kw, -1);
    /* an extension: the grid time on the session's monotonic clock (with the session, a key
     * that names the archive row, so a consumer can drop the duplicates of at-least-once) */
    jb_num(&b, "mono_s", (double)smp->mono_ns / 1e9, 3);
    jb_begin(&b, "clock");
    jb_str(&b, "source", utc_known ? "gps" : "monotonic");
    jb_str(&b, "quality", utc_known ? "gps" : "unsynced");
    jb_end(&b);
    /* the session's first row on the same clock as ts: a page opened late shows the start a
     * page open from the beginning shows */
    jb_num(&b, "session_start_ts",
           utc_known && isfinite(c->start_utc_s) ? c->start_utc_s
           : utc_known ? smp->utc_s - ((double)smp->mono_ns / 1e9 - c->t_start_s)
                       : c->t_start_s, 3);
    /* where speed and SOC came from (issue 19), and what the bus adds */
    jb_str(&b, "speed_source", r->speed_src >= 0 ? speed_sources[r->speed_src] : NULL);
    jb_str(&b, "soc_source", isfinite(smp->soc_pct) ? "bus"
                             : isfinite(mdl->soc_measured_current_pct) ? "current" : NULL);
    if (isfinite(smp->soc_pct) && isfinite(mdl->soc_measured_current_pct))
        jb_num(&b, "soc_estimate_pct", mdl->soc_measured_current_pct, -1);
    if (isfinite(smp->air_temp_c))
        jb_num(&b, "air_temp_c", smp->air_temp_c, -1);
    if (isfinite(smp->aux_kw))
        jb_num(&b, "aux_kw", smp->aux_kw, -1);
    jb_end(&b);
    publish_reliable(pub, "snapshot", js, 0);
    publish_value(pub, "state/speed_mps", smp->speed_mps, 3);
    publish_value(pub, "state/power_kw", smp->power_kw, 2);
    publish_value(pub, "state/soc_pct", r->soc_pct, 2);
    publish_value(pub, "model/power_kw", mdl->power_kw, 2);
    publish_value(pub, "model/soc_pct", mdl->soc_pct, 2);
    publish_value(pub, "model/range_km", mdl->range_km, 1);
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
    if (!strstr(body, "\"ts\"")) {
        char t[32];
        k += snprintf(js + k, n - (size_t)k, ", \"ts\": %s", out_json_fmt(t, sizeof(t), ts, 3));
    }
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
    p->cur.energy_measured_kwh = NAN;
    p->cur.energy_error_pct = NAN;
    /* SOC from the session's rows (commit): the bus's, else the estimate, else none */
    p->cur.soc_start_pct = p->cur.soc_end_pct = NAN;
    p->cur.soc_estimate_start_pct = p->cur.soc_estimate_end_pct = NAN;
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
                               p->profile_sets, time_ns(p, t_s), NAN};
    int64_t id;
    if (store_session_begin(p->o.st, &ss, &id) != 0)
        return -1;
    return session_adopt(p, id, t_s);
}

/* The session's summary JSON (its last message): the figures of issue 4's contract, then
 * where speed and SOC came from and what was refused on the way (issue 19). */
static void summary_json(const struct pipeline *p, const struct pipeline_session *c, char *js,
                         size_t len)
{
    struct jbuf b;
    char refused[2048];

    jb_init(&b, js, len);
    jb_begin(&b, NULL);
    jb_num(&b, "duration_s", c->t_end_s - c->t_start_s, 1);
    jb_num(&b, "distance_km", c->distance_km, 3);
    jb_num(&b, "energy_measured_kwh", c->energy_measured_kwh, 4);
    jb_num(&b, "energy_model_kwh", c->energy_model_kwh, 4);
    jb_num(&b, "energy_error_pct", c->energy_error_pct, 2);
    jb_num(&b, "soc_start_pct", c->soc_start_pct, 2);
    jb_num(&b, "soc_end_pct", c->soc_end_pct, 2);
    jb_int(&b, "samples", c->samples);
    jb_int(&b, "session", c->id);
    /* the summary is the session's last message: its seq is one past the last snapshot's or
     * event's, so a consumer that has seq messages of the session has them all */
    jb_int(&b, "seq", p->seq);
    jb_num(&b, "ts",
           isfinite(c->start_utc_s) ? c->start_utc_s + (c->t_end_s - c->t_start_s) : c->t_end_s,
           3);
    jb_str(&b, "soc_source", c->soc_source);
    if (c->soc_source && strcmp(c->soc_source, "bus") == 0 && isfinite(c->soc_estimate_end_pct)) {
        jb_num(&b, "soc_estimate_pct", c->soc_estimate_end_pct, 2);
        jb_num(&b, "soc_estimate_start_pct", c->soc_estimate_start_pct, 2);
    }
    jb_str(&b, "speed_source", c->speed_source);
    jb_raw(&b, "out_of_range", pipeline_refused_json(&c->refused, refused, sizeof(refused)));
    jb_members(&b, p->o.summary_extra);
    jb_end(&b);
}

static int session_end(struct pipeline *p)
{
    struct pipeline_session *c = &p->cur;
    char js[4096];
    int rc = 0;
    long most = 0;

    if (c->id <= 0)
        return 0;
    if (c->power_rows == 0)
        c->energy_measured_kwh = NAN; /* nothing measured: absent, not 0 */
    if (c->model_rows == 0)
        c->energy_model_kwh = NAN;
    c->energy_error_pct = c->energy_measured_kwh > 0.0 && isfinite(c->energy_model_kwh)
                              ? (c->energy_model_kwh - c->energy_measured_kwh) /
                                    c->energy_measured_kwh * 100.0
                              : (double)NAN;
    c->speed_source = NULL;
    for (int k = 0; k < 3; k++)
        if (c->speed_rows[k] > most) {
            most = c->speed_rows[k];
            c->speed_source = speed_sources[k];
        }
    summary_json(p, c, js, sizeof(js));
    {
        char stored[4096];
        int k = store_session_set_start(p->o.st, c->id, time_ns(p, c->t_start_s),
                                        c->start_utc_s) != 0
                    ? -1
                    : store_session_end_stored(
                          p->o.st, c->id, time_ns(p, c->t_end_s),
                          isfinite(c->start_utc_s) ? c->start_utc_s + (c->t_end_s - c->t_start_s)
                                                   : (double)NAN,
                          js, stored, sizeof(stored));
        if (k < 0)
            rc = -1;
        /* published as stored: a truncated session's summary is its rows', with the message's
         * identity added (it was the pipeline's full-length one) */
        if (k == 1) {
            struct jbuf b;
            size_t n = strlen(stored);
            if (n > 1 && stored[n - 1] == '}') {
                stored[n - 1] = '\0';
                snprintf(js, sizeof(js), "%s", stored);
                jb_init(&b, js + strlen(js), sizeof(js) - strlen(js));
                b.first[0] = 0; /* members after the stored ones */
                jb_int(&b, "seq", p->seq);
                jb_num(&b, "ts",
                       isfinite(c->start_utc_s) ? c->start_utc_s + (c->t_end_s - c->t_start_s)
                                                : c->t_end_s,
                       3);
                if (strlen(js) + 2 <= sizeof(js))
                    strcat(js, "}");
            }
        }
    }
    p->seq++;
    if (p->o.pub) {
        char t[64];
        snprintf(t, sizeof(t), "session/%lld/summary", (long long)c->id);
        publish_reliable(p->o.pub, t, js, 0);
    }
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
    double t = (double)r->smp.mono_ns / 1e9, est = r->mdl.soc_measured_current_pct;

    if (c->samples == 0) /* the step before a session's first row is not the session's */
        r->dx_m = r->de_meas_kwh = r->de_model_kwh = 0.0;
    c->distance_km += r->dx_m / 1000.0;
    if (isfinite(r->smp.power_kw)) {
        if (c->power_rows++ == 0)
            c->energy_measured_kwh = 0.0;
        c->energy_measured_kwh += r->de_meas_kwh;
        r->smp.energy_kwh = c->energy_measured_kwh;
    } else
        r->smp.energy_kwh = NAN; /* no power: no energy in this row (absent, not the sum) */
    if (isfinite(r->mdl.power_kw)) {
        c->model_rows++;
        c->energy_model_kwh += r->de_model_kwh;
        r->mdl.energy_kwh = c->energy_model_kwh;
    }
    if (c->distance_km > 1.0 && c->energy_measured_kwh > 0.0) /* range from consumption so far */
        r->mdl.range_km = r->soc_pct / 100.0 * ev_pack_energy_kwh(&p->o.veh->pack) /
                          (c->energy_measured_kwh / c->distance_km);
    if (isnan(c->start_utc_s) && isfinite(r->smp.utc_s))
        c->start_utc_s = r->smp.utc_s - (t - c->t_start_s);
    c->t_end_s = t;
    /* SOC: the car's own from its first bus reading in the session on, else the estimate */
    if (isfinite(r->smp.soc_pct)) {
        if (!c->soc_source || strcmp(c->soc_source, "bus") != 0)
            c->soc_start_pct = r->smp.soc_pct;
        c->soc_source = "bus";
        c->soc_end_pct = r->smp.soc_pct;
    } else if (isfinite(est) && (!c->soc_source || strcmp(c->soc_source, "current") == 0)) {
        if (!c->soc_source)
            c->soc_start_pct = est;
        c->soc_source = "current";
        c->soc_end_pct = est;
    }
    if (isfinite(est)) {
        if (isnan(c->soc_estimate_start_pct))
            c->soc_estimate_start_pct = est;
        c->soc_estimate_end_pct = est;
    }
    if (r->speed_src >= 0)
        c->speed_rows[r->speed_src]++;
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
        publish_step(p->o.pub, c, p->seq++, r);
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
    /* the vehicle's speed by precedence: the bus's own, the GPS's, the rpm through the gearing */
    const double by[3] = {vals[PIPE_BUS_SPEED], vals[PIPE_SPEED], vals[PIPE_RPM] * k_rpm};
    double v_meas = NAN, theta, p_meas, i_meas, wind_from = NAN, wind_speed = NAN;

    memset(r, 0, sizeof(*r));
    r->speed_src = -1;
    for (int k = 0; k < 3 && r->speed_src < 0; k++)
        if (isfinite(by[k])) {
            v_meas = by[k];
            r->speed_src = k;
        }
    /* the step since the last row, by the trapezoid rule; none after a gap (nothing is made
     * up across it; commit leaves out a session's first step, which lies before it) */
    r->dx_m = isfinite(v_meas) && isfinite(p->v_prev) ? 0.5 * (v_meas + p->v_prev) * p->period_s
                                                      : 0.0;
    p->x_m += r->dx_m;
    p->v_prev = v_meas;
    r->smp = (struct store_sample){
        .mono_ns = time_ns(p, tg),
        .utc_s = isfinite(vals[PIPE_UTC])     ? vals[PIPE_UTC]
                 : isfinite(p->utc_offset_s) ? tg + p->utc_offset_s
                                             : (double)NAN,
        .speed_mps = v_meas,
        .lat = vals[PIPE_LAT],
        .lon = vals[PIPE_LON],
        .elevation_m = vals[PIPE_ALT],
        .grade = NAN,
        .heading_deg = vals[PIPE_COURSE],
        .wind_u_mps = NAN,
        .wind_v_mps = NAN,
        .air_temp_c = vals[PIPE_AIR_T],
        .pressure_kpa = NAN,
        .pack_v = vals[PIPE_PACK_V],
        .pack_a = vals[PIPE_PACK_A],
        .power_kw = NAN,
        .energy_kwh = NAN,
        .soc_pct = vals[PIPE_SOC],
        .motor_rpm = vals[PIPE_RPM],
        .battery_temp_c = vals[PIPE_BATT_T],
        .bus_speed_mps = vals[PIPE_BUS_SPEED],
        .aux_kw = vals[PIPE_AUX],
        .motor_current_a = vals[PIPE_MOTOR_A],
        .motor_voltage_v = vals[PIPE_MOTOR_V],
        .motor_temp_c = vals[PIPE_MOTOR_T],
        .controller_temp_c = vals[PIPE_CTRL_T],
        .throttle_pct = vals[PIPE_THROTTLE],
        .regen = vals[PIPE_REGEN],
        .brake = vals[PIPE_BRAKE],
        .reverse = vals[PIPE_REVERSE],
        .fault = vals[PIPE_FAULT],
    };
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
    /* measured energy like the distance: the trapezoid over the step since the last row, the
     * same interval as the model's step energy, so that a session's rows sum to its summary */
    r->de_meas_kwh = isfinite(p_meas) && isfinite(p->p_prev_w)
                         ? 0.5 * (p_meas + p->p_prev_w) * p->period_s / 3.6e6
                         : 0.0;
    p->p_prev_w = p_meas;
    /* the bus's first SOC: the estimate and the model's battery start from the car's own
     * figure, not the profile's initial_soc_pct */
    if (isfinite(vals[PIPE_SOC]) && !p->soc_anchored) {
        double f = vals[PIPE_SOC] / 100.0;
        p->soc_anchored = 1;
        p->cr_meas_ah = (1.0 - f) * p->c_total_ah;
        p->s.soc = f;
        p->s.cr_ah = (1.0 - f) * p->d.c_total_ah;
    }
    /* shadow mode: the model on the measured speed, grade and wind; a measured accessory
     * load (aux_kw) in place of the profile's, as the loop does (model/loop_obs.c), and the
     * air's density from its measured temperature */
    r->mdl = (struct store_model){r->smp.mono_ns, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
    if (isfinite(v_meas)) {
        struct ev_step_out out;
        p->in.v_target_mps = v_meas;
        p->in.theta_rad = theta;
        p->in.wind_mps = isfinite(wind_speed) ? wind_speed : veh->env.wind_mps;
        p->in.wind_angle_rad = isfinite(wind_from) ? wind_from + EV_PI
                                                   : veh->env.wind_angle_deg * EV_PI / 180.0;
        p->in.accessory_w = isfinite(vals[PIPE_AUX])
                                ? vals[PIPE_AUX] * 1000.0 + veh->accessory_extra_w
                                : veh->accessory_w;
        p->in.air_density_kg_m3 = isfinite(vals[PIPE_AIR_T])
                                      ? ev_air_density_kg_m3(vals[PIPE_AIR_T], 101.325)
                                      : veh->env.air_density_kg_m3;
        ev_step(veh, &p->d, &p->s, &p->in, &out);
        r->de_model_kwh = out.p_batt_w * p->period_s / 3.6e6;
        r->mdl.power_kw = out.p_batt_w / 1000.0;
        r->mdl.current_a = out.i_batt_a;
        r->mdl.soc_pct = p->s.soc * 100.0;
    }
    if (isfinite(i_meas)) {
        p->current_seen = 1;
        p->cr_meas_ah += ev_pack_dcr_ah(&veh->pack, veh->battery_model, i_meas, p->period_s);
    }
    /* the ch. 3 estimate exists once a current has been measured: without one it would be
     * the profile's initial SOC, said as if it were measured */
    r->mdl.soc_measured_current_pct =
        p->current_seen ? 100.0 * (1.0 - p->cr_meas_ah / p->c_total_ah) : (double)NAN;
    r->soc_pct = isfinite(r->smp.soc_pct) ? r->smp.soc_pct : r->mdl.soc_measured_current_pct;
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
    p->period_ns = fabs(p->period_s * 1e9 - nearbyint(p->period_s * 1e9)) < 1e-3
                       ? (int64_t)llround(p->period_s * 1e9)
                       : 0;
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
    p->p_prev_w = NAN;
    p->utc_offset_s = NAN;
    p->snapshot_every = (long)llround(o->grid_hz / (o->snapshot_hz > 0.0 ? o->snapshot_hz : 1.0));
    if (p->snapshot_every < 1)
        p->snapshot_every = 1;
    p->gps_up = -1;
    p->speed_src = -1;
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
    if (isfinite(value) && !pipeline_value_ok(ch, value)) {
        pipeline_refuse(p, limits[ch].col, 1);
        return -1;
    }
    if (ch == PIPE_SOC && !p->soc_awake) {
        if (value == 0.0)
            return 0; /* a BMS before it wakes: not a reading */
        p->soc_awake = 1;
    }
    return align_push(p->al, (int)ch, t_s, value);
}

void pipeline_refuse(struct pipeline *p, const char *what, int64_t n)
{
    refused_add(&p->refused, what, n);
    if (p->cur.id > 0)
        refused_add(&p->cur.refused, what, n);
}

const char *pipeline_speed_source(const struct pipeline *p)
{
    return p->speed_src >= 0 ? speed_sources[p->speed_src] : NULL;
}

const struct pipeline_refused *pipeline_refusals(const struct pipeline *p)
{
    return &p->refused;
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
        p->speed_src = r.speed_src;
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
    store_add_event(p->o.st, p->cur.id, time_ns(p, t_s), utc_s, name, detail);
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
