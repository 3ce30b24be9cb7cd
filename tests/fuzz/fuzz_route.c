/* fuzz_route: route_parse on arbitrary bytes. A parsed route holds at least 2 rows of finite,
 * in-range values (comparison columns agreeing with them); a failed one is empty and says
 * why (and is left empty, name included); the result does not depend on the size of the
 * message buffer or on the name. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "route.h"
#include "units.h"

static void check_ok(const struct route_data *r)
{
    if (r->n < 2 || !r->speed_mps || !r->elevation_m || (r->has_comparison & ~1))
        abort();
    /* The first row whose columns 3-8 were not all numbers, if any, ends has_comparison. */
    if (r->bad_cmp_line < 0 || (r->bad_cmp_line && r->has_comparison) ||
        (r->bad_cmp_line && (r->bad_cmp_col < 3 || r->bad_cmp_col > ROUTE_COMPARISON_COLS)))
        abort();
    for (int c = 0; c < ROUTE_COMPARISON_COLS; c++)
        if (!r->cmp[c])
            abort();
    for (size_t i = 0; i < r->n; i++) {
        double v = r->speed_mps[i], e = r->elevation_m[i];
        if (!isfinite(v) || v < 0.0 || v > 300.0 * EV_MPH_TO_MPS + 1e-9)
            abort();
        if (!isfinite(e) || e < -500.0 || e > 9000.0)
            abort();
        if (r->has_comparison) {
            for (int c = 0; c < ROUTE_COMPARISON_COLS; c++)
                if (!isfinite(r->cmp[c][i]))
                    abort();
            if (r->cmp[0][i] * EV_MPH_TO_MPS != v || r->cmp[1][i] != e)
                abort();
        }
    }
}

static void check_failed(const struct route_data *r, const char *err, size_t errlen)
{
    if (r->n || r->speed_mps || r->elevation_m || r->has_comparison || r->bad_cmp_line)
        abort();
    for (int c = 0; c < ROUTE_COMPARISON_COLS; c++)
        if (r->cmp[c])
            abort();
    if (errlen > 1 && (!err[0] || strnlen(err, errlen) >= errlen))
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *text = (const char *)data;
    struct route_data r, r2;
    char err[256], tiny[4];
    size_t n;
    int rc, rc2;

    err[0] = '\0';
    rc = route_parse(text, size, "fuzz.csv", &r, err, sizeof err);
    if (rc == 0)
        check_ok(&r);
    else if (rc == -1)
        check_failed(&r, err, sizeof err);
    else
        abort();
    if (rc == 0 && strcmp(r.name, "fuzz.csv") != 0)
        abort();
    n = r.n;
    /* Again with a tiny message buffer and a name longer than route_data.name. */
    {
        char longname[400];
        memset(longname, 'n', sizeof longname - 1);
        longname[sizeof longname - 1] = '\0';
        rc2 = route_parse(text, size, longname, &r2, tiny, sizeof tiny);
    }
    if (rc2 != rc || r2.n != n)
        abort();
    if (rc == 0) {
        check_ok(&r2);
        if (strnlen(r2.name, sizeof r2.name) != sizeof r2.name - 1) /* cut, NUL-terminated */
            abort();
        if (r2.has_comparison != r.has_comparison ||
            memcmp(r.speed_mps, r2.speed_mps, n * sizeof(double)) != 0 ||
            memcmp(r.elevation_m, r2.elevation_m, n * sizeof(double)) != 0)
            abort();
    } else {
        check_failed(&r2, tiny, sizeof tiny);
    }
    route_free(&r);
    route_free(&r2);
    route_free(&r2); /* route_free leaves an empty route behind: freeing twice is safe */
    return 0;
}
