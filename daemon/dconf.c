/* dconf: evtelemd.conf through one table of keys (Redis's config.c habit). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dconf.h"
#include "fileio.h"
#include "ini.h"
#include "publish.h"

enum kind {
    K_STR,  /* a string of at most size - 1 bytes; fn, when set, checks it first */
    K_NUM,  /* a double in [lo, hi] (the file's unit), stored times scale */
    K_INT,  /* the same, stored as int (truncated) */
    K_LONG, /* the same, stored as long */
    K_BOOL, /* yes/true/1 or no/false/0, stored as int */
    K_FN,   /* parsed and stored by fn (lists, enumerations, hex ids) */
};

enum apply { RESTART, SIGHUP }; /* SIGHUP: the key is in struct dconf_sources */

struct dconf_key;
/* Checks (K_STR) or parses and stores (K_FN) v for k. Returns 0, or -1 with the reason. */
typedef int key_fn(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                   size_t len);

struct dconf_key {
    const char *sec, *key;
    enum kind kind;
    double lo, hi;
    const char *def;  /* the default as it would be written in the file; NULL: none (zero) */
    double scale;     /* file unit to field unit: max_wait_ms is stored in s (0.001) */
    enum apply apply;
    size_t off, size; /* the field in struct dconf */
    key_fn *fn;
};

#define F(field) offsetof(struct dconf, field), sizeof(((struct dconf *)0)->field)

static key_fn check_name, check_topic, check_prefix, check_ifname, check_nonempty;
static key_fn parse_ifaces, parse_mode, parse_pids, parse_reqid, parse_port, parse_baud;

/* Every key, once. docs/evtelemd.conf.md and evtelemd.conf(5) say the same (tests/man/check.sh
 * reads the section and key of each line below). */
