/* drive: drive tables, archive sessions and comparison files as 1 Hz measured drives. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>


#include "drive.h"
#include "fileio.h"
#include "forces.h"
#include "route.h"
#include "units.h"

#define MAX_FIELDS 64
#define MAX_SAMPLES 1000000 /* bins: 11.5 days at 1 Hz, 27.8 h of an archive's 10 Hz grid */

/* The vocabulary: column name, channel, factor to SI. */
static const struct col {
    const char *name;
    int ch;
    double scale;
} cols[] = {
    {"speed_mps", DRV_SPEED, 1.0},          {"speed_kmh", DRV_SPEED, EV_KPH_TO_MPS},
    {"speed_mph", DRV_SPEED, EV_MPH_TO_MPS}, {"elevation_m", DRV_ELEV, 1.0},
    {"lat", DRV_LAT, 1.0},                  {"lon", DRV_LON, 1.0},
    {"heading_deg", DRV_HEADING, 1.0},      {"pack_v", DRV_PACK_V, 1.0},
    {"pack_a", DRV_PACK_A, 1.0},            {"power_kw", DRV_POWER, 1000.0},
    {"energy_kwh", DRV_ENERGY, 1.0},        {"soc_pct", DRV_SOC, 1.0},
    {"air_temp_c", DRV_AIR_T, 1.0},         {"pressure_kpa", DRV_PRESSURE, 1.0},
    {"wind_u_mps", DRV_WIND_U, 1.0},        {"wind_v_mps", DRV_WIND_V, 1.0},
    {"wind_mps", DRV_WIND, 1.0},            {"wind_dir_deg", DRV_WIND_DIR, 1.0},
    {"battery_temp_c", DRV_BATT_T, 1.0},    {"motor_rpm", DRV_RPM, 1.0},
    {"aux_kw", DRV_AUX, 1000.0},            {"cabin_temp_c", DRV_CABIN_T, 1.0},
    {"climate_on", DRV_CLIMATE, 1.0},
};
#define NCOLS ((int)(sizeof(cols) / sizeof(cols[0])))

static const char *ch_name[DRV_COUNT] = {
    "speed", "elevation_m", "lat", "lon", "heading_deg", "pack_v", "pack_a", "power_kw",
    "energy_kwh", "soc_pct", "air_temp_c", "pressure_kpa", "wind_u_mps", "wind_v_mps",
    "wind_mps", "wind_dir_deg", "battery_temp_c", "motor_rpm", "aux_kw", "cabin_temp_c",
    "climate_on", "grade"};

static int is_angle(int ch)
{
    return ch == DRV_HEADING || ch == DRV_WIND_DIR;
}

/* Bins of one second. kind: 1 = rows fell in it, 2 = bridged (interpolated), 0 = gap. */
struct acc {
    struct drive *dr;
    unsigned char *kind;
    size_t cap;
    int present[DRV_COUNT];
    long bin;                     /* the open bin, -1 before the first row */
    double bin_s;                 /* its length: 1 s, or the archive's grid period */
    double t_last;                /* the last row's time */
    double sum[DRV_COUNT], sum_c[DRV_COUNT], cnt[DRV_COUNT], last[DRV_COUNT];
    char err[320];
};

static int grow(struct acc *a, size_t need)
{
    size_t nc = a->cap ? a->cap : 4096;
    if (need <= a->cap)
        return 0;
    while (nc < need)
        nc *= 2;
    for (int c = 0; c < DRV_COUNT; c++) {
        double *p;
        if (!a->present[c])
            continue;
        p = realloc(a->dr->ch[c], nc * sizeof(double));
        if (!p)
            return -1;
        a->dr->ch[c] = p;
    }
    {
        unsigned char *k = realloc(a->kind, nc);
        if (!k)
            return -1;
        a->kind = k;
    }
    a->cap = nc;
    return 0;
}

static void close_bin(struct acc *a)
{
    size_t b = (size_t)a->bin;
    for (int c = 0; c < DRV_COUNT; c++) {
        double x = (double)NAN;
        if (!a->present[c])
            continue;
        if (a->cnt[c] > 0.0) {
            if (c == DRV_ENERGY)
                x = a->last[c]; /* a counter: its value at the end of the second */
            else if (is_angle(c))
                x = fmod(atan2(a->sum[c], a->sum_c[c]) * 180.0 / EV_PI + 360.0, 360.0);
            else
                x = a->sum[c] / a->cnt[c];
        }
        a->dr->ch[c][b] = x;
        a->sum[c] = a->sum_c[c] = a->cnt[c] = 0.0;
    }
    a->kind[b] = 1;
}

