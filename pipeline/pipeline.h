/* pipeline: everything after the source boundary, shared by `evtelem ingest` (recorded
 * bundles) and evtelemd (live sources): alignment onto the grid, speed, distance and causal
 * grade, wind as a vector, the model in shadow mode, sessions, the archive and MQTT.
 *
 * Sources push samples of the channels below in time order per channel, in seconds on the one
 * monotonic timeline; pipeline_run() then processes every grid point that is decided (see
 * align.h). Sessions:
 *   auto_sessions = 0  one session, begun at create, closed by pipeline_finish();
 *   auto_sessions = 1  a session starts once the car has been active for start_after_s (active:
 *                      moving faster than active_speed_mps, or controller traffic on the CAN:
 *                      pack voltage, current or rpm fresh), with those start_after_s of rows
 *                      kept; it stops once it has been inactive for stop_after_s (hysteresis:
 *                      a stop at a light is not the end of a drive). A session runs from its
 *                      first active row to its last: inactive rows are held back (not stored,
 *                      not published) until activity resumes, and dropped when the session
 *                      stops; rows outside sessions are not stored. stop_after_s x grid_hz is
 *                      at most 36000 rows (10 MB held).
 * The model's SOC and the chapter 3 estimate run on across sessions of one pipeline (the pack
 * is not recharged by parking); distance and energies start at 0 in every session.
 *
 * One thread. Ownership: the pipeline borrows veh, st and pub; strings are copied. */
#ifndef EVTELEM_PIPELINE_H
#define EVTELEM_PIPELINE_H

#include <stdint.h>

#include "publish.h"
#include "store.h"
#include "vehicle.h"

/* The aligned channels. Speed, position, course, elevation and UTC come from the GPS; pack
 * voltage, current, rpm, battery temperature and SOC from the CAN; wind from the anemometer
 * (MWV: angle from the bow where it comes from; speed negative = apparent wind). */
enum pipe_ch {
    PIPE_SPEED, PIPE_LAT, PIPE_LON, PIPE_ALT, PIPE_COURSE, PIPE_UTC, PIPE_PACK_V, PIPE_PACK_A,
    PIPE_RPM, PIPE_BATT_T, PIPE_SOC, PIPE_WIND_ANGLE, PIPE_WIND_SPEED, PIPE_COUNT
};

/* Live: how long past its due time (its last sample plus its interval) a signal's next sample
 * is waited for: its delivery through the kernel, gpsd and the loop. The daemon's tick runs
 * this long after each grid point, when a signal without samples stops holding it. */
#define PIPE_LATE_S 0.05

struct pipeline_session {
    int64_t id;
    double t_start_s, t_end_s;             /* monotonic timeline, first and last row */
    double start_utc_s;                    /* NAN when no GPS time */
    double distance_km;
    double energy_measured_kwh, energy_model_kwh, energy_error_pct; /* error NAN if no energy */
    double soc_start_pct, soc_end_pct;     /* ch. 3 estimate from the measured current */
    double model_soc_end_pct;
    long samples;
};

struct pipeline_opts {
    const struct ev_vehicle *veh;  /* borrowed, must outlive the pipeline */
    const char *profile;           /* the profile spec, stored with the session */
    const char *profile_sets;      /* its overrides, "section.key=value" lines, or NULL */
    const char *source;            /* "bundle:<dir>" or "live" */
    const char *name;              /* the session's name, or NULL */
    const char *boot_id;           /* NULL for recordings */
    double grid_hz;                /* 10 */
    double t_start_s;              /* the first grid point */
    struct store *st;
    struct publisher *pub;         /* NULL: no MQTT */
    int auto_sessions;
    double start_after_s;          /* 3 (at most 10) */
    double stop_after_s;           /* 300 */
    double active_speed_mps;       /* 0.5 */
    double snapshot_hz;            /* MQTT snapshots per second (0 = 1; at most grid_hz) */
    double max_wait_s;             /* live: decide a grid point at most this late, and without
                                      waiting for a signal PIPE_LATE_S past its next sample's
                                      due time (align.h); 0 = offline, wait for every signal */
    int64_t session;               /* auto_sessions 0: an open session to use (its start is
                                      set at the close), or 0 to begin one */
    const char *summary_extra;     /* JSON members appended to every session summary, or NULL */
    /* called after each second of data is committed (pacing, MQTT service, health), and when
     * a session closes (its summary JSON already stored and published); either may be NULL.
     * Offline without MQTT (no pub, max_wait_s 0) rows are committed every 10 s of data. */
    void (*on_second)(void *ctx, double t_s, double utc_s);
    void (*on_session_end)(void *ctx, const struct pipeline_session *s);
    void *ctx;
};

struct pipeline;

/* Returns NULL with a message in err (bad options, the vehicle cannot be simulated, no memory,
 * or the archive refused the session). */
struct pipeline *pipeline_create(const struct pipeline_opts *o, char *err, size_t len);

/* Closes the open session (if any) and frees. NULL ignored. Returns 0, or -1 if the archive
 * refused the close (the message in store_error). */
int pipeline_finish(struct pipeline *p);
void pipeline_destroy(struct pipeline *p);

/* Feeds one sample; -1 if rejected (not finite, or back in time for its channel). */
int pipeline_push(struct pipeline *p, enum pipe_ch ch, double t_s, double value);
/* No more samples of ch will come (a channel the source does not have: at once). */
void pipeline_end_channel(struct pipeline *p, enum pipe_ch ch);

/* Live: no source provides ch for now (grid points do not wait for it); 0 undoes it. */
void pipeline_channel_absent(struct pipeline *p, enum pipe_ch ch, int absent);

/* Live: UTC for rows without a GPS time, as CLOCK_REALTIME - CLOCK_MONOTONIC (the system
 * clock once NTP has set it); NAN = none. Rows with a GPS time keep it. */
void pipeline_set_utc_offset(struct pipeline *p, double real_minus_mono_s);

/* Processes the grid points decided at watermark_s (HUGE_VAL: the input has ended), up to
 * t_last_s (HUGE_VAL: no limit). Returns the number processed. */
long pipeline_run(struct pipeline *p, double watermark_s, double t_last_s);

/* An event at t_s: stored in the open session (or in none, as session NULL) and published as
 * event/<name> when it belongs to a session. detail is JSON or NULL. */
void pipeline_event(struct pipeline *p, double t_s, double utc_s, const char *name,
                    const char *detail);

/* The open session's id, or 0. */
int64_t pipeline_session(const struct pipeline *p);
/* Sessions closed so far, grid points processed, samples rejected by the aligner. */
long pipeline_sessions_closed(const struct pipeline *p);
long pipeline_steps(const struct pipeline *p);
long pipeline_rejected(const struct pipeline *p);
/* The latest grid point's time and the open session's running summary (NULL when none). */
const struct pipeline_session *pipeline_current(const struct pipeline *p);

#endif
