/* jsonscan: checks that an MQTT payload is one JSON object that PostgreSQL's jsonb accepts
 * (RFC 8259 grammar, well-formed UTF-8, no \u0000, nesting at most JSONSCAN_DEPTH) and reads
 * the numbers of some of its top-level keys (the collector's seq, session, ts). No
 * allocation; the input need not be NUL-terminated. Pure: no I/O. */
#ifndef EVTELEM_JSONSCAN_H
#define EVTELEM_JSONSCAN_H

#include <stddef.h>

#define JSONSCAN_DEPTH 32

struct jsonscan_key {
    const char *name;  /* a top-level key, compared byte for byte (no escapes) */
    double value;      /* its value when it is a number */
    int found;         /* 1 number, 2 present but not a number, 0 absent */
};

/* Returns 0 if s[0..n) is a valid object (keys found filled in), else -1 with the byte
 * offset of the first error in *err_off and a static reason in *why. */
int jsonscan_object(const char *s, size_t n, struct jsonscan_key *keys, int nkeys,
                    size_t *err_off, const char **why);

#endif
