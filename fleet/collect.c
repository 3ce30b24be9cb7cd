/* collect: MQTT (libmosquitto, acknowledgements held until commit) into the central archive. */
#include <errno.h>
#include <math.h>
#include <poll.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include <mosquitto.h>
#include <mqtt_protocol.h>

#include "collect.h"
#include "jsonscan.h"
#include "pgarchive.h"

struct collector {
    const struct collect_opts *o;
    struct collect_stats *st;
    struct pga *pga;
    struct mosquitto *mosq;
    int connected;             /* CONNACK received on the current client */
    double mqtt_next_s, mqtt_backoff_s, pg_next_s;
    struct pga_msg *b;         /* the open batch */
    char *(*own)[5];           /* the strings each of its messages owns */
    size_t nb, capb;
    double batch_t0;
    char topic_root[256];
    char last_pg_err[512], last_mqtt_err[256];
    char lib_err[256];         /* libmosquitto's last error line (OpenSSL's reason for a TLS
                                  failure), said with the connection's failure */
    double next_stats_s;
    long stats_received, rejects_told;
    int oom;                   /* a message could not be kept: acknowledge nothing read */
    int refused;               /* the broker refused this client's CONNECT (said) */
};

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static void drop_batch(struct collector *c)
{
    for (size_t i = 0; i < c->nb; i++)
        for (int k = 0; k < 5; k++)
            free(c->own[i][k]);
    c->nb = 0;
}

/* Forgets the broker connection without writing anything: no acknowledgement of what was
 * read leaves, so the broker delivers it again on the next connection. */
static void drop_mqtt(struct collector *c)
{
    if (c->mosq)
        mosquitto_destroy(c->mosq);
    c->mosq = NULL;
    c->connected = 0;
    drop_batch(c);
}

static char *dupn(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = '\0';
    }
    return d;
}

static int is_count(double x, double min)
{
    return isfinite(x) && x >= min && x <= 9007199254740992.0 && x == floor(x);
}

/* Classifies one message into the batch (a copy). A message that cannot be stored as what its
 * topic says becomes a reject with the reason: it is acknowledged like the others, and kept. */
