/* loop_int: private to the loop's files (loop.c, loop_obs.c, loop_fit.c, loop_select.c,
 * loop_guard.c, loop_eval.c, loop_interval.c): the analysis's shared state and the functions that cross those
 * files. Not part of the model's interface: callers use loop.h.
 *
 * Ownership: ev_loop_analyze owns every array reached from struct an and struct dw and frees
 * them all when it returns; the vehicle, the options and the measured drives are borrowed. */
#ifndef EVTELEM_LOOP_INT_H
#define EVTELEM_LOOP_INT_H

#include <math.h>
#include <stddef.h>

#include "loop.h"
#include "residual.h"
#include "vehicle.h"

#define CL 7           /* the climate load's column (EV_EFFECT_CLIMATE) */
#define NPE 8          /* the power effects' columns: accessory .. regen (EV_EFFECT_* 0..6), CL */
#define NCOL (NPE + 1) /* and a switching accessory */
#define SW NPE         /* its column */
#define HW EV_EFFECT_HEADWIND /* the column the drives' own winds use */
#define MAX_SET 3

/* The effect of a column, and the column of an effect (the capacity has none). */
static inline int loop_effect_of(int col)
{
    return col == SW ? EV_EFFECT_ACCESSORY : col == CL ? EV_EFFECT_CLIMATE : col;
}

static inline int loop_col_of(int effect)
{
    return effect == EV_EFFECT_CLIMATE ? CL : effect;
}

static inline int loop_is_valid(const struct ev_meas *m, size_t i)
{
    return (!m->valid || m->valid[i]) && isfinite(m->d.speed_mps[i]);
}

/* A sample whose step the model ran: measured, and so was the one before (the first sample
 * after a gap only places the car). */
static inline int loop_stepped(const struct ev_meas *m, size_t i)
{
    return i > 0 && loop_is_valid(m, i) && loop_is_valid(m, i - 1);
}

/* --- one drive's observations --- */

/* One drive's work: every array owned (anc, anc_v only on a SOC-only drive). */
struct dw {
    const struct ev_meas *m; /* borrowed: the caller's drive */
    size_t n, n_fit;        /* samples; the split (split mode) */
    size_t n_meas;          /* measured samples */
    double *sp, *el, *p0, *s0, *p, *s; /* owned: one block of 6 n at sp, the others in it */
    int soc_only;
    double e_ref_kwh;       /* what a whole SOC is worth */
    size_t *anc;            /* SOC anchors: the SOC reading changes between anc-1 and anc */
    double *anc_v;          /* the crossing: the mean of the two readings */
    size_t n_anc;
    size_t nobs;
    size_t *lo, *hi;        /* observation k spans samples [lo, hi) (SOC: anchors lo, hi) */
    int *part;              /* 0 fitting part, 1 held out */
    double *meas;           /* measured observation [kW] */
    double *obs0;           /* the declared model's */
    double *y;              /* (meas - declared) / sigma */
    double *J;              /* J[c * nobs + k]: d(model obs)/d(value) / sigma, NCOL columns */
    double *y0, *J0;        /* y and J at the declared point, kept (loop_linearise) */
    double sigma;
    double *dT;             /* the climate's temperature difference [K] a sample (0 off or
                               unknown): |cabin or set - air| x on; NULL without air */
};

/* --- metrics over a sample range of a run --- */

struct acc_m {
    double e_model, e_meas, sse_p, sse_s;
    size_t n_p, n_s;
};

/* Normal equations of one drive's observations of one part: G = J'J, g = J'y, yy = y'y over
 * the columns cols (k of them). */
struct neq {
    double G[NCOL][NCOL], g[NCOL], yy;
    double s_y, s_j[NCOL], s_m; /* unweighted sums [kW]: residual, signatures, measured */
    size_t n;
};

/* A drive's own wind eliminated from its normal equations (the Schur complement on column
 * HW: fitw), and what it leaves for the constraint that the drives' winds average to none:
 * a = G[HW][.] / U, b = g[HW] / U, c = 1 / U, with U = G[HW][HW] (all 0 without a signature). */