static const struct dconf_key keys[] = {
    /* section, key, kind, lo, hi, default, scale, applied, field, parser or check */
    {"daemon", "database", K_STR, 0, 0, "/var/lib/evtelem/evtelem.db", 1, RESTART,
     F(database), check_nonempty},
    {"daemon", "vehicle", K_STR, 0, 0, "vw-beetle", 1, RESTART, F(vehicle), check_nonempty},
    {"daemon", "vehicle_id", K_STR, 0, 0, "car", 1, RESTART, F(vehicle_id), check_name},
    {"daemon", "grid_hz", K_NUM, 1, 100, "10", 1, RESTART, F(grid_hz), NULL},
    {"daemon", "max_wait_ms", K_NUM, 0, 5000, "1500", 1e-3, RESTART, F(max_wait_s), NULL},
    {"daemon", "quota_mb", K_NUM, 0, 1e7, "0", 1, RESTART, F(quota_mb), NULL},
    {"session", "start_after_s", K_NUM, 0, 10, "3", 1, RESTART, F(start_after_s), NULL},
    {"session", "stop_after_s", K_NUM, 1, 3600, "300", 1, RESTART, F(stop_after_s), NULL},
    {"session", "active_speed_mps", K_NUM, 0.01, 10, "0.5", 1, RESTART, F(active_speed_mps), NULL},
    {"can", "interfaces", K_FN, 0, 0, NULL, 1, SIGHUP, F(src.can_if), parse_ifaces},
    {"can", "rcvbuf_kb", K_INT, 0, 65536, "1024", 1, SIGHUP, F(src.rcvbuf_kb), NULL},
    {"can", "dbc", K_STR, 0, 0, NULL, 1, RESTART, F(dbc), NULL},
    {"can", "signal_map", K_STR, 0, 0, NULL, 1, RESTART, F(signal_map), NULL},
    {"obd", "mode", K_FN, 0, 0, "off", 1, SIGHUP, F(src.obd.mode), parse_mode},
    {"obd", "interface", K_STR, 0, 0, NULL, 1, SIGHUP, F(src.obd_if), check_ifname},
    {"obd", "pids", K_FN, 0, 0, NULL, 1, SIGHUP, F(src.obd.pid), parse_pids},
    {"obd", "request_id", K_FN, 0, 0, "7DF", 1, SIGHUP, F(src.obd.request_id), parse_reqid},
    {"obd", "timeout_ms", K_NUM, 10, 5000, "100", 1e-3, SIGHUP, F(src.obd.timeout_s), NULL},
    {"obd", "backoff_max_s", K_NUM, 1, 3600, "30", 1, SIGHUP, F(src.obd.backoff_max_s), NULL},
    {"obd", "yield_s", K_NUM, 0, 3600, "5", 1, SIGHUP, F(src.obd.yield_s), NULL},
    {"gpsd", "enabled", K_BOOL, 0, 0, "yes", 1, SIGHUP, F(src.gpsd_enabled), NULL},
    {"gpsd", "host", K_STR, 0, 0, "localhost", 1, SIGHUP, F(src.gpsd_host), NULL},
    {"gpsd", "port", K_FN, 1, 65535, "2947", 1, SIGHUP, F(src.gpsd_port), parse_port},
    {"serial", "path", K_STR, 0, 0, NULL, 1, SIGHUP, F(src.serial_path), NULL},
    {"serial", "baud", K_FN, 0, 1e6, "4800", 1, SIGHUP, F(src.serial_baud), parse_baud},
    {"mqtt", "host", K_STR, 0, 0, NULL, 1, RESTART, F(mqtt_host), NULL},
    {"mqtt", "port", K_INT, 1, 65535, "1883", 1, RESTART, F(mqtt_port), NULL},
    {"mqtt", "topic_root", K_STR, 0, 0, NULL, 1, RESTART, F(topic_root), check_topic},
    {"mqtt", "username", K_STR, 0, 0, NULL, 1, RESTART, F(mqtt_user), NULL},
    {"mqtt", "password", K_STR, 0, 0, NULL, 1, RESTART, F(mqtt_password), NULL},
    {"mqtt", "cafile", K_STR, 0, 0, NULL, 1, RESTART, F(mqtt_cafile), NULL},
    {"mqtt", "keepalive_s", K_INT, 5, 3600, "30", 1, RESTART, F(mqtt_keepalive_s), NULL},
    {"mqtt", "snapshot_hz", K_NUM, 0.01, 100, "1", 1, RESTART, F(snapshot_hz), NULL},
    {"mqtt", "outbox_max", K_LONG, 100, 1e8, "100000", 1, RESTART, F(outbox_max), NULL},
    {"mqtt", "ha_discovery", K_STR, 0, 0, NULL, 1, RESTART, F(ha_prefix), check_prefix},
    {"record", "dir", K_STR, 0, 0, NULL, 1, RESTART, F(record_dir), NULL},
    {"record", "compress", K_BOOL, 0, 0, "no", 1, RESTART, F(record_compress), NULL},
    {"record", "frames", K_BOOL, 0, 0, "no", 1, RESTART, F(record_frames), NULL},
    {"residual", "interval_s", K_NUM, 0, 86400, "300", 1, RESTART, F(residual_interval_s), NULL},
    {"residual", "min_session_s", K_NUM, 120, 86400, "600", 1, RESTART, F(residual_min_s), NULL},
    {"residual", "window_s", K_NUM, 0, 604800, "3600", 1, RESTART, F(residual_window_s), NULL},
};

#define N_KEYS (sizeof(keys) / sizeof(keys[0]))

static void *field(struct dconf *c, const struct dconf_key *k)
{
    return (char *)c + k->off;
}

static const struct dconf_key *find(const char *sec, const char *key)
{
    for (size_t i = 0; i < N_KEYS; i++)
        if (!strcmp(keys[i].sec, sec) && !strcmp(keys[i].key, key))
            return &keys[i];
    return NULL;
}

/* --- the checks and parsers of the keys that are more than a string or a number ---------- */

static int num(const struct dconf_key *k, const char *v, double *out, char *why, size_t len)
{
    char *end;
    double d = strtod(v, &end);
    if (end == v || *end || !isfinite(d) || d < k->lo || d > k->hi) {
        snprintf(why, len, "'%.30s' is not a number from %g to %g", v, k->lo, k->hi);
        return -1;
    }
    *out = d;
    return 0;
}

/* The same, a whole number (a port of 1883.5 is a mistake, not 1883). */
static int whole(const struct dconf_key *k, const char *v, double *out, char *why, size_t len)
{
    if (num(k, v, out, why, len) != 0)
        return -1;
    if (*out != floor(*out)) {
        snprintf(why, len, "'%.30s' is not a whole number from %g to %g", v, k->lo, k->hi);
        return -1;
    }
    return 0;
}

