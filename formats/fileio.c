/* fileio: whole-file reads. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <zstd.h>

#include "fileio.h"

static const unsigned char zstd_magic[4] = {0x28, 0xB5, 0x2F, 0xFD};

/* The stream of a zstd file (its magic read already: it is fed in as input first). */
struct zin {
    ZSTD_DStream *ds;
    unsigned char *in;
    size_t in_len, in_pos;
    int eof;
};

static struct zin *zin_open(FILE *f, const unsigned char *head, size_t head_len)
{
    struct zin *z = calloc(1, sizeof(*z));
    (void)f;
    if (!z || !(z->in = malloc(ZSTD_DStreamInSize())) || !(z->ds = ZSTD_createDStream())) {
        if (z)
            free(z->in);
        free(z);
        return NULL;
    }
    ZSTD_initDStream(z->ds);
    memcpy(z->in, head, head_len);
    z->in_len = head_len;
    return z;
}

static void zin_close(struct zin *z)
{
    if (!z)
        return;
    ZSTD_freeDStream(z->ds);
    free(z->in);
    free(z);
}

/* Up to cap decompressed bytes into dst: their count, 0 at the end, -1 with errno (EIO for a
 * damaged or cut stream). */
static ssize_t zin_read(struct zin *z, FILE *f, void *dst, size_t cap)
{
    ZSTD_outBuffer out = {dst, cap, 0};
    while (out.pos == 0) {
        ZSTD_inBuffer in;
        size_t r;
        if (z->in_pos == z->in_len) {
            if (z->eof)
                return 0;
            z->in_len = fread(z->in, 1, ZSTD_DStreamInSize(), f);
            z->in_pos = 0;
            if (z->in_len == 0) {
                if (ferror(f))
                    return -1;
                z->eof = 1;
                continue;
            }
        }
        in = (ZSTD_inBuffer){z->in, z->in_len, z->in_pos};
        r = ZSTD_decompressStream(z->ds, &out, &in);
        z->in_pos = in.pos;
        if (ZSTD_isError(r)) {
            errno = EIO;
            return -1;
        }
    }
    return (ssize_t)out.pos;
}

/* The first bytes of f: a zstd stream (then z is set up with them), or pushed back. */
static int sniff(FILE *f, struct zin **z)
{
    unsigned char h[4];
    size_t n = fread(h, 1, sizeof(h), f);
    *z = NULL;
    if (n == sizeof(h) && memcmp(h, zstd_magic, 4) == 0) {
        if (!(*z = zin_open(f, h, n))) {
            errno = ENOMEM;
            return -1;
        }
        return 0;
    }
    if (ferror(f))
        return -1;
    rewind(f);
    return 0;
}

char *fileio_or_zst(const char *path, char *out, size_t len)
{
    struct stat sb;
    if (stat(path, &sb) != 0 && errno == ENOENT) {
        int n = snprintf(out, len, "%s.zst", path);
        if (n > 0 && (size_t)n < len && stat(out, &sb) == 0)
            return out;
    }
    snprintf(out, len, "%s", path);
    return out;
}

struct fileio_zw {
    FILE *f;
    ZSTD_CStream *cs;
    unsigned char *out;
    size_t out_cap;
};

struct fileio_zw *fileio_zw_open(const char *path, int compress)
{
    struct fileio_zw *w = calloc(1, sizeof(*w));
    if (!w) {
        errno = ENOMEM;
        return NULL;
    }
    if (!(w->f = fopen(path, "w"))) {
        free(w);
        return NULL;
    }
    if (compress) {
        w->out_cap = ZSTD_CStreamOutSize();
        if (!(w->cs = ZSTD_createCStream()) || !(w->out = malloc(w->out_cap)) ||
            ZSTD_isError(ZSTD_initCStream(w->cs, 3))) {
            fileio_zw_close(w);
            errno = ENOMEM;
            return NULL;
        }
    }
    return w;
}

/* Drives the compressor: op ZSTD_e_continue with data, ZSTD_e_flush or ZSTD_e_end. */
static int zw_push(struct fileio_zw *w, const void *data, size_t len, ZSTD_EndDirective op)
{
    ZSTD_inBuffer in = {data, len, 0};
    size_t left;
    do {
        ZSTD_outBuffer out = {w->out, w->out_cap, 0};
        left = ZSTD_compressStream2(w->cs, &out, &in, op);
        if (ZSTD_isError(left)) {
            errno = EIO;
            return -1;
        }
        if (out.pos && fwrite(w->out, 1, out.pos, w->f) != out.pos)
            return -1;
    } while (op == ZSTD_e_continue ? in.pos < in.size : left > 0);
    return 0;
}

int fileio_zw_write(struct fileio_zw *w, const void *data, size_t len)
{
    if (!w->cs)
        return fwrite(data, 1, len, w->f) == len ? 0 : -1;
    return zw_push(w, data, len, ZSTD_e_continue);
}

int fileio_zw_flush(struct fileio_zw *w)
{
    if (w->cs && zw_push(w, NULL, 0, ZSTD_e_flush) != 0)
        return -1;
    return fflush(w->f) == 0 ? 0 : -1;
}

int fileio_zw_close(struct fileio_zw *w)
{
    int rc = 0;
    if (!w)
        return 0;
    if (w->cs && w->f && zw_push(w, NULL, 0, ZSTD_e_end) != 0)
        rc = -1;
    if (w->f && fclose(w->f) != 0)
        rc = -1;
    ZSTD_freeCStream(w->cs);
    free(w->out);
    free(w);
    return rc;
}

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
    struct zin *z = NULL;

    if (!f)
        return NULL;
    if (sniff(f, &z) != 0) {
        int e = errno;
        fclose(f);
        errno = e;
        return NULL;
    }
    for (;;) {
        size_t got;
        if (cap - n < 65536) {
            char *nb = realloc(buf, cap + (1u << 20) + 1);
            if (!nb) {
                free(buf);
                zin_close(z);
                fclose(f);
                errno = ENOMEM;
                return NULL;
            }
            buf = nb;
            cap += 1u << 20;
        }
        if (z) {
            ssize_t k = zin_read(z, f, buf + n, cap - n);
            if (k < 0) {
                int e = errno ? errno : EIO;
                free(buf);
                zin_close(z);
                fclose(f);
                errno = e;
                return NULL;
            }
            got = (size_t)k;
        } else
            got = fread(buf + n, 1, cap - n, f);
        n += got;
        if (n > max_bytes) {
            free(buf);
            zin_close(z);
            fclose(f);
            errno = EFBIG;
            return NULL;
        }
        if (got == 0)
            break;
    }
    zin_close(z);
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
    if (sniff(l->f, (struct zin **)&l->z) != 0) {
        int e = errno;
        fclose(l->f);
        l->f = NULL;
        errno = e;
        return -1;
    }
    l->buf = malloc(l->chunk + MAX_LINE + 1);
    if (!l->buf) {
        zin_close(l->z);
        l->z = NULL;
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
    if (l->z) {
        ssize_t k = zin_read(l->z, l->f, buf + l->have, l->chunk);
        if (k < 0) {
            errno = errno ? errno : EIO;
            return -1;
        }
        got = (size_t)k;
    } else {
        got = fread(buf + l->have, 1, l->chunk, l->f);
        if (got == 0 && ferror(l->f)) {
            errno = errno ? errno : EIO;
            return -1;
        }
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
    zin_close(l->z);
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