/* One row at time t (seconds) with values in SI (NAN = empty). 0, or -1 with a->err set. */
static int push_row(struct acc *a, double t, const double *v)
{
    long b;
    if (a->bin < 0) {
        a->dr->t0_s = t;
        a->bin = 0;
        a->t_last = t;
    }
    if (t < a->t_last) {
        snprintf(a->err, sizeof(a->err), "time %.9g is before the previous row's %.9g", t,
                 a->t_last);
        return -1;
    }
    b = (long)floor((t - a->dr->t0_s) / a->bin_s + 1e-6);
    if (b >= MAX_SAMPLES) {
        snprintf(a->err, sizeof(a->err), "more than %.0f s of drive (%d samples of %g s)",
                 MAX_SAMPLES * a->bin_s, MAX_SAMPLES, a->bin_s);
        return -1;
    }
    if (b > a->bin) {
        int bridge = t - a->t_last <= DRIVE_BRIDGE_S + 1e-9;
        if (grow(a, (size_t)b + 1) != 0) {
            snprintf(a->err, sizeof(a->err), "out of memory");
            return -1;
        }
        close_bin(a);
        for (long k = a->bin + 1; k < b; k++) {
            a->kind[k] = bridge ? 2 : 0;
            for (int c = 0; c < DRV_COUNT; c++)
                if (a->present[c])
                    a->dr->ch[c][k] = (double)NAN;
        }
        a->bin = b;
    } else if (grow(a, (size_t)b + 1) != 0) {
        snprintf(a->err, sizeof(a->err), "out of memory");
        return -1;
    }
    for (int c = 0; c < DRV_COUNT; c++) {
        if (!a->present[c] || !isfinite(v[c]))
            continue;
        if (is_angle(c)) {
            a->sum[c] += sin(v[c] * EV_PI / 180.0);
            a->sum_c[c] += cos(v[c] * EV_PI / 180.0);
        } else {
            a->sum[c] += v[c];
        }
        a->cnt[c] += 1.0;
        a->last[c] = v[c];
    }
    a->t_last = t;
    return 0;
}

/* Interpolates a channel over runs of NAN between finite neighbours at most max_s apart
 * (angles along the shorter way round). */
static void bridge(double *x, size_t n, double max_s, int angle)
{
    size_t i = 0;
    while (i < n) {
        size_t j;
        if (isfinite(x[i]) || i == 0) {
            i++;
            continue;
        }
        j = i;
        while (j < n && !isfinite(x[j]))
            j++;
        if (j < n && isfinite(x[i - 1]) && (double)(j - i + 1) <= max_s) {
            double a = x[i - 1], d = x[j] - a;
            if (angle)
                d = fmod(d + 540.0, 360.0) - 180.0;
            for (size_t k = i; k < j; k++) {
                double y = a + d * (double)(k - i + 1) / (double)(j - i + 1);
                x[k] = angle ? fmod(y + 360.0, 360.0) : y;
            }
        }
        i = j;
    }
}

/* Closes the last bin, interpolates the short silences and marks the gaps. */
static int acc_end(struct acc *a)
{
    struct drive *dr = a->dr;
    if (a->bin < 0) {
        snprintf(a->err, sizeof(a->err), "no data rows");
        return -1;
    }
    close_bin(a);
    dr->n = (size_t)a->bin + 1;
    for (int c = 0; c < DRV_COUNT; c++)
        if (a->present[c] && c != DRV_SOC && c != DRV_ENERGY) /* SOC steps are information */
            bridge(dr->ch[c], dr->n, DRIVE_BRIDGE_S / a->bin_s, is_angle(c));
    dr->valid = malloc(dr->n);
    if (!dr->valid) {
        snprintf(a->err, sizeof(a->err), "out of memory");
        return -1;
    }
    dr->dt_s = a->bin_s;
    dr->gap_s = 0.0;
    for (size_t i = 0; i < dr->n; i++) {
        dr->valid[i] = a->kind[i] != 0 && dr->ch[DRV_SPEED] && isfinite(dr->ch[DRV_SPEED][i]);
        if (!dr->valid[i])
            dr->gap_s += dr->dt_s;
    }
    return 0;
}

static void acc_free(struct acc *a)
{
    free(a->kind);
    a->kind = NULL;
}

static void append(char *buf, size_t len, const char *s)
{
    size_t k = strlen(buf);
    if (k + 3 < len)
        snprintf(buf + k, len - k, "%s%s", k ? ", " : "", s);
}

