/* residual_in: comparison file or archive session -> struct ev_drive. */
#define _GNU_SOURCE /* open_memstream */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "export.h"
#include "residual_in.h"

static int constant(const double *x, size_t n)
{
    for (size_t i = 1; i < n; i++)
        if (x[i] != x[0])
            return 0;
    return 1;
}

/* The checks and the arrays, once the route is parsed. */
static int finish(struct residual_in *in, char *err, size_t len)
{
    struct route_data *r = &in->route;
    if (!r->has_comparison) {
        if (r->bad_cmp_line)
            snprintf(err, len, "%s:%d: column %d is not a number", in->source, r->bad_cmp_line,
                     r->bad_cmp_col);
        else
            snprintf(err, len, "%s: not a comparison file: every row needs the 8 columns speed "
                               "mph, elevation m, distance mi, SOC %%, voltage V, current A, "
                               "power kW, energy kWh", in->source);
        return -1;
    }
    if (r->n < 120) {
        snprintf(err, len, "%s: %zu rows; the analysis needs at least 120 s", in->source, r->n);
        return -1;
    }
    in->power_w = malloc(r->n * sizeof(double));
    in->soc = malloc(r->n * sizeof(double));
    in->current_a = malloc(r->n * sizeof(double));
    if (!in->power_w || !in->soc || !in->current_a) {
        snprintf(err, len, "out of memory");
        return -1;
    }
    for (size_t i = 0; i < r->n; i++) {
        in->power_w[i] = -r->cmp[ROUTE_C_POWER][i] * 1000.0; /* the file: discharge negative */
        in->current_a[i] = -r->cmp[ROUTE_C_CURR][i];
        in->soc[i] = r->cmp[ROUTE_C_SOC][i] / 100.0;
    }
    in->d.n = r->n;
    in->d.dt_s = 1.0;
    in->d.speed_mps = r->speed_mps;
    in->d.elevation_m = r->elevation_m;
    in->d.power_w = in->power_w;
    /* a constant SOC or current column counts as not measured */
    in->d.soc = constant(in->soc, r->n) ? NULL : in->soc;
    in->d.current_a = constant(in->current_a, r->n) ? NULL : in->current_a;
    return 0;
}

int residual_in_file(struct residual_in *in, const char *path, char *err, size_t len)
{
    memset(in, 0, sizeof(*in));
    snprintf(in->source, sizeof(in->source), "%s", path);
    if (route_load_file(path, &in->route, err, len) != 0)
        return -1;
    return finish(in, err, len);
}

int residual_in_db(struct residual_in *in, const char *db_path, int64_t session, char *err,
                   size_t len)
{
    char *buf = NULL;
    size_t blen = 0;
    FILE *mf;
    int rc;

    memset(in, 0, sizeof(*in));
    snprintf(in->source, sizeof(in->source), "%.500s session %lld", db_path, (long long)session);
    mf = open_memstream(&buf, &blen); /* the session as the thesis's comparison file */
    if (!mf) {
        snprintf(err, len, "%s", strerror(errno));
        return -1;
    }
    rc = export_session(db_path, session, EXPORT_COMPARISON, mf, err, len);
    fclose(mf);
    if (rc == 0)
        rc = route_parse(buf, blen, in->source, &in->route, err, len);
    free(buf);
    return rc != 0 ? -1 : finish(in, err, len);
}

void residual_in_free(struct residual_in *in)
{
    route_free(&in->route);
    free(in->power_w);
    free(in->soc);
    free(in->current_a);
    memset(in, 0, sizeof(*in));
}
