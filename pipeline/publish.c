/* publish: MQTT with an outbox in the archive (see publish.h). */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mosquitto.h>

#include "log.h"
#include "output.h"
#include "publish.h"

#define MAX_INFLIGHT 1024
#define BACKOFF_MIN_S 1.0
#define BACKOFF_MAX_S 30.0
#define CONNACK_WAIT_S 5.0 /* a dial without CONNACK by then is given up (a silent network) */

struct inflight {
    int mid;
    int64_t row;
};

/* The connection: DOWN (no socket; dial at next_try_s), CONNECTING (CONNECT sent, waiting for
 * CONNACK until give_up_s), UP (accepted). */
enum conn { DOWN, CONNECTING, UP };

struct publisher {
    struct mosquitto *mosq;
    char client_id[128], will[320], user[128], pass[128], cafile[512];
    int has_user;
    int fresh;                  /* mosq is new, never dialled */
    struct store *st;
    char root[256];
    char host[256];
    char ha_prefix[128], vid[64]; /* Home Assistant discovery when ha_prefix[0] */
    int port, keepalive_s, max_inflight;
    enum conn conn;
    unsigned gen;               /* bumped with every dial: the socket is a new one */
    double now_s;               /* the caller's time of the current call (callbacks use it) */
    double next_try_s, give_up_s, backoff_s;
    int64_t last_row;           /* highest outbox row handed over */
    struct inflight fl[MAX_INFLIGHT];
    int n_fl;
    int64_t done[MAX_INFLIGHT]; /* rows acknowledged (or refused for good): deleted in work */
    int n_done;
    int stall;                  /* hand-over stopped for this turn (a transient refusal) */
    int64_t outbox_max;
    char said[160];             /* the last failure logged: a retry loop says it once */
    int pub_rc_said;            /* the last publish result logged (0 = none) */
    struct publish_stats stats;
};

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void topic(const struct publisher *p, const char *sub, char *buf, size_t len)
{
    snprintf(buf, len, "%s/%s", p->root, sub);
}

/* A failure of the connection, logged when it differs from the last one said. */
static void say(struct publisher *p, const char *why)
{
    if (strcmp(why, p->said) == 0)
        return;
    snprintf(p->said, sizeof(p->said), "%s", why);
    log_warnx("mqtt: %s:%d: %s", p->host, p->port, why);
}

/* A mosquitto_publish() result: NO_CONN is no failure (the message is queued: field notes);
 * anything else is said once per distinct code, without a debug switch. Returns rc. */
static int publish_rc(struct publisher *p, const char *t, int rc)
{
    if (rc != MOSQ_ERR_SUCCESS && rc != MOSQ_ERR_NO_CONN && rc != p->pub_rc_said) {
        p->pub_rc_said = rc;
        log_warnx("mqtt: publish to %s: %s", t, mosquitto_strerror(rc));
    }
    return rc;
}

/* The retained plain values ingest publishes (state/ measured, model/ predicted) as Home
 * Assistant sensors. Keep in step with publish_step() in ingest.c. */
static const struct ha_sensor {
    const char *sub, *name, *unit, *device_class;
} ha_sensors[] = {
    {"state/speed_mps", "Speed", "m/s", "speed"},
    {"state/power_kw", "Battery power", "kW", "power"},
    {"state/soc_pct", "State of charge", "%", "battery"},
    {"model/power_kw", "Model battery power", "kW", "power"},
    {"model/soc_pct", "Model state of charge", "%", "battery"},
    {"model/range_km", "Model range", "km", "distance"},
};

/* Retained discovery configs, sent on every connect (a broker may have lost them); each sensor
 * goes unavailable with the status topic and expires 60 s after its last value. */