/* --- the CSV --- */

static int parse_cell(const char *s, double *x)
{
    char *end;
    while (*s == ' ' || *s == '\t')
        s++;
    if (!*s || strcasecmp(s, "nan") == 0 || strcasecmp(s, "na") == 0) {
        *x = (double)NAN;
        return 0;
    }
    errno = 0;
    *x = strtod(s, &end);
    while (*end == ' ' || *end == '\t' || *end == '\r')
        end++;
    /* (ERANGE also means underflow: 4.9e-324 is a number; an overflow is not finite) */
    return (end != s && !*end && isfinite(*x)) ? 0 : -1;
}

int drive_parse(struct drive *dr, const char *text, size_t len, const char *name,
                const struct drive_colmap *cmap, char *err, size_t errlen)
{
    struct acc a;
    int map[MAX_FIELDS], ncol = 0, time_col = -1, line = 0, header = 0, rc = -1;
    double time_scale = 1.0, mscale[MAX_FIELDS];
    size_t pos = 0, skipped = 0;
    char *buf = NULL;
    size_t bufcap = 0;

    memset(dr, 0, sizeof(*dr));
    memset(&a, 0, sizeof(a));
    snprintf(dr->source, sizeof(dr->source), "%s", name);
    a.dr = dr;
    a.bin = -1;
    a.bin_s = 1.0;
    for (;;) {
        char *f[MAX_FIELDS];
        int nf, got = route_next_line(text, len, &pos, &line, &buf, &bufcap, name, err, errlen);

        if (got < 0)
            goto out;
        if (got == 0)
            break;
        nf = route_split(buf, f, MAX_FIELDS);
        if (nf == 0 || f[0][0] == '#')
            continue;
        if (!header) {
            /* the header: every name once; the time and speed columns must be there */
            int speed = 0;
            static const char *times[] = {"t_s", "mono_ns", "utc_s"};
            char mapped[MAX_FIELDS][32];
            if (nf >= MAX_FIELDS) {
                snprintf(err, errlen, "%s:%d: more than %d columns", name, line, MAX_FIELDS - 1);
                goto out;
            }
            ncol = nf;
            for (int i = 0; i < nf; i++) { /* a logger's own names read as the vocabulary's */
                mscale[i] = 1.0;
                for (int k = 0; cmap && k < cmap->n; k++)
                    if (strcmp(f[i], cmap->e[k].theirs) == 0) {
                        snprintf(mapped[i], sizeof(mapped[i]), "%s", cmap->e[k].ours);
                        f[i] = mapped[i];
                        mscale[i] = cmap->e[k].scale;
                        break;
                    }
            }
            for (int i = 0; i < nf; i++) {
                map[i] = -1;
                for (int j = 0; j < i; j++)
                    if (strcmp(f[i], f[j]) == 0) {
                        snprintf(err, errlen, "%s:%d: column '%s' appears twice", name, line, f[i]);
                        goto out;
                    }
                for (int k = 0; k < NCOLS; k++)
                    if (strcmp(f[i], cols[k].name) == 0) {
                        map[i] = k;
                        if (a.present[cols[k].ch]) {
                            snprintf(err, errlen, "%s:%d: '%s' and another column both give the "
                                                  "%s", name, line, f[i], ch_name[cols[k].ch]);
                            goto out;
                        }
                        a.present[cols[k].ch] = 1;
                        speed |= cols[k].ch == DRV_SPEED;
                    }
            }
            for (int t = 0; t < 3 && time_col < 0; t++)
                for (int i = 0; i < nf; i++)
                    if (strcmp(f[i], times[t]) == 0) {
                        time_col = i;
                        time_scale = (t == 1 ? 1e-9 : 1.0) * mscale[i];
                    }
            for (int i = 0; i < nf; i++)
                if (map[i] < 0 && i != time_col && strcmp(f[i], "t_s") != 0 &&
                    strcmp(f[i], "mono_ns") != 0 && strcmp(f[i], "utc_s") != 0)
                    append(dr->ignored, sizeof(dr->ignored), f[i]);
            if (time_col < 0 || !speed) {
                snprintf(err, errlen, "%s:%d: not a drive table: the header needs a time column "
                                      "(t_s, mono_ns or utc_s) and a speed column (speed_mps, "
                                      "speed_kmh or speed_mph)%s", name, line,
                         time_col < 0 && !speed ? "" : time_col < 0 ? "; no time column"
                                                                    : "; no speed column");
                goto out;
            }
            header = 1;
            continue;
        }
        {
            double v[DRV_COUNT], t;
            if (nf > ncol) {
                snprintf(err, errlen, "%s:%d: %d fields for the header's %d columns", name, line,
                         nf, ncol);
                goto out;
            }
            for (int c = 0; c < DRV_COUNT; c++)
                v[c] = (double)NAN;
            t = (double)NAN;
            if (time_col < nf && parse_cell(f[time_col], &t) != 0) {
                snprintf(err, errlen, "%s:%d: time '%s' is not a number", name, line, f[time_col]);
                goto out;
            }
            if (!isfinite(t)) {
                skipped++; /* no time: the row cannot be placed */
                continue;
            }
            for (int i = 0; i < nf; i++) {
                double x;
                if (map[i] < 0)
                    continue;
                if (parse_cell(f[i], &x) != 0) {
                    snprintf(err, errlen, "%s:%d: %s '%s' is not a number", name, line,
                             cols[map[i]].name, f[i]);
                    goto out;
                }
                v[cols[map[i]].ch] = x * mscale[i] * cols[map[i]].scale;
            }
            if (push_row(&a, t * time_scale, v) != 0) {
                snprintf(err, errlen, "%s:%d: %s", name, line, a.err);
                goto out;
            }
        }
    }
    if (!header) {
        snprintf(err, errlen, "%s: empty: no header row", name);
        goto out;
    }
    if (acc_end(&a) != 0) {
        snprintf(err, errlen, "%s: %s", name, a.err);
        goto out;
    }
    if (skipped) {
        char note[96];
        snprintf(note, sizeof(note), "%zu rows without a time skipped", skipped);
        append(dr->notes, sizeof(dr->notes), note);
    }
    rc = 0;
out:
    free(buf);
    acc_free(&a);
    if (rc != 0)
        drive_free(dr);
    return rc;
}

