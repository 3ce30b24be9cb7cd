/* isotp: passive ISO 15765-2 reassembly for OBD-II traffic, and the frames a tester sends. Pure. */
#ifndef EVTELEM_ISOTP_H
#define EVTELEM_ISOTP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/*
 * Protocol control information (first payload byte, high nibble):
 *   0 single frame (SF)      0L dd..          L = 1..7 data bytes (CAN FD: 00 LL dd.., LL <= 62)
 *   1 first frame (FF)       1L LL dd*6       12-bit length 8..4095, then consecutive frames
 *   2 consecutive frame (CF) 2N dd*7          N = sequence number 1, 2, .. 15, 0, 1, ...
 *   3 flow control (FC)      3S BS ST         S 0 continue, 1 wait, 2 overflow; BS block size;
 *                                             ST separation time (00-7F ms, F1-F9 100-900 us)
 * Examples (OBD-II, ids as in ISO 15765-4):
 *   7DF 02 01 0C                    functional request mode 01 PID 0C (engine speed)
 *   7E8 04 41 0C 1A F8              SF reply of ECU 0x7E8: 41 0C 1A F8 (1726 rpm)
 *   7E8 10 14 49 02 01 31 44 34     FF of a 20-byte VIN reply, then 7E0 30 00 00, then
 *   7E8 21 ...  7E8 22 ...          CFs; done when 20 bytes have arrived
 * A reply that stops before the FF length is never "done": it times out (N_Cr, 1000 ms by
 * default, measured on the time stamps passed in) or is aborted by a sequence error or by a
 * new SF/FF on the same id. The reassembler only listens; a tester answers FFs itself with
 * isotp_encode_fc.
 *
 * Ids: responses 0x7E8-0x7EF and 0x18DAF1xx (29-bit, from ECU xx to tester F1); requests 0x7DF,
 * 0x7E0-0x7E7, 0x18DB33F1 and 0x18DAxxF1. Other ids are ignored.
 */

#define ISOTP_MAX_LEN 4095
#define ISOTP_CHANNELS 16

typedef enum {
    ISOTP_NONE = 0,   /* frame taken, nothing complete yet */
    ISOTP_DONE,       /* *out holds a complete message */
    ISOTP_FLOW,       /* a flow control frame (in *out: fc_status, block size, stmin) */
    ISOTP_EIGNORED,   /* not an OBD diagnostic id */
    ISOTP_EFRAME,     /* malformed PCI or length */
    ISOTP_ESEQ,       /* consecutive frame out of sequence: reassembly aborted */
    ISOTP_EUNEXPECTED,/* consecutive frame with no first frame */
    ISOTP_ETIMEOUT,   /* the previous reassembly on this id timed out; this frame dropped */
    ISOTP_EABORTED    /* a new SF/FF replaced an unfinished reassembly (the new one is taken) */
} isotp_status;

const char *isotp_strerror(isotp_status st);

typedef enum { ISOTP_ID_OTHER = 0, ISOTP_ID_REQUEST, ISOTP_ID_RESPONSE } isotp_id_kind;

/* Classifies an id. ecu (may be NULL) receives the ECU: n (0..7) for 11-bit 0x7E8+n and
 * 0x7E0+n, the ECU address byte for 29-bit ids, 0xFF for functional requests.
 * Example: 0x7EA -> ISOTP_ID_RESPONSE, ecu 2; 0x18DAF110 -> ISOTP_ID_RESPONSE, ecu 0x10. */
isotp_id_kind isotp_classify(uint32_t id, bool extended, uint8_t *ecu);

typedef struct {
    uint32_t id;
    bool extended;
    isotp_id_kind kind;
    uint8_t ecu;
    const uint8_t *data; /* into the reassembler; valid until its next call */
    size_t len;
    uint8_t fc_status, fc_block_size, fc_stmin;
} isotp_msg;

typedef struct {
    bool active;
    uint32_t id;
    bool extended;
    uint16_t expected, got;
    uint8_t next_sn;
    int64_t last_ns;
    uint8_t buf[ISOTP_MAX_LEN];
} isotp_channel;

typedef struct {
    int64_t timeout_ns;      /* N_Cr: longest gap between FF/CF frames */
    uint32_t lru;
    isotp_channel ch[ISOTP_CHANNELS];
    uint8_t sf[64];          /* single frame payload handed out */
} isotp_rx;

/* Initialises a reassembler (caller-owned storage, about 66 kB). timeout_ns <= 0 means 1 s. */
void isotp_rx_init(isotp_rx *rx, int64_t timeout_ns);

/* Feeds one CAN frame received at t_ns (any monotonic time base). Never allocates. */
isotp_status isotp_rx_frame(isotp_rx *rx, uint32_t id, bool extended, const uint8_t *data,
                            size_t len, int64_t t_ns, isotp_msg *out);

/* Drops reassemblies idle since before t_ns - timeout; returns how many. */
size_t isotp_rx_expire(isotp_rx *rx, int64_t t_ns);

/* Builds a single frame: frame[0] = len, payload, padding with pad up to 8 bytes.
 * Returns 8, or 0 if len is 0 or over 7. */
size_t isotp_encode_sf(const uint8_t *payload, size_t len, uint8_t pad, uint8_t frame[8]);
/* Builds a flow control frame (30 BS ST, padded). Returns 8. */
size_t isotp_encode_fc(uint8_t status, uint8_t block_size, uint8_t stmin, uint8_t pad,
                       uint8_t frame[8]);

#endif
