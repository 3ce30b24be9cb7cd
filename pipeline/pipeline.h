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

/* The aligned channels. Speed, position, course, elevation and UTC come from the GPS
 * (PIPE_SPEED .. PIPE_UTC); the car's own from the CAN through the signal map or OBD-II
 * (PIPE_PACK_V .. PIPE_FAULT: every input a map accepts); wind from the anemometer (MWV: angle
 * from the bow where it comes from; speed negative = apparent wind). Units: m/s, degrees, m,
 * UTC epoch s, V, A (+ = discharge), rpm, degC, %, kW (+ = drawn), 0/1 for the flags.
 *
 * The vehicle's speed, by precedence (docs/pipeline.md): the bus's (PIPE_BUS_SPEED, a mapped
 * speed_kmh or PID 0D), else the GPS's, else the motor rpm through the profile's gearing. Its
 * SOC: the bus's (PIPE_SOC, a mapped soc_pct or PID 5B; a BMS's zeros before its first real
 * reading are not readings), else the chapter 3 estimate from the measured current, else none.
 *
 * Every sample is checked against the channel's physical limits (pipeline_push); one outside
 * is refused and counted by the channel's column name. */
enum pipe_ch {
    PIPE_SPEED, PIPE_LAT, PIPE_LON, PIPE_ALT, PIPE_COURSE, PIPE_UTC,
    PIPE_PACK_V, PIPE_PACK_A, PIPE_RPM, PIPE_BATT_T, PIPE_SOC,
    PIPE_BUS_SPEED, PIPE_AIR_T, PIPE_AUX, PIPE_MOTOR_A, PIPE_MOTOR_V, PIPE_MOTOR_T, PIPE_CTRL_T,
    PIPE_THROTTLE, PIPE_REGEN, PIPE_BRAKE, PIPE_REVERSE, PIPE_FAULT,
    PIPE_WIND_ANGLE, PIPE_WIND_SPEED, PIPE_COUNT
};
#define PIPE_GPS_LAST PIPE_UTC    /* PIPE_SPEED .. this: the GPS's */
#define PIPE_CAN_LAST PIPE_FAULT  /* PIPE_PACK_V .. this: the CAN's */

/* The channel's column name in the archive's samples ("speed_mps", "bus_speed_mps", ...), the
 * name its refusals are counted under. */
const char *pipeline_channel_name(enum pipe_ch ch);

/* 1 when value is within ch's physical limits (latitude -90..90, GPS speed 0..150 m/s, pack
 * voltage 0..2000 V, SOC 0..100 %, ...; the table in pipeline.c). */
int pipeline_value_ok(enum pipe_ch ch, double value);

/* Values refused before they reached a row, by what refused them: a DBC signal outside its
 * declared range ("MESSAGE.SIGNAL"), a channel outside its limits (its column name), a gpsd
 * fix ("gpsd.mode", "gpsd.latitude", ...). At most PIPE_MAX_REFUSED names; more are counted
 * under "other". */
#define PIPE_MAX_REFUSED 32
struct pipeline_refused {
    size_t n;
    struct {
        char what[96];
        int64_t count;
    } e[PIPE_MAX_REFUSED];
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
    double energy_measured_kwh;            /* NAN when no row had a measured power */
    double energy_model_kwh, energy_error_pct; /* error NAN without both energies */
    double soc_start_pct, soc_end_pct;     /* the car's own (soc_source "bus") if the session
                                              had one, else the ch. 3 estimate from the
                                              measured current ("current"); NAN: neither */
    const char *soc_source;                /* "bus", "current" or NULL; static */
    double soc_estimate_start_pct, soc_estimate_end_pct; /* the ch. 3 estimate; NAN without
                                              current */
    double model_soc_end_pct;
    const char *speed_source;              /* what gave most of its rows' speed: "bus", "gps",
                                              "rpm", or NULL (no speed); static */
    long speed_rows[3];                    /* rows whose speed came from the bus, GPS, rpm */
    long power_rows;                       /* rows with a measured power */
    long model_rows;                       /* rows the model ran on (it needs a speed) */
    long samples;
    struct pipeline_refused refused;       /* during the session */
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

/* Feeds one sample; -1 if rejected (outside the channel's limits: counted as refused under its
 * column name; not finite, or back in time for its channel). A SOC of 0 before the first
 * nonzero one is a BMS that has not woken: dropped, 0, and not counted. */
int pipeline_push(struct pipeline *p, enum pipe_ch ch, double t_s, double value);

/* A value a source refused before it became a sample (what: see struct pipeline_refused;
 * copied); counted in the open session's summary and in pipeline_refusals' totals. */
void pipeline_refuse(struct pipeline *p, const char *what, int64_t n);

/* What gave the latest row's speed ("bus", "gps", "rpm"), or NULL: the health topic's. */
const char *pipeline_speed_source(const struct pipeline *p);

/* Every refusal since the pipeline began (the health topic's "out_of_range"). */
const struct pipeline_refused *pipeline_refusals(const struct pipeline *p);

/* The counts of r as a JSON object into buf ({"NETGAIN_STATUS.MotorRPM": 12, "lat": 1}; "{}"
 * when none). Returns buf. */
char *pipeline_refused_json(const struct pipeline_refused *r, char *buf, size_t len);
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