/* Whether x names a column of the vocabulary (the time columns too). */
int drive_vocabulary_has(const char *x)
{
    if (!strcmp(x, "t_s") || !strcmp(x, "mono_ns") || !strcmp(x, "utc_s"))
        return 1;
    for (int k = 0; k < NCOLS; k++)
        if (strcmp(x, cols[k].name) == 0)
            return 1;
    return 0;
}

/* The whole file (drive tables of a day fit; 2 GiB at most), or NULL with err set. */
static char *read_text(const char *path, size_t *n, char *err, size_t len)
{
    char *text = fileio_read(path, (size_t)1 << 31, n);
    if (!text)
        snprintf(err, len, "%s: %s", path, strerror(errno));
    return text;
}

int drive_read_file(struct drive *dr, const char *path, const struct drive_colmap *map,
                    char *err, size_t len)
{
    size_t n;
    char *text = read_text(path, &n, err, len);
    int rc;
    memset(dr, 0, sizeof(*dr));
    if (!text)
        return -1;
    rc = drive_parse(dr, text, n, path, map, err, len);
    free(text);
    return rc;
}

int drive_is_table(const char *text, size_t len)
{
    size_t pos = 0;
    while (pos < len) {
        const char *nl = memchr(text + pos, '\n', len - pos);
        size_t n = nl ? (size_t)(nl - text - pos) : len - pos;
        char buf[4096], *f[MAX_FIELDS];
        int nf, t = 0, s = 0;
        if (n >= sizeof(buf))
            n = sizeof(buf) - 1;
        memcpy(buf, text + pos, n);
        buf[n] = '\0';
        pos += n + (nl ? 1 : 0);
        nf = route_split(buf, f, MAX_FIELDS);
        if (nf == 0 || f[0][0] == '#')
            continue;
        for (int i = 0; i < nf; i++) {
            t |= !strcmp(f[i], "t_s") || !strcmp(f[i], "mono_ns") || !strcmp(f[i], "utc_s");
            s |= !strcmp(f[i], "speed_mps") || !strcmp(f[i], "speed_kmh") ||
                 !strcmp(f[i], "speed_mph");
        }
        return t && s;
    }
    return 0;
}

/* --- the archive --- */

const struct drive_column drive_archive_columns[DRIVE_ARCHIVE_NCOLUMNS] = {
    {"speed_mps", DRV_SPEED, 1},       {"elevation_m", DRV_ELEV, 1},
    {"lat", DRV_LAT, 1},               {"lon", DRV_LON, 1},
    {"heading_deg", DRV_HEADING, 1},   {"pack_v", DRV_PACK_V, 1},
    {"pack_a", DRV_PACK_A, 1},         {"power_kw", DRV_POWER, 1000},
    {"energy_kwh", DRV_ENERGY, 1},     {"soc_pct", DRV_SOC, 1},
    {"air_temp_c", DRV_AIR_T, 1},      {"pressure_kpa", DRV_PRESSURE, 1},
    {"wind_u_mps", DRV_WIND_U, 1},     {"wind_v_mps", DRV_WIND_V, 1},
    {"battery_temp_c", DRV_BATT_T, 1}, {"motor_rpm", DRV_RPM, 1},
    {"grade", DRV_GRADE, 1}};

