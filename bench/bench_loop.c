/* bench_loop: issue 13's target, 20 drives of 30 min pooled (leave one drive out, up to three
 * effects, every candidate) analysed in under 5 s on one core. The drives come from
 * model/drivegen.c (the benchmark measures time, not correctness). Prints figures; never
 * fails on time. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "drivegen.h"
#include "loop.h"
#include "profile.h"

#define N_DRIVES 20
#define N_SAMPLES 1800

static double clock_s(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

int main(void)
{
    static struct ev_vehicle v;
    static struct ev_meas ms[N_DRIVES];
    static struct ev_loop_drive_report per[N_DRIVES];
    struct ev_loop_report rep;
    struct ev_loop_opts o;
    struct ev_gen_opts go;
    double *a = calloc((size_t)N_DRIVES * N_SAMPLES * 10, sizeof(double));
    double best_cpu = 1e9, best_wall = 1e9, one_cpu = 1e9;
    char err[512];

    if (!a || profile_load(&v, "gmc-jimmy", NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "bench_loop: %s\n", a ? err : "out of memory");
        free(a);
        return 1;
    }
    ev_gen_defaults(&go);
    go.effect = ev_effect_find("mass");
    go.value = 200.0;
    for (int k = 0; k < N_DRIVES; k++) {
        const size_t ns = N_SAMPLES;
        double *b = a + (size_t)k * ns * 10;
        struct ev_gen_drive g = {N_SAMPLES,  b,          b + ns,     b + 2 * ns, b + 3 * ns,
                                 b + 4 * ns, b + 5 * ns, b + 6 * ns, b + 7 * ns, b + 8 * ns,
                                 b + 9 * ns};
        go.seed = (uint64_t)(k + 1);
        if (ev_gen_drive(&v, &go, &g) != 0) {
            free(a);
            return 1;
        }
        ms[k].d = (struct ev_drive){N_SAMPLES, 1.0, g.speed_mps, g.elev_m, g.power_w, g.soc,
                                    g.current_a};
    }
    ev_loop_defaults(&o);
    for (int rep_i = 0; rep_i < 3; rep_i++) {
        double c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID), w0 = clock_s(CLOCK_MONOTONIC), c1, w1;
        if (ev_loop_analyze(&v, ms, N_DRIVES, &o, &rep, per) != 0) {
            fputs("bench_loop: the analysis failed\n", stderr);
            return 1;
        }
        c1 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        w1 = clock_s(CLOCK_MONOTONIC);
        if (c1 - c0 < best_cpu)
            best_cpu = c1 - c0;
        if (w1 - w0 < best_wall)
            best_wall = w1 - w0;
    }
    {
        double c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        struct ev_loop_report r1;
        ev_loop_analyze(&v, ms, 1, &o, &r1, per);
        one_cpu = clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0;
    }
    printf("loop analysis, %d drives x %d s pooled (leave one drive out): %.2f s CPU, %.2f s "
           "wall (best of 3; %.2f of the 5 s target)\n", N_DRIVES, N_SAMPLES, best_cpu, best_wall,
           best_cpu / 5.0);
    printf("  one drive alone (70/30, switching loads scanned): %.3f s CPU; pooled / one: %.0fx\n",
           one_cpu, best_cpu / one_cpu);
    printf("  named: %s %.4g (truth mass 200 kg)\n",
           rep.n_effects ? ev_effect_info(rep.effects[0].effect)->name : "none",
           rep.n_effects ? rep.effects[0].value : 0.0);
    free(a);
    return 0;
}
