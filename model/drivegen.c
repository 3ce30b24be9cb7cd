/* drivegen: seeded synthetic drives with one hidden effect and sensor noise. */
#include <math.h>
#include <string.h>

#include "battery.h"
#include "drivegen.h"
#include "residual.h"
#include "units.h"

/* xorshift64*: small, fast, good enough for test data; never 0. */
struct rng {
    uint64_t s;
};

static uint64_t next(struct rng *r)
{
    r->s ^= r->s >> 12;
    r->s ^= r->s << 25;
    r->s ^= r->s >> 27;
    return r->s * 2685821657736338717ULL;
}

static double uniform(struct rng *r)
{
    return (double)(next(r) >> 11) * (1.0 / 9007199254740992.0);
}

static double gauss(struct rng *r)
{
    /* Box-Muller; u1 in (0, 1] */
    double u1 = 1.0 - uniform(r), u2 = uniform(r);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * EV_PI * u2);
}

void ev_gen_defaults(struct ev_gen_opts *o)
{
    memset(o, 0, sizeof(*o));
    o->seed = 1;
    o->effect = EV_EFFECT_NONE;
    o->speed_noise_mps = 0.05;
    o->power_noise_frac = 0.02;
    o->power_noise_kw = 0.1;
    o->elev_quantum_m = 1.0;
    o->soc_quantum_pct = 0.1;
    o->highway_share = 0.35;
    o->hilliness = 0.04;
}

void ev_gen_route(uint64_t seed, const struct ev_gen_opts *o, size_t n, double *speed_mps,
                  double *elev_m)
{
    struct rng r = {seed * 0x9E3779B97F4A7C15ULL + 0x1234567ULL};
    double lambda_m[3] = {800.0, 2500.0, 7000.0}, weight[3] = {0.3, 0.4, 0.3}, amp[3], phase[3];
    double v = 0.0, x = 0.0;
    size_t t = 0;

    for (int k = 0; k < 3; k++) {
        lambda_m[k] *= 0.7 + 0.6 * uniform(&r);
        amp[k] = o->hilliness * weight[k] * lambda_m[k] / (2.0 * EV_PI);
        phase[k] = 2.0 * EV_PI * uniform(&r);
    }
    while (t < n) {
        size_t dwell = t == 0 ? 5 : 5 + (size_t)(35.0 * uniform(&r));
        int highway = uniform(&r) < o->highway_share;
        double target = highway ? 24.0 + 7.0 * uniform(&r) : 9.0 + 9.0 * uniform(&r);
        double a_max = 0.8 + 1.0 * uniform(&r), decel = 1.0 + 1.5 * uniform(&r);
        size_t cruise = (size_t)((highway ? 90.0 : 20.0) + (highway ? 300.0 : 120.0) * uniform(&r));
        double wobble = 0.0;
        int segments = 1 + (int)(3.0 * uniform(&r));

        for (size_t i = 0; i < dwell && t < n; i++)
            speed_mps[t++] = v = 0.0;
        for (int seg = 0; seg < segments && t < n; seg++) {
            /* accelerate (or slow) to the target, then cruise around it */
            while (t < n && fabs(v - target) > 0.05) {
                double step = v < target ? fmin(a_max * fmin(1.0, (target - v) / 3.0 + 0.3), target - v)
                                         : -fmin(decel, v - target);
                v += step;
                speed_mps[t++] = v;
            }
            for (size_t i = 0; i < cruise && t < n; i++) {
                wobble = 0.9 * wobble + 0.1 * gauss(&r); /* cruise: +-0.25 m/s */
                speed_mps[t++] = fmax(0.5, target + wobble);
            }
            v = t > 0 ? speed_mps[t - 1] : 0.0;
            target = highway ? 24.0 + 7.0 * uniform(&r) : 9.0 + 9.0 * uniform(&r);
        }
        /* stop */
        while (t < n && v > 0.0) {
            v = fmax(0.0, v - decel);
            speed_mps[t++] = v;
        }
    }
    /* End at rest: brake over the last seconds as hard as needed (at most ~2.5 m/s^2). */
    {
        size_t k = n;
        double cap = 0.0;
        while (k > 0) {
            k--;
            if (speed_mps[k] <= cap)
                break;
            speed_mps[k] = cap;
            cap += 2.0;
        }
    }
    for (size_t i = 0; i < n; i++) {
        double e = 300.0;
        if (i > 0)
            x += 0.5 * (speed_mps[i - 1] + speed_mps[i]);
        for (int k = 0; k < 3; k++)
            e += amp[k] * sin(2.0 * EV_PI * x / lambda_m[k] + phase[k]);
        elev_m[i] = e;
    }
}

int ev_gen_drive(const struct ev_vehicle *v, const struct ev_gen_opts *o, struct ev_gen_drive *g)
{
    struct rng r = {o->seed * 0xD1B54A32D192ED03ULL + 77ULL};

    ev_gen_route(o->seed, o, g->n, g->true_speed_mps, g->true_elev_m);
    if (ev_shadow_run(v, g->true_speed_mps, g->true_elev_m, g->n, 1.0, o->effect, o->value,
                      g->true_power_w, g->true_soc) != 0)
        return -1;
    /* the current the sensors see: Eq. 18's at the true power (into current_a for now) */
    ev_shadow_current(v, g->true_speed_mps, g->true_elev_m, g->n, 1.0, o->effect, o->value,
                      g->current_a);
    if (o->lowspeed_load_w > 0.0) {
        /* not a step input: added to the power, and its charge to the SOC (1 string) */
        double drop = 0.0;
        for (size_t i = 1; i < g->n; i++) {
            double vt = g->true_speed_mps[i];
            if (vt < 12.0) {
                double volt = ev_pack_map_voltage_v(&v->pack, g->true_soc[i], g->current_a[i]);
                g->true_power_w[i] += o->lowspeed_load_w;
                g->current_a[i] += o->lowspeed_load_w / volt;
                drop += o->lowspeed_load_w / volt / 3600.0 /
                        (v->pack.cell_capacity_ah * v->pack.parallel);
            }
            g->true_soc[i] -= drop;
        }
    }
    for (size_t i = 0; i < g->n; i++) {
        double vt = g->true_speed_mps[i], p = g->true_power_w[i], volt;
        g->speed_mps[i] = vt > 0.0 ? fmax(0.0, vt + o->speed_noise_mps * gauss(&r)) : 0.0;
        g->elev_m[i] = o->elev_quantum_m > 0.0
                           ? floor(g->true_elev_m[i] / o->elev_quantum_m + 0.5) * o->elev_quantum_m
                           : g->true_elev_m[i];
        g->power_w[i] = p * (1.0 + o->power_noise_frac * gauss(&r)) +
                        o->power_noise_kw * 1000.0 * gauss(&r);
        g->soc[i] = o->soc_quantum_pct > 0.0
                        ? floor(g->true_soc[i] * 100.0 / o->soc_quantum_pct + 0.5) *
                              o->soc_quantum_pct / 100.0
                        : g->true_soc[i];
        {
            double i_true = g->current_a[i];
            /* terminal voltage V - 2 R I (Eq. 17), so that V x I is the terminal power */
            volt = fabs(i_true) > 1e-9 ? p / i_true
                                       : ev_pack_map_voltage_v(&v->pack, g->true_soc[i], 0.0);
            g->voltage_v[i] = volt + 0.2 * gauss(&r);
            g->current_a[i] = i_true * (1.0 + o->power_noise_frac * gauss(&r));
        }
    }
    return 0;
}