static void ha_discovery(struct publisher *p)
{
    char t[512], st[320], av[320], js[2048];
    topic(p, "status", av, sizeof(av));
    for (size_t i = 0; i < sizeof(ha_sensors) / sizeof(ha_sensors[0]); i++) {
        const struct ha_sensor *s = &ha_sensors[i];
        char obj[64];
        size_t k = 0;
        for (const char *c = s->sub; *c && k + 1 < sizeof(obj); c++) /* object id: [a-z0-9_] */
            obj[k++] = *c == '/' ? '_' : *c;
        obj[k] = 0;
        topic(p, s->sub, st, sizeof(st));
        snprintf(t, sizeof(t), "%s/sensor/evtelem_%s/%s/config", p->ha_prefix, p->vid, obj);
        {
            char uid[192], dev[128], name[128];
            struct jbuf b;
            snprintf(uid, sizeof(uid), "evtelem_%s_%s", p->vid, obj);
            snprintf(dev, sizeof(dev), "evtelem_%s", p->vid);
            snprintf(name, sizeof(name), "evtelem %s", p->vid);
            jb_init(&b, js, sizeof(js));
            jb_begin(&b, NULL);
            jb_str(&b, "name", s->name);
            jb_str(&b, "unique_id", uid);
            jb_str(&b, "state_topic", st);
            jb_str(&b, "unit_of_measurement", s->unit);
            jb_str(&b, "device_class", s->device_class);
            jb_str(&b, "state_class", "measurement");
            jb_int(&b, "expire_after", 60);
            jb_str(&b, "availability_topic", av);
            jb_str(&b, "payload_available", "online");
            jb_str(&b, "payload_not_available", "offline");
            jb_begin(&b, "device");
            jb_abegin(&b, "identifiers");
            jb_str(&b, NULL, dev);
            jb_aend(&b);
            jb_str(&b, "name", name);
            jb_str(&b, "manufacturer", "evtelem");
            jb_end(&b);
            jb_end(&b);
            if (!jb_ok(&b))
                continue; /* cannot happen with the bounded root and id above */
        }
        publish_rc(p, t, mosquitto_publish(p->mosq, NULL, t, (int)strlen(js), js, 1, true));
    }
}

static void on_connect(struct mosquitto *m, void *obj, int rc)
{
    struct publisher *p = obj;
    char t[320];
    (void)m;
    if (rc != 0) { /* the broker's CONNACK refused us; the library then closes the socket */
        char why[128];
        snprintf(why, sizeof(why), "the broker refused the connection: %s",
                 mosquitto_connack_string(rc));
        say(p, why);
        return;
    }
    p->conn = UP;
    p->backoff_s = BACKOFF_MIN_S;
    p->said[0] = '\0';
    p->pub_rc_said = 0;
    log_info("mqtt: connected to %s:%d", p->host, p->port);
    topic(p, "status", t, sizeof(t));
    publish_rc(p, t, mosquitto_publish(p->mosq, NULL, t, 6, "online", 1, true));
    if (p->ha_prefix[0])
        ha_discovery(p);
}

/* The connection is gone (any cause): a fresh client at the next dial, after the backoff. */
static void conn_down(struct publisher *p)
{
    if (p->conn == UP)
        log_warnx("mqtt: connection to %s:%d lost; the outbox keeps what is not acknowledged",
                  p->host, p->port);
    if (p->conn != DOWN)
        p->next_try_s = p->now_s + p->backoff_s;
    if (p->conn == CONNECTING) /* a failed dial: the next after it waits longer */
        p->backoff_s = fmin(2.0 * p->backoff_s, BACKOFF_MAX_S);
    p->conn = DOWN;
}

static void on_disconnect(struct mosquitto *m, void *obj, int rc)
{
    (void)m;
    (void)rc;
    conn_down(obj);
}

static void on_publish(struct mosquitto *m, void *obj, int mid)
{
    struct publisher *p = obj;
    (void)m;
    for (int i = 0; i < p->n_fl; i++)
        if (p->fl[i].mid == mid) {
            if (p->n_done < MAX_INFLIGHT) /* (always: at most max_inflight between two works) */
                p->done[p->n_done++] = p->fl[i].row;
            p->fl[i] = p->fl[--p->n_fl];
            p->stats.acked++;
            return;
        }
}

/* Ends the connection: a socket libmosquitto left open is closed now, not left half open (a
 * socket the loop no longer reads would keep waking it: epoll is level-triggered). */
static void close_conn(struct publisher *p)
{
    if (p->mosq && mosquitto_socket(p->mosq) >= 0) {
        mosquitto_destroy(p->mosq);
        p->mosq = NULL;
    }
    conn_down(p);
}

/* A libmosquitto call's result: anything but success ends the connection, said with its
 * reason (libmosquitto 2.0 has then closed the socket and called on_disconnect already; what it
 * left open is closed here). Called only outside libmosquitto's callbacks. */
static void loop_rc(struct publisher *p, const char *what, int rc)
{
    char why[200];
    if (rc == MOSQ_ERR_SUCCESS)
        return;
    if (rc == MOSQ_ERR_ERRNO) /* a system error: the socket's (ECONNREFUSED, ETIMEDOUT...) */
        snprintf(why, sizeof(why), "%s: %s", what, strerror(errno));
    else if (rc == MOSQ_ERR_CONN_REFUSED) /* on_connect said why */
        why[0] = '\0';
    else if (rc == MOSQ_ERR_NO_CONN && p->conn == DOWN)
        return; /* no socket: nothing to do until the next dial */
    else
        snprintf(why, sizeof(why), "%s: %s", what, mosquitto_strerror(rc));
    if (why[0])
        say(p, why);
    close_conn(p);
}