struct r1 {
    double a[NCOL], b, c;
};

/* --- the analysis --- */

struct an {
    const struct ev_vehicle *v;  /* borrowed */
    struct ev_vehicle *vv;       /* scratch copy for runs (owned) */
    const struct ev_loop_opts *o; /* borrowed */
    struct dw *w;                /* owned, nd of them */
    size_t nd;
    int lodo;                    /* leave one drive out */
    struct neq *fit, *held;      /* per drive: fitting part, held-out part (split); owned */
    struct neq fit_all;
    double *sw_col;              /* the switching accessory's column (drive 0), nobs; owned */
    size_t sw_lo, sw_hi;         /* on for observations [sw_lo, sw_hi) (drive 0) */
    double neutral[NPE];
    double lo_b[NCOL], hi_b[NCOL]; /* physical bounds of the values, by column */
    double decl[NCOL];           /* the declared figure each bound is relative to */
    int usable[NCOL];            /* a column with a signature */
    int lin0;                    /* 1: every drive's y0 and J0 hold the declared point */
    int dw_ok;                   /* pooled (leave one drive out) with the headwind allowed:
                                    each drive may carry its own wind, and a held-out drive
                                    is judged after its own wind */
    size_t nd_w;                 /* drives with a wind signature */
    struct neq *fitw;            /* per drive: fit[d] with its own wind eliminated; owned */
    struct r1 *r1;               /* per drive; owned */
    double *wind;                /* per drive: the own winds of the set being refined [m/s] */
};

/* The set being scored: columns and, for the switching load, its observation range. */
struct cand_set {
    int k;
    int cols[MAX_SET];
    int dw;                      /* 1: each drive with its own wind (A->dw_ok) */
    size_t sw_lo, sw_hi;
    double theta[MAX_SET], sse_fit, sse_held, bic, n_eff, n_eff_held;
    double bias_held, meas_held; /* the held-out parts' residual and measurement summed per
                                    drive, then their magnitudes over the drives [kW] */
    int params;                  /* fitted numbers, switching times included */
};

/* The exact runs of an analysis: the effects each drive is run with (eff_d[d], k_d[d] of them)
 * and the figures of the declared model (0) and of the named effects (1): the held-out parts
 * pooled, each drive whole, the held-out blocks' weighted SSE and the drives' summed held-out
 * energy error [kWh]. ev_loop_analyze owns eff_d, k_d, whole0 and whole1 (nd entries each). */
struct exact {
    struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS];
    int *k_d;
    struct acc_m held0, held1, *whole0, *whole1;
    double blk0, blk1, abs0, abs1;
};

/* loop_step.c: the analysis's 1 s step. loop_steps_make: the drives as the loop analyses them
 * (steps[d]: drive d averaged to 1 s steps when it is sampled at 1/r s, r = 2 .. 1000, and its
 * whole seconds hold at least min_s measured; else drive d itself); loop_steps_counts: the
 * report's sample counts put back in the drives' own samples, and its step_s;
 * loop_steps_free: what make allocated (S owns steps, bufs and ratio). */
struct loop_steps {
    struct ev_meas *steps;
    double **bufs;
    size_t *ratio;
    size_t nd;
};
int loop_steps_make(const struct ev_meas *drives, size_t nd, double min_s, struct loop_steps *S);
void loop_steps_counts(const struct loop_steps *S, const struct ev_meas *drives,
                       struct ev_loop_report *rep, struct ev_loop_drive_report *per);
void loop_steps_free(struct loop_steps *S);

/* loop_obs.c: the shadow run, the road, one drive's observations, the noise, the metrics. */
int loop_run(const struct ev_vehicle *v0, struct ev_vehicle *vv, const struct ev_meas *m,
             const double *sp, const double *el, const double *dT,
             const struct ev_loop_effect *eff, int k, double *p, double *soc);
int loop_climate_dt(const struct ev_meas *m, double set_c, double *dT);
int loop_prepare(const struct ev_meas *m, double *sp, double *el);
void loop_obs_of(const struct dw *w, const double *p, const double *soc, double *out);
int loop_make_obs(struct dw *w, const struct ev_loop_opts *o, int split);
void loop_metrics_add(const struct dw *w, const double *p, const double *soc, size_t lo,
                      size_t hi, struct acc_m *a);