/* --- rows from another reader --- */

struct drive_rows {
    struct acc a;
    int failed;
};

struct drive_rows *drive_rows_begin(struct drive *dr, const char *source, double bin_s,
                                    const int present[DRV_COUNT])
{
    struct drive_rows *w = calloc(1, sizeof(*w));
    memset(dr, 0, sizeof(*dr));
    if (!w)
        return NULL;
    snprintf(dr->source, sizeof(dr->source), "%s", source);
    w->a.dr = dr;
    w->a.bin = -1;
    w->a.bin_s = bin_s > 0.0 ? bin_s : 1.0;
    for (int c = 0; c < DRV_COUNT; c++)
        w->a.present[c] = present[c] != 0;
    return w;
}

int drive_rows_push(struct drive_rows *w, double t_s, const double v[DRV_COUNT])
{
    if (w->failed)
        return -1;
    if (push_row(&w->a, t_s, v) != 0) {
        w->failed = 1;
        return -1;
    }
    return 0;
}

int drive_rows_end(struct drive_rows *w, int ok, char *err, size_t len)
{
    struct drive *dr = w->a.dr;
    int rc = -1;
    if (w->failed)
        snprintf(err, len, "%s: %s", dr->source, w->a.err);
    else if (ok && acc_end(&w->a) != 0)
        snprintf(err, len, "%s: %s", dr->source, w->a.err);
    else if (ok)
        rc = 0;
    acc_free(&w->a);
    free(w);
    if (rc != 0)
        drive_free(dr);
    return rc;
}

/* --- the thesis's comparison file --- */

int drive_read_comparison(struct drive *dr, const char *path, char *err, size_t len)
{
    struct route_data r;
    static const int chs[] = {DRV_SPEED, DRV_ELEV, DRV_SOC, DRV_PACK_A, DRV_POWER, DRV_ENERGY};

    memset(dr, 0, sizeof(*dr));
    snprintf(dr->source, sizeof(dr->source), "%s", path);
    if (route_load_file(path, &r, err, len) != 0)
        return -1;
    if (!r.has_comparison) {
        if (r.bad_cmp_line)
            snprintf(err, len, "%s:%d: column %d is not a number", path, r.bad_cmp_line,
                     r.bad_cmp_col);
        else
            snprintf(err, len, "%s: not a comparison file: every row needs the 8 columns speed "
                               "mph, elevation m, distance mi, SOC %%, voltage V, current A, "
                               "power kW, energy kWh", path);
        route_free(&r);
        return -1;
    }
    dr->n = r.n;
    dr->dt_s = 1.0;
    dr->valid = malloc(r.n);
    for (size_t i = 0; i < sizeof(chs) / sizeof(chs[0]); i++)
        dr->ch[chs[i]] = malloc(r.n * sizeof(double));
    for (size_t i = 0; i < sizeof(chs) / sizeof(chs[0]); i++)
        if (!dr->ch[chs[i]] || !dr->valid) {
            snprintf(err, len, "%s: out of memory", path);
            route_free(&r);
            drive_free(dr);
            return -1;
        }
    for (size_t i = 0; i < r.n; i++) {
        dr->valid[i] = 1;
        dr->ch[DRV_SPEED][i] = r.speed_mps[i];
        dr->ch[DRV_ELEV][i] = r.elevation_m[i];
        dr->ch[DRV_SOC][i] = r.cmp[ROUTE_C_SOC][i];
        dr->ch[DRV_PACK_A][i] = -r.cmp[ROUTE_C_CURR][i];       /* the file: discharge < 0 */
        dr->ch[DRV_POWER][i] = -r.cmp[ROUTE_C_POWER][i] * 1000.0;
        dr->ch[DRV_ENERGY][i] = r.cmp[ROUTE_C_ENERGY][i];
    }
    route_free(&r);
    return 0;
}

/* --- the model's inputs --- */

/* A channel that never changes (a logger's zero-filled column) is not measured. */
static int constant(const double *x, size_t n, double *value)
{
    double first = (double)NAN;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            continue;
        if (!isfinite(first))
            first = x[i];
        else if (x[i] != first)
            return 0;
    }
    *value = first;
    return 1;
}