/* A fresh libmosquitto client. What the old one had in flight is forgotten: every row still in
 * the outbox is handed over again (at least once; the broker may see a message twice, the
 * archive never does). Returns 0, or -1 with the reason said. */
static int new_client(struct publisher *p)
{
    int rc;
    if (p->mosq)
        mosquitto_destroy(p->mosq);
    p->mosq = mosquitto_new(p->client_id, true, p);
    p->n_fl = 0;
    p->last_row = 0;
    p->fresh = 1;
    if (!p->mosq) {
        say(p, "cannot make a client: out of memory");
        return -1;
    }
    mosquitto_connect_callback_set(p->mosq, on_connect);
    mosquitto_disconnect_callback_set(p->mosq, on_disconnect);
    mosquitto_publish_callback_set(p->mosq, on_publish);
    /* small messages in bursts (a snapshot, then its retained values): with Nagle's
     * algorithm each burst waited for the broker's delayed ACK, ~40 ms (bench/live_uml.sh) */
    if ((rc = mosquitto_will_set(p->mosq, p->will, 7, "offline", 1, true)) != MOSQ_ERR_SUCCESS ||
        (rc = mosquitto_int_option(p->mosq, MOSQ_OPT_TCP_NODELAY, 1)) != MOSQ_ERR_SUCCESS ||
        (p->has_user &&
         (rc = mosquitto_username_pw_set(p->mosq, p->user, p->pass)) != MOSQ_ERR_SUCCESS) ||
        (p->cafile[0] && (rc = mosquitto_tls_set(p->mosq, p->cafile, NULL, NULL, NULL, NULL)) !=
                             MOSQ_ERR_SUCCESS)) {
        char why[160];
        snprintf(why, sizeof(why), "cannot set up the client: %s", mosquitto_strerror(rc));
        say(p, why);
        return -1;
    }
    return 0;
}

/* Dials with a fresh client. Non-blocking: an unreachable broker (a car out of coverage) must
 * not stall the loop for the TCP timeout; CONNECT goes out when the socket is writable. (A host
 * name is still resolved with a blocking getaddrinfo: give an address on the car.) */
static void dial(struct publisher *p)
{
    int rc;
    p->conn = CONNECTING; /* a failure below counts as a failed dial */
    p->gen++;
    if (!p->fresh && new_client(p) != 0) {
        conn_down(p);
        return;
    }
    p->fresh = 0;
    rc = mosquitto_connect_async(p->mosq, p->host, p->port, p->keepalive_s);
    if (rc != MOSQ_ERR_SUCCESS) {
        loop_rc(p, "connect", rc);
        return;
    }
    p->stats.reconnects++; /* TCP is on its way (health's mqtt_connects) */
    p->give_up_s = p->now_s + CONNACK_WAIT_S;
}

int publish_topic_check(const char *root, const char *ha_prefix, char *why, size_t len)
{
    const char *what[2] = {root, ha_prefix};
    for (int k = 0; k < 2; k++) {
        char t[512];
        int rc;
        if (!what[k])
            continue;
        snprintf(t, sizeof(t), "%s/status", what[k]);
        rc = mosquitto_validate_utf8(t, (int)strlen(t));
        if (rc == MOSQ_ERR_SUCCESS)
            rc = mosquitto_pub_topic_check(t);
        if (rc != MOSQ_ERR_SUCCESS || strlen(what[k]) > 200) {
            snprintf(why, len, "'%.60s' is not a topic to publish under: %s", what[k],
                     rc != MOSQ_ERR_SUCCESS ? mosquitto_strerror(rc) : "over 200 bytes");
            return -1;
        }
    }
    return 0;
}

