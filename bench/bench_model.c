/* bench_model: cost of the model step and of a whole range simulation (VW Beetle, UDDS to
 * 20 % SOC). Prints figures and ratios to the targets (1 us a step, 50 ms a
 * full-range simulation); never fails on time. Usage: bench_model [repetitions] */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "perf.h"
#include "profile.h"
#include "route.h"
#include "sim.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* ns per ev_step over the cycle, repeated `reps` times; apply_limits selects simulation or
 * shadow mode. Returns the median over 7 runs. */
static double step_ns(const struct ev_vehicle *v, const struct route_data *r, int reps,
                      int apply_limits, double *sink)
{
    struct ev_derived d;
    double runs[7];

    ev_derive(v, &d);
    for (int k = 0; k < 7; k++) {
        struct ev_state s;
        struct ev_step_in in = {.dt_s = 1.0,
                                .mass_kg = d.mass_kg,
                                .accessory_w = v->accessory_w,
                                .air_density_kg_m3 = v->env.air_density_kg_m3,
                                .apply_limits = apply_limits};
        struct ev_step_out o;
        long steps = 0;
        double t0 = now_s();
        for (int rep = 0; rep < reps; rep++) {
            ev_state_init(v, &d, &s);
            for (size_t i = 1; i < r->n; i++) {
                in.v_target_mps = r->speed_mps[i];
                ev_step(v, &d, &s, &in, &o);
                steps++;
            }
            *sink += s.energy_kwh;
        }
        runs[k] = (now_s() - t0) / (double)steps * 1e9;
    }
    qsort(runs, 7, sizeof(double), cmp);
    return runs[3];
}

int main(int argc, char **argv)
{
    static struct ev_vehicle v;
    struct route_data r;
    struct ev_route er;
    struct ev_sim_opts o = {EV_STOP_SOC, 0, 20.0, 10000};
    struct ev_sim_result res;
    struct ev_perf_result perf;
    char err[512];
    int reps = argc > 1 ? atoi(argv[1]) : 200;
    double sink = 0.0, sims[15], perfs[7], shadow, limited;

    if (reps < 1)
        reps = 1;
    if (profile_load(&v, "vw-beetle", NULL, 0, err, sizeof(err)) != 0 ||
        route_load_cycle("udds", &r, err, sizeof(err)) != 0) {
        fprintf(stderr, "bench_model: %s\n", err);
        return 1;
    }
    er.speed_mps = r.speed_mps;
    er.elevation_m = r.elevation_m;
    er.n = r.n;
    er.dt_s = 1.0;

    shadow = step_ns(&v, &r, reps, 0, &sink);
    limited = step_ns(&v, &r, reps, 1, &sink);
    for (int k = 0; k < 15; k++) {
        double t0 = now_s();
        ev_sim_route(&v, &er, &o, NULL, NULL, &res);
        sims[k] = (now_s() - t0) * 1e3;
    }
    for (int k = 0; k < 7; k++) {
        double t0 = now_s();
        ev_performance(&v, &perf);
        perfs[k] = (now_s() - t0) * 1e3;
    }
    qsort(sims, 15, sizeof(double), cmp);
    qsort(perfs, 7, sizeof(double), cmp);

    printf("model step, shadow mode (no limits):  %8.1f ns/step  (%.3f of the 1 us target)\n",
           shadow, shadow / 1000.0);
    printf("model step, simulation (limits):      %8.1f ns/step  (%.3f of the 1 us target; "
           "%.2fx shadow)\n",
           limited, limited / 1000.0, limited / shadow);
    printf("full-range sim, Beetle UDDS to 20%% SOC: %7.2f ms median (%.3f of the 50 ms target), "
           "%ld steps, %.2f cycles, %.1f mi\n",
           sims[7], sims[7] / 50.0, res.steps, res.cycles_complete, res.range_mi);
    printf("  per step inside the simulation:     %8.1f ns/step\n", sims[7] * 1e6 / (double)res.steps);
    printf("performance runs (accel x3, top speed, grade): %.2f ms median\n", perfs[3]);
    if (sink == 12345.0)
        puts("");
    route_free(&r);
    return 0;
}
