/* presets: the vehicle, motor and pack presets and the standard cycles compiled into the
 * binary (data/ at build time). Lookups return static storage. */
#ifndef EVTELEM_PRESETS_H
#define EVTELEM_PRESETS_H

#include <stddef.h>

#include "embedded.h"

enum preset_kind { PRESET_VEHICLE, PRESET_MOTOR, PRESET_PACK, PRESET_CYCLE };

/* The embedded file called name (e.g. "vw-beetle"), or NULL. Case-sensitive. */
const struct embedded_file *preset_find(enum preset_kind kind, const char *name);

/* Writes the names of one kind, separated by ", ", into buf (truncated to len). */
void preset_list(enum preset_kind kind, char *buf, size_t len);

#endif
