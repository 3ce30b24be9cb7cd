/* publish: MQTT over libmosquitto, driven from our loop (mosquitto_socket, loop_read,
 * loop_write, loop_misc; no thread of libmosquitto's).
 *
 * Topics under root (default evtelem/<vehicle id>):
 *   status              retained "online"/"offline" (also the last will)
 *   snapshot            one flat JSON object per published step, QoS 1, via the outbox
 *   state/<name>        retained plain values, measured (QoS 0, latest only)
 *   model/<name>        retained plain values, predicted
 *   event/<name>        QoS 1 via the outbox, not retained
 *   session/current     retained session id; session/<id>/summary QoS 1 via the outbox
 *   health              frames/s, errors, drops, outbox backlog, clock (QoS 0, 10 s)
 *   <ha_prefix>/sensor/evtelem_<id>/<state|model>_<name>/config
 *                       optional Home Assistant discovery, retained, on every connect
 *
 * Delivery: every QoS 1 message is first a row of the archive's outbox, committed with the
 * batch it belongs to; it is handed to libmosquitto (at most max_inflight at a time) and its row
 * deleted when the broker acknowledges it (on_publish, by message id). libmosquitto resends
 * what is in flight after a reconnect; a return of MOSQ_ERR_NO_CONN is not a loss (field
 * notes) and never causes a second publish. Rows left after a crash are sent on the next start:
 * at least once, never lost, bounded by outbox_max (oldest dropped first, counted).
 * Ownership: the publisher borrows the store; strings passed in are copied. */
#ifndef EVTELEM_PUBLISH_H
#define EVTELEM_PUBLISH_H

#include <stdint.h>

#include "store.h"

struct publish_opts {
    const char *host;          /* broker */
    int port;                  /* 1883 */
    const char *root;          /* topic root; NULL = evtelem/<vehicle_id> */
    const char *vehicle_id;    /* used in the default root and client id */
    const char *username, *password; /* NULL = none */
    const char *cafile;        /* TLS when set */
    int keepalive_s;           /* 30 */
    int max_inflight;          /* QoS 1 messages handed over unacknowledged: 100 */
    int64_t outbox_max;        /* rows kept while the broker is away: 100000 */
    const char *ha_prefix;     /* Home Assistant discovery prefix ("homeassistant"); NULL = off */
};

struct publisher;

/* Checks that topics under root (and under ha_prefix, unless NULL) can be published: no
 * wildcards, valid UTF-8, within MQTT's length. Returns 0, or -1 with the reason in why. */
int publish_topic_check(const char *root, const char *ha_prefix, char *why, size_t len);

/* Creates the client and starts connecting (failure to connect is not an error: it retries
 * with backoff, 1 s doubling to 30 s, from publish_work). Returns 0, or -1 with a message in
 * err (a topic root publish_topic_check refuses, no memory, a bad TLS file). */
int publish_create(struct publisher **out, struct store *st, const struct publish_opts *o,
                   char *err, size_t len);

/* Publishes "offline", flushes what it can within drain_ms and disconnects. NULL ignored. */
void publish_destroy(struct publisher *p, int drain_ms);

/* Queues a QoS 1 message through the outbox (topic relative to the root). */
int publish_reliable(struct publisher *p, const char *subtopic, const char *payload, int retain);

/* Publishes a QoS 0 message now if connected (retained state, health); dropped otherwise. */
int publish_now(struct publisher *p, const char *subtopic, const char *payload, int retain);

/* Driving it from a loop of one's own (evtelemd's epoll), as libmosquitto's external loop is
 * meant to be used (mosquitto's lib/loop.c does the same with select):
 *   fd = publish_socket(p, &gen)   the broker socket while connecting or connected, else -1;
 *                                  gen changes with every new socket (a reused number is a
 *                                  new socket all the same: watch it again)
 *   publish_want_write(p)          1 while libmosquitto has bytes to send: watch writability
 *   publish_io(p, r, w, now_s)     the socket was readable (or in error) / writable
 *   publish_work(p, now_s)         once per loop turn, before sleeping: dial when due, delete
 *                                  acknowledged rows (one transaction), trim the outbox, hand
 *                                  committed rows over, keepalive (loop_misc)
 * Every libmosquitto result is acted on: a failure closes the connection, is logged once
 * (until the reason changes) and the next dial waits for the backoff; a broker refusing the
 * CONNECT is logged with its reason (mosquitto_connack_string). now_s is CLOCK_MONOTONIC. */
int publish_socket(struct publisher *p, unsigned *gen);
int publish_want_write(struct publisher *p);
void publish_io(struct publisher *p, int readable, int writable, double now_s);
void publish_work(struct publisher *p, double now_s);
/* The loop cannot watch the socket (why: "epoll_ctl: ..."): the connection is closed, said,
 * and dialled again after the backoff. */
void publish_drop(struct publisher *p, const char *why, double now_s);

/* For a caller without a loop (evtelem ingest, the drain at exit): waits at most timeout_ms
 * for the socket, then publish_io and publish_work. */
void publish_service(struct publisher *p, int timeout_ms);

/* Waits until the outbox is empty or timeout_ms passes; returns the rows still waiting. */
int64_t publish_drain(struct publisher *p, int timeout_ms);

struct publish_stats {
    int64_t sent, acked;
    int64_t reconnects;        /* connections dialled (TCP started) */
    int64_t dropped;           /* outbox rows dropped: over outbox_max, or refused by the library */
    int64_t backlog;           /* outbox rows waiting */
    int connected;             /* the broker accepted the connection */
};
void publish_get_stats(struct publisher *p, struct publish_stats *s);

#endif