static void add_message(struct collector *c, const struct mosquitto_message *msg)
{
    struct jsonscan_key keys[] = {{"seq", 0, 0}, {"session", 0, 0}, {"ts", 0, 0}};
    struct pga_msg m = {0};
    const char *t = msg->topic, *vid, *rest, *why = NULL;
    char reason[256] = "", *own[5] = {NULL}; /* vehicle id, name, payload, topic, reason */
    size_t rl = strlen(c->topic_root), vl, off = 0;
    const char *payload = msg->payload ? (const char *)msg->payload : "";
    size_t plen = msg->payloadlen > 0 ? (size_t)msg->payloadlen : 0;

    if (c->nb == c->capb) {
        size_t nc = c->capb ? 2 * c->capb : 256;
        struct pga_msg *nb = realloc(c->b, nc * sizeof(*nb));
        char *(*no)[5];
        if (nb)
            c->b = nb;
        no = nb ? realloc(c->own, nc * sizeof(*no)) : NULL;
        if (!no) {
            c->oom = 1; /* nothing read is acknowledged: the next connection delivers it again */
            return;
        }
        c->own = no;
        c->capb = nc;
    }
    if (c->nb == 0)
        c->batch_t0 = now_s();
    c->st->received++;
    if (strncmp(t, c->topic_root, rl) != 0 || t[rl] != '/' || !(rest = strchr(t + rl + 1, '/'))) {
        snprintf(reason, sizeof(reason), "not a vehicle's topic under %.200s/", c->topic_root);
        goto reject;
    }
    vid = t + rl + 1;
    vl = (size_t)(rest - vid);
    rest++;
    if (jsonscan_object(payload, plen, keys, 3, &off, &why) != 0) {
        snprintf(reason, sizeof(reason), "payload byte %zu: %s", off, why);
        goto reject;
    }
    m.ts_s = keys[2].found == 1 ? keys[2].value : (double)NAN;
    if (strcmp(rest, "snapshot") == 0 || strncmp(rest, "event/", 6) == 0) {
        m.kind = rest[0] == 's' ? PGA_SNAPSHOT : PGA_EVENT;
        /* what is wrong, said as it is: missing, or there with a value it cannot have */
        if (keys[0].found != 1 || !is_count(keys[0].value, 0)) {
            if (keys[0].found == 1)
                snprintf(reason, sizeof(reason), "\"seq\" %.17g: not a count (0, 1, ...)",
                         keys[0].value);
            else
                snprintf(reason, sizeof(reason), "no \"seq\" (a count): the identity "
                                                 "(vehicle_id, session, seq) is incomplete");
            goto reject;
        }
        if (keys[1].found != 1 || !is_count(keys[1].value, 1)) {
            if (keys[1].found == 1)
                snprintf(reason, sizeof(reason), "\"session\" %.17g: not a session id (1, 2, "
                                                 "...)", keys[1].value);
            else
                snprintf(reason, sizeof(reason), "no \"session\" (a positive integer)");
            goto reject;
        }
        if (!isfinite(m.ts_s) || fabs(m.ts_s) > 1e11) {
            if (keys[2].found == 1)
                snprintf(reason, sizeof(reason), "\"ts\" %.17g: not epoch (or monotonic) "
                                                 "seconds: at most 1e11 either way", m.ts_s);
            else
                snprintf(reason, sizeof(reason), "no \"ts\" (epoch seconds)");
            goto reject;
        }
        m.seq = (int64_t)keys[0].value;
        m.session = (int64_t)keys[1].value;
        if (m.kind == PGA_EVENT && !(m.name = own[1] = strdup(rest + 6)))
            goto oom;
    } else if (strncmp(rest, "session/", 8) == 0) {
        char *end;
        long long id = strtoll(rest + 8, &end, 10);
        if (end == rest + 8 || strcmp(end, "/summary") != 0 || id < 1) {
            snprintf(reason, sizeof(reason), "session/<id>/summary: not a session id");
            goto reject;
        }
        if (keys[1].found && (keys[1].found != 1 || keys[1].value != (double)id)) {
            snprintf(reason, sizeof(reason), "the summary's \"session\" is not its topic's");
            goto reject;
        }
        m.kind = PGA_SUMMARY;
        m.session = id;
        m.seq = keys[0].found == 1 && is_count(keys[0].value, 0) ? (int64_t)keys[0].value : 0;
        if (!(fabs(m.ts_s) <= 1e11))
            m.ts_s = NAN;
    } else {
        snprintf(reason, sizeof(reason), "not a snapshot, event or session summary");
        goto reject;
    }
    /* the topic too: a payload the server refuses becomes a reject, which needs it */
    if (!(m.vehicle_id = own[0] = dupn(vid, vl)) || !(m.payload = own[2] = dupn(payload, plen)) ||
        !(m.topic = own[3] = strdup(t)))
        goto oom;
    goto keep;
reject:
    free(own[1]);
    own[1] = NULL;
    m = (struct pga_msg){0};
    m.kind = PGA_REJECT;
    if (!(m.topic = own[3] = strdup(t)) || !(m.reason = own[4] = strdup(reason)) ||
        !(m.payload = own[2] = dupn(payload, plen)))
        goto oom;
    if (c->rejects_told < 10 || c->rejects_told % 1000 == 0) /* a bad publisher must not flood */
        fprintf(stderr, "collect: %s: %s (kept in evtelem_rejected)\n", t, reason);
    c->rejects_told++;
keep:
    m.len = plen;
    c->b[c->nb] = m;
    memcpy(c->own[c->nb], own, sizeof(own));
    c->nb++;
    return;
oom:
    for (int k = 0; k < 5; k++)
        free(own[k]);
    c->oom = 1;
}

static void on_message(struct mosquitto *m, void *obj, const struct mosquitto_message *msg)
{
    (void)m;
    add_message(obj, msg);
}

static void on_connect(struct mosquitto *m, void *obj, int rc, int flags,
                       const mosquitto_property *props)
{
    struct collector *c = obj;
    char t[3][300];
    char *subs[3] = {t[0], t[1], t[2]};
    (void)props;
    if (rc != 0) {
        char why[160];
        /* (a wrong password, a user the broker does not know: said once until it changes) */
        snprintf(why, sizeof(why), "refused: %s", mosquitto_reason_string(rc));
        if (strcmp(why, c->last_mqtt_err) != 0)
            fprintf(stderr, "collect: the broker %s:%d refused the connection: %s\n",
                    c->o->host, c->o->port, mosquitto_reason_string(rc));
        snprintf(c->last_mqtt_err, sizeof(c->last_mqtt_err), "%s", why);
        c->refused = 1;
        return;
    }
    c->last_mqtt_err[0] = '\0';
    c->connected = 1;
    c->mqtt_backoff_s = 1.0;
    c->st->mqtt_connects++;
    fprintf(stderr, "collect: connected to %s:%d as %s (%s)\n", c->o->host, c->o->port,
            c->o->client_id,
            flags & 1 ? "the broker kept our session: what came meanwhile follows"
                      : "a new session: the broker held nothing for us");
    snprintf(t[0], sizeof(t[0]), "%s/+/snapshot", c->topic_root);
    snprintf(t[1], sizeof(t[1]), "%s/+/event/+", c->topic_root);
    snprintf(t[2], sizeof(t[2]), "%s/+/session/+/summary", c->topic_root);
    mosquitto_subscribe_multiple(m, NULL, 3, subs, 1, 0, NULL);
}