static int check_nonempty(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                          size_t len)
{
    (void)c, (void)k;
    if (!*v) {
        snprintf(why, len, "empty (leave the key out for the default)");
        return -1;
    }
    return 0;
}

static int check_name(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                      size_t len)
{
    char root[200];
    (void)c, (void)k;
    snprintf(root, sizeof(root), "evtelem/%.150s", v); /* the default topic root */
    if (!*v || strpbrk(v, "#+/\"\\ ")) {
        snprintf(why, len, "a name without # + / \" \\ or spaces");
        return -1;
    }
    return publish_topic_check(root, NULL, why, len);
}

static int check_topic(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                       size_t len)
{
    (void)c, (void)k;
    if (!*v || strpbrk(v, "#+\"\\")) {
        snprintf(why, len, "a topic without # + \" \\");
        return -1;
    }
    return publish_topic_check(v, NULL, why, len);
}

static int check_prefix(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                        size_t len)
{
    (void)c, (void)k;
    if (strpbrk(v, "#+")) {
        snprintf(why, len, "a topic prefix without wildcards (empty = off)");
        return -1;
    }
    return *v ? publish_topic_check(v, NULL, why, len) : 0;
}

static int check_ifname(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                        size_t len)
{
    (void)c;
    if (!*v || strlen(v) >= k->size || strpbrk(v, " \t,")) {
        snprintf(why, len, "one interface name of at most 15 characters");
        return -1;
    }
    return 0;
}

static int parse_ifaces(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                        size_t len)
{
    char buf[256], *save = NULL, *tok;
    (void)k;
    if (strlen(v) >= sizeof(buf)) {
        snprintf(why, len, "too long");
        return -1;
    }
    snprintf(buf, sizeof(buf), "%s", v);
    c->src.n_can = 0;
    for (tok = strtok_r(buf, " ,\t", &save); tok; tok = strtok_r(NULL, " ,\t", &save)) {
        if (c->src.n_can == DCONF_MAX_CAN || strlen(tok) >= sizeof(c->src.can_if[0])) {
            snprintf(why, len, "at most 8 interface names of 15 characters");
            return -1;
        }
        snprintf(c->src.can_if[c->src.n_can++], sizeof(c->src.can_if[0]), "%s", tok);
    }
    return 0;
}

static int parse_mode(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                      size_t len)
{
    static const char *const names[] = {[OBDPOLL_OFF] = "off", [OBDPOLL_POLL] = "poll",
                                        [OBDPOLL_PASSIVE] = "passive"};
    (void)k;
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++)
        if (!strcmp(v, names[i])) {
            c->src.obd.mode = (enum obdpoll_mode)i;
            return 0;
        }
    snprintf(why, len, "off, poll or passive");
    return -1;
}

static int parse_pids(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                      size_t len)
{
    (void)k;
    return obdpoll_parse_pids(&c->src.obd, v, why, len) == 0 ? 0 : -1;
}

/* hex, with or without 0x; 29-bit when over 7FF or written with 8 digits */
static int parse_reqid(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                       size_t len)
{
    const char *h = (v[0] == '0' && (v[1] == 'x' || v[1] == 'X')) ? v + 2 : v;
    char *end;
    unsigned long id = strtoul(h, &end, 16);
    (void)k;
    if (end == h || *end || strspn(h, "0123456789abcdefABCDEF") != strlen(h) || id > 0x1FFFFFFF) {
        snprintf(why, len, "a hex CAN id: 7DF, 7E0..7E7, or 29-bit 18DB33F1");
        return -1;
    }
    c->src.obd.request_id = (uint32_t)id;
    c->src.obd.request_extended = id > 0x7FF || strlen(h) == 8;
    return 0;
}

/* a number, kept as the service string libgps takes */
static int parse_port(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                      size_t len)
{
    double d;
    if (whole(k, v, &d, why, len) != 0)
        return -1;
    snprintf(field(c, k), k->size, "%d", (int)d);
    return 0;
}

