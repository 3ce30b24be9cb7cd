/* dconf: evtelemd.conf. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dconf.h"
#include "fileio.h"
#include "ini.h"

struct ctx {
    struct dconf *c;
    const char *path;
    char *err;
    size_t len;
};

static int fail(struct ctx *x, int line, const char *sec, const char *key, const char *why)
{
    snprintf(x->err, x->len, "%s:%d: [%s] %s: %s", x->path, line, sec, key, why);
    return 1;
}

static int num(struct ctx *x, int line, const char *sec, const char *key, const char *v,
               double lo, double hi, double *out)
{
    char *end, why[96];
    double d = strtod(v, &end);
    if (end == v || *end || !isfinite(d) || d < lo || d > hi) {
        snprintf(why, sizeof(why), "'%.30s' is not a number from %g to %g", v, lo, hi);
        return fail(x, line, sec, key, why);
    }
    *out = d;
    return 0;
}

static int str(struct ctx *x, int line, const char *sec, const char *key, const char *v,
               char *dst, size_t cap)
{
    if (strlen(v) >= cap)
        return fail(x, line, sec, key, "too long");
    snprintf(dst, cap, "%s", v);
    return 0;
}

static int yesno(struct ctx *x, int line, const char *sec, const char *key, const char *v, int *out)
{
    if (!strcmp(v, "yes") || !strcmp(v, "true") || !strcmp(v, "1"))
        *out = 1;
    else if (!strcmp(v, "no") || !strcmp(v, "false") || !strcmp(v, "0"))
        *out = 0;
    else
        return fail(x, line, sec, key, "yes or no");
    return 0;
}

static int on_key(void *vctx, int line, const char *sec, const char *key, const char *v)
{
    struct ctx *x = vctx;
    struct dconf *c = x->c;
    double d;

#define IS(s, k) (!strcmp(sec, s) && !strcmp(key, k))
    if (IS("daemon", "database"))
        return str(x, line, sec, key, v, c->database, sizeof(c->database));
    if (IS("daemon", "vehicle"))
        return str(x, line, sec, key, v, c->vehicle, sizeof(c->vehicle));
    if (IS("daemon", "vehicle_id")) {
        if (!*v || strpbrk(v, "#+/\"\\ "))
            return fail(x, line, sec, key, "a name without # + / \" \\ or spaces");
        return str(x, line, sec, key, v, c->vehicle_id, sizeof(c->vehicle_id));
    }
    if (IS("daemon", "grid_hz"))
        return num(x, line, sec, key, v, 1, 100, &c->grid_hz);
    if (IS("daemon", "max_wait_ms")) {
        if (num(x, line, sec, key, v, 0, 5000, &d))
            return 1;
        c->max_wait_s = d / 1000.0;
        return 0;
    }
    if (IS("daemon", "quota_mb"))
        return num(x, line, sec, key, v, 0, 1e7, &c->quota_mb);
    if (IS("session", "start_after_s"))
        return num(x, line, sec, key, v, 0, 10, &c->start_after_s);
    if (IS("session", "stop_after_s"))
        return num(x, line, sec, key, v, 1, 3600, &c->stop_after_s);
    if (IS("session", "active_speed_mps"))
        return num(x, line, sec, key, v, 0.01, 10, &c->active_speed_mps);
    if (IS("can", "interfaces")) {
        char buf[256], *save = NULL, *tok;
        if (strlen(v) >= sizeof(buf))
            return fail(x, line, sec, key, "too long");
        snprintf(buf, sizeof(buf), "%s", v);
        c->n_can = 0;
        for (tok = strtok_r(buf, " ,\t", &save); tok; tok = strtok_r(NULL, " ,\t", &save)) {
            if (c->n_can == DCONF_MAX_CAN || strlen(tok) >= sizeof(c->can_if[0]))
                return fail(x, line, sec, key, "at most 8 interface names of 15 characters");
            snprintf(c->can_if[c->n_can++], sizeof(c->can_if[0]), "%s", tok);
        }
        return 0;
    }
    if (IS("can", "rcvbuf_kb")) {
        if (num(x, line, sec, key, v, 0, 65536, &d))
            return 1;
        c->rcvbuf_kb = (int)d;
        return 0;
    }
    if (IS("can", "dbc"))
        return str(x, line, sec, key, v, c->dbc, sizeof(c->dbc));
    if (IS("can", "signal_map"))
        return str(x, line, sec, key, v, c->signal_map, sizeof(c->signal_map));
    if (IS("obd", "mode")) {
        if (!strcmp(v, "off"))
            c->obd.mode = OBDPOLL_OFF;
        else if (!strcmp(v, "poll"))
            c->obd.mode = OBDPOLL_POLL;
        else if (!strcmp(v, "passive"))
            c->obd.mode = OBDPOLL_PASSIVE;
        else
            return fail(x, line, sec, key, "off, poll or passive");
        c->obd_line = line;
        return 0;
    }
    if (IS("obd", "interface")) {
        if (!*v || strlen(v) >= sizeof(c->obd_if) || strpbrk(v, " \t,"))
            return fail(x, line, sec, key, "one interface name of at most 15 characters");
        return str(x, line, sec, key, v, c->obd_if, sizeof(c->obd_if));
    }
    if (IS("obd", "pids")) {
        char why[160];
        if (obdpoll_parse_pids(&c->obd, v, why, sizeof(why)) != 0)
            return fail(x, line, sec, key, why);
        return 0;
    }
    if (IS("obd", "request_id")) {
        /* hex, with or without 0x; 29-bit when over 7FF or written with 8 digits */
        const char *h = (v[0] == '0' && (v[1] == 'x' || v[1] == 'X')) ? v + 2 : v;
        char *end;
        unsigned long id = strtoul(h, &end, 16);
        if (end == h || *end || strspn(h, "0123456789abcdefABCDEF") != strlen(h) ||
            id > 0x1FFFFFFF)
            return fail(x, line, sec, key, "a hex CAN id: 7DF, 7E0..7E7, or 29-bit 18DB33F1");
        c->obd.request_id = (uint32_t)id;
        c->obd.request_extended = id > 0x7FF || strlen(h) == 8;
        return 0;
    }
    if (IS("obd", "timeout_ms")) {
        if (num(x, line, sec, key, v, 10, 5000, &d))
            return 1;
        c->obd.timeout_s = d / 1000.0;
        return 0;
    }
    if (IS("obd", "backoff_max_s"))
        return num(x, line, sec, key, v, 1, 3600, &c->obd.backoff_max_s);
    if (IS("obd", "yield_s"))
        return num(x, line, sec, key, v, 0, 3600, &c->obd.yield_s);
    if (IS("gpsd", "enabled"))
        return yesno(x, line, sec, key, v, &c->gpsd_enabled);
    if (IS("gpsd", "host"))
        return str(x, line, sec, key, v, c->gpsd_host, sizeof(c->gpsd_host));
    if (IS("gpsd", "port")) {
        if (num(x, line, sec, key, v, 1, 65535, &d))
            return 1;
        snprintf(c->gpsd_port, sizeof(c->gpsd_port), "%d", (int)d);
        return 0;
    }
    if (IS("serial", "path"))
        return str(x, line, sec, key, v, c->serial_path, sizeof(c->serial_path));
    if (IS("serial", "baud")) {
        static const int ok[] = {4800, 9600, 19200, 38400, 57600, 115200};
        if (num(x, line, sec, key, v, 0, 1e6, &d))
            return 1;
        for (size_t i = 0; i < sizeof(ok) / sizeof(ok[0]); i++)
            if ((int)d == ok[i] && d == (double)ok[i]) {
                c->serial_baud = ok[i];
                return 0;
            }
        return fail(x, line, sec, key, "4800, 9600, 19200, 38400, 57600 or 115200");
    }
    if (IS("mqtt", "host"))
        return str(x, line, sec, key, v, c->mqtt_host, sizeof(c->mqtt_host));
    if (IS("mqtt", "port")) {
        if (num(x, line, sec, key, v, 1, 65535, &d))
            return 1;
        c->mqtt_port = (int)d;
        return 0;
    }
    if (IS("mqtt", "topic_root")) {
        if (!*v || strpbrk(v, "#+\"\\"))
            return fail(x, line, sec, key, "a topic without # + \" \\");
        return str(x, line, sec, key, v, c->topic_root, sizeof(c->topic_root));
    }
    if (IS("mqtt", "username"))
        return str(x, line, sec, key, v, c->mqtt_user, sizeof(c->mqtt_user));
    if (IS("mqtt", "password"))
        return str(x, line, sec, key, v, c->mqtt_password, sizeof(c->mqtt_password));
    if (IS("mqtt", "cafile"))
        return str(x, line, sec, key, v, c->mqtt_cafile, sizeof(c->mqtt_cafile));
    if (IS("mqtt", "keepalive_s")) {
        if (num(x, line, sec, key, v, 5, 3600, &d))
            return 1;
        c->mqtt_keepalive_s = (int)d;
        return 0;
    }
    if (IS("mqtt", "snapshot_hz")) {
        c->snapshot_line = line;
        return num(x, line, sec, key, v, 0.01, 100, &c->snapshot_hz);
    }
    if (IS("mqtt", "outbox_max")) {
        if (num(x, line, sec, key, v, 100, 1e8, &d))
            return 1;
        c->outbox_max = (long)d;
        return 0;
    }
    if (IS("mqtt", "ha_discovery")) {
        if (strpbrk(v, "#+"))
            return fail(x, line, sec, key, "a topic prefix without wildcards (empty = off)");
        return str(x, line, sec, key, v, c->ha_prefix, sizeof(c->ha_prefix));
    }
    if (IS("record", "dir"))
        return str(x, line, sec, key, v, c->record_dir, sizeof(c->record_dir));
    if (IS("residual", "interval_s"))
        return num(x, line, sec, key, v, 0, 86400, &c->residual_interval_s);
    if (IS("residual", "min_session_s"))
        return num(x, line, sec, key, v, 120, 86400, &c->residual_min_s);
