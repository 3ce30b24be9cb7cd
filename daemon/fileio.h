/* fileio: whole-file reads for the loaders (profiles, routes), line streams for logs. */
#ifndef EVTELEM_FILEIO_H
#define EVTELEM_FILEIO_H

#include <stddef.h>

/* Reads path into a new NUL-terminated buffer (the caller frees it); *len gets the byte count
 * without the NUL. Files over max_bytes fail with EFBIG. Returns NULL with errno set. */
char *fileio_read(const char *path, size_t max_bytes, size_t *len);

/* Streams a file line by line, 1 MiB at a time (a day of a busy bus never sits in memory):
 * fn gets each line without its '\n', writable, NUL-terminated at line[len] (len counts any
 * NUL bytes inside), and its 1-based number. A line over 64 KiB is passed in pieces. fn
 * returns 0 to go on. Returns 0, fn's nonzero value, or -1 with errno set (ENOENT: no file). */
int fileio_lines(const char *path, int (*fn)(void *ctx, char *line, size_t len, long lineno),
                 void *ctx);

#endif
