/* collect: the fleet's collector. Subscribes at QoS 1 with a persistent MQTT v5 session to
 * every vehicle under a topic root (R/+/snapshot, R/+/event/+, R/+/session/+/summary) and
 * writes what arrives into the central archive (pgarchive.h) in batches.
 *
 * Delivery: a message is acknowledged to the broker only after the batch holding it has
 * committed. libmosquitto 2.0 writes a PUBACK as soon as it reads the PUBLISH, unless the
 * client is marked threaded (mosquitto_threaded_set), in which case packets wait for
 * mosquitto_loop_write; the collector marks it so, reads while a batch is open and calls
 * loop_write only once every message it has read is committed (and reads nothing while
 * acknowledgements are still being written). A kill -9 at any point therefore leaves every
 * uncommitted message unacknowledged in the broker's session, which delivers it again on the
 * next connection; committed-but-unacknowledged ones come again too and are dropped by the
 * idempotent insert. While PostgreSQL is unreachable the collector disconnects from the broker
 * without acknowledging anything and the broker queues for its session (bounded by the
 * broker's max_queued_messages / max_queued_bytes: docs/fleet.md).
 *
 * One thread. Ownership: options are borrowed for the call. */
#ifndef EVTELEM_COLLECT_H
#define EVTELEM_COLLECT_H

#include <signal.h>
#include <stdint.h>

struct collect_opts {
    const char *host;          /* the central broker */
    int port;                  /* 1883 */
    const char *root;          /* topic root above the vehicle ids: "evtelem" */
    const char *conninfo;      /* libpq connection string */
    const char *client_id;     /* "evtelem-collect": the broker keeps the session by it */
    const char *username, *password; /* NULL = none */
    const char *cafile;        /* TLS when set: the CA the broker's certificate must come from
                                  (its name is checked against host) */
    const char *certfile, *keyfile; /* a client certificate and its key (PEM, no passphrase),
                                  both or neither; only with cafile */
    int keepalive_s;           /* 30 */
    int64_t session_expiry_s;  /* how long the broker keeps the session while we are away:
                                  604800 (a week) */
    int batch_max;             /* messages per transaction at most: 1000 */
    int flush_ms;              /* a batch is committed at most this long after its first
                                  message: 200 */
    int receive_max;           /* unacknowledged messages the broker may send: 2 x batch_max,
                                  so the next batch arrives while one commits */
    int stats_s;               /* a progress line every this many seconds (0 = none): 10 */
    volatile sig_atomic_t *stop; /* set by a signal handler: commit, acknowledge, leave */
};

struct collect_stats {
    long received, stored, duplicates, rejected, batches;
    long mqtt_connects, pg_outages;
};

/* Runs until *o->stop. Returns 0; -1 with a message in err when it cannot start (bad options,
 * TLS files that cannot be read, the archive's schema is newer than this build). An
 * unreachable broker or database is waited for, with a message; so is a broker that refuses
 * the connection (a TLS handshake that fails, a wrong password), with the reason. */
int collect_run(const struct collect_opts *o, struct collect_stats *s, char *err, size_t len);

#endif
