/* store: the SQLite archive (schema/ files, applied in order under PRAGMA user_version and
 * compiled into the binary).
 *
 * Writes are batched: store_add_*() queue rows in memory and store_flush() writes the queue
 * in one transaction (the pipeline flushes every 0.5-1 s of data). A committed batch is
 * complete or absent after a crash (WAL, synchronous=NORMAL: at most the last batch is lost
 * on power loss, never the file). The database never wedges on a full disk: its size is
 * capped with max_page_count below the free space, so SQLITE_FULL arrives while the disk still
 * has room. Room is made before it is needed: while fewer than a headroom of pages is free
 * inside the quota, each flush first runs a few retention steps, each deleting at most a chunk
 * of the oldest closed session's rows in its own transaction, then emptying the WAL, so that no
 * step's WAL outgrows the reserve (field notes: on a really full disk even DELETE fails in WAL
 * mode, and one transaction deleting a session grows the WAL to the session's size). On
 * SQLITE_FULL the steps go on until the headroom is free, and the batch is written again.
 * A session whose rows the archive could not take is closed 'truncated' (schema/003).
 *
 * One thread. Ownership: the store owns its handle and queue; strings passed in are copied. */
#ifndef EVTELEM_STORE_H
#define EVTELEM_STORE_H

#include <stddef.h>
#include <stdint.h>

#include "frameblock.h"

struct store;

struct store_opts {
    const char *path;          /* database file; created if absent */
    int64_t quota_bytes;       /* size cap; 0 = the free space at open less a reserve */
    int64_t reserve_bytes;     /* kept free for the WAL: 0 = 8 MiB or a quarter of the free space */
    int check_sessions_only;   /* integrity_check at open of the sessions table only (evtelemd's
                                  start; see archive_check_db); 0 = the whole file */
};

/* Opens (and creates or migrates) the archive. Returns 0, or -1 with a message in err. */
int store_open(struct store **out, const struct store_opts *o, char *err, size_t len);

/* A writer of the archive: one of each kind at a time, evtelemd ("daemon") and `evtelem
 * ingest` ("ingest"). Each holds a lock on its own part of ARCHIVE.lock (an open file
 * description's lock, F_OFD_SETLK) for as long as its store is open; the kernel releases it
 * when the process dies, in any PID namespace, so that it also says who is alive (a writer
 * that was pid 1 in a container is as gone as any other). An ingest beside a daemon is allowed
 * (SQLite serialises their transactions; their sessions have their own ids); two of a kind are
 * not: the second waits up to wait_s for the first, then is refused with "another evtelem
 * ingest (pid N, on boot B, since T) writes ARCHIVE". */
enum store_role { STORE_DAEMON = 0, STORE_INGEST = 1 };
struct store_writer {
    enum store_role role;
    double wait_s;             /* how long to wait for another writer of this kind, or for a
                                  reader that keeps the WAL from being emptied (0: never; a
                                  daemon then holds a batch in memory, bounded) */
    /* called once when a wait begins, with why ("another evtelem ingest (pid 12, ...) writes
     * a.db", "a reader (pid 34 (python3)) holds a.db: its WAL cannot be emptied"); may be NULL */
    void (*on_wait)(void *ctx, const char *why);
    void *ctx;
};

/* store_open as a writer of w's kind (see above); err says who holds the archive when it is
 * refused. The lock is held until store_close. */
int store_open_writer(struct store **out, const struct store_opts *o,
                      const struct store_writer *w, char *err, size_t len);

/* Flushes the queue and closes. NULL is ignored. */
void store_close(struct store *st);

/* The schema version of the open database (the newest this build knows: archive.h's
 * archive_schema_latest). */
int store_schema_version(struct store *st);

struct store_session {
    const char *name;          /* may be NULL */
    const char *vehicle;
    const char *profile;       /* may be NULL */
    const char *source;
    const char *boot_id;       /* may be NULL */
    const char *profile_sets;  /* the profile overrides, "section.key=value" lines; may be NULL */
    int64_t start_mono_ns;
    double start_utc_s;        /* NAN = unknown */
};

