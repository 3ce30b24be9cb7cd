/* fileio: whole-file reads. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fileio.h"

char *fileio_read(const char *path, size_t max_bytes, size_t *len)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    size_t cap = 0, n = 0;

    if (!f)
        return NULL;
    for (;;) {
        size_t got;
        if (cap - n < 65536) {
            char *nb = realloc(buf, cap + (1u << 20) + 1);
            if (!nb) {
                free(buf);
                fclose(f);
                errno = ENOMEM;
                return NULL;
            }
            buf = nb;
            cap += 1u << 20;
        }
        got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (n > max_bytes) {
            free(buf);
            fclose(f);
            errno = EFBIG;
            return NULL;
        }
        if (got == 0)
            break;
    }
    if (ferror(f)) {
        int e = errno ? errno : EIO;
        free(buf);
        fclose(f);
        errno = e;
        return NULL;
    }
    fclose(f);
    buf[n] = '\0';
    *len = n;
    return buf;
}

#define CHUNK (1u << 20)
#define MAX_LINE (64u << 10)

int fileio_lines(const char *path, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                 void *ctx)
{
    FILE *f = fopen(path, "rb");
    char *buf;
    size_t have = 0;
    long lineno = 0;
    int rc = 0;

    if (!f)
        return -1;
    buf = malloc(CHUNK + MAX_LINE + 1);
    if (!buf) {
        fclose(f);
        errno = ENOMEM;
        return -1;
    }
    for (;;) {
        size_t got = fread(buf + have, 1, CHUNK + MAX_LINE - have, f), start = 0;
        char *nl;
        have += got;
        while ((nl = memchr(buf + start, '\n', have - start))) {
            size_t len = (size_t)(nl - (buf + start));
            *nl = '\0';
            if ((rc = fn(ctx, buf + start, len, ++lineno)) != 0)
                goto out;
            start += len + 1;
        }
        if (got == 0 || have - start >= MAX_LINE) { /* the end, or a line too long: pass it */
            if (have > start) {
                buf[have] = '\0';
                if ((rc = fn(ctx, buf + start, have - start, ++lineno)) != 0)
                    goto out;
            }
            start = have;
            if (got == 0)
                break;
        }
        memmove(buf, buf + start, have - start);
        have -= start;
    }
    if (ferror(f)) {
        rc = -1;
        errno = errno ? errno : EIO;
    }
out:
    free(buf);
    fclose(f);
    return rc;
}