#undef IS
    if (!strcmp(sec, "set")) {
        size_t n = strlen(key) + strlen(v) + 2;
        if (c->n_sets == DCONF_MAX_SETS || !(c->sets[c->n_sets] = malloc(n)))
            return fail(x, line, sec, key, "too many overrides");
        snprintf(c->sets[c->n_sets++], n, "%s=%s", key, v);
        return 0;
    }
    return fail(x, line, sec, key,
                strcmp(sec, "daemon") && strcmp(sec, "session") && strcmp(sec, "can") &&
                        strcmp(sec, "gpsd") && strcmp(sec, "serial") && strcmp(sec, "mqtt") &&
                        strcmp(sec, "residual") && strcmp(sec, "record") && strcmp(sec, "obd")
                    ? "unknown section"
                    : "unknown key");
}

int dconf_load(struct dconf *c, const char *path, char *err, size_t len)
{
    struct ctx x = {c, path, err, len};
    size_t n;
    char *text;
    int bad = 0, rc;

    memset(c, 0, sizeof(*c));
    snprintf(c->database, sizeof(c->database), "/var/lib/evtelem/evtelem.db");
    snprintf(c->vehicle, sizeof(c->vehicle), "vw-beetle");
    snprintf(c->vehicle_id, sizeof(c->vehicle_id), "car");
    c->grid_hz = 10.0;
    c->max_wait_s = 0.05;
    c->start_after_s = 3.0;
    c->stop_after_s = 300.0;
    c->active_speed_mps = 0.5;
    c->rcvbuf_kb = 1024;
    c->gpsd_enabled = 1;
    snprintf(c->gpsd_host, sizeof(c->gpsd_host), "localhost");
    snprintf(c->gpsd_port, sizeof(c->gpsd_port), "2947");
    c->serial_baud = 4800;
    c->mqtt_port = 1883;
    c->mqtt_keepalive_s = 30;
    c->outbox_max = 100000;
    c->snapshot_hz = 1.0;
    c->residual_interval_s = 300.0;
    c->residual_min_s = 600.0;
    obdpoll_cfg_default(&c->obd);
    text = fileio_read(path, (size_t)1 << 20, &n);
    if (!text) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    rc = ini_parse(text, n, on_key, &x, &bad);
    free(text);
    if (rc == -1)
        snprintf(err, len, "%s:%d: not a section, key = value, or comment", path, bad);
    if (rc == 0 && c->obd.mode != OBDPOLL_OFF) {
        int k = 0;
        if (!c->obd_if[0] && c->n_can > 0)
            snprintf(c->obd_if, sizeof(c->obd_if), "%s", c->can_if[0]);
        while (k < c->n_can && strcmp(c->can_if[k], c->obd_if) != 0)
            k++;
        if (k == c->n_can) {
            snprintf(err, len, "%s:%d: [obd] interface: '%s' is not one of [can] interfaces", path,
                     c->obd_line, c->obd_if);
            rc = 1;
        } else if (c->obd.mode == OBDPOLL_POLL && c->obd.n_pids == 0) {
            snprintf(err, len, "%s:%d: [obd] mode = poll needs pids (e.g. pids = 0C:10 0D:5)",
                     path, c->obd_line);
            rc = 1;
        }
    }
    if (rc == 0 && c->snapshot_hz > c->grid_hz) {
        snprintf(err, len, "%s:%d: [mqtt] snapshot_hz: %g is more than [daemon] grid_hz %g", path,
                 c->snapshot_line, c->snapshot_hz, c->grid_hz);
        rc = 1;
    }
    if (rc != 0) {
        dconf_free(c);
        return -1;
    }
    return 0;
}

void dconf_free(struct dconf *c)
{
    for (int i = 0; i < c->n_sets; i++)
        free(c->sets[i]);
    c->n_sets = 0;
}