/* Starts a session (written at once); *id receives its id (the first in a new file is 1). */
int store_session_begin(struct store *st, const struct store_session *s, int64_t *id);

/* The same for a recorded bundle: its hash stored with it, and with unless_stored, in the same
 * transaction, nothing begun when a complete session of that bundle is stored already (*id 0,
 * *already its id; already may be NULL). Returns 0, or -1 with the message set. */
int store_session_begin_bundle(struct store *st, const struct store_session *s,
                               const char *bundle_hash, int unless_stored, int64_t *id,
                               int64_t *already);

/* Sets a session's start once known (a recording's first time stamp comes after the id is
 * needed). utc NAN = unknown. */
int store_session_set_start(struct store *st, int64_t id, int64_t start_mono_ns, double start_utc_s);

/* Closes a session with its summary JSON (copied; may be NULL), as 'complete'; if the archive
 * dropped some of its rows, as 'truncated' with a summary computed from the rows it holds.
 * Flushes first. */
int store_session_end(struct store *st, int64_t id, int64_t end_mono_ns, double end_utc_s,
                      const char *summary_json);

/* The same, and what was stored: returns 0 (complete, summary_json stored), 1 (truncated:
 * stored[0..slen) gets the summary computed from the rows, which is what the session is), or
 * -1 with the message set. */
int store_session_end_stored(struct store *st, int64_t id, int64_t end_mono_ns,
                             double end_utc_s, const char *summary_json, char *stored,
                             size_t slen);

/* Closes a session that holds raw frames only (ingest --raw of a log no signal map decodes) as
 * 'complete', its extent its frames', why in the summary's "detail". Returns 0, or -1. */
int store_session_end_frames(struct store *st, int64_t id, const char *why);

/* Closes a session cut short (SIGINT, SIGTERM, a failed ingest) as 'interrupted': its extent
 * and summary computed from the rows it holds, why (copied; may be NULL) in the summary's
 * "detail". Flushes first. Returns 0, or -1. */
int store_session_interrupt(struct store *st, int64_t id, const char *why);

/* Closes the sessions a crash, kill -9 or power cut left open, as 'interrupted' with their true
 * extent and a summary from their rows; a session whose writer still runs (its kind's lock is
 * held: an ingest beside the daemon; for a writer of an older build, same boot and its pid
 * alive) is left alone. Returns how many, or -1. */
int store_close_orphans(struct store *st);

/* One aligned sample: NAN for a value that is not measured or stale (stored as NULL). */
struct store_sample {
    int64_t mono_ns;
    double utc_s, speed_mps, lat, lon, elevation_m, grade, heading_deg, wind_u_mps, wind_v_mps,
        air_temp_c, pressure_kpa, pack_v, pack_a, power_kw, energy_kwh, soc_pct, motor_rpm,
        battery_temp_c;
    /* schema 4: the rest of what a signal map feeds (speed_mps is the vehicle's speed by the
     * pipeline's precedence; bus_speed_mps the bus's own when it gave one) */
    double bus_speed_mps, aux_kw, motor_current_a, motor_voltage_v, motor_temp_c,
        controller_temp_c, throttle_pct, regen, brake, reverse, fault;
};

struct store_model {
    int64_t mono_ns;
    double power_kw, current_a, energy_kwh, soc_pct, soc_measured_current_pct, range_km,
        residual_kw, residual_mean_kw, residual_sd_kw;
};

/* Queue rows for the next flush. Return 0, or -1 when the queue cannot grow (out of
 * memory: the row is counted as dropped). */
int store_add_sample(struct store *st, int64_t session, const struct store_sample *s);
int store_add_model(struct store *st, int64_t session, const struct store_model *m);
/* A raw frame (can_id with bit 31 for 29 bits; flags 1 RTR, 2 FD, 4 error frame, BRS/ESI << 4):
 * into the session's open block of frames (frames.h), which goes into the queue when it is
 * full (4,096 frames or 2 s) or the session ends; store_add_frame_rec keeps how its log line was
 * written too, so that an export gives the line back. */
int store_add_frame(struct store *st, int64_t session, int64_t mono_ns, const char *iface,
                    uint32_t can_id, unsigned flags, const uint8_t *data, size_t len);
