/* publish: MQTT with an outbox in the archive (see publish.h). */
#include <ctype.h>
#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mosquitto.h>

#include "log.h"
#include "publish.h"

#define MAX_INFLIGHT 1024

struct inflight {
    int mid;
    int64_t row;
};

struct publisher {
    struct mosquitto *mosq;
    char client_id[128], will[320], user[128], pass[128], cafile[512];
    int has_user, lost;
    struct store *st;
    char root[256];
    char host[256];
    char ha_prefix[128], vid[64]; /* Home Assistant discovery when ha_prefix[0] */
    int port, keepalive_s, max_inflight;
    int connected;
    double next_try_s, backoff_s;
    int64_t last_row;           /* highest outbox row handed over */
    struct inflight fl[MAX_INFLIGHT];
    int n_fl;
    int64_t outbox_max;
    struct publish_stats stats;
};

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int new_client(struct publisher *p);

static void topic(const struct publisher *p, const char *sub, char *buf, size_t len)
{
    snprintf(buf, len, "%s/%s", p->root, sub);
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
        int n = snprintf(js, sizeof(js),
                 "{\"name\": \"%s\", \"unique_id\": \"evtelem_%s_%s\", \"state_topic\": \"%s\", "
                 "\"unit_of_measurement\": \"%s\", \"device_class\": \"%s\", "
                 "\"state_class\": \"measurement\", \"expire_after\": 60, "
                 "\"availability_topic\": \"%s\", \"payload_available\": \"online\", "
                 "\"payload_not_available\": \"offline\", \"device\": {\"identifiers\": "
                 "[\"evtelem_%s\"], \"name\": \"evtelem %s\", \"manufacturer\": \"evtelem\"}}",
                 s->name, p->vid, obj, st, s->unit, s->device_class, av, p->vid, p->vid);
        if (n < 0 || (size_t)n >= sizeof(js))
            continue; /* cannot happen with the bounded root and id above */
        mosquitto_publish(p->mosq, NULL, t, (int)strlen(js), js, 1, true);
    }
}

static void on_connect(struct mosquitto *m, void *obj, int rc)
{
    struct publisher *p = obj;
    char t[320];
    (void)m;
    if (rc != 0)
        return;
    p->connected = 1;
    p->backoff_s = 1.0;
    log_info("mqtt: connected to %s:%d", p->host, p->port);
    topic(p, "status", t, sizeof(t));
    mosquitto_publish(p->mosq, NULL, t, 6, "online", 1, true);
    if (p->ha_prefix[0])
        ha_discovery(p);
}

static void on_disconnect(struct mosquitto *m, void *obj, int rc)
{
    struct publisher *p = obj;
    (void)m;
    (void)rc;
    if (p->connected)
        log_warnx("mqtt: connection to %s:%d lost; the outbox keeps what is not acknowledged",
                  p->host, p->port);
    p->connected = 0;
    p->lost = 1; /* a new client is made before the next attempt: the outbox is the queue */
    p->next_try_s = now_s() + p->backoff_s;
}

static void on_publish(struct mosquitto *m, void *obj, int mid)
{
    struct publisher *p = obj;
    (void)m;
    for (int i = 0; i < p->n_fl; i++)
        if (p->fl[i].mid == mid) {
            store_outbox_delete(p->st, p->fl[i].row);
            p->fl[i] = p->fl[--p->n_fl];
            p->stats.acked++;
            return;
        }
}

static void try_connect(struct publisher *p)
{
    int rc;
    if (now_s() < p->next_try_s)
        return;
    if (p->lost && new_client(p) != 0)
        return;
    /* non-blocking connect: an unreachable broker (a car out of coverage) must not stall the
     * loop for the TCP timeout; the loop writes CONNECT when the socket becomes writable.
     * (A host name is still resolved with a blocking getaddrinfo: give an address on the car.) */
    rc = mosquitto_connect_async(p->mosq, p->host, p->port, p->keepalive_s);
    if (rc != MOSQ_ERR_SUCCESS) {
        p->next_try_s = now_s() + p->backoff_s;
        p->backoff_s = p->backoff_s * 2.0 > 30.0 ? 30.0 : p->backoff_s * 2.0;
    } else {
        /* TCP is up; CONNACK comes through the loop. Do not dial again before it or a timeout. */
        p->stats.reconnects++;
        p->next_try_s = now_s() + 5.0;
    }
}

/* A fresh libmosquitto client. What the old one had in flight is forgotten: every row still in
 * the outbox is handed over again (at least once; the broker may see a message twice, the
 * archive never does). */
static int new_client(struct publisher *p)
{
    if (p->mosq)
        mosquitto_destroy(p->mosq);
    p->mosq = mosquitto_new(p->client_id, true, p);
    if (!p->mosq)
        return -1;
    mosquitto_connect_callback_set(p->mosq, on_connect);
    mosquitto_disconnect_callback_set(p->mosq, on_disconnect);
    mosquitto_publish_callback_set(p->mosq, on_publish);
    mosquitto_will_set(p->mosq, p->will, 7, "offline", 1, true);
    /* small messages in bursts (a snapshot, then its retained values): with Nagle's
     * algorithm each burst waited for the broker's delayed ACK, ~40 ms (bench/live_uml.sh) */
    mosquitto_int_option(p->mosq, MOSQ_OPT_TCP_NODELAY, 1);
    if (p->has_user && mosquitto_username_pw_set(p->mosq, p->user, p->pass) != MOSQ_ERR_SUCCESS)
        return -1;
    if (p->cafile[0] && mosquitto_tls_set(p->mosq, p->cafile, NULL, NULL, NULL, NULL) != MOSQ_ERR_SUCCESS)
        return -1;
    p->n_fl = 0;
    p->last_row = 0;
    p->lost = 0;
    return 0;
}