static int parse_baud(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                      size_t len)
{
    static const int ok[] = {4800, 9600, 19200, 38400, 57600, 115200};
    double d;
    if (num(k, v, &d, why, len) != 0)
        return -1;
    for (size_t i = 0; i < sizeof(ok) / sizeof(ok[0]); i++)
        if ((int)d == ok[i] && d == (double)ok[i]) {
            c->src.serial_baud = ok[i];
            return 0;
        }
    snprintf(why, len, "4800, 9600, 19200, 38400, 57600 or 115200");
    return -1;
}

/* --- one key ------------------------------------------------------------------------------ */

/* Stores v into k's field. Returns 0, or -1 with the reason in why. */
static int set_key(struct dconf *c, const struct dconf_key *k, const char *v, char *why,
                   size_t len)
{
    void *f = field(c, k);
    double d;

    switch (k->kind) {
    case K_STR:
        if (k->fn && k->fn(c, k, v, why, len) != 0)
            return -1;
        if (strlen(v) >= k->size) {
            snprintf(why, len, "too long");
            return -1;
        }
        snprintf(f, k->size, "%s", v);
        return 0;
    case K_NUM:
    case K_INT:
    case K_LONG:
        if ((k->kind == K_NUM ? num : whole)(k, v, &d, why, len) != 0)
            return -1;
        if (k->kind == K_NUM)
            *(double *)f = d * k->scale;
        else if (k->kind == K_INT)
            *(int *)f = (int)(d * k->scale);
        else
            *(long *)f = (long)(d * k->scale);
        return 0;
    case K_BOOL:
        if (!strcmp(v, "yes") || !strcmp(v, "true") || !strcmp(v, "1"))
            *(int *)f = 1;
        else if (!strcmp(v, "no") || !strcmp(v, "false") || !strcmp(v, "0"))
            *(int *)f = 0;
        else {
            snprintf(why, len, "yes or no");
            return -1;
        }
        return 0;
    case K_FN:
        return k->fn(c, k, v, why, len);
    }
    return -1;
}

/* --- the file ----------------------------------------------------------------------------- */

struct ctx {
    struct dconf *c;
    const char *path;
    char *err;
    size_t len;
    int line[N_KEYS]; /* where each key was set (0: the default), for the cross-key checks */
    int set_line[DCONF_MAX_SETS]; /* where each [set] override was given */
};

static int key_error(struct ctx *x, int line, const char *sec, const char *key, const char *why)
{
    snprintf(x->err, x->len, "%s:%d: [%s] %s: %s", x->path, line, sec, key, why);
    return 1;
}

static int on_key(void *vctx, int line, const char *sec, const char *key, const char *v)
{
    struct ctx *x = vctx;
    struct dconf *c = x->c;
    const struct dconf_key *k = find(sec, key);
    char why[200];

    if (k) {
        /* a key given twice: which one was meant is not ours to guess */
        if (x->line[k - keys]) {
            snprintf(why, sizeof(why), "given again (first on line %d)", x->line[k - keys]);
            return key_error(x, line, sec, key, why);
        }
        if (set_key(c, k, v, why, sizeof(why)) != 0)
            return key_error(x, line, sec, key, why);
        x->line[k - keys] = line;
        return 0;
    }
    if (!strcmp(sec, "set")) {
        size_t n = strlen(key) + strlen(v) + 2, kl = strlen(key);
        for (int i = 0; i < c->n_sets; i++)
            if (!strncmp(c->sets[i], key, kl) && c->sets[i][kl] == '=') {
                snprintf(why, sizeof(why), "given again (first on line %d)", x->set_line[i]);
                return key_error(x, line, sec, key, why);
            }
        if (c->n_sets == DCONF_MAX_SETS || !(c->sets[c->n_sets] = malloc(n)))
            return key_error(x, line, sec, key, "too many overrides");
        x->set_line[c->n_sets] = line;
        snprintf(c->sets[c->n_sets++], n, "%s=%s", key, v);
        return 0;
    }
    for (size_t i = 0; i < N_KEYS; i++)
        if (!strcmp(keys[i].sec, sec))
            return key_error(x, line, sec, key, "unknown key");
    return key_error(x, line, sec, key, "unknown section");
}

static int line_of(const struct ctx *x, const char *sec, const char *key)
{
    return x->line[find(sec, key) - keys];
}

