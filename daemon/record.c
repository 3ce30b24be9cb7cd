/* record: a live run as a bundle. */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "log.h"
#include "record.h"

struct recorder {
    char path[PATH_MAX];
    FILE *can, *gps, *wind;
    int failed;
};

static const char *name_of(const struct recorder *r, const FILE *f)
{
    return f == r->can ? "can.log" : f == r->gps ? "gps.nmea" : "wind.nmea";
}

static FILE *create(struct recorder *r, const char *name, char *err, size_t len)
{
    char p[PATH_MAX + 16];
    FILE *f;
    snprintf(p, sizeof(p), "%s/%s", r->path, name);
    f = fopen(p, "w");
    if (!f)
        snprintf(err, len, "%s: %s", p, strerror(errno));
    return f;
}

struct recorder *record_open(const char *dir, const char *name, const char *vehicle_spec,
                             const char *sets_text, char *err, size_t len)
{
    struct recorder *r = calloc(1, sizeof(*r));
    FILE *ini;
    if (!r) {
        snprintf(err, len, "out of memory");
        return NULL;
    }
    if ((size_t)snprintf(r->path, sizeof(r->path), "%s/%s", dir, name) >= sizeof(r->path)) {
        snprintf(err, len, "%.200s...: [record] dir is too long a path", dir);
        free(r);
        return NULL;
    }
    if (mkdir(dir, 0750) != 0 && errno != EEXIST) {
        snprintf(err, len, "%s: %s", dir, strerror(errno));
        free(r);
        return NULL;
    }
    if (mkdir(r->path, 0750) != 0) {
        snprintf(err, len, "%s: %s", r->path, strerror(errno));
        free(r);
        return NULL;
    }
    if (!(ini = create(r, "bundle.ini", err, len)) || !(r->can = create(r, "can.log", err, len)) ||
        !(r->gps = create(r, "gps.nmea", err, len)) || !(r->wind = create(r, "wind.nmea", err, len))) {
        if (ini)
            fclose(ini);
        record_close(r);
        return NULL;
    }
    /* one clock for all three files: no offsets to estimate */
    fprintf(ini, "# Recorded by evtelemd (CLOCK_MONOTONIC receive times).\n[bundle]\n"
                 "vehicle = %s\nname = %s\ngps_offset_s = 0\nwind_offset_s = 0\n",
            vehicle_spec, name);
    if (sets_text && *sets_text) {
        const char *p = sets_text;
        fputs("\n[set]\n", ini);
        while (*p) {
            const char *nl = strchr(p, '\n'), *eq;
            size_t n = nl ? (size_t)(nl - p) : strlen(p);
            eq = memchr(p, '=', n);
            if (eq)
                fprintf(ini, "%.*s = %.*s\n", (int)(eq - p), p, (int)(n - (size_t)(eq - p) - 1), eq + 1);
            p += n + (nl ? 1 : 0);
        }
    }
    if (fclose(ini) != 0) {
        snprintf(err, len, "%s/bundle.ini: %s", r->path, strerror(errno));
        record_close(r);
        return NULL;
    }
    return r;
}

/* errno is the failed write's when ferror is first seen (called right after the write) */
static void check(struct recorder *r, FILE *f)
{
    if (ferror(f) && !r->failed) {
        r->failed = 1;
        log_warn("%s/%s: recording stopped", r->path, name_of(r, f));
    }
}

void record_frame(struct recorder *r, double t_s, const char *iface, const cd_frame *f)
{
    char buf[200];
    if (!r || r->failed || cd_format_frame(f, buf, sizeof(buf)) < 0)
        return;
    fprintf(r->can, "(%.6f) %s %s\n", t_s, iface, buf);
    check(r, r->can);
}

void record_line(struct recorder *r, const char *kind, double t_s, const char *line)
{
    FILE *f;
    if (!r || r->failed)
        return;
    f = strcmp(kind, "wind") == 0 ? r->wind : r->gps;
    fprintf(f, "(%.6f) %s\n", t_s, line);
    check(r, f);
}

void record_flush(struct recorder *r)
{
    if (!r || r->failed)
        return;
    /* each checked at once, so that the message has that file's errno */
    fflush(r->can);
    check(r, r->can);
    if (!r->failed) {
        fflush(r->gps);
        check(r, r->gps);
    }
    if (!r->failed) {
        fflush(r->wind);
        check(r, r->wind);
    }
}

const char *record_path(const struct recorder *r)
{
    return r->path;
}

/* fclose writes the last buffered second: on a full SD card that is where it fails */
static int close_one(struct recorder *r, FILE *f)
{
    int bad;
    const char *name;
    if (!f)
        return 0;
    bad = ferror(f);
    name = name_of(r, f); /* before fclose: f is not to be looked at after it */
    if (fclose(f) != 0 && !bad) {
        log_warn("%s/%s: the last buffered data was not written", r->path, name);
        return -1;
    }
    return bad ? -1 : 0;
}

int record_close(struct recorder *r)
{
    int rc = 0;
    if (!r)
        return 0;
    /* a recording that already stopped was said once, by check() */
    rc |= close_one(r, r->can);
    rc |= close_one(r, r->gps);
    rc |= close_one(r, r->wind);
    free(r);
    return rc ? -1 : 0;
}