int publish_create(struct publisher **out, struct store *st, const struct publish_opts *o,
                   char *err, size_t len)
{
    struct publisher *p = calloc(1, sizeof(*p));

    *out = NULL;
    if (!p) {
        snprintf(err, len, "out of memory");
        return -1;
    }
    mosquitto_lib_init();
    p->st = st;
    p->port = o->port > 0 ? o->port : 1883;
    p->keepalive_s = o->keepalive_s > 0 ? o->keepalive_s : 30;
    p->max_inflight = o->max_inflight > 0 && o->max_inflight <= MAX_INFLIGHT ? o->max_inflight : 100;
    p->outbox_max = o->outbox_max > 0 ? o->outbox_max : 100000;
    p->backoff_s = 1.0;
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
    if (new_client(p) != 0) {
        snprintf(err, len, "mqtt: cannot set up the client (%s)", strerror(errno));
        publish_destroy(p, 0);
        return -1;
    }
    try_connect(p);
    *out = p;
    return 0;
}

static void hand_over(void *ctx, const struct store_outbox_row *r)
{
    struct publisher *p = ctx;
    char t[512];
    int mid = 0, rc;

    topic(p, r->topic, t, sizeof(t));
    rc = mosquitto_publish(p->mosq, &mid, t, (int)strlen(r->payload), r->payload, r->qos,
                           r->retain != 0);
    /* MOSQ_ERR_NO_CONN still queues the message (field notes): track it like the others */
    if (rc == MOSQ_ERR_SUCCESS || rc == MOSQ_ERR_NO_CONN) {
        p->fl[p->n_fl].mid = mid;
        p->fl[p->n_fl].row = r->id;
        p->n_fl++;
        p->stats.sent++;
        p->last_row = r->id;
    } else if (getenv("EVTELEM_MQTT_DEBUG")) {
        fprintf(stderr, "mqtt: publish of row %lld: %s\n", (long long)r->id, mosquitto_strerror(rc));
    }
}

void publish_service(struct publisher *p, int timeout_ms)
{
    int fd;

    if (!p->connected)
        try_connect(p);
    p->stats.dropped += store_outbox_trim(p->st, p->outbox_max);
    if (p->connected && p->n_fl < p->max_inflight)
        store_outbox_fetch(p->st, p->last_row, p->max_inflight - p->n_fl, hand_over, p);
    fd = mosquitto_socket(p->mosq);
    if (fd >= 0) {
        struct pollfd pfd = {fd, POLLIN | (mosquitto_want_write(p->mosq) ? POLLOUT : 0), 0};
        if (poll(&pfd, 1, timeout_ms) > 0) {
            if (pfd.revents & (POLLIN | POLLHUP | POLLERR))
                mosquitto_loop_read(p->mosq, 1);
            if (pfd.revents & POLLOUT)
                mosquitto_loop_write(p->mosq, 1);
        }
        mosquitto_loop_misc(p->mosq);
    } else if (timeout_ms > 0) {
        struct timespec ts = {timeout_ms / 1000, (long)(timeout_ms % 1000) * 1000000L};
        nanosleep(&ts, NULL);
    }
}

int publish_socket(struct publisher *p)
{
    return p->connected ? mosquitto_socket(p->mosq) : -1;
}

int publish_reliable(struct publisher *p, const char *subtopic, const char *payload, int retain)
{
    return store_outbox_add(p->st, subtopic, payload, 1, retain);
}

int publish_now(struct publisher *p, const char *subtopic, const char *payload, int retain)
{
    char t[512];
    if (!p->connected)
        return -1;
    topic(p, subtopic, t, sizeof(t));
    return mosquitto_publish(p->mosq, NULL, t, (int)strlen(payload), payload, 0, retain != 0) ==
                   MOSQ_ERR_SUCCESS
               ? 0
               : -1;
}

int64_t publish_drain(struct publisher *p, int timeout_ms)
{
    double end = now_s() + timeout_ms / 1000.0;
    store_flush(p->st);
    while (now_s() < end && (store_outbox_count(p->st) > 0 || p->n_fl > 0))
        publish_service(p, 50);
    return store_outbox_count(p->st);
}

void publish_get_stats(struct publisher *p, struct publish_stats *s)
{
    *s = p->stats;
    s->backlog = store_outbox_count(p->st);
    s->connected = p->connected;
}

void publish_destroy(struct publisher *p, int drain_ms)
{
    char t[320];
    if (!p)
        return;
    if (p->mosq) {
        if (drain_ms > 0)
            publish_drain(p, drain_ms);
        if (p->connected) {
            int mid = 0;
            double end = now_s() + 1.0;
            topic(p, "status", t, sizeof(t));
            mosquitto_publish(p->mosq, &mid, t, 7, "offline", 1, true);
            while (now_s() < end && mosquitto_want_write(p->mosq))
                publish_service(p, 20);
            p->connected = 0; /* a clean exit: on_disconnect must not report a loss */
            mosquitto_disconnect(p->mosq);
            mosquitto_loop_write(p->mosq, 1);
        }
        mosquitto_destroy(p->mosq);
    }
    mosquitto_lib_cleanup();
    free(p);
}
