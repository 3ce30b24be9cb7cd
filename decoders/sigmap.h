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
    SIGMAP_SPEED_KMH,          /* the car's own speed: wheel speeds, a speedometer message */
    SIGMAP_SOC_PCT,            /* the car's own SOC: the BMS */
    SIGMAP_AIR_TEMP_C,         /* outside air */
    SIGMAP_AUX_KW,             /* a measured accessory, DC-DC or climate load; + = drawn */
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
 * A signal whose DBC declares a range ([min|max], unless both 0) and whose physical value lies
 * outside it by more than half a raw step is not copied: out_of_range[input] is set instead
 * (out_of_range may be NULL). Returns how many were set. Does not allocate.
 * Example: MotorRPM [0|8000], factor 1, decoded 3e17 -> have false, out_of_range true. */
size_t sigmap_apply(const sigmap *map, const dbc_message *m, const dbc_value *values,
                    double inputs[SIGMAP_N_INPUTS], bool have[SIGMAP_N_INPUTS],
                    bool out_of_range[SIGMAP_N_INPUTS]);

/* 1 when signal s declares a range and value lies outside it by more than half a raw step
 * (|factor| / 2: the nearest raw value is then outside too; a NAN is outside), else 0. The
 * rule sigmap_apply and `evtelem decode` share. */
int sigmap_out_of_range(const dbc_signal *s, double value);

#endif
