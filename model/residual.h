/* residual: closes the loop between the model and a measured drive. Re-runs the model in
 * shadow mode on the measured speed and elevation, takes the residual in battery power
 * (measured - predicted) and SOC, and for each effect of a fixed vocabulary adds it with one
 * parameter, fits the parameter by nonlinear least squares (GSL) on the first part of the
 * drive and scores it on the held-out rest. An effect is identified only when it is strongly
 * supported on the fitting part (BIC with an effective sample size) and improves the held-out
 * error; otherwise the answer is "none".
 *
 * The analysis allocates its work arrays once per call (never per model step) and does no
 * I/O. */
#ifndef EVTELEM_RESIDUAL_H
#define EVTELEM_RESIDUAL_H

#include <stddef.h>

#include "vehicle.h"

enum ev_effect {
    EV_EFFECT_ACCESSORY,  /* undeclared constant electrical load [kW] */
    EV_EFFECT_MASS,       /* undeclared mass [kg] */
    EV_EFFECT_HEADWIND,   /* constant wind along the travel, + against [m/s] */
    EV_EFFECT_ROLLING,    /* extra resistive force while moving [N] */
    EV_EFFECT_DRAG_AREA,  /* change of C_D A_f [m^2] */
    EV_EFFECT_DRIVETRAIN, /* factor on motor x transmission efficiency [fraction] */
    EV_EFFECT_REGEN,      /* regenerative braking ratio [fraction] */
    EV_EFFECT_CAPACITY,   /* factor on usable capacity [fraction]; SOC residual only: the
                             ch. 3 SOC driven by the measured current against the measured SOC */
    EV_EFFECT_CLIMATE,    /* a climate load [kW per K of |air - cabin| temperature]: only the
                             loop (loop.h) fits it, from a drive's measured air temperature */
    EV_EFFECT_COUNT
};
#define EV_EFFECT_NONE (-1)

struct ev_effect_info {
    const char *name;  /* "accessory", ... (the JSON contract's names) */
    const char *unit;  /* "kW", "kg", "m/s", "N", "m^2", "fraction" */
    double neutral;    /* value that changes nothing (0, or 1 for factors; regen: declared) */
    double scale;      /* typical size, for the fit's parameter scaling */
    double lo, hi;     /* physical bounds of the value */
};

const struct ev_effect_info *ev_effect_info(int effect);
/* Index of an effect by name, or EV_EFFECT_NONE. */
int ev_effect_find(const char *name);

/* A measured drive at a fixed step. The caller owns the arrays. */
struct ev_drive {
    size_t n;
    double dt_s;
    const double *speed_mps;
    const double *elevation_m;
    const double *power_w;  /* measured battery power, + = discharge */
    const double *soc;      /* measured SOC [fraction], or NULL */
    const double *current_a;/* measured pack current [A], + = discharge, or NULL (then power /
                               the model's pack voltage) */
};

/* Shadow run of v over speed/elevation (n samples, used as given) with one effect of size
 * value added (effect EV_EFFECT_NONE: the declared model). Writes the predicted battery power
 * [W] and SOC [fraction] of each sample to p_w and soc (n each; sample 0 is the initial state,
 * power 0). Returns 0, or -1 if the vehicle cannot be simulated. */
int ev_shadow_run(const struct ev_vehicle *v, const double *speed_mps, const double *elev_m,
                  size_t n, double dt_s, int effect, double value, double *p_w, double *soc);

/* The same shadow run's pack current [A] per sample (Eq. 18), into i_a (n). */
int ev_shadow_current(const struct ev_vehicle *v, const double *speed_mps, const double *elev_m,
                      size_t n, double dt_s, int effect, double value, double *i_a);

/* Centered moving average over +-half samples (shorter at the ends). */
void ev_smooth(const double *in, double *out, size_t n, int half);

/* Moving average of elev over +-half_m of travelled distance (from speed at dt_s steps):
 * GPS elevation must be smoothed along the road, not in time, before it is differentiated
 * into a grade (ch. 2 section 4.2.1 traces the largest residual to whole-metre elevation). */
void ev_smooth_by_distance(const double *speed_mps, const double *elev_m, double *out,
                           double *dist, size_t n, double dt_s, double half_m);
/* (dist: caller scratch of n doubles) */

