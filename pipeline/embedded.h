/* embedded: files compiled into the binary by cmake/embed.cmake (presets, cycles, schema). */
#ifndef EVTELEM_EMBEDDED_H
#define EVTELEM_EMBEDDED_H
#include <stddef.h>

struct embedded_file {
    const char *name; /* base name without extension, e.g. "vw-beetle" */
    const char *data; /* file bytes followed by a NUL; static storage */
    size_t len;       /* bytes, without the NUL */
};

/* Tables end with an entry whose name is NULL. */
extern const struct embedded_file vehicles_files[];
extern const struct embedded_file motors_files[];
extern const struct embedded_file packs_files[];
extern const struct embedded_file cycles_files[];
extern const struct embedded_file schema_files[];
extern const struct embedded_file schema_pg_files[]; /* schema/pg/: the central archive */
extern const struct embedded_file dbc_files[]; /* netgain.dbc and netgain.map */

#endif