int store_add_frame_rec(struct store *st, int64_t session, const fb_frame *fr);
/* A flush also commits the open block of frames (evtelemd: a power cut then loses at most its
 * commit interval of frames; an ingest fills its blocks). */
void store_frames_commit_partial(struct store *st, int on);
int store_add_line(struct store *st, int64_t session, int64_t mono_ns, const char *source,
                   const char *line);
int store_add_signal(struct store *st, int64_t session, int64_t mono_ns, const char *name,
                     double value);
/* Events may belong to no session: session 0 is stored as NULL. */
int store_add_event(struct store *st, int64_t session, int64_t mono_ns, double utc_s,
                    const char *name, const char *detail);

/* MQTT outbox (bounded; pipeline/publish.c): a message queued with the next batch, so that it is
 * committed with the data it describes and survives a crash until the broker acknowledges it. */
int store_outbox_add(struct store *st, const char *topic, const char *payload, int qos, int retain);

struct store_outbox_row {
    int64_t id;
    const char *topic, *payload; /* valid during the callback only */
    int qos, retain;
};
/* Calls fn for up to max committed rows with id > after_id, oldest first. Returns the count,
 * or -1 with the message set. */
int store_outbox_fetch(struct store *st, int64_t after_id, int max,
                       void (*fn)(void *ctx, const struct store_outbox_row *r), void *ctx);
/* Deletes acknowledged rows (n ids, borrowed), in one transaction. Returns 0, or -1 with the
 * message set (the rows stay: sent again after a restart, at least once). */
int store_outbox_delete(struct store *st, const int64_t *ids, size_t n);
/* Rows in the outbox (kept by the store: no query), and the newest committed row's id (0 when
 * there has been none; ids are never reused). */
int64_t store_outbox_count(struct store *st);
int64_t store_outbox_last_id(struct store *st);
/* Drops the oldest QoS 0 rows, then the oldest rows, beyond max_rows. Returns how many were
 * dropped, or -1 with the message set. */
int64_t store_outbox_trim(struct store *st, int64_t max_rows);

/* Writes the queue in one transaction. Returns 0; -1 if the batch could not be written even
 * after making room (its rows are then counted as dropped and the queue emptied, so the
 * archive stays consistent and the caller goes on). */
int store_flush(struct store *st);

/* Why the last batch the archive could not take was dropped ("it is full and no closed
 * session is left to make room", "a reader (pid N, comm) held the archive ..."), or "". */
const char *store_drop_reason(struct store *st);

/* What the open did that its user should hear of, or "": "archive upgraded from schema 4 to
 * 5: its N raw frames stored one per row by an earlier build stay so, ...". */
const char *store_note(const struct store *st);

struct store_stats {
    int64_t batches, rows, dropped_rows, evicted_sessions;
    int64_t quota_bytes;
};
void store_get_stats(struct store *st, struct store_stats *s);

/* A session's committed samples and events (queued rows not counted). Returns 0, or -1. */
int store_session_counts(struct store *st, int64_t id, int64_t *samples, int64_t *events);

/* Re-ingest (schema/003 bundle_hash): stores a session's bundle hash (borrowed); finds the
 * first complete session of a hash (*complete_id, 0 if none) and counts its interrupted or
 * truncated ones (*others); deletes those (except keep_id), in retention's bounded steps,
 * returning how many. All return 0 (or the count), or -1 with the message set. */
int store_session_set_hash(struct store *st, int64_t id, const char *hash);
int store_bundle_find(struct store *st, const char *hash, int64_t *complete_id, int64_t *others);
int store_bundle_drop_partial(struct store *st, const char *hash, int64_t keep_id);

/* Errors: every function that can fail returns -1 (or NULL) and sets this message, which
 * stays until the next failure; none fails silently. The message (the store's storage). */
const char *store_error(struct store *st);

/* 1 once any statement found the file damaged (SQLITE_CORRUPT, SQLITE_NOTADB): the caller
 * stops and reports it (exit 1), it is not a full disk. store_error() has the message. */
int store_damaged(struct store *st);

/* For the tools: the raw handle (sqlite3 *), owned by the store. */
void *store_db(struct store *st);

#endif