static void on_disconnect(struct mosquitto *m, void *obj, int rc, const mosquitto_property *p)
{
    struct collector *c = obj;
    (void)m;
    (void)p;
    if (c->connected)
        fprintf(stderr, "collect: lost the broker (%s); the session keeps what is not "
                        "acknowledged\n", mosquitto_strerror(rc));
    c->connected = 0;
}

/* libmosquitto says why a TLS handshake failed only in its log ("OpenSSL Error[0]: ...
 * certificate verify failed"): kept for the message about the failed connection. */
static void on_log(struct mosquitto *m, void *obj, int level, const char *line)
{
    struct collector *c = obj;
    (void)m;
    if (level == MOSQ_LOG_ERR)
        snprintf(c->lib_err, sizeof(c->lib_err), "%s", line);
}

/* Where new_client's TLS files are checked: 0, or -1 with libmosquitto's reason in err. */
static int set_tls(struct mosquitto *m, const struct collect_opts *o, char *err, size_t len)
{
    int rc = mosquitto_tls_set(m, o->cafile, NULL, o->certfile, o->keyfile, NULL);
    if (rc != MOSQ_ERR_SUCCESS) {
        snprintf(err, len, "TLS: %s%s%s%s%s: %s", o->cafile, o->certfile ? ", " : "",
                 o->certfile ? o->certfile : "", o->keyfile ? ", " : "",
                 o->keyfile ? o->keyfile : "", mosquitto_strerror(rc));
        return -1;
    }
    return 0;
}

/* TLS files that cannot be read are a mistake to say at the start, not to wait out. */
static int check_tls(const struct collect_opts *o, char *err, size_t len)
{
    const char *files[3] = {o->cafile, o->certfile, o->keyfile};
    struct mosquitto *m;
    int rc;

    for (int i = 0; i < 3; i++)
        if (files[i] && access(files[i], R_OK) != 0) {
            snprintf(err, len, "TLS: %s: %s", files[i], strerror(errno));
            return -1;
        }
    mosquitto_lib_init();
    m = mosquitto_new(NULL, true, NULL);
    rc = m ? set_tls(m, o, err, len) : -1;
    if (!m)
        snprintf(err, len, "out of memory");
    else
        mosquitto_destroy(m);
    mosquitto_lib_cleanup();
    return rc;
}

/* Says why the broker cannot be used, once until the reason changes; forgets the client. */
static int mqtt_failed(struct collector *c, const char *why)
{
    if (strcmp(why, c->last_mqtt_err) != 0)
        fprintf(stderr, "collect: cannot reach the broker %s:%d: %s (trying again)\n",
                c->o->host, c->o->port, why);
    snprintf(c->last_mqtt_err, sizeof(c->last_mqtt_err), "%s", why);
    drop_mqtt(c);
    return -1;
}

static int new_client(struct collector *c)
{
    const struct collect_opts *o = c->o;
    mosquitto_property *props = NULL;
    char e[256];
    int rc;

    drop_mqtt(c);
    c->refused = 0;
    c->mosq = mosquitto_new(o->client_id, false, c); /* clean start off: a persistent session */
    if (!c->mosq)
        return -1;
    mosquitto_int_option(c->mosq, MOSQ_OPT_PROTOCOL_VERSION, MQTT_PROTOCOL_V5);
    mosquitto_int_option(c->mosq, MOSQ_OPT_RECEIVE_MAXIMUM, o->receive_max);
    mosquitto_int_option(c->mosq, MOSQ_OPT_TCP_NODELAY, 1);
    /* packets wait for mosquitto_loop_write: PUBACKs leave after the commit (collect.h) */
    mosquitto_threaded_set(c->mosq, true);
    mosquitto_connect_v5_callback_set(c->mosq, on_connect);
    mosquitto_disconnect_v5_callback_set(c->mosq, on_disconnect);
    mosquitto_message_callback_set(c->mosq, on_message);
    mosquitto_log_callback_set(c->mosq, on_log);
    c->lib_err[0] = '\0';
    if (o->username && (rc = mosquitto_username_pw_set(c->mosq, o->username, o->password)) != 0)
        return mqtt_failed(c, mosquitto_strerror(rc));
    if (o->cafile && set_tls(c->mosq, o, e, sizeof(e)) != 0)
        return mqtt_failed(c, e); /* (checked at the start: a file gone since) */
    mosquitto_property_add_int32(&props, MQTT_PROP_SESSION_EXPIRY_INTERVAL,
                                 (uint32_t)o->session_expiry_s);
    rc = mosquitto_connect_bind_v5(c->mosq, o->host, o->port, o->keepalive_s, NULL, props);
    mosquitto_property_free_all(&props);
    if (rc != MOSQ_ERR_SUCCESS) {
        /* a TLS handshake that failed: OpenSSL's reason is in libmosquitto's log line */
        snprintf(e, sizeof(e), "%s%s%.160s", rc == MOSQ_ERR_ERRNO ? strerror(errno) : mosquitto_strerror(rc),
                 c->lib_err[0] ? "; " : "", c->lib_err);
        return mqtt_failed(c, e);
    }
    return 0;
}

