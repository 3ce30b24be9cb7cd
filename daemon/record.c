/* record: a live run as a bundle. */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fileio.h"
#include "log.h"
#include "record.h"

struct recorder {
    char path[PATH_MAX];
    struct fileio_zw *can, *gps, *wind;
    int compress;
    int failed;
};

static const char *name_of(const struct recorder *r, const struct fileio_zw *f)
{
    if (r->compress)
        return f == r->can ? "can.log.zst" : f == r->gps ? "gps.nmea.zst" : "wind.nmea.zst";
    return f == r->can ? "can.log" : f == r->gps ? "gps.nmea" : "wind.nmea";
}

static struct fileio_zw *create(struct recorder *r, const char *name, char *err, size_t len)
{
    char p[PATH_MAX + 16];
    struct fileio_zw *f;
    snprintf(p, sizeof(p), "%s/%s%s", r->path, name, r->compress ? ".zst" : "");
    f = fileio_zw_open(p, r->compress);
    if (!f)
        snprintf(err, len, "%s: %s", p, strerror(errno));
    return f;
}

struct recorder *record_open(const char *dir, const char *name, const char *vehicle_spec,
                             const char *sets_text, int compress, char *err, size_t len)
{
    struct recorder *r = calloc(1, sizeof(*r));
    char ini_path[PATH_MAX + 16];
    FILE *ini;
    if (!r) {
        snprintf(err, len, "out of memory");
        return NULL;
    }
    r->compress = compress;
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
    snprintf(ini_path, sizeof(ini_path), "%s/bundle.ini", r->path);
    if (!(ini = fopen(ini_path, "w")))
        snprintf(err, len, "%s: %s", ini_path, strerror(errno));
    if (!ini || !(r->can = create(r, "can.log", err, len)) ||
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

/* errno is the failed write's (called right after it) */
static void check(struct recorder *r, struct fileio_zw *f, int rc)
{
    if (rc != 0 && !r->failed) {
        r->failed = 1;
        log_warn("%s/%s: recording stopped", r->path, name_of(r, f));
    }
}

/* "(t) " then text and a line end */
static void put_line(struct recorder *r, struct fileio_zw *f, double t_s, const char *a,
                     const char *b)
{
    char line[400];
    int n = snprintf(line, sizeof(line), "(%.6f) %s%s%s\n", t_s, a, b ? " " : "", b ? b : "");
    if (n < 0 || (size_t)n >= sizeof(line))
        return; /* a line no source makes (an NMEA line is at most 82 bytes) */
    check(r, f, fileio_zw_write(f, line, (size_t)n));
}

void record_frame(struct recorder *r, double t_s, const char *iface, const cd_frame *f)
{
    char buf[200];
    if (!r || r->failed || cd_format_frame(f, buf, sizeof(buf)) < 0)
        return;
    put_line(r, r->can, t_s, iface, buf);
}

void record_line(struct recorder *r, const char *kind, double t_s, const char *line)
{
    if (!r || r->failed)
        return;
    put_line(r, strcmp(kind, "wind") == 0 ? r->wind : r->gps, t_s, line, NULL);
}

void record_flush(struct recorder *r)
{
    if (!r || r->failed)
        return;
    /* each checked at once, so that the message has that file's errno; compressed, each
     * flush ends a zstd block: what is on the card reads back after a power cut */
    check(r, r->can, fileio_zw_flush(r->can));
    if (!r->failed)
        check(r, r->gps, fileio_zw_flush(r->gps));
    if (!r->failed)
        check(r, r->wind, fileio_zw_flush(r->wind));
}

const char *record_path(const struct recorder *r)
{
    return r->path;
}

/* the close writes the last buffered second: on a full SD card that is where it fails */
static int close_one(struct recorder *r, struct fileio_zw *f)
{
    const char *name;
    if (!f)
        return 0;
    name = name_of(r, f); /* before the close: f is not to be looked at after it */
    if (fileio_zw_close(f) != 0) {
        if (!r->failed)
            log_warn("%s/%s: the last buffered data was not written", r->path, name);
        return -1;
    }
    return 0;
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
    rc |= r->failed ? -1 : 0;
    free(r);
    return rc ? -1 : 0;
}
