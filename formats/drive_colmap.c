/* drive_colmap: a logger's own column names read as the drive table's vocabulary (the
 * residual command's --columns FILE, or a profile's [columns]; drive.h). */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "drive.h"
#include "fileio.h"

/* A name of letters, digits and _ . - (a CSV header's), copied into out (cap bytes). */
static const char *take_name(const char *p, char *out, size_t cap)
{
    size_t k = 0;
    while (*p == ' ' || *p == '\t')
        p++;
    while (*p && (isalnum((unsigned char)*p) || *p == '_' || *p == '.' || *p == '-')) {
        if (k + 1 >= cap)
            return NULL;
        out[k++] = *p++;
    }
    out[k] = '\0';
    return k ? p : NULL;
}

int drive_colmap_parse(struct drive_colmap *map, const char *text, size_t len, const char *name,
                       int first_line, char *err, size_t errlen)
{
    size_t pos = 0;
    int line = first_line - 1;
    while (pos < len) {
        const char *nl = memchr(text + pos, '\n', len - pos), *p;
        size_t n = nl ? (size_t)(nl - text - pos) : len - pos;
        char buf[512], ours[32], theirs[64], *end;
        struct drive_colmap_entry *e;
        double scale = 1.0;

        line++;
        if (n >= sizeof(buf)) {
            snprintf(err, errlen, "%s:%d: line too long", name, line);
            return -1;
        }
        memcpy(buf, text + pos, n);
        buf[n] = '\0';
        pos += n + (nl ? 1 : 0);
        if ((end = strchr(buf, '#')))
            *end = '\0';
        for (p = buf; *p == ' ' || *p == '\t' || *p == '\r'; p++)
            ;
        if (!*p)
            continue;
        if (!(p = take_name(p, ours, sizeof(ours)))) {
            snprintf(err, errlen, "%s:%d: expected 'name = logger_column [scale]'", name, line);
            return -1;
        }
        while (*p == ' ' || *p == '\t')
            p++;
        if (*p != '=' || !(p = take_name(p + 1, theirs, sizeof(theirs)))) {
            snprintf(err, errlen, "%s:%d: %s: expected '= logger_column [scale]'", name, line,
                     ours);
            return -1;
        }
        while (*p == ' ' || *p == '\t')
            p++;
        if (*p == '*') /* "dcdc_lv_w * 0.001" reads as well */
            p++;
        if (*p && *p != '\r') {
            errno = 0;
            scale = strtod(p, &end);
            while (*end == ' ' || *end == '\t' || *end == '\r')
                end++;
            if (end == p || *end || !isfinite(scale) || scale == 0.0) {
                snprintf(err, errlen, "%s:%d: %s: scale '%s' is not a finite nonzero number",
                         name, line, ours, p);
                return -1;
            }
        }
        if (!drive_vocabulary_has(ours)) {
            snprintf(err, errlen, "%s:%d: '%s' is not a column of the drive table's vocabulary "
                     "(t_s, speed_mps, elevation_m, pack_v, pack_a, power_kw, soc_pct, "
                     "air_temp_c, battery_temp_c, aux_kw, cabin_temp_c, climate_on, ...: "
                     "docs/residual.md)", name, line, ours);
            return -1;
        }
        for (int k = 0; k < map->n; k++) {
            if (strcmp(map->e[k].ours, ours) == 0) {
                snprintf(err, errlen, "%s:%d: %s is mapped twice (to %s and %s)", name, line,
                         ours, map->e[k].theirs, theirs);
                return -1;
            }
            if (strcmp(map->e[k].theirs, theirs) == 0) {
                snprintf(err, errlen, "%s:%d: %s is read twice (as %s and %s)", name, line,
                         theirs, map->e[k].ours, ours);
                return -1;
            }
        }
        if (map->n >= DRIVE_COLMAP_MAX) {
            snprintf(err, errlen, "%s:%d: more than %d columns mapped", name, line,
                     DRIVE_COLMAP_MAX);
            return -1;
        }
        e = &map->e[map->n++];
        snprintf(e->ours, sizeof(e->ours), "%s", ours);
        snprintf(e->theirs, sizeof(e->theirs), "%s", theirs);
        e->scale = scale;
    }
    return 0;
}

/* The whole file, or NULL with err set. */
static char *read_text(const char *path, size_t *n, char *err, size_t len)
{
    char *text = fileio_read(path, (size_t)1 << 24, n);
    if (!text)
        snprintf(err, len, "%s: %s", path, strerror(errno));
    return text;
}

int drive_colmap_read(struct drive_colmap *map, const char *path, char *err, size_t len)
{
    size_t n;
    char *text = read_text(path, &n, err, len);
    int rc;
    if (!text)
        return -1;
    rc = drive_colmap_parse(map, text, n, path, 1, err, len);
    free(text);
    return rc;
}

int drive_colmap_profile(struct drive_colmap *map, const char *path, char *err, size_t len)
{
    size_t n, pos = 0, start = 0;
    int line = 0, in = 0, first = 0, rc = 0;
    char *text;
    if (!strchr(path, '/') && !strstr(path, ".ini"))
        return 0; /* a preset's name: presets map no columns */
    if (!(text = read_text(path, &n, err, len)))
        return -1;
    /* the lines of [columns], up to the next section */
    while (pos <= n && rc == 0) {
        const char *nl = pos < n ? memchr(text + pos, '\n', n - pos) : NULL;
        size_t k = nl ? (size_t)(nl - text - pos) : n - pos, i = 0;
        line++;
        while (i < k && (text[pos + i] == ' ' || text[pos + i] == '\t'))
            i++;
        if (i < k && text[pos + i] == '[') {
            if (in)
                rc = drive_colmap_parse(map, text + start, pos - start, path, first, err, len);
            in = k - i >= 9 && strncmp(text + pos + i, "[columns]", 9) == 0;
            start = pos + k + (nl ? 1 : 0);
            first = line + 1;
        }
        pos += k + 1;
        if (!nl)
            break;
    }
    if (in && rc == 0)
        rc = drive_colmap_parse(map, text + start, n - start, path, first, err, len);
    free(text);
    return rc;
}
