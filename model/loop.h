/* loop: closes the loop on measured drives (issue 13). One or several drives, each with
 * whatever it measured: battery power (or only the SOC), wind, air density, battery
 * temperature, a separately measured accessory load, and gaps. The model runs in shadow mode
 * on each drive with everything it measured; the residual is compared in 10 s block means of
 * battery power, or, on a drive that logs only the SOC, as the energy the SOC implies over
 * windows between its steps (the chapter 3 battery model turns the model's current into its
 * SOC). Up to three effects of the vocabulary (residual.h) are selected jointly, each
 * linearised around the declared model: every subset is fitted by least squares, scored by
 * the BIC on the fitting part and by its error on the held-out part (the last 30 % of each
 * drive, or, with three drives or more, each drive predicted from a fit on the others). A
 * load that switches on or off partway is a candidate with its times. Guard rails: only a
 * physical value that improves the held-out error is named; effects whose signatures are
 * nearly collinear are reported as ambiguous, never split. The chosen set is then refined by
 * Gauss-Newton on the full model and every figure is from exact runs.
 *
 * Two kinds of effect (issue 21): the car's properties (mass, rolling, drag_area, drivetrain,
 * regen, capacity, a constant accessory load), one value for every drive, which a calibrated
 * profile carries; and the day's conditions (a wind along the travel, a climate load that
 * follows the air temperature), which belong to each drive and never go into a profile.
 * Pooled drives carry a wind of their own each (the days' winds averaging to none), and a
 * held-out drive is judged after its own wind. Every value is bounded relative to the declared
 * car; a fit that presses against a bound is not named. Every drive's predicted energy comes
 * with an interval from the held-out spread.
 *
 * Pure: numbers in, numbers out; allocates its work arrays once per call. */
#ifndef EVTELEM_LOOP_H
#define EVTELEM_LOOP_H

#include <stddef.h>

#include "residual.h"
#include "vehicle.h"

#define EV_LOOP_MAX_EFFECTS 6 /* three power effects, the drives' winds, the capacity */

/* A measured drive with every channel. d holds speed, elevation, power, SOC and current
 * (residual.h: NULL where not measured); the rest are NULL when not measured, and inside an
 * array NAN marks a sample without the value. */
struct ev_meas {
    struct ev_drive d;
    const unsigned char *valid;      /* 1 = measured sample, 0 = in a gap (skipped); NULL = all */
    const double *wind_mps;          /* true wind speed, with */
    const double *wind_angle_rad;    /* its angle from the direction of travel (ev_airflow) */
    const double *air_density_kg_m3; /* from the air temperature and pressure */
    const double *battery_temp_c;    /* the pack's temperature (ch. 3 Eq. 10) */
    const double *accessory_w;       /* the accessories' measured draw */
    const double *air_temp_c;        /* ambient, for the climate load */
    const double *cabin_temp_c;      /* the cabin's, where logged (else the set temperature) */
    const double *climate_on;        /* the climate system on (nonzero) or off (0) */
    int road_as_given;               /* 1: elevation_m is already a conditioned profile (the
                                        archive's own grade, integrated): no second smoothing */
};

struct ev_loop_opts {
    double heldout_frac;    /* with fewer than 3 drives, the last share of each: 0.3 */
    double block_s;         /* power blocks: 10 s */
    double soc_window_s;    /* SOC windows at least this long: 120 s */
    double bic_threshold;   /* the BIC drop an effect must bring: 10 */
    double min_improvement; /* relative held-out gain an effect must bring: 0.02 */
    double collinear;       /* |cosine| of two signatures above which they are ambiguous: 0.95 */
    int max_effects;        /* power effects selected together: 3 */
    int switching;          /* 1: look for a load that switches (single drive) */
    unsigned effects;       /* the vocabulary to consider, bit (1 << EV_EFFECT_*); 0 = all
                               (on a chassis dyno, e.g., no wind and no road to vary) */
    double climate_set_c;   /* the cabin's set temperature where none is logged: 21 degC */
    double interval_level;  /* the prediction intervals' level: 0.8 */
    double prior_interval_pct; /* a calibration's interval (its profile's [calibration]) for
                                  drives the analysis itself cannot spread: NAN = none */
};
void ev_loop_defaults(struct ev_loop_opts *o);