static double *alloc_n(size_t n)
{
    return malloc((n ? n : 1) * sizeof(double));
}

/* Bearing of travel from the track where no heading was logged (held while standing). */
static double *heading_from_track(const struct drive *dr)
{
    const double *lat = dr->ch[DRV_LAT], *lon = dr->ch[DRV_LON];
    double *h = alloc_n(dr->n), last = (double)NAN;
    size_t from = 0;
    if (!h)
        return NULL;
    for (size_t i = 0; i < dr->n; i++) {
        h[i] = last;
        if (!isfinite(lat[i]) || !isfinite(lon[i]))
            continue;
        if (isfinite(lat[from]) && isfinite(lon[from])) {
            double p1 = lat[from] * EV_PI / 180.0, p2 = lat[i] * EV_PI / 180.0,
                   dl = (lon[i] - lon[from]) * EV_PI / 180.0;
            double y = sin(dl) * cos(p2), x = cos(p1) * sin(p2) - sin(p1) * cos(p2) * cos(dl);
            double dist = 6371000.0 * hypot(p2 - p1, dl * cos(0.5 * (p1 + p2)));
            if (dist >= 5.0) { /* 5 m of track: GPS jitter at a stop gives no direction */
                last = fmod(atan2(y, x) * 180.0 / EV_PI + 360.0, 360.0);
                for (size_t k = from + 1; k <= i; k++)
                    h[k] = last;
                from = i;
            }
        } else {
            from = i;
        }
    }
    return h;
}