int publish_create(struct publisher **out, struct store *st, const struct publish_opts *o,
                   char *err, size_t len)
{
    struct publisher *p;
    char why[200];

    *out = NULL;
    mosquitto_lib_init();
    if (!(p = calloc(1, sizeof(*p)))) {
        snprintf(err, len, "out of memory");
        mosquitto_lib_cleanup();
        return -1;
    }
    p->st = st;
    p->port = o->port > 0 ? o->port : 1883;
    p->keepalive_s = o->keepalive_s > 0 ? o->keepalive_s : 30;
    p->max_inflight = o->max_inflight > 0 && o->max_inflight <= MAX_INFLIGHT ? o->max_inflight : 100;
    p->outbox_max = o->outbox_max > 0 ? o->outbox_max : 100000;
    p->backoff_s = BACKOFF_MIN_S;
    snprintf(p->host, sizeof(p->host), "%s", o->host);
    if (o->root)
        snprintf(p->root, sizeof(p->root), "%s", o->root);
    else
        snprintf(p->root, sizeof(p->root), "evtelem/%s", o->vehicle_id ? o->vehicle_id : "car");
    snprintf(p->client_id, sizeof(p->client_id), "evtelem-%s", o->vehicle_id ? o->vehicle_id : "car");
    topic(p, "status", p->will, sizeof(p->will));
    if (o->ha_prefix) {
        size_t k = 0;
        snprintf(p->ha_prefix, sizeof(p->ha_prefix), "%s", o->ha_prefix);
        for (const char *c = o->vehicle_id ? o->vehicle_id : "car"; *c && k + 1 < sizeof(p->vid);
             c++) /* Home Assistant ids take [a-zA-Z0-9_-] */
            p->vid[k++] = (isalnum((unsigned char)*c) || *c == '-') ? *c : '_';
        p->vid[k] = 0;
    }
    if (o->username) {
        p->has_user = 1;
        snprintf(p->user, sizeof(p->user), "%s", o->username);
        snprintf(p->pass, sizeof(p->pass), "%s", o->password ? o->password : "");
    }
    if (o->cafile)
        snprintf(p->cafile, sizeof(p->cafile), "%s", o->cafile);
    if (publish_topic_check(p->root, o->ha_prefix, why, sizeof(why)) != 0) {
        snprintf(err, len, "mqtt: topic root %s", why);
        publish_destroy(p, 0);
        return -1;
    }
    if (new_client(p) != 0) { /* the same setup every dial repeats: its errors are ours */
        snprintf(err, len, "mqtt: %s", p->said);
        publish_destroy(p, 0);
        return -1;
    }
    p->now_s = now_s();
    dial(p);
    *out = p;
    return 0;
}

/* Rows are handed over in id order; a row the library refuses for good (a topic or size it
 * will never take) is dropped and counted, so it cannot hold up the rows behind it. */
static void hand_over(void *ctx, const struct store_outbox_row *r)
{
    struct publisher *p = ctx;
    char t[512];
    int mid = 0, rc;

    if (p->stall)
        return;
    topic(p, r->topic, t, sizeof(t));
    rc = publish_rc(p, t, mosquitto_publish(p->mosq, &mid, t, (int)strlen(r->payload), r->payload,
                                            r->qos, r->retain != 0));
    switch (rc) {
    case MOSQ_ERR_SUCCESS:
    case MOSQ_ERR_NO_CONN: /* still queued (field notes): track it like the others */
        p->fl[p->n_fl].mid = mid;
        p->fl[p->n_fl].row = r->id;
        p->n_fl++;
        p->stats.sent++;
        p->last_row = r->id;
        break;
    case MOSQ_ERR_INVAL:
    case MOSQ_ERR_PAYLOAD_SIZE:
    case MOSQ_ERR_MALFORMED_UTF8:
    case MOSQ_ERR_OVERSIZE_PACKET:
    case MOSQ_ERR_QOS_NOT_SUPPORTED:
        log_warnx("mqtt: outbox row %lld (%s) dropped: the library will never send it",
                  (long long)r->id, r->topic);
        if (p->n_done < MAX_INFLIGHT)
            p->done[p->n_done++] = r->id;
        p->stats.dropped++;
        p->last_row = r->id;
        break;
    default: /* out of memory and the like: the next turn tries again */
        p->stall = 1;
        break;
    }
}

int publish_socket(struct publisher *p, unsigned *gen)
{
    if (gen)
        *gen = p->gen;
    return p->conn != DOWN ? mosquitto_socket(p->mosq) : -1;
}

/* (conn != DOWN implies a client: loop_rc and dial keep it so) */
int publish_want_write(struct publisher *p)
{
    return p->conn != DOWN && mosquitto_want_write(p->mosq);
}

void publish_io(struct publisher *p, int readable, int writable, double t_s)
{
    p->now_s = t_s;
    if (readable && p->conn != DOWN)
        loop_rc(p, "read", mosquitto_loop_read(p->mosq, 1));
    if (writable && p->conn != DOWN)
        loop_rc(p, "write", mosquitto_loop_write(p->mosq, 1));
}

