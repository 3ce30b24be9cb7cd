/* drivegen: synthetic measured drives for testing the residual loop. A seeded generator builds
 * a realistic route (stops, urban and highway cruising, hills), drives the declared vehicle
 * over it in shadow mode with one hidden effect of known size, and adds sensor noise the way
 * the thesis's equipment had it: GPS speed noise, power and voltage noise, and elevation
 * quantized to whole metres (GPS Visualizer, ch. 2 section 4.2.1). Pure and deterministic:
 * the same seed gives the same drive. */
#ifndef EVTELEM_DRIVEGEN_H
#define EVTELEM_DRIVEGEN_H

#include <stddef.h>
#include <stdint.h>

#include "vehicle.h"

struct ev_gen_opts {
    uint64_t seed;
    int effect;              /* EV_EFFECT_* or EV_EFFECT_NONE */
    double value;            /* its size, in the effect's unit */
    double speed_noise_mps;  /* 1-sigma GPS speed noise while moving: 0.1 */
    double power_noise_frac; /* 1-sigma relative power noise: 0.02 */
    double power_noise_kw;   /* 1-sigma absolute power noise: 0.1 */
    double elev_quantum_m;   /* elevation resolution: 1.0 (0 = exact) */
    double soc_quantum_pct;  /* SOC resolution: 0.1 */
    double highway_share;    /* share of cruising segments at highway speed: 0.35 */
    double hilliness;        /* peak grade of the terrain [fraction]: 0.04 */
    double lowspeed_load_w;  /* an effect outside the vocabulary: a load that runs only
                                below 12 m/s, stopped included (a radiator fan), 0 = none */
};
void ev_gen_defaults(struct ev_gen_opts *o);

/* A generated drive: n samples at 1 Hz in caller-provided arrays of n doubles each. The true_*
 * arrays hold what the generator drove; the others what the sensors reported. */
struct ev_gen_drive {
    size_t n;
    double *true_speed_mps, *true_elev_m;
    double *speed_mps, *elev_m;   /* measured */
    double *power_w;              /* measured battery power, + = discharge */
    double *soc;                  /* measured SOC [fraction] */
    double *voltage_v, *current_a;/* measured pack voltage and current (+ = discharge) */
    double *true_power_w, *true_soc;
};

/* Fills speed and elevation of a route of n 1 Hz samples (starts and ends at rest). */
void ev_gen_route(uint64_t seed, const struct ev_gen_opts *o, size_t n, double *speed_mps,
                  double *elev_m);

/* Generates a drive of v with the hidden effect. Returns 0, or -1 if v cannot be simulated. */
int ev_gen_drive(const struct ev_vehicle *v, const struct ev_gen_opts *o, struct ev_gen_drive *g);

#endif