int drive_finish(struct drive *dr, double min_s, char *err, size_t len)
{
    size_t n = dr->n, moving = 0;
    double c;
    double *sp = dr->ch[DRV_SPEED];

    memset(&dr->m, 0, sizeof(dr->m));
    if (!sp) {
        snprintf(err, len, "%s: no speed", dr->source);
        return -1;
    }
    for (size_t i = 0; i < n; i++)
        moving += dr->valid[i] && sp[i] > 0.5;
    if ((double)n * dr->dt_s - dr->gap_s < min_s - 1e-9) {
        snprintf(err, len, "%s: %.0f s of measured drive; the analysis needs at least %.0f s",
                 dr->source, (double)n * dr->dt_s - dr->gap_s, min_s);
        return -1;
    }
    if (moving == 0) {
        snprintf(err, len, "%s: the vehicle never moves (speed at most 0.5 m/s throughout)",
                 dr->source);
        return -1;
    }
    for (size_t i = 0; i < n; i++)
        if (sp[i] < 0.0)
            sp[i] = -sp[i]; /* unsigned speed (reverse is still travel) */
    /* what never changes was not measured */
    {
        static const int chk[] = {DRV_PACK_V, DRV_PACK_A, DRV_POWER, DRV_ENERGY, DRV_SOC, DRV_AUX};
        for (size_t k = 0; k < sizeof(chk) / sizeof(chk[0]); k++) {
            int ch = chk[k];
            char note[96];
            if (!dr->ch[ch] || !constant(dr->ch[ch], n, &c))
                continue;
            if (isfinite(c))
                snprintf(note, sizeof(note), "%s constant (%g): not measured", ch_name[ch],
                         ch == DRV_POWER || ch == DRV_AUX ? c / 1000.0 : c);
            else
                snprintf(note, sizeof(note), "%s empty", ch_name[ch]);
            append(dr->notes, sizeof(dr->notes), note);
            free(dr->ch[ch]);
            dr->ch[ch] = NULL;
        }
    }
    /* elevation: held through holes, flat without any */
    dr->elev = alloc_n(n);
    if (!dr->elev)
        goto nomem;
    {
        double last = (double)NAN;
        const double *e = dr->ch[DRV_ELEV];
        for (size_t i = 0; e && i < n && !isfinite(last); i++)
            if (isfinite(e[i]))
                last = e[i];
        if (!isfinite(last)) {
            last = 0.0;
            append(dr->notes, sizeof(dr->notes), "no elevation: a flat road");
        }
        for (size_t i = 0; i < n; i++) {
            if (e && isfinite(e[i]))
                last = e[i];
            dr->elev[i] = last;
        }
    }
    /* the archive's grade is the road shadow mode drove (the same conditioning, causal):
     * integrated over the distance into the profile the model reads. A gap adds no distance
     * (one NaN speed would make every later point NaN); a grade column with no value (the
     * central archive's snapshots have none) leaves the measured elevation. */
    if (dr->ch[DRV_GRADE] && !(constant(dr->ch[DRV_GRADE], n, &c) && !isfinite(c))) {
        double z = dr->elev[0];
        for (size_t i = 0; i < n; i++) {
            double g = dr->ch[DRV_GRADE][i];
            if (i > 0 && isfinite(sp[i - 1]) && isfinite(sp[i]))
                z += (isfinite(g) ? g : 0.0) * 0.5 * (sp[i - 1] + sp[i]) * dr->dt_s;
            dr->elev[i] = z;
        }
        dr->m.road_as_given = 1;
    }
    /* battery power: the logged power, else volts x amps, else the energy counter's slope */
    if (dr->ch[DRV_POWER] || (dr->ch[DRV_PACK_V] && dr->ch[DRV_PACK_A]) || dr->ch[DRV_ENERGY]) {
        dr->power_w = alloc_n(n);
        if (!dr->power_w)
            goto nomem;
        for (size_t i = 0; i < n; i++) {
            double p;
            if (dr->ch[DRV_POWER])
                p = dr->ch[DRV_POWER][i];
            else if (dr->ch[DRV_PACK_V] && dr->ch[DRV_PACK_A])
                p = dr->ch[DRV_PACK_V][i] * dr->ch[DRV_PACK_A][i];
            else
                p = i > 0 ? (dr->ch[DRV_ENERGY][i] - dr->ch[DRV_ENERGY][i - 1]) * 3.6e6 /
                                dr->dt_s
                          : (double)NAN;
            dr->power_w[i] = dr->valid[i] ? p : (double)NAN;
        }
    }
    if (dr->ch[DRV_PACK_A] || (dr->power_w && dr->ch[DRV_PACK_V])) {
        dr->current_a = alloc_n(n);
        if (!dr->current_a)
            goto nomem;
        for (size_t i = 0; i < n; i++)
            dr->current_a[i] = dr->ch[DRV_PACK_A] ? dr->ch[DRV_PACK_A][i]
                                                  : dr->power_w[i] / dr->ch[DRV_PACK_V][i];
    }
    if (dr->ch[DRV_SOC]) {
        dr->soc = alloc_n(n);
        if (!dr->soc)
            goto nomem;
        for (size_t i = 0; i < n; i++)
            dr->soc[i] = dr->valid[i] ? dr->ch[DRV_SOC][i] / 100.0 : (double)NAN;
    }
    if (!dr->power_w && !dr->current_a && !dr->soc) {
        snprintf(err, len, "%s: nothing measured to compare the model with: give pack_v and "
                           "pack_a, power_kw, energy_kwh or a soc_pct that changes%s%s",
                 dr->source, dr->notes[0] ? " (" : "", dr->notes[0] ? dr->notes : "");
        if (dr->notes[0])
            strncat(err, ")", len - strlen(err) - 1);
        return -1;
    }
    /* wind relative to the direction of travel */
    {
        const double *u = dr->ch[DRV_WIND_U], *w = dr->ch[DRV_WIND_V];
        double *uu = NULL, *vv = NULL, *hd = dr->ch[DRV_HEADING], *own = NULL;
        if (!(u && w) && dr->ch[DRV_WIND] && dr->ch[DRV_WIND_DIR]) {
            /* speed and the direction it blows from -> the velocity's components */
            uu = alloc_n(n);
            vv = alloc_n(n);
            if (!uu || !vv) {
                free(uu);
                free(vv);
                goto nomem;
            }
            for (size_t i = 0; i < n; i++) {
                double a = dr->ch[DRV_WIND_DIR][i] * EV_PI / 180.0;
                uu[i] = -dr->ch[DRV_WIND][i] * sin(a);
                vv[i] = -dr->ch[DRV_WIND][i] * cos(a);
            }
            u = uu;
            w = vv;
        }
        if (u && w && !hd && dr->ch[DRV_LAT] && dr->ch[DRV_LON])
            hd = own = heading_from_track(dr);
        if (u && w && !hd)
            append(dr->notes, sizeof(dr->notes), "wind without heading or track: not used");
        if (u && w && hd) {
            dr->wind_mps = alloc_n(n);
            dr->wind_angle_rad = alloc_n(n);
            if (!dr->wind_mps || !dr->wind_angle_rad) {
                free(uu);
                free(vv);
                free(own);
                goto nomem;
            }
            for (size_t i = 0; i < n; i++) {
                double h = hd[i] * EV_PI / 180.0;
                double along = u[i] * sin(h) + w[i] * cos(h); /* + = blowing with the car */
                double cross = u[i] * cos(h) - w[i] * sin(h);
                if (!isfinite(along) || !isfinite(cross)) {
                    dr->wind_mps[i] = dr->wind_angle_rad[i] = (double)NAN;
                    continue;
                }
                dr->wind_mps[i] = hypot(along, cross);
                dr->wind_angle_rad[i] = atan2(cross, along);
            }
        }
        free(uu);
        free(vv);
        free(own);
    }
    if (dr->ch[DRV_AIR_T]) {
        dr->rho = alloc_n(n);
        if (!dr->rho)
            goto nomem;
        if (!dr->ch[DRV_PRESSURE])
            append(dr->notes, sizeof(dr->notes), "air density at 101.325 kPa (no pressure_kpa)");
        for (size_t i = 0; i < n; i++) {
            double p = dr->ch[DRV_PRESSURE] ? dr->ch[DRV_PRESSURE][i] : 101.325;
            dr->rho[i] = ev_air_density_kg_m3(dr->ch[DRV_AIR_T][i], p);
        }
    }
    dr->aux_w = dr->ch[DRV_AUX];
    dr->m.d = (struct ev_drive){n, dr->dt_s, sp, dr->elev, dr->power_w, dr->soc, dr->current_a};
    dr->m.valid = dr->valid;
    dr->m.wind_mps = dr->wind_mps;
    dr->m.wind_angle_rad = dr->wind_angle_rad;
    dr->m.air_density_kg_m3 = dr->rho;
    dr->m.battery_temp_c = dr->ch[DRV_BATT_T];
    dr->m.accessory_w = dr->aux_w;
    dr->m.air_temp_c = dr->ch[DRV_AIR_T];
    dr->m.cabin_temp_c = dr->ch[DRV_CABIN_T];
    dr->m.climate_on = dr->ch[DRV_CLIMATE];
    return 0;
nomem:
    snprintf(err, len, "%s: out of memory", dr->source);
    return -1;
}

