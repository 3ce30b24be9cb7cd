/* align: puts signals that arrive at their own rates onto one fixed time grid (issue 4), as a
 * stream, so that the live daemon and the offline ingest share it.
 *
 * Each signal is pushed in time order (seconds on the one monotonic timeline). A grid point
 * t is emitted once it is decided for every signal: its stream has reached t, or the caller's
 * watermark (the time every source has passed) is a staleness limit beyond t. Per signal:
 *   ALIGN_LINEAR  linear interpolation between the samples either side of t, when both are
 *                 within the staleness limit of t; else the nearer one if it is within the
 *                 limit (at a stream's ends); else NAN. Never a value outside its neighbours.
 *   ALIGN_HOLD    the last sample at or before t if it is within the limit, else NAN (states,
 *                 counters, flags).
 *   ALIGN_ANGLE   like LINEAR on the unit circle, in degrees [0, 360) (headings, wind
 *                 directions): 350 and 10 give 0, not 180.
 * Example: LINEAR, stale 1 s, samples (0.0, 10) (0.5, 20): t = 0.25 gives 15; t = 2.0 gives
 * NAN (the last sample is 1.5 s old).
 *
 * No allocation after align_create; one aligner per pipeline, not shared between threads. */
#ifndef EVTELEM_ALIGN_H
#define EVTELEM_ALIGN_H

#include <stddef.h>

#define ALIGN_MAX_SIGNALS 32
#define ALIGN_RING 1024 /* samples kept per signal: 10 s of a 100 Hz signal */

enum align_kind { ALIGN_LINEAR, ALIGN_HOLD, ALIGN_ANGLE };

struct align_def {
    const char *name;       /* static storage, for messages */
    enum align_kind kind;
    double stale_s;         /* beyond this from t, a sample does not count */
};

struct aligner;

/* A grid of period_s from start_s (the first grid point). defs (n <= ALIGN_MAX_SIGNALS) is
 * copied. Returns NULL on bad arguments or no memory. */
struct aligner *align_create(const struct align_def *defs, int n, double period_s, double start_s);
void align_destroy(struct aligner *a);

/* Live use: a grid point waits for each signal's next sample only while that sample can still
 * come in time, so that it is interpolated as offline (a 5 Hz GPS on a 10 Hz grid: every
 * other point lies between two fixes, and holding the older one makes the speed a staircase
 * and the model's acceleration alternate between 0 and double). A signal holds point t back
 *   until late_s after its next sample is due (its last sample plus the longest of its last
 *   8 intervals within its staleness limit; at t itself for a signal without a sample or an
 *   interval yet), and
 *   at most max_wait_s after t (the latency bound; a signal slower than that is held).
 * A signal that stopped (a lost GPS, an unplugged sensor) thus holds points late_s after their
 * time, not max_wait_s. When its wait is over the signal gives its last sample within the
 * limit instead of an interpolation (a gap's edge rule). Default: no limit (offline, exact). */
void align_set_max_wait(struct aligner *a, double max_wait_s, double late_s);

/* Feeds one sample of signal k. Returns 0; -1 if it is not finite or goes back in time for its
 * signal (counted in align_rejected, never used). */
int align_push(struct aligner *a, int k, double t_s, double value);

/* Emits the next grid point if it is decided given watermark_s (HUGE_VAL at the end of the
 * input). Writes its time and one value per signal (NAN = none) and returns 1; returns 0 if
 * the next point is not decided yet, lies after the watermark, or if every signal is absent
 * (nothing to align: no point is made up). With watermark HUGE_VAL and every signal ended,
 * every later point is decided: the caller bounds the loop (pipeline_run's t_last_s). */
int align_next(struct aligner *a, double watermark_s, double *t_grid_s, double *values);

/* Marks signal k's stream as ended: no more samples will come, so it holds no grid point back
 * (a channel the bundle does not have is ended from the start). */
void align_end(struct aligner *a, int k);

/* Live: signal k has no source at the moment (none configured), so grid points do not wait for
 * it; unlike align_end this can be undone when a source appears (SIGHUP). */
void align_set_absent(struct aligner *a, int k, int absent);

/* The time of the grid point align_next() decides next (it may not be decided yet). */
double align_next_time(const struct aligner *a);

/* Samples rejected (not finite, back in time, or pushed out of a full ring while the grid still
 * needed them). */
long align_rejected(const struct aligner *a);

#endif
