/* sigmap: which decoded CAN signal feeds which model input (a DBC plus a map = a controller). */
#ifndef EVTELEM_SIGMAP_H
#define EVTELEM_SIGMAP_H

#include <stdbool.h>
#include <stddef.h>

#include "dbc.h"

/*
 * Grammar, one entry per line:
 *   <input> = <MESSAGE>.<SIGNAL> [<scale> [<offset>]]     input = physical * scale + offset
 * '#' or ';' start a comment (also after an entry); blank lines and "[section]" headers are
 * ignored so that a map can live inside the daemon's ini file. Each input at most once.
 * Example (decoders/dbc/netgain.map):
 *   pack_voltage_v = NETGAIN_STATUS.PackVoltage
 *   pack_current_a = OTHER_BMS.Current -1        a BMS that counts charge positive
 * Errors read "file:line: key: why".
 */

typedef enum {
    SIGMAP_PACK_VOLTAGE_V = 0,
    SIGMAP_PACK_CURRENT_A,     /* positive = discharge */
    SIGMAP_MOTOR_RPM,
    SIGMAP_MOTOR_CURRENT_A,
    SIGMAP_MOTOR_VOLTAGE_V,
    SIGMAP_BATTERY_TEMP_C,
    SIGMAP_MOTOR_TEMP_C,
    SIGMAP_CONTROLLER_TEMP_C,
    SIGMAP_THROTTLE_PCT,
    SIGMAP_REGEN,              /* 0/1 */
    SIGMAP_BRAKE,              /* 0/1 */
    SIGMAP_REVERSE,            /* 0/1 */
    SIGMAP_FAULT,              /* 0/1 */
    SIGMAP_SPEED_KMH,
    SIGMAP_SOC_PCT,
    SIGMAP_N_INPUTS
} sigmap_input;

/* The input's name as written in a map ("pack_voltage_v"), or NULL. */
const char *sigmap_input_name(sigmap_input in);

#define SIGMAP_MAX_ENTRIES SIGMAP_N_INPUTS

typedef struct {
    sigmap_input input;
    char message[64], signal[64];
    double scale, offset;
    int line;
    /* set by sigmap_bind */
    const dbc_message *msg;
    int sig_index;
} sigmap_entry;

typedef struct {
    size_t n;
    sigmap_entry e[SIGMAP_MAX_ENTRIES];
} sigmap;

typedef struct {
    char text[256];
} sigmap_error;

/* Parses a map from text[0..len) into *out (caller-owned). filename only for messages. */
bool sigmap_parse(const char *text, size_t len, const char *filename, sigmap *out,
                  sigmap_error *err);
/* Resolves every entry against db (which must outlive the map's use). */
bool sigmap_bind(sigmap *map, const dbc_db *db, const char *filename, sigmap_error *err);
/* Copies the inputs that frame m feeds from its decoded values into inputs[], setting have[].
 * Returns how many were set. Does not allocate. */
size_t sigmap_apply(const sigmap *map, const dbc_message *m, const dbc_value *values,
                    double inputs[SIGMAP_N_INPUTS], bool have[SIGMAP_N_INPUTS]);

#endif
