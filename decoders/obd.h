/* obd: SAE J1979 mode 01 requests and replies (current data PIDs). Pure. */
#ifndef EVTELEM_OBD_H
#define EVTELEM_OBD_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/*
 * A mode 01 reply (an ISO-TP message from isotp_rx_frame) is
 *   41 <pid> <data bytes of pid> [<pid> <data> ...]     up to six PIDs per reply
 * and a negative reply is 7F <mode> <NRC>. Data bytes are called A, B, C, D as in J1979.
 *
 * Examples:
 *   41 0C 1A F8        -> PID 0C engine speed (256A+B)/4 = 1726 rpm
 *   41 0D 32           -> PID 0D vehicle speed 50 km/h
 *   41 00 BE 1F B8 10  -> PIDs supported 01-20 bitmap (MSB of A is PID 01)
 *   41 A6 00 01 E2 40  -> PID A6 odometer 12345.6 km
 * Enumerated PIDs (03, 12, 1C, 51) decode to their code in value (03: A + 256 * B) with a status
 * for codes J1979 does not define; PID 1E gives 0 or 1.
 */

typedef enum {
    OBD_OK = 0,
    OBD_EUNKNOWN,  /* PID evtelem does not decode */
    OBD_ELEN,      /* too few data bytes for the PID */
    OBD_EVALUE,    /* bytes present but not a valid J1979 value (enum code, several bits) */
    OBD_ENEGATIVE, /* 7F negative response */
    OBD_EMODE,     /* not a mode 01 reply */
    OBD_EINVAL
} obd_status;

const char *obd_strerror(obd_status st);

typedef struct {
    uint8_t pid;
    double value;         /* physical value in unit */
    const char *unit;     /* "rpm", "km/h", "degC", "%", "kPa", "Pa", "V", "mA", "g/s", ... */
    const char *name;     /* short snake_case name, e.g. "engine_rpm" */
    uint32_t bitmap;      /* PIDs 00/20/40/...: bit 31 = pid+1, bit 0 = pid+32 */
} obd_value;

/* Data bytes PID pid takes in a reply, 0 if unknown. */
size_t obd_pid_length(uint8_t pid);
/* Decodes one PID's data bytes (after "41 pid"). len may exceed the PID's length; it may
 * also be shorter when the value uses only the first bytes (PIDs 14-1B and 55-58 read A). */
obd_status obd_decode_pid(uint8_t pid, const uint8_t *data, size_t len, obd_value *out);

/* Walks a mode 01 reply: decodes up to max PIDs into out, *n set to how many. A PID evtelem
 * does not know stops the walk (its length is unknown) with OBD_EUNKNOWN after the PIDs before
 * it. Negative replies give OBD_ENEGATIVE with out[0].value = the NRC. */
obd_status obd_decode_reply(const uint8_t *msg, size_t len, obd_value *out, size_t max,
                            size_t *n);

/* Whether a supported-PIDs bitmap reply (from PID base 00, 20, 40, ...) lists pid. */
bool obd_pid_supported(uint8_t base, uint32_t bitmap, uint8_t pid);

/* Builds a mode 01 request for 1..6 PIDs as a single CAN frame, padded with pad.
 * Send it on 0x7DF (or 0x18DB33F1 on 29-bit buses). Returns 8, or 0 for a bad count.
 * Example: pids {0x0C, 0x0D} -> 03 01 0C 0D pad pad pad pad. */
size_t obd_encode_request(const uint8_t *pids, size_t n, uint8_t pad, uint8_t frame[8]);

#endif
