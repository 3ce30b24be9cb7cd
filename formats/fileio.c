/* fileio: whole-file reads. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fileio.h"

/* A regular file only: O_NONBLOCK so that a FIFO without a writer cannot block the open, then
 * fstat (a directory, FIFO or device is refused: it would read as empty or never end). */
static FILE *open_regular(const char *path)
{
    struct stat sb;
    FILE *f;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0)
        return NULL;
    if (fstat(fd, &sb) != 0) {
        int e = errno;
        close(fd);
        errno = e;
        return NULL;
    }
    if (!S_ISREG(sb.st_mode)) {
        close(fd);
        errno = S_ISDIR(sb.st_mode) ? EISDIR : EINVAL;
        return NULL;
    }
    if (!(f = fdopen(fd, "rb"))) {
        int e = errno;
        close(fd);
        errno = e;
    }
    return f;
}

const char *fileio_strerror(int e)
{
    return e == EINVAL ? "not a regular file (a FIFO or a device)"
           : e == EFBIG ? "too big" : strerror(e);
}

char *fileio_read(const char *path, size_t max_bytes, size_t *len)
{
    FILE *f = open_regular(path);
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

int fileio_lines_open(struct fileio_lines *l, const char *path)
{
    return fileio_lines_open_chunk(l, path, 0);
}

int fileio_lines_open_chunk(struct fileio_lines *l, const char *path, size_t chunk_bytes)
{
    memset(l, 0, sizeof(*l));
    l->chunk = chunk_bytes >= 4096 && chunk_bytes < CHUNK ? chunk_bytes : CHUNK;
    l->f = open_regular(path);
    if (!l->f)
        return -1;
    l->buf = malloc(l->chunk + MAX_LINE + 1);
    if (!l->buf) {
        fclose(l->f);
        l->f = NULL;
        errno = ENOMEM;
        return -1;
    }
    return 0;
}

int fileio_lines_step(struct fileio_lines *l, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                      void *ctx)
{
    char *buf = l->buf, *nl;
    size_t got, start = 0;
    int rc;

    if (!l->f)
        return 0;
    /* a chunk (what the step promises), into room for it beside a partial line: what is left
     * after a step is always under MAX_LINE (a longer line is passed cut below) */
    got = fread(buf + l->have, 1, l->chunk, l->f);
    if (got == 0 && ferror(l->f)) {
        errno = errno ? errno : EIO;
        return -1;
    }
    l->have += got;
    if (l->skip) { /* the rest of a line too long to pass whole, already passed cut */
        nl = memchr(buf, '\n', l->have);
        start = nl ? (size_t)(nl - buf) + 1 : l->have;
        l->skip = nl == NULL;
    }
    while ((nl = memchr(buf + start, '\n', l->have - start))) {
        size_t len = (size_t)(nl - (buf + start));
        *nl = '\0';
        if ((rc = fn(ctx, buf + start, len, ++l->lineno)) != 0)
            return rc;
        start += len + 1;
    }
    if (got == 0 || l->have - start >= MAX_LINE) {
        /* the end without a final newline, or a line too long: pass what there is, and skip
         * the rest of a long one (its number stays one line) */
        if (l->have > start) {
            buf[l->have] = '\0';
            if ((rc = fn(ctx, buf + start, l->have - start, ++l->lineno)) != 0)
                return rc;
            l->skip = got != 0;
        }
        start = l->have;
    }
    memmove(buf, buf + start, l->have - start);
    l->have -= start;
    return got == 0 ? 0 : 1;
}

void fileio_lines_close(struct fileio_lines *l)
{
    if (l->f)
        fclose(l->f);
    free(l->buf);
    memset(l, 0, sizeof(*l));
}

int fileio_lines(const char *path, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                 void *ctx)
{
    struct fileio_lines l;
    int rc;
    if (fileio_lines_open(&l, path) != 0)
        return -1;
    while ((rc = fileio_lines_step(&l, fn, ctx)) == 1)
        ;
    fileio_lines_close(&l);
    return rc;
}
