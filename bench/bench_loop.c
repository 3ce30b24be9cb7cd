/* bench_loop: the loop's cost. Issue 13's target, 20 drives of 30 min pooled (leave one drive
 * out, up to three effects, every candidate) analysed in under 5 s on one core; and issue 20's,
 * a cost linear in the drive's length: one drive of 30 min to 24 h at 1 Hz (a drive table's
 * seconds) and at 10 Hz (an archive session's grid, which the loop averages to 1 s steps,
 * model/loop_step.c), side by side, with the seconds per hour
 * of drive (a straight line keeps that ratio). The drives come from model/drivegen.c with a
 * hidden mass (the benchmark measures time, not correctness). Prints figures; never fails on
 * time.
 *
 *   bench_loop [pooled|scale]   (default: both) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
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

/* One generated drive of n 1 Hz samples in b (10 n doubles). */
static int gen(const struct ev_vehicle *v, struct ev_gen_opts *go, uint64_t seed, size_t n,
               double *b, struct ev_meas *m)
{
    struct ev_gen_drive g = {n,         b,         b + n,     b + 2 * n, b + 3 * n, b + 4 * n,
                             b + 5 * n, b + 6 * n, b + 7 * n, b + 8 * n, b + 9 * n};
    go->seed = seed;
    if (ev_gen_drive(v, go, &g) != 0)
        return -1;
    memset(m, 0, sizeof(*m));
    m->d = (struct ev_drive){n, 1.0, g.speed_mps, g.elev_m, g.power_w, g.soc, g.current_a};
    return 0;
}

static int pooled(const struct ev_vehicle *v, struct ev_gen_opts *go)
{
    static struct ev_meas ms[N_DRIVES];
    static struct ev_loop_drive_report per[N_DRIVES];
    struct ev_loop_report rep;
    struct ev_loop_opts o;
    double *a = calloc((size_t)N_DRIVES * N_SAMPLES * 10, sizeof(double));
    double best_cpu = 1e9, best_wall = 1e9, one_cpu;

    if (!a)
        return -1;
    for (int k = 0; k < N_DRIVES; k++)
        if (gen(v, go, (uint64_t)(k + 1), N_SAMPLES, a + (size_t)k * N_SAMPLES * 10, &ms[k]) != 0) {
            free(a);
            return -1;
        }
    ev_loop_defaults(&o);
    for (int rep_i = 0; rep_i < 3; rep_i++) {
        double c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID), w0 = clock_s(CLOCK_MONOTONIC), c1, w1;
        if (ev_loop_analyze(v, ms, N_DRIVES, &o, &rep, per) != 0) {
            fputs("bench_loop: the analysis failed\n", stderr);
            free(a);
            return -1;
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
        ev_loop_analyze(v, ms, 1, &o, &r1, per);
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

/* The drive at 10 Hz: each 1 Hz channel interpolated linearly (the archive's grid). */
static int upsample(const struct ev_meas *m1, double *b, struct ev_meas *m10)
{
    const double *in[5] = {m1->d.speed_mps, m1->d.elevation_m, m1->d.power_w, m1->d.soc,
                           m1->d.current_a};
    size_t n1 = m1->d.n, n = 10 * (n1 - 1) + 1;
    for (int c = 0; c < 5; c++)
        for (size_t i = 0; i < n; i++) {
            size_t k = i / 10, k1 = k + 1 < n1 ? k + 1 : k;
            double f = (double)(i % 10) / 10.0;
            b[(size_t)c * n + i] = in[c][k] + f * (in[c][k1] - in[c][k]);
        }
    memset(m10, 0, sizeof(*m10));
    m10->d = (struct ev_drive){n, 0.1, b, b + n, b + 2 * n, b + 3 * n, b + 4 * n};
    return 0;
}

/* CPU seconds of one analysis of the drive m (the best of reps). */
static double analyse_s(const struct ev_vehicle *v, const struct ev_meas *m, int reps,
                        struct ev_loop_report *rep)
{
    struct ev_loop_opts o;
    struct ev_loop_drive_report per;
    double best = HUGE_VAL;
    ev_loop_defaults(&o);
    for (int r = 0; r < reps; r++) {
        double c0 = clock_s(CLOCK_PROCESS_CPUTIME_ID);
        if (ev_loop_analyze(v, m, 1, &o, rep, &per) != 0)
            return (double)NAN;
        best = fmin(best, clock_s(CLOCK_PROCESS_CPUTIME_ID) - c0);
    }
    return best;
}

static int scale(const struct ev_vehicle *v, struct ev_gen_opts *go)
{
    static const double hours[] = {0.5, 1, 2, 4, 8, 12, 24};
    const size_t n_max = (size_t)(24 * 3600) + 1;
    double *b1 = malloc(10 * n_max * sizeof(double));
    double *b10 = malloc(5 * (10 * n_max) * sizeof(double));
    double per_h1 = (double)NAN, per_h10 = (double)NAN;

    if (!b1 || !b10) {
        free(b1);
        free(b10);
        return -1;
    }
    printf("\nloop analysis of one drive against its length (CPU s; s per hour of drive; a "
           "straight line keeps the ratio):\n");
    printf("  %8s %10s %10s %8s %10s %10s %8s  %s\n", "drive", "1 Hz s", "s/h", "x 30min",
           "10 Hz s", "s/h", "x 30min", "named (1 Hz, 10 Hz)");
    for (size_t i = 0; i < sizeof(hours) / sizeof(hours[0]); i++) {
        size_t n = (size_t)(hours[i] * 3600.0) + 1;
        struct ev_meas m1, m10;
        struct ev_loop_report rep, r10;
        double t1, t10;
        if (gen(v, go, 7, n, b1, &m1) != 0 || upsample(&m1, b10, &m10) != 0)
            break;
        t1 = analyse_s(v, &m1, hours[i] <= 2 ? 3 : 1, &rep);
        t10 = analyse_s(v, &m10, hours[i] <= 1 ? 3 : 1, &r10);
        if (i == 0) {
            per_h1 = t1 / hours[i];
            per_h10 = t10 / hours[i];
        }
        printf("  %6.1f h %10.3f %10.3f %8.2f %10.3f %10.3f %8.2f  %s, %s\n", hours[i], t1,
               t1 / hours[i], t1 / hours[i] / per_h1, t10, t10 / hours[i],
               t10 / hours[i] / per_h10,
               rep.n_effects ? ev_effect_info(rep.effects[0].effect)->name : "none",
               r10.n_effects ? ev_effect_info(r10.effects[0].effect)->name : "none");
        fflush(stdout);
    }
    free(b1);
    free(b10);
    return 0;
}

int main(int argc, char **argv)
{
    static struct ev_vehicle v;
    struct ev_gen_opts go;
    const char *what = argc > 1 ? argv[1] : "both";
    char err[512];
    int rc = 0;

    if (profile_load(&v, "gmc-jimmy", NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "bench_loop: %s\n", err);
        return 1;
    }
    ev_gen_defaults(&go);
    go.effect = ev_effect_find("mass");
    go.value = 200.0;
    if (strcmp(what, "pooled") && strcmp(what, "scale") && strcmp(what, "both")) {
        fputs("usage: bench_loop [pooled|scale]\n", stderr);
        return 2;
    }
    if (strcmp(what, "scale") != 0)
        rc |= pooled(&v, &go);
    if (strcmp(what, "pooled") != 0)
        rc |= scale(&v, &go);
    return rc ? 1 : 0;
}
