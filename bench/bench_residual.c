/* bench_residual: the residual analysis of a 1 h drive at 1 Hz (target: under 2 s), with the
 * generator's time beside it. Prints figures and ratios; never fails on time. */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "drivegen.h"
#include "profile.h"
#include "residual.h"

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

int main(void)
{
    static struct ev_vehicle v;
    const size_t n = 3601;
    double *a = calloc(n * 10, sizeof(double)), ta[5], tg[5];
    struct ev_gen_drive g;
    struct ev_gen_opts o;
    struct ev_residual_opts ro;
    struct ev_residual_report rep;
    char err[512];

    if (!a || profile_load(&v, "gmc-jimmy", NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "bench_residual: %s\n", a ? err : "out of memory");
        free(a);
        return 1;
    }
    g = (struct ev_gen_drive){n,         a,         a + n,     a + 2 * n, a + 3 * n, a + 4 * n,
                              a + 5 * n, a + 6 * n, a + 7 * n, a + 8 * n, a + 9 * n};
    ev_gen_defaults(&o);
    o.effect = ev_effect_find("mass");
    o.value = 300.0;
    ev_residual_defaults(&ro);
    for (int k = 0; k < 5; k++) {
        struct ev_drive d;
        double t0 = now_s();
        o.seed = (uint64_t)(k + 1);
        ev_gen_drive(&v, &o, &g);
        tg[k] = now_s() - t0;
        d = (struct ev_drive){n, 1.0, g.speed_mps, g.elev_m, g.power_w, g.soc, g.current_a};
        t0 = now_s();
        ev_residual_analyze(&v, &d, &ro, &rep);
        ta[k] = now_s() - t0;
    }
    qsort(ta, 5, sizeof(double), cmp);
    qsort(tg, 5, sizeof(double), cmp);
    printf("residual analysis, 1 h drive at 1 Hz (8 candidates + pair check): %.3f s median "
           "(%.3f of the 2 s target)\n", ta[2], ta[2] / 2.0);
    printf("  generating the drive: %.4f s; analysis / generation: %.0fx\n", tg[2], ta[2] / tg[2]);
    printf("  last run identified: %s\n", rep.chosen >= 0 ? ev_effect_info(rep.chosen)->name : "none");
    free(a);
    return 0;
}