struct ev_loop_metrics loop_metrics_of(const struct acc_m *a);
int loop_declare(struct an *A);

/* loop_fit.c: small linear algebra, the normal equations, a set's fit and score. */
int loop_solve(const double *a_in, const double *b_in, int k, double *x, double *inv);
void loop_neq_sum(struct neq *out, const struct neq *a, const struct neq *b, double sign);
int loop_neq_fit(const struct neq *q, const int *cols, int k, double *theta, double *sse,
                 double *inv);
double loop_value_of(const struct an *A, int col, double theta);
void loop_sw_fill(struct an *A, size_t lo, size_t hi);
void loop_neq_build(struct an *A);
void loop_neq_dw(const struct an *A, size_t skip, struct neq *out);
double loop_wind_of(const struct an *A, size_t d, const struct cand_set *c, const double *theta,
                    double mu);
double loop_wind_mu(const struct an *A, const struct cand_set *c, const double *theta);
int loop_score(struct an *A, struct cand_set *c);
double loop_dbic(const struct cand_set *c, const struct cand_set *b);
double loop_cosine(const struct neq *q, int a, int b);

/* loop_select.c: the joint selection of a set and its effects. */
int loop_has_col(const struct cand_set *c, int col);
void loop_select_set(struct an *A, struct cand_set *cur, char *reason, size_t rlen);
int loop_set_effects(const struct an *A, const struct cand_set *c, const double *theta,
                     struct ev_loop_effect *out);

/* loop_guard.c: the physical bounds, the guard rails on exact runs, the capacity's candidate.
 * The bounds, relative to the declared car (docs/residual.md, Guard rails, gives the reasons): */
#define BOUND_ROAD_LOAD 0.4        /* rolling force and C_D A: within 40 % of the declared */
#define BOUND_MASS_LESS 0.3        /* mass: from -30 % ... */
#define BOUND_MASS_MORE 1.0        /* ... to +100 % of the declared */
#define BOUND_WHEEL_ETA 0.98       /* the chain's best efficiency, battery to wheels, at most */
#define BOUND_DRIVETRAIN_LO 0.6    /* the drivetrain factor at least */
#define BOUND_ACCESSORY_KW 15.0    /* a constant accessory load at most [kW] */
#define BOUND_WIND_MPS 20.0        /* a drive's wind along the travel at most [m/s] */
#define BOUND_CLIMATE_KW_PER_K 0.4 /* the climate load at most [kW/K] */
void loop_bounds(struct an *A, double v_mean);
void loop_bound_text(const struct an *A, int col, double x, char *buf, size_t len);
void loop_bound_why(const struct an *A, const struct cand_set *c, char *buf, size_t len);
int loop_physical(const struct an *A, const struct cand_set *c);
int loop_guard_exact(struct an *A, struct exact *X, const struct cand_set *chosen,
                     struct ev_loop_effect *eff, double *shift, int k, struct ev_loop_report *rep);
void loop_capacity_candidate(struct an *A, struct ev_candidate *c, double *factor_out);

/* loop_eval.c: signatures, exact runs and the report's figures. */
#define LOOP_ALL_COLS ((1u << NPE) - 1u)
int loop_linearise(struct an *A, const struct ev_loop_effect *eff, int k, const double *wind,
                   unsigned cols);
void loop_exact_metrics(struct an *A, struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS],
                        const int *k_d, struct acc_m *held, struct acc_m *whole_d,
                        double *held_block_sse, double *abs_err_kwh);
void loop_residual_report(const struct an *A, struct ev_loop_report *rep);
void loop_candidates(struct an *A, struct ev_loop_report *rep,
                     struct ev_loop_effect (*eff_d)[EV_LOOP_MAX_EFFECTS], int *k_d);

/* loop_interval.c: the predictions' intervals. */
void loop_intervals(const struct an *A, const struct exact *X, struct ev_loop_report *rep,
                    struct ev_loop_drive_report *per, const double *e_car);

#endif