static void pg_report(struct collector *c, const char *e)
{
    if (strcmp(e, c->last_pg_err) != 0)
        fprintf(stderr, "collect: %s (the broker keeps the messages; trying again)\n", e);
    snprintf(c->last_pg_err, sizeof(c->last_pg_err), "%s", e);
}

/* Commits the batch; on success its acknowledgements may go. On failure the broker
 * connection is dropped unacknowledged (the database is away). */
static int commit(struct collector *c)
{
    struct pga_batch_result r = {0};
    char e[512];
    if (c->nb == 0)
        return 0;
    if (pga_write_batch(c->pga, c->b, c->nb, &r, e, sizeof(e)) != 0) {
        c->st->pg_outages++;
        pg_report(c, e);
        drop_mqtt(c);
        c->pg_next_s = now_s() + 1.0;
        return -1;
    }
    c->st->stored += r.stored;
    c->st->duplicates += r.duplicates;
    c->st->rejected += r.rejected;
    c->st->batches++;
    drop_batch(c);
    return 0;
}

static void stats_line(struct collector *c, double t)
{
    const struct collect_stats *s = c->st;
    if (c->o->stats_s <= 0 || t < c->next_stats_s)
        return;
    c->next_stats_s = t + c->o->stats_s;
    if (s->received == c->stats_received)
        return; /* quiet while nothing happens */
    c->stats_received = s->received;
    fprintf(stderr, "collect: %ld received, %ld stored, %ld duplicates dropped, %ld rejected, "
                    "%ld batches\n", s->received, s->stored, s->duplicates, s->rejected, s->batches);
}

