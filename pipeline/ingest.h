/* ingest: runs a recorded drive (a bundle folder) through the pipeline: decode, clock offsets,
 * alignment onto the grid, shadow-mode model, archive (issue 4).
 *
 * A bundle is a folder of:
 *   can.log     candump -l lines, any number of interfaces
 *   gps.nmea    NMEA 0183; each line optionally prefixed by its receive time in candump style,
 *               "(1700000000.123456) $GPRMC,...", else timed by RMC/GGA UTC and the RMC date
 *   wind.nmea   the anemometer's lines (MWV), same prefix rule
 *   bundle.ini  optional:
 *                 [bundle] vehicle = PRESET|FILE, dbc = FILE, signal_map = FILE,
 *                          name = TEXT, gps_offset_s = S (GPS clock minus CAN clock),
 *                          wind_offset_s = S
 *                 [set]    section.key = value    profile overrides, as evtelem sim --set
 * Without bundle.ini: the NetGain DBC and its map, the vw-beetle profile, offsets estimated.
 * The GPS offset is estimated by cross-correlating GPS speed with the speed the motor rpm gives
 * (gear ratio and tire radius of the profile), unless bundle.ini states it. */
#ifndef EVTELEM_INGEST_H
#define EVTELEM_INGEST_H

#include <signal.h>
#include <stdint.h>

#include "pipeline.h"
#include "publish.h"
#include "store.h"

struct ingest_opts {
    const char *bundle;        /* folder */
    const char *vehicle;       /* overrides bundle.ini's vehicle, may be NULL */
    double grid_hz;            /* 10 */
    int keep_raw;              /* store the raw CAN frames too */
    int progress;              /* draw a progress bar on stderr */
    struct publisher *pub;     /* MQTT, or NULL (borrowed) */
    double speed;              /* 0: as fast as possible; 1: real time; X: X times */
    const char *name;          /* the session's name, or NULL (bundle.ini's name=, if any) */
    int split;                 /* sessions by the start/stop rules (pipeline.h), not one */
    double start_after_s, stop_after_s; /* their hysteresis; 0 = defaults (3 s, 300 s) */
    /* called for every session closed, or NULL */
    void (*on_session)(void *ctx, const struct pipeline_session *s);
    void *ctx;
    /* set (to the signal's number) by a SIGINT or SIGTERM handler, or NULL: the ingest stops
     * after the batch it is in and closes the open session as interrupted (its rows kept) */
    volatile sig_atomic_t *stop;
    int force;                 /* store a bundle again even if it is stored completely */
    /* read the logs whole into memory before aligning them (the way for logs out of time
     * order, taken by itself when it finds one); else they are streamed, a second read of
     * the files, in memory bounded by the read-ahead (tests compare the two ways) */
    int in_memory;
};

/* Inputs and clocks of the whole bundle; the session fields are those of the last session
 * closed (the only one without --split). */
struct ingest_summary {
    int64_t session;
    long sessions;                          /* closed by this ingest */
    double duration_s, distance_km;
    double start_utc_s;                     /* NAN when no GPS time */
    double energy_measured_kwh, energy_model_kwh, energy_error_pct; /* NAN: not measured */
    double soc_start_pct, soc_end_pct;      /* the car's own, else the ch. 3 estimate */
    const char *soc_source;                 /* "bus", "current" or NULL (pipeline.h) */
    double soc_estimate_start_pct, soc_estimate_end_pct; /* the estimate beside the bus's */
    double model_soc_end_pct;
    const char *speed_source;               /* "bus", "gps", "rpm" or NULL */
    struct pipeline_refused refused;        /* values refused (out of range), whole bundle */
    double gps_offset_s;                    /* applied to GPS (and wind, unless configured) */
    int gps_offset_estimated;               /* 1 estimated, 0 from bundle.ini */
    double gps_offset_corr;                 /* correlation at the estimate */
    long can_frames, can_decoded, gps_fixes, wind_samples, samples;
    long parse_errors;
    long dropped_batches;                   /* batches the archive could not take */
    long rows_dropped;                      /* their rows */
    char drop_reason[512];                  /* why (store_drop_reason) */
    long out_of_window;                     /* samples a day or more from the rest, dropped */
    long clock_steps;                       /* backward time steps found in the logs */
    int read_whole;                         /* the logs were read whole into memory (out of
                                             * time order, or in_memory), not streamed */
    int gps_offset_rejected;                /* the estimate was not trusted (see the summary) */
    char first_error[256];                  /* "file:line: why" of the first bad input */
    int interrupted;                        /* the signal that stopped it before the end
                                               (*stop), or 0 (also for one after the last
                                               batch: nothing was cut) */
    int64_t already;                        /* the bundle is stored completely as this
                                               session: nothing was stored (without force) */
    long replaced;                          /* interrupted or truncated sessions of the same
                                               bundle deleted after it was stored whole */
    char bundle_hash[64];                   /* "fnv1a64:<hex>:<bytes>" */
    long raw_only;                          /* --raw of a log nothing decodes: its frames were
                                               stored (this many), no rows: the session is them */
};

/* Ingests the bundle into st as one new session. Returns 0 (also when *o->stop stopped it:
 * then sum->interrupted is the signal and sum->session the session closed as interrupted), or
 * -1 with a message in err (the session begun is closed as interrupted). */
int ingest_bundle(struct store *st, const struct ingest_opts *o, struct ingest_summary *sum,
                  char *err, size_t len);

/* The bundle's identity: FNV-1a 64 over the names, sizes and contents of the folder's
 * regular files in name order, and their total size: "fnv1a64:<16 hex>:<bytes>" into out
 * (at least 48 bytes). A content identity against accidents (the same drive ingested twice),
 * not against an adversary. Returns 0, or -1 with a message in err. */
int ingest_bundle_hash(const char *dir, char *out, size_t len, char *err, size_t elen);

/* Offset (seconds) that best aligns b onto a (b's clock minus a's), by cross-correlation of the
 * two series resampled at step_s, searched over +-max_lag_s; *corr gets the correlation.
 * Returns NAN when the series overlap too little. */
double ingest_xcorr_offset(const double *ta, const double *va, size_t na, const double *tb,
                           const double *vb, size_t nb, double step_s, double max_lag_s,
                           double *corr);

#endif