enum ev_signal {
    EV_SIG_SPEED, EV_SIG_SPEED2, EV_SIG_ACCEL, EV_SIG_GRADE, EV_SIG_ELEVATION, EV_SIG_TIME,
    EV_SIG_MOVING, EV_SIG_COUNT
};
const char *ev_signal_name(int signal);

struct ev_residual_opts {
    double heldout_frac;     /* last fraction of samples held out: 0.3 */
    double block_s;          /* the fit compares block means of this length [s]: 10 */
    int smooth_speed_half;   /* speed smoothing, samples each side: 0 (timing matters) */
    double smooth_elev_m;    /* elevation smoothing over +- this distance [m]: 100 */
    double bic_threshold;    /* required BIC drop (strong evidence): 10 */
    double min_improvement;  /* required relative held-out power RMSE gain: 0.02 */
    double ambiguity;        /* runner-up within this share of the best's explained SSE: 0.9 */
};
void ev_residual_defaults(struct ev_residual_opts *o);

struct ev_candidate {
    int effect;
    int fitted;                      /* 0: not applicable (capacity without SOC) or failed */
    double value, stderr_value;      /* in the effect's unit */
    double delta_bic;                /* versus the declared model, on the fitting part */
    double explained;                /* share of the fitting part's residual SSE removed */
    double heldout_energy_error_pct; /* (predicted - measured) / measured energy, held out */
    double heldout_power_rmse_kw;
    double heldout_soc_rmse_pct;     /* NAN without SOC */
    int significant;
};

struct ev_residual_report {
    size_t n, n_fit;
    double before_energy_error_pct, before_power_rmse_kw, before_soc_rmse_pct;
    double after_energy_error_pct, after_power_rmse_kw, after_soc_rmse_pct;
    double residual_mean_kw, residual_sd_kw;   /* declared model, whole drive */
    double n_eff_ratio;                        /* effective / actual samples (autocorrelation) */
    double corr[EV_SIG_COUNT];                 /* Pearson(residual, signal), whole drive */
    double corr_after[EV_SIG_COUNT];           /* the same after the chosen effect, held out */
    struct ev_candidate cand[EV_EFFECT_COUNT];
    int chosen;                                /* effect or EV_EFFECT_NONE */
    int ambiguous_with;                        /* effect or EV_EFFECT_NONE */
    int second_effect;                         /* a second effect still helps on top: the
                                                  residual is not one effect of the vocabulary */
    int confident;                             /* 1: unambiguous, no second effect, and nothing
                                                  left correlated with the signals */
};

/* Runs the analysis. rep is filled; returns 0, or -1 for invalid input (fewer than 60
 * samples, no measured power, a vehicle that cannot be simulated, out of memory). */
int ev_residual_analyze(const struct ev_vehicle *v, const struct ev_drive *d,
                        const struct ev_residual_opts *o, struct ev_residual_report *rep);

/* The analysis's prepared inputs: the smoothed speed and elevation it runs the model on.
 * Writes n samples to each (for plots and exports); scratch: n doubles. */
void ev_residual_prepare(const struct ev_drive *d, const struct ev_residual_opts *o,
                         double *speed_mps, double *elev_m, double *scratch);

/* Adds one effect of size value to a model step's inputs (the capacity: to d's capacity),
 * on top of what in already holds (a headwind adds to the step's wind along the travel). The
 * climate load depends on each step's temperatures: the loop adds it (loop_run), not this. */
struct ev_derived;
struct ev_step_in;
void ev_effect_add(const struct ev_vehicle *v, struct ev_derived *d, struct ev_step_in *in,
                   int effect, double value);

/* Pearson correlation of a and b over [lo, hi); NAN for fewer than 3 samples. */
double ev_pearson(const double *a, const double *b, size_t lo, size_t hi);

/* The signals the residual is correlated with (enum ev_signal), sig[s * n + i], from the
 * prepared speed and elevation. */
void ev_residual_signals(const struct ev_drive *d, const double *sp, const double *el, double *sig);

/* Applies an identified effect to a vehicle profile in memory (for --apply): accessory adds
 * to accessory_w, mass to payload_kg, headwind sets the environment's wind, rolling and
 * drag_area adjust crr/cd (traditional), a_rr/a_d (advanced) or the road load's a and c,
 * drivetrain scales the motor
 * efficiency, regen sets the ratio, capacity scales the pack's capacity factor; the climate
 * load, a condition of each drive, changes nothing. */
void ev_effect_apply(struct ev_vehicle *v, int effect, double value);

#endif