int collect_run(const struct collect_opts *o, struct collect_stats *s, char *err, size_t len)
{
    struct collector c = {0};
    char e[512];
    int rc;

    memset(s, 0, sizeof(*s));
    if (!o->host || !o->conninfo || !o->client_id || !o->root || o->port <= 0 ||
        o->batch_max < 1 || o->flush_ms < 1 || o->receive_max < 1 || o->receive_max > 65535 ||
        o->session_expiry_s < 0 || o->session_expiry_s > 4294967295LL ||
        !o->certfile != !o->keyfile || (o->certfile && !o->cafile) || (o->password && !o->username)) {
        snprintf(err, len, "collect: bad options");
        return -1;
    }
    if (o->cafile && check_tls(o, err, len) != 0)
        return -1;
    c.o = o;
    c.st = s;
    c.mqtt_backoff_s = 1.0;
    snprintf(c.topic_root, sizeof(c.topic_root), "%s", o->root);
    while (!*o->stop && (rc = pga_open(&c.pga, o->conninfo, e, sizeof(e))) != 0) {
        if (rc == -2) {
            snprintf(err, len, "%s", e);
            return -1;
        }
        pg_report(&c, e);
        sleep_ms(1000);
    }
    if (!c.pga)
        return 0;
    c.last_pg_err[0] = '\0';
    fprintf(stderr, "collect: central archive schema version %d\n", pga_schema_version(c.pga));
    mosquitto_lib_init();
    while (!*o->stop) {
        double t = now_s();
        struct pollfd pfd;
        int fd, timeout_ms = 1000;

        stats_line(&c, t);
        if (!pga_connected(c.pga)) {
            drop_mqtt(&c);
            if (t >= c.pg_next_s) {
                if (pga_reconnect(c.pga, e, sizeof(e)) == 0) {
                    fprintf(stderr, "collect: postgresql is back\n");
                    c.last_pg_err[0] = '\0';
                } else {
                    pg_report(&c, e);
                    c.pg_next_s = t + 1.0;
                }
            }
            if (!pga_connected(c.pga))
                sleep_ms(100);
            continue;
        }
        if (!c.mosq || (!c.connected && mosquitto_socket(c.mosq) < 0)) {
            if (t < c.mqtt_next_s) {
                sleep_ms(50);
                continue;
            }
            if (new_client(&c) != 0) {
                c.mqtt_next_s = t + c.mqtt_backoff_s;
                c.mqtt_backoff_s = fmin(10.0, 2.0 * c.mqtt_backoff_s);
                continue;
            }
            c.mqtt_next_s = t + 5.0; /* CONNACK within 5 s, or dial again */
        }
        if (!c.connected && t >= c.mqtt_next_s && mosquitto_socket(c.mosq) >= 0) {
            drop_mqtt(&c); /* no CONNACK */
            continue;
        }
        fd = mosquitto_socket(c.mosq);
        if (fd < 0) {
            c.connected = 0;
            continue;
        }
        pfd.fd = fd;
        pfd.revents = 0;
        if (c.nb == 0 && mosquitto_want_write(c.mosq))
            pfd.events = POLLOUT; /* acknowledgements of committed messages: no reading now */
        else
            pfd.events = POLLIN;
        if (c.nb > 0) {
            double left_ms = (c.batch_t0 + o->flush_ms / 1000.0 - t) * 1000.0;
            timeout_ms = left_ms < 0 ? 0 : (int)ceil(left_ms);
        }
        rc = MOSQ_ERR_SUCCESS;
        if (poll(&pfd, 1, timeout_ms) > 0 && pfd.events == POLLOUT)
            rc = mosquitto_loop_write(c.mosq, 1);
        else if (pfd.events == POLLIN) {
            /* what the socket (and TLS) holds, up to a full batch; read even without POLLIN,
             * since TLS may hold decrypted bytes the socket no longer shows */
            do {
                rc = mosquitto_loop_read(c.mosq, 1);
                pfd.revents = 0;
            } while (rc == MOSQ_ERR_SUCCESS && c.nb < (size_t)o->batch_max &&
                     poll(&pfd, 1, 0) > 0 && (pfd.revents & POLLIN));
        }
        if (rc != MOSQ_ERR_SUCCESS || c.oom) {
            if (c.connected) {
                fprintf(stderr, "collect: lost the broker (%s)\n",
                        c.oom ? "out of memory" : mosquitto_strerror(rc));
            } else if (!c.refused && !c.oom) {
                /* closed before its CONNACK: e.g. TLS 1.3 says a missing client
                 * certificate only after the handshake, at the first read */
                snprintf(e, sizeof(e), "%s%s%.160s", mosquitto_strerror(rc),
                         c.lib_err[0] ? "; " : "", c.lib_err);
                mqtt_failed(&c, e);
            }
            drop_mqtt(&c); /* what was read is not acknowledged: it comes again */
            c.oom = 0;
            c.mqtt_next_s = now_s() + c.mqtt_backoff_s;
            continue;
        }
        if (!c.connected && c.nb > 0)
            drop_batch(&c);
        if (c.nb > 0 && (c.nb >= (size_t)o->batch_max ||
                         now_s() >= c.batch_t0 + o->flush_ms / 1000.0))
            commit(&c);
        if (c.mosq && c.nb == 0 && mosquitto_want_write(c.mosq) &&
            mosquitto_loop_write(c.mosq, 1) != MOSQ_ERR_SUCCESS) {
            drop_mqtt(&c); /* (committed: what was not acknowledged comes again, a duplicate) */
            continue;
        }
        if (c.mosq)
            mosquitto_loop_misc(c.mosq);
    }
    /* stopping: commit what was read, let its acknowledgements out, leave the session */
    if (c.mosq && c.connected && commit(&c) == 0) {
        double end = now_s() + 2.0;
        while (c.mosq && mosquitto_want_write(c.mosq) && now_s() < end) {
            struct pollfd pfd = {mosquitto_socket(c.mosq), POLLOUT, 0};
            if (pfd.fd < 0 || poll(&pfd, 1, 100) < 0)
                break;
            if (pfd.revents & POLLOUT)
                mosquitto_loop_write(c.mosq, 1);
        }
        if (c.mosq) {
            c.connected = 0; /* a clean exit: on_disconnect must not report a loss */
            mosquitto_disconnect(c.mosq);
            mosquitto_loop_write(c.mosq, 1);
        }
    }
    drop_mqtt(&c);
    free(c.b);
    free(c.own);
    pga_close(c.pga);
    mosquitto_lib_cleanup();
    return 0;
}
