/* embedded: files compiled into the binary by cmake/embed.cmake. The tables here are the
 * formats' own (presets and cycles, formats/CMakeLists.txt); a room that embeds files of its
 * own declares its tables in its own header (the archive's schema in pipeline/archive.h, the
 * default DBC in pipeline/feed.h, the central schema in fleet/pgarchive.h). */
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

#endif
