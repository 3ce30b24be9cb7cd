/* fileio: whole-file reads for the loaders (profiles, routes), line streams for logs, and a
 * zstd writer for recordings. A file that starts with zstd's magic (28 B5 2F FD: can.log.zst,
 * a recording made with [record] compress) is read as what it decompresses to, streamed:
 * every reader here takes a compressed log as it takes a plain one. */
#ifndef EVTELEM_FILEIO_H
#define EVTELEM_FILEIO_H

#include <stddef.h>

/* Reads path into a new NUL-terminated buffer (the caller frees it); *len gets the byte count
 * without the NUL. Files over max_bytes fail with EFBIG. Returns NULL with errno set. Here and
 * in fileio_lines_open only regular files are read: a directory fails with EISDIR, a FIFO or
 * device with EINVAL (opened without blocking, so a FIFO with no writer cannot hang us). */
char *fileio_read(const char *path, size_t max_bytes, size_t *len);

/* strerror, with EINVAL and EFBIG worded for the errors above. Static storage. */
const char *fileio_strerror(int e);

/* The same, a chunk at a time (for sources that yield between chunks). */
struct fileio_lines {
    void *f;        /* FILE * */
    char *buf;
    size_t have;
    long lineno;
    int skip;       /* inside a line too long for the buffer, already passed cut */
    size_t chunk;   /* bytes read per step */
    void *z;        /* the file's zstd stream (ZSTD_DStream *), or NULL: a plain file */
};
/* Opens; returns 0, or -1 with errno set. */
int fileio_lines_open(struct fileio_lines *l, const char *path);
/* The same with steps of chunk_bytes (4 KiB up to the default 1 MiB; 0: the default): several
 * logs open at once, each read a little ahead, hold little memory. */
int fileio_lines_open_chunk(struct fileio_lines *l, const char *path, size_t chunk_bytes);
/* Passes the complete lines of the next chunk (1 MiB unless opened with less) to fn. Returns 1 while more may come, 0 at the
 * end of the file, fn's nonzero value, or -1 with errno set. */
int fileio_lines_step(struct fileio_lines *l, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                      void *ctx);
void fileio_lines_close(struct fileio_lines *l);

/* Streams a file line by line, 1 MiB at a time (a day of a busy bus never sits in memory):
 * fn gets each line without its '\n', writable, NUL-terminated at line[len] (len counts any
 * NUL bytes inside), and its 1-based number. A line that does not fit the buffer (1 MiB + 64 KiB)
 * is passed cut, the rest of it skipped; the numbers of the lines after it stay right. fn
 * returns 0 to go on. Returns 0, fn's nonzero value, or -1 with errno set (ENOENT: no file). */
int fileio_lines(const char *path, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                 void *ctx);

/* "PATH" when it exists, else "PATH.zst" when that does (a compressed recording's can.log):
 * into out. Returns out. */
char *fileio_or_zst(const char *path, char *out, size_t len);

/* A file written through zstd's streaming compressor (level 3), or plainly when compress is 0.
 * fileio_zw_flush ends a zstd block so that everything written so far can be read back (a
 * power cut loses at most what came after); fileio_zw_close ends the stream. Each returns 0,
 * or -1 with errno set (ENOMEM, EIO, or the write's). */
struct fileio_zw;
struct fileio_zw *fileio_zw_open(const char *path, int compress);
int fileio_zw_write(struct fileio_zw *w, const void *data, size_t len);
int fileio_zw_flush(struct fileio_zw *w);
int fileio_zw_close(struct fileio_zw *w);

#endif
