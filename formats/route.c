/* route: route file and standard cycle loading. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "fileio.h"
#include "grade.h"
#include "presets.h"
#include "route.h"
#include "units.h"

#define MAX_FIELDS 32
#define MAX_ROWS 1000000 /* 11.5 days at 1 Hz */

void route_free(struct route_data *r)
{
    free(r->speed_mps);
    free(r->elevation_m);
    for (int i = 0; i < ROUTE_COMPARISON_COLS; i++)
        free(r->cmp[i]);
    memset(r, 0, sizeof(*r));
}

int route_split(char *s, char **f, int max)
{
    int n = 0;

    if (strpbrk(s, ",;")) {
        for (;;) {
            char *sep = strpbrk(s, ",;");
            char *e;
            while (*s == ' ' || *s == '\t')
                s++;
            if (sep)
                *sep = '\0';
            e = s + strlen(s);
            while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r'))
                *--e = '\0';
            if (n == max)
                return n;
            f[n++] = s;
            if (!sep)
                return (n == 1 && !*f[0]) ? 0 : n;
            s = sep + 1;
        }
    }
    for (;;) {
        while (*s == '\t' || *s == ' ' || *s == '\r')
            s++;
        if (!*s || n == max)
            return n;
        f[n++] = s;
        while (*s && *s != '\t' && *s != ' ' && *s != '\r')
            s++;
        if (*s)
            *s++ = '\0';
    }
}

static int to_num(const char *s, double *x)
{
    char *end;
    errno = 0;
    *x = strtod(s, &end);
    /* (ERANGE also means underflow: 4.9e-324 is a number; an overflow is not finite) */
    return (end != s && *end == '\0' && isfinite(*x)) ? 0 : -1;
}

static int grow(struct route_data *r, size_t *cap)
{
    size_t nc = *cap ? *cap * 2 : 4096;
    double *a = realloc(r->speed_mps, nc * sizeof(double));
    if (!a)
        return -1;
    r->speed_mps = a;
    a = realloc(r->elevation_m, nc * sizeof(double));
    if (!a)
        return -1;
    r->elevation_m = a;
    for (int i = 0; i < ROUTE_COMPARISON_COLS; i++) {
        a = realloc(r->cmp[i], nc * sizeof(double));
        if (!a)
            return -1;
        r->cmp[i] = a;
    }
    *cap = nc;
    return 0;
}

int route_next_line(const char *text, size_t len, size_t *pos, int *line, char **buf,
                    size_t *bufcap, const char *name, char *err, size_t errlen)
{
    const char *nl;
    size_t n;

    if (*pos >= len)
        return 0;
    if (*pos == 0 && len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0)
        *pos = 3; /* a UTF-8 byte order mark (spreadsheets write one) is not the header's */
    nl = memchr(text + *pos, '\n', len - *pos);
    n = nl ? (size_t)(nl - text - *pos) : len - *pos;
    ++*line;
    if (n >= *bufcap) { /* room for n and the NUL (n + 1 could wrap) */
        char *nb = realloc(*buf, n + 1);
        if (!nb) {
            snprintf(err, errlen, "%s:%d: out of memory", name, *line);
            return -1;
        }
        *buf = nb;
        *bufcap = n + 1;
    }
    if (memchr(text + *pos, '\0', n)) {
        snprintf(err, errlen, "%s:%d: NUL byte: not a text file", name, *line);
        return -1;
    }
    memcpy(*buf, text + *pos, n);
    (*buf)[n] = '\0';
    *pos += n + (nl ? 1 : 0);
    return 1;
}