void publish_work(struct publisher *p, double t_s)
{
    int64_t n;

    p->now_s = t_s;
    if (p->conn == DOWN && t_s >= p->next_try_s)
        dial(p);
    else if (p->conn == CONNECTING && t_s >= p->give_up_s) {
        say(p, "no answer to CONNECT within 5 s");
        close_conn(p);
    }
    if (p->n_done > 0) {
        if (store_outbox_delete(p->st, p->done, (size_t)p->n_done) != 0)
            log_warnx("mqtt: %s (those rows are sent again after a restart)", store_error(p->st));
        p->n_done = 0;
    }
    if (store_outbox_count(p->st) > p->outbox_max) {
        n = store_outbox_trim(p->st, p->outbox_max);
        if (n < 0)
            log_warnx("mqtt: %s", store_error(p->st));
        else
            p->stats.dropped += n;
    }
    p->stall = 0;
    if (p->conn == UP && p->n_fl < p->max_inflight && store_outbox_last_id(p->st) > p->last_row &&
        store_outbox_fetch(p->st, p->last_row, p->max_inflight - p->n_fl, hand_over, p) < 0)
        log_warnx("mqtt: %s", store_error(p->st));
    if (p->conn != DOWN)
        loop_rc(p, "keepalive", mosquitto_loop_misc(p->mosq));
}

void publish_drop(struct publisher *p, const char *why, double t_s)
{
    p->now_s = t_s;
    say(p, why);
    close_conn(p);
}

void publish_service(struct publisher *p, int timeout_ms)
{
    int fd = publish_socket(p, NULL);
    if (fd >= 0) {
        struct pollfd pfd = {fd, POLLIN | (publish_want_write(p) ? POLLOUT : 0), 0};
        if (poll(&pfd, 1, timeout_ms) > 0)
            publish_io(p, (pfd.revents & (POLLIN | POLLHUP | POLLERR)) != 0,
                       (pfd.revents & POLLOUT) != 0, now_s());
    } else if (timeout_ms > 0) {
        struct timespec ts = {timeout_ms / 1000, (long)(timeout_ms % 1000) * 1000000L};
        nanosleep(&ts, NULL);
    }
    publish_work(p, now_s());
}

int publish_reliable(struct publisher *p, const char *subtopic, const char *payload, int retain)
{
    return store_outbox_add(p->st, subtopic, payload, 1, retain);
}

int publish_now(struct publisher *p, const char *subtopic, const char *payload, int retain)
{
    char t[512];
    if (p->conn != UP)
        return -1;
    topic(p, subtopic, t, sizeof(t));
    return publish_rc(p, t, mosquitto_publish(p->mosq, NULL, t, (int)strlen(payload), payload, 0,
                                              retain != 0)) == MOSQ_ERR_SUCCESS
               ? 0
               : -1;
}

int64_t publish_drain(struct publisher *p, int timeout_ms)
{
    double end = now_s() + timeout_ms / 1000.0;
    if (store_flush(p->st) != 0)
        log_warnx("mqtt: %s", store_error(p->st));
    while (now_s() < end && (store_outbox_count(p->st) > 0 || p->n_fl > 0))
        publish_service(p, 50);
    return store_outbox_count(p->st);
}

void publish_get_stats(struct publisher *p, struct publish_stats *s)
{
    *s = p->stats;
    s->backlog = store_outbox_count(p->st);
    s->connected = p->conn == UP;
}

void publish_destroy(struct publisher *p, int drain_ms)
{
    char t[320];
    if (!p)
        return;
    if (p->mosq) {
        if (drain_ms > 0)
            publish_drain(p, drain_ms);
        if (p->conn == UP) {
            int mid = 0;
            double end = now_s() + 1.0;
            topic(p, "status", t, sizeof(t));
            publish_rc(p, t, mosquitto_publish(p->mosq, &mid, t, 7, "offline", 1, true));
            while (now_s() < end && publish_want_write(p))
                publish_service(p, 20);
            p->conn = DOWN; /* a clean exit: on_disconnect must not report a loss */
            if (mosquitto_disconnect(p->mosq) == MOSQ_ERR_SUCCESS)
                mosquitto_loop_write(p->mosq, 1);
        }
        mosquitto_destroy(p->mosq);
    }
    if (p->n_done > 0 && store_outbox_delete(p->st, p->done, (size_t)p->n_done) != 0)
        log_warnx("mqtt: %s", store_error(p->st));
    mosquitto_lib_cleanup();
    free(p);
}
