/* presets: lookup in the embedded data tables. */
#include <stdio.h>
#include <string.h>

#include "presets.h"

static const struct embedded_file *table(enum preset_kind kind)
{
    switch (kind) {
    case PRESET_VEHICLE:
        return vehicles_files;
    case PRESET_MOTOR:
        return motors_files;
    case PRESET_PACK:
        return packs_files;
    case PRESET_CYCLE:
        return cycles_files;
    }
    return NULL;
}

const struct embedded_file *preset_find(enum preset_kind kind, const char *name)
{
    for (const struct embedded_file *f = table(kind); f && f->name; f++)
        if (strcmp(f->name, name) == 0)
            return f;
    return NULL;
}

void preset_list(enum preset_kind kind, char *buf, size_t len)
{
    size_t used = 0;

    if (len == 0)
        return;
    buf[0] = '\0';
    for (const struct embedded_file *f = table(kind); f && f->name; f++) {
        int n = snprintf(buf + used, len - used, "%s%s", used ? ", " : "", f->name);
        if (n < 0 || (size_t)n >= len - used)
            break;
        used += (size_t)n;
    }
}