void drive_free(struct drive *dr)
{
    for (int c = 0; c < DRV_COUNT; c++)
        free(dr->ch[c]);
    free(dr->valid);
    free(dr->power_w);
    free(dr->current_a);
    free(dr->soc);
    free(dr->elev);
    free(dr->wind_mps);
    free(dr->wind_angle_rad);
    free(dr->rho);
    memset(dr, 0, sizeof(*dr));
}

int drive_to_route(const struct drive *dr, struct route_data *r, char *err, size_t len)
{
    double last_e = (double)NAN;
    memset(r, 0, sizeof(*r));
    snprintf(r->name, sizeof(r->name), "%.250s", dr->source);
    if (!dr->ch[DRV_SPEED] || dr->n < 2 || fabs(dr->dt_s - 1.0) > 1e-9) {
        snprintf(err, len, "%s: a route needs at least 2 s of speed at 1 Hz", dr->source);
        return -1;
    }
    r->n = dr->n;
    r->speed_mps = alloc_n(dr->n);
    r->elevation_m = alloc_n(dr->n);
    if (!r->speed_mps || !r->elevation_m) {
        route_free(r);
        snprintf(err, len, "%s: out of memory", dr->source);
        return -1;
    }
    for (size_t i = 0; dr->ch[DRV_ELEV] && i < dr->n && !isfinite(last_e); i++)
        last_e = dr->ch[DRV_ELEV][i];
    if (!isfinite(last_e))
        last_e = 0.0;
    for (size_t i = 0; i < dr->n; i++) {
        double v = dr->ch[DRV_SPEED][i];
        r->speed_mps[i] = dr->valid[i] && isfinite(v) ? fabs(v) : 0.0;
        if (dr->ch[DRV_ELEV] && isfinite(dr->ch[DRV_ELEV][i]))
            last_e = dr->ch[DRV_ELEV][i];
        r->elevation_m[i] = last_e;
    }
    return 0;
}

int drive_load_route(const char *path, struct route_data *r, char *err, size_t len)
{
    size_t n;
    char *text = read_text(path, &n, err, len);
    int rc;
    memset(r, 0, sizeof(*r));
    if (!text)
        return -1;
    if (drive_is_table(text, n)) {
        struct drive dr;
        rc = drive_parse(&dr, text, n, path, NULL, err, len);
        if (rc == 0) {
            rc = drive_to_route(&dr, r, err, len);
            drive_free(&dr);
        }
    } else {
        rc = route_parse(text, n, path, r, err, len);
    }
    free(text);
    return rc;
}
