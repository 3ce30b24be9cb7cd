/* fit: the calibration loops of the thesis. A bounded nonlinear least-squares driver (GSL's
 * trust-region solver; the thesis used Gauss-Newton), the coastdown fit of ch. 2 section 3
 * (a_D, b_D, a_rr, b_rr, d_rr, alpha, beta from velocity-time runs) and the battery fit of
 * ch. 3 section 4 (alpha, beta, and C_r^0 / gamma from discharges to the cut-off).
 * The fits allocate their work arrays once per call, never per model step, and do no I/O. */
#ifndef EVTELEM_FIT_H
#define EVTELEM_FIT_H

#include <stddef.h>

#define EV_FIT_MAX_PARAMS 8

/* Residuals r[0..m) at parameters x[0..p). Return 0, or nonzero to stop the fit. */
typedef int (*ev_fit_residual_fn)(const double *x, double *r, void *ctx);

struct ev_fit_problem {
    int p;                         /* parameters, <= EV_FIT_MAX_PARAMS */
    size_t m;                      /* residuals, > p */
    double x0[EV_FIT_MAX_PARAMS];  /* start */
    double lo[EV_FIT_MAX_PARAMS];  /* physical bounds (inclusive); lo == hi fixes the value */
    double hi[EV_FIT_MAX_PARAMS];
    ev_fit_residual_fn fn;
    void *ctx;
};

struct ev_fit_result {
    double x[EV_FIT_MAX_PARAMS];
    double se[EV_FIT_MAX_PARAMS];  /* standard errors (from J^T J and the residual variance) */
    double rms;                    /* root mean square residual at the solution */
    int iterations;
    int at_bound[EV_FIT_MAX_PARAMS];
};

/* Minimises sum r^2 within the bounds (a smooth transform keeps every trial inside them).
 * Returns 0, or -1 if the problem is malformed or the solver fails at the start. */
int ev_fit_least_squares(const struct ev_fit_problem *pb, struct ev_fit_result *res);

/* --- coastdown (ch. 2) --- */

/* One coastdown run: drive components disengaged, velocity falling. The caller owns arrays. */
struct ev_coast_run {
    size_t n;
    const double *t_s;             /* sample times, increasing */
    const double *v_mps;           /* measured speed */
    const double *elev_m;          /* elevation, or NULL (flat) */
    const double *wind_mps;        /* wind speed with the thesis's sign (assisting +), or NULL */
    const double *wind_angle_rad;  /* relative to the direction of travel, or NULL (0) */
    double mass_kg;                /* as weighed for this run */
    double tire_pressure_kpa;
    double air_density_kg_m3;
    double frontal_area_m2;
};

/* The advanced model's coastdown coefficients, ch. 2 Table 3's order. */
struct ev_coast_coeffs {
    double a_d, b_d, a_rr, b_rr, d_rr, alpha, beta;
};

/* Integrates -m dV/dt = F_D + F_RR + F_GR (ch. 2 Eq. 21) by explicit Euler from the run's first
 * speed, writing the modelled speed of every sample into v_model (n). */
void ev_coast_simulate(const struct ev_coast_run *run, const struct ev_coast_coeffs *c,
                       double *v_model);

/* Fits the seven coefficients to the runs (all at once, as the thesis's Table 3), by the
 * thesis's staged procedure: constant drag and rolling coefficient first, then everything
 * within physical bounds. k_d and lift are neglected (ch. 2 section 4.2.1). rms_mps receives
 * the velocity residual. Returns 0 or -1. */
int ev_coast_fit(const struct ev_coast_run *runs, int n_runs, struct ev_coast_coeffs *out,
                 struct ev_coast_coeffs *se, double *rms_mps);

/* Finds coastdown segments in a normal drive: |current| below current_eps_a, speed above
 * 5 m/s and falling, for at least min_s seconds. Writes up to max [start, end) sample index
 * pairs; returns how many. */
int ev_coast_detect(const double *speed_mps, const double *current_a, size_t n,
                    double current_eps_a, double min_s, double dt_s, size_t (*seg)[2], int max);

/* --- battery (ch. 3) --- */

/* One discharge test to the cut-off voltage (the end is 100 % depth of discharge). */
struct ev_discharge_test {
    size_t n;
    const double *t_s;             /* sample times, increasing */
    const double *current_a;       /* + = discharge */
    const double *temperature_c;   /* cell temperature, or NULL with temperature_const_c */
    double temperature_const_c;
};

struct ev_battery_fit {
    double alpha, beta, cr0_over_gamma_ah; /* the identifiable quantities */
    double se_alpha, se_beta, se_cr0_over_gamma_ah;
    int beta_fixed;                /* 1 when the tests span under 2 K: beta cannot be fitted */
    int alpha_fixed;               /* 1 when all tests ran at one current (within 20 %): alpha
                                      cannot be fitted and stays 1 (plain coulomb counting) */
    double rms_dod;                /* residual in depth of discharge [fraction] */
};

/* Fits alpha in [1, 1.5] and beta in [0, 10] (ch. 3's physical bounds) and C_r^0 / gamma to the
 * relative discharge curves of the tests, at 1 A and 298.15 K references. Only the ratio of
 * C_r^0 and gamma is identifiable from discharges to the cut-off (both scale the removed
 * charge alike); fix gamma (e.g. 1, as ch. 3's Table 3) to report C_r^0. Returns 0 or -1. */
int ev_battery_fit_tests(const struct ev_discharge_test *tests, int n_tests,
                         struct ev_battery_fit *out);

#endif
