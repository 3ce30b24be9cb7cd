/* loop_route.h: the test drives' stop-and-go route and their random numbers, shared by
 * test_loop.c and test_loop_rules.c (each simulates its own car over it, independently of the
 * model's code). Header-only, for the unit tests. */
#ifndef EVTELEM_TEST_LOOP_ROUTE_H
#define EVTELEM_TEST_LOOP_ROUTE_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

struct rng {
    uint64_t s;
};

static inline double uni(struct rng *r)
{
    r->s ^= r->s >> 12;
    r->s ^= r->s << 25;
    r->s ^= r->s >> 27;
    return (double)((r->s * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

static inline double gauss(struct rng *r)
{
    double u1 = 1.0 - uni(r), u2 = uni(r);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * 3.14159265358979 * u2);
}

/* A stop-and-go route: stops, accelerations, cruises at town or highway speed, hills of up to
 * about 4 %; it ends at rest. */
static inline void loop_route(uint64_t seed, size_t n, double *v, double *z)
{
    struct rng r = {seed * 0x9E3779B97F4A7C15ULL + 12345};
    size_t t = 0;
    double x = 0.0, l1 = 900.0 + 600.0 * uni(&r), l2 = 3000.0 + 3000.0 * uni(&r);
    double ph1 = 6.28 * uni(&r), ph2 = 6.28 * uni(&r);
    while (t < n) {
        double target = uni(&r) < 0.35 ? 22.0 + 8.0 * uni(&r) : 8.0 + 9.0 * uni(&r);
        double acc = 0.6 + 0.9 * uni(&r), dec = 1.0 + 1.5 * uni(&r), s = 0.0;
        size_t stop = 5 + (size_t)(25.0 * uni(&r)), cruise = 30 + (size_t)(240.0 * uni(&r));
        for (size_t i = 0; i < stop && t < n; i++)
            v[t++] = 0.0;
        while (s < target && t < n)
            v[t++] = s = fmin(target, s + acc);
        for (size_t i = 0; i < cruise && t < n; i++)
            v[t++] = target + 0.3 * sin(0.05 * (double)i);
        s = t > 0 ? v[t - 1] : 0.0;
        while (s > 0.0 && t < n)
            v[t++] = s = fmax(0.0, s - dec);
    }
    for (size_t k = n - 1, cap = 0; k > 0 && v[k] > (double)cap; k--, cap += 2)
        v[k] = (double)cap;
    for (size_t i = 0; i < n; i++) {
        if (i > 0)
            x += 0.5 * (v[i - 1] + v[i]);
        z[i] = 250.0 + 0.025 * l1 / 6.28 * sin(6.28 * x / l1 + ph1) +
               0.02 * l2 / 6.28 * sin(6.28 * x / l2 + ph2);
    }
}

#endif
