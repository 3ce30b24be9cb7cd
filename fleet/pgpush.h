/* pgpush: a car's SQLite archive into the central archive at full rate (evtelem push).
 *
 * For each session: its row in evtelem_sessions (metadata, profile, summary), then every
 * aligned sample with its model outputs into evtelem_samples, identity (vehicle_id, session,
 * seq) with seq the row's position in the session (0 = first, in time order). Rows go in
 * chunks, one transaction each, in order, so what the central archive holds of a session is
 * always a prefix: a second run starts after it (resumable), and any overlap is dropped by the
 * idempotent insert. A session whose first row differs from the central archive's row 0 of the
 * same (vehicle_id, session) is refused: another archive under the same vehicle id.
 * Events are not pushed: they reach the central archive live (evtelem collect), whose identity
 * for them is the message's seq, which the car's archive does not keep.
 *
 * Ownership: options are borrowed for the call. */
#ifndef EVTELEM_PGPUSH_H
#define EVTELEM_PGPUSH_H

#include <stdint.h>
#include <stdio.h>

struct push_opts {
    const char *db_path;       /* the car's archive (opened read-only; the daemon may run) */
    const char *conninfo;      /* the central archive */
    const char *vehicle_id;    /* NULL: each session's vehicle (the profile's name), which is
                                  also evtelem ingest's and evtelemd's default MQTT id */
    int64_t session;           /* 0 = every session */
    long chunk_rows;           /* rows per transaction: 5000 */
    int progress;              /* a progress line on stderr */
};

struct push_stats {
    long sessions, sessions_failed;
    long rows_sent;            /* rows this run sent (the central archive may have had some) */
    long rows_central;         /* rows of the pushed sessions in the central archive at the end */
    long rows_car;             /* rows of the pushed sessions in the car's archive */
};

/* Pushes; one line per session on out. Returns 0 when every session is complete in the
 * central archive, 1 when one or more failed (each said why on stderr), -1 when nothing could
 * be done (err). */
int push_run(const struct push_opts *o, struct push_stats *s, FILE *out, char *err, size_t len);

#endif