struct ev_loop_effect {
    int effect;             /* EV_EFFECT_* */
    double value;           /* in the effect's unit (residual.h) */
    double plus_minus;      /* one standard error */
    double from_s, to_s;    /* a switching load: on from from_s to to_s, seconds from its
                               drive's start; NAN when it holds the whole drive (to_s NAN:
                               on to the end) */
    size_t drive;           /* the drive a switching load was found on */
    int ambiguous_with;     /* an effect with a nearly collinear signature, or EV_EFFECT_NONE */
    double delta_bic;       /* the BIC it saves (what dropping it would cost) */
    int scope;              /* EV_SCOPE_VEHICLE (the car's, applied) or EV_SCOPE_DRIVE */
    int per_drive;          /* 1: a value for each drive (ev_loop_drive_report.headwind_mps);
                               value is then their RMS */
};
enum { EV_SCOPE_VEHICLE, EV_SCOPE_DRIVE };
/* The scope of an effect: the day's conditions (headwind, climate) are the drive's. */
int ev_loop_scope(int effect);

struct ev_loop_metrics {
    double energy_error_pct; /* (predicted - measured) / measured; measured: the battery's,
                                or on a SOC-only drive the SOC-implied energy */
    double power_rmse_kw;    /* per second; NAN without measured power */
    double soc_rmse_pct;     /* model SOC against the measured; NAN without SOC */
};

struct ev_loop_drive_report {
    size_t samples, heldout; /* measured samples; those scored as held out */
    int soc_only;            /* compared through the SOC */
    struct ev_loop_metrics before, after; /* over the whole drive; after: the effects as
                                             predicted for it (with 3+ drives, from the
                                             others' fit) */
    double energy_measured_kwh, energy_model_kwh;
    double energy_interval_pct; /* the prediction's interval (after): |energy error| within it
                                   at the report's interval_level; NAN when none */
    double before_interval_pct; /* the same for before, the declared car's prediction */
    double headwind_mps;     /* the drive's own wind when the drives' winds are named, NAN */
    double climate_kw;       /* the named climate load's mean over the drive [kW], NAN */
};

struct ev_loop_report {
    int n_effects;
    struct ev_loop_effect effects[EV_LOOP_MAX_EFFECTS]; /* the strongest first */
    int chosen;              /* effects[0].effect, or EV_EFFECT_NONE */
    char reason[256];        /* why nothing was named (or a caveat), "" otherwise */
    struct ev_candidate cand[EV_EFFECT_COUNT]; /* each effect alone */
    struct ev_loop_metrics before, after;      /* the held-out parts, pooled */
    int leave_one_out;       /* 1: held out by whole drives */
    size_t n_drives, n_samples, n_fit, n_heldout;
    int soc_only;            /* every drive compared through its SOC */
    double residual_mean_kw, residual_sd_kw;   /* declared model, all drives */
    double corr[EV_SIG_COUNT];                 /* of the residual, first drive */
    size_t grade_clamped;    /* steps of the conditioned roads still at the grade clamp */
    double step_s;           /* the analysis's step: a drive sampled faster than 1 s is
                                averaged to 1 s steps first (loop_step.c); counts of samples
                                are the drives' own */
    char bound_of[EV_EFFECT_COUNT][160]; /* a candidate that presses against its physical
                                            bound: which bound ("" inside) */
    double interval_level;   /* of every energy_interval_pct */
    int interval_method;     /* EV_INTERVAL_* */
    double calib_interval_pct; /* what a profile calibrated on these drives predicts within:
                                  the spread of the held-out drives as the car's properties
                                  alone predict them (a profile carries no condition); with
                                  3+ drives, else NAN */
};
enum {
    EV_INTERVAL_NONE,
    EV_INTERVAL_HELDOUT_DRIVES, /* the other drives' held-out errors (leave one drive out) */
    EV_INTERVAL_PROFILE,        /* the profile's calibration (prior_interval_pct) */
    EV_INTERVAL_BLOCKS          /* the drive's own held-out part: its bias and its blocks' spread */
};

/* Runs the analysis on n drives (1 .. 1000). rep and per_drive (n entries) are filled.
 * Returns 0, or -1 for invalid input (a drive under 120 measured samples or with nothing to
 * compare, a vehicle that cannot be simulated, out of memory). */
int ev_loop_analyze(const struct ev_vehicle *v, const struct ev_meas *drives, size_t n,
                    const struct ev_loop_opts *o, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per_drive);

/* The shadow run of one measured drive with k effects (switching ones by their from/to),
 * writing predicted battery power [W] (NAN in gaps) and SOC [fraction] per sample. The road
 * is the drive's elevation through the grade conditioning. Returns 0 or -1. */
int ev_loop_shadow(const struct ev_vehicle *v, const struct ev_meas *m,
                   const struct ev_loop_effect *eff, int k, double *p_w, double *soc);

/* Writes every effect of the car (scope EV_SCOPE_VEHICLE) into the vehicle (ev_effect_apply);
 * a switching load as its average over the drives it was found on (its share of their time).
 * The day's conditions (wind, climate) are never written. */
void ev_loop_apply(struct ev_vehicle *v, const struct ev_loop_report *rep,
                   const struct ev_meas *drives, size_t n);

#endif