int route_parse(const char *text, size_t len, const char *name, struct route_data *r,
                char *err, size_t errlen)
{
    size_t pos = 0, cap = 0;
    int line = 0, all_cmp = 1, seen_data = 0;
    char *buf = NULL;
    size_t bufcap = 0;

    memset(r, 0, sizeof(*r));
    snprintf(r->name, sizeof(r->name), "%s", name);
    for (;;) {
        char *f[MAX_FIELDS];
        int nf, got = route_next_line(text, len, &pos, &line, &buf, &bufcap, name, err, errlen);
        double v[ROUTE_COMPARISON_COLS];

        if (got < 0)
            goto fail;
        if (got == 0)
            break;
        nf = route_split(buf, f, MAX_FIELDS);
        if (nf == 0 || f[0][0] == '#')
            continue;
        if (to_num(f[0], &v[0]) != 0) {
            if (!seen_data) {
                seen_data = 1; /* header row */
                continue;
            }
            snprintf(err, errlen, "%s:%d: speed '%s' is not a number", name, line, f[0]);
            goto fail;
        }
        seen_data = 1;
        if (nf < 2) {
            snprintf(err, errlen, "%s:%d: needs speed [mph] and elevation [m], found one field",
                     name, line);
            goto fail;
        }
        if (to_num(f[1], &v[1]) != 0) {
            snprintf(err, errlen, "%s:%d: elevation '%s' is not a number", name, line, f[1]);
            goto fail;
        }
        if (v[0] < 0.0 || v[0] > 300.0) {
            snprintf(err, errlen, "%s:%d: speed %g mph out of range (0 to 300)", name, line, v[0]);
            goto fail;
        }
        if (v[1] < -500.0 || v[1] > 9000.0) {
            snprintf(err, errlen, "%s:%d: elevation %g m out of range (-500 to 9000)", name, line,
                     v[1]);
            goto fail;
        }
        /* Columns 3-8 count as comparison data only if all are numbers; otherwise they are
         * the "further columns" a route file may carry and are ignored. */
        if (nf >= ROUTE_COMPARISON_COLS) {
            for (int i = 2; i < ROUTE_COMPARISON_COLS; i++)
                if (to_num(f[i], &v[i]) != 0) {
                    if (all_cmp && !r->bad_cmp_line) {
                        r->bad_cmp_line = line;
                        r->bad_cmp_col = i + 1;
                    }
                    all_cmp = 0;
                    break;
                }
        } else {
            all_cmp = 0;
        }
        if (r->n >= MAX_ROWS) {
            snprintf(err, errlen, "%s:%d: more than %d rows", name, line, MAX_ROWS);
            goto fail;
        }
        if (r->n == cap && grow(r, &cap) != 0)
            goto nomem;
        r->speed_mps[r->n] = v[0] * EV_MPH_TO_MPS;
        r->elevation_m[r->n] = v[1];
        for (int i = 0; i < ROUTE_COMPARISON_COLS; i++)
            r->cmp[i][r->n] = (all_cmp && nf >= ROUTE_COMPARISON_COLS) ? v[i] : 0.0;
        r->n++;
    }
    free(buf);
    if (r->n < 2) {
        snprintf(err, errlen, "%s: %zu data rows; a route needs at least 2 (1 Hz samples)", name,
                 r->n);
        route_free(r);
        return -1;
    }
    r->has_comparison = all_cmp;
    return 0;
nomem:
    snprintf(err, errlen, "%s:%d: out of memory", name, line);
fail:
    free(buf);
    route_free(r);
    return -1;
}

int route_load_file(const char *path, struct route_data *r, char *err, size_t errlen)
{
    size_t n;
    char *text;
    int rc;

    memset(r, 0, sizeof(*r));
    text = fileio_read(path, (size_t)1 << 30, &n);
    if (!text) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    rc = route_parse(text, n, path, r, err, errlen);
    free(text);
    return rc;
}

int route_load_cycle(const char *name, struct route_data *r, char *err, size_t errlen)
{
    char key[32], names[256];
    size_t j = 0;
    const struct embedded_file *e;

    memset(r, 0, sizeof(*r));
    for (size_t i = 0; name[i] && j + 1 < sizeof(key); i++)
        if (name[i] != '-' && name[i] != '_')
            key[j++] = (char)tolower((unsigned char)name[i]);
    key[j] = '\0';
    if (strcmp(key, "nedcl") == 0)
        strcpy(key, "nedc");
    e = preset_find(PRESET_CYCLE, key);
    if (!e) {
        preset_list(PRESET_CYCLE, names, sizeof(names));
        snprintf(err, errlen, "unknown cycle '%s' (cycles: %s)", name, names);
        return -1;
    }
    return route_parse(e->data, e->len, e->name, r, err, errlen);
}

long route_condition_grade(struct route_data *r, size_t *clamped_raw)
{
    double *out = malloc((r->n ? r->n : 1) * sizeof(double)),
           *scratch = malloc((r->n ? r->n : 1) * sizeof(double));
    long k;

    *clamped_raw = 0;
    if (!out || !scratch) {
        free(out);
        free(scratch);
        return -1;
    }
    *clamped_raw = ev_grade_clamped(r->speed_mps, r->elevation_m, r->n, 1.0);
    ev_grade_condition(r->speed_mps, r->elevation_m, r->n, 1.0, out, scratch);
    memcpy(r->elevation_m, out, r->n * sizeof(double));
    k = (long)ev_grade_clamped(r->speed_mps, r->elevation_m, r->n, 1.0);
    free(out);
    free(scratch);
    return k;
}