/* The rules between keys, once the file is read. Returns 0, or -1 with the message. */
static int cross_checks(struct ctx *x)
{
    struct dconf *c = x->c;
    struct dconf_sources *s = &c->src;

    if (s->obd.mode != OBDPOLL_OFF) {
        int k = 0;
        if (!s->obd_if[0] && s->n_can > 0)
            snprintf(s->obd_if, sizeof(s->obd_if), "%s", s->can_if[0]);
        while (k < s->n_can && strcmp(s->can_if[k], s->obd_if) != 0)
            k++;
        if (k == s->n_can) {
            snprintf(x->err, x->len, "%s:%d: [obd] interface: '%s' is not one of [can] interfaces",
                     x->path, line_of(x, "obd", "mode"), s->obd_if);
            return -1;
        }
        if (s->obd.mode == OBDPOLL_POLL && s->obd.n_pids == 0) {
            snprintf(x->err, x->len, "%s:%d: [obd] mode = poll needs pids (e.g. pids = 0C:10 0D:5)",
                     x->path, line_of(x, "obd", "mode"));
            return -1;
        }
    }
    /* without a source the daemon would record nothing (and has nothing to wait for) */
    if (s->n_can == 0 && !s->gpsd_enabled && !s->serial_path[0]) {
        int line = line_of(x, "gpsd", "enabled");
        char at[16] = "";
        if (line > 0)
            snprintf(at, sizeof(at), ":%d", line);
        snprintf(x->err, x->len,
                 "%s%s: no source: [gpsd] enabled = no, and neither [can] interfaces nor "
                 "[serial] path is set (evtelemd would record nothing)", x->path, at);
        return -1;
    }
    if (c->snapshot_hz > c->grid_hz) {
        snprintf(x->err, x->len, "%s:%d: [mqtt] snapshot_hz: %g is more than [daemon] grid_hz %g",
                 x->path, line_of(x, "mqtt", "snapshot_hz"), c->snapshot_hz, c->grid_hz);
        return -1;
    }
    return 0;
}

int dconf_load(struct dconf *c, const char *path, char *err, size_t len)
{
    struct ctx x = {c, path, err, len, {0}, {0}};
    size_t n;
    char *text, why[200];
    int bad = 0, rc;

    memset(c, 0, sizeof(*c));
    obdpoll_cfg_default(&c->src.obd); /* the fields no key sets; the keys' defaults follow */
    for (size_t i = 0; i < N_KEYS; i++)
        if (keys[i].def && set_key(c, &keys[i], keys[i].def, why, sizeof(why)) != 0) {
            snprintf(err, len, "the default of [%s] %s: %s", keys[i].sec, keys[i].key, why);
            return -1;
        }
    text = fileio_read(path, (size_t)1 << 20, &n);
    if (!text) {
        snprintf(err, len, "%s: %s%s", path, fileio_strerror(errno),
                 errno == EFBIG ? " (over 1 MiB)" : "");
        return -1;
    }
    rc = ini_parse(text, n, on_key, &x, &bad);
    free(text);
    if (rc == -1)
        snprintf(err, len, "%s:%d: not a section, key = value, or comment", path, bad);
    if (rc != 0 || cross_checks(&x) != 0) {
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

/* Appends "[sec] key" to the list in out. */
static void list_add(char *out, size_t len, size_t *used, int n, const char *sec, const char *key)
{
    if (*used < len)
        *used += (size_t)snprintf(out + *used, len - *used, "%s[%s]%s%s", n > 1 ? ", " : "", sec,
                                  key[0] ? " " : "", key);
}

int dconf_restart_keys(const struct dconf *cur, const struct dconf *next, char *out, size_t len)
{
    size_t used = 0;
    int n = 0, sets_differ = cur->n_sets != next->n_sets;

    out[0] = '\0';
    for (size_t i = 0; i < N_KEYS; i++) {
        const struct dconf_key *k = &keys[i];
        const char *a = (const char *)cur + k->off, *b = (const char *)next + k->off;
        if (k->apply == RESTART &&
            (k->kind == K_STR ? strcmp(a, b) != 0 : memcmp(a, b, k->size) != 0))
            list_add(out, len, &used, ++n, k->sec, k->key);
    }
    for (int i = 0; !sets_differ && i < cur->n_sets; i++)
        sets_differ = strcmp(cur->sets[i], next->sets[i]) != 0;
    if (sets_differ) /* the profile's overrides */
        list_add(out, len, &used, ++n, "set", "");
    return n;
}
