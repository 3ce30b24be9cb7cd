/* fileio: whole-file reads for the loaders (profiles, routes, bundles). */
#ifndef EVTELEM_FILEIO_H
#define EVTELEM_FILEIO_H

#include <stddef.h>

/* Reads path into a new NUL-terminated buffer (the caller frees it); *len gets the byte count
 * without the NUL. Files over max_bytes fail with EFBIG. Returns NULL with errno set. */
char *fileio_read(const char *path, size_t max_bytes, size_t *len);

#endif
