/* frameblock: CAN frames as one block for storage, encoded in columns that compress, and back,
 * bit for bit (issue 22). Pure: no I/O, no allocation (the caller gives the scratch).
 *
 * A block holds up to FB_MAX_FRAMES frames in the order they were read (of any interfaces: a
 * log of two buses comes back interleaved as it was). Columns (all little-endian; varints are
 * LEB128, deltas zigzagged):
 *   header   "FB1" 0, u32 frames n, u32 ids k, i64 first time [ns], u32 time unit [ns]
 *   ids      k x u32: the id dictionary in order of first appearance (id | FB_KEY_EXT for a
 *            29-bit id | FB_KEY_ERR for an error frame)
 *   ifaces   u8 count m (1..FB_MAX_IFACES), then each name: u8 length, its bytes
 *   iface    n x u8: each frame's interface in that list
 *   index    n x u8 (k <= 256) or u16: each frame's id in the dictionary
 *   times    n - 1 varints: the time since the frame before, in time units (1000 ns when
 *            every time is a whole microsecond, as candump -l writes them; else 1 ns)
 *   flags    n x u8: RTR 1, FD 2, FD's BRS 4, ESI 8
 *   lengths  n x u8: the payload's bytes (RTR: the requested length)
 *   raw dlc  n x u8: a classic frame's DLC 9..15 written with "_X", else 0
 *   format   n x u8: how its log line was written: 9 fraction digits 1, direction R 2, T 4
 *   seconds  n x u8: the digits of its seconds (candump pads to 10)
 *   spaces   n x u8: the spaces before the interface's name
 *   payloads for each id in dictionary order, its frames' bytes: a mode byte, then either
 *            (mode 1, every frame of the id the same length L) byte 0 of each frame, byte 1
 *            of each, ... (a column per byte position: counters, slow signals and constant
 *            bytes line up) or (mode 0) each frame's bytes in turn
 * The columns are what a general compressor (zstd, in the store) then shrinks: a real car's bus
 * drops from 51 bytes a frame as candump text to a few (docs/pipeline.md).
 * Example: fb_encode(frames, 4096, buf, fb_encode_bound(4096), scratch) then
 * fb_decode(buf, len, out, 4096, &n, scratch) gives the same 4096 frames. */
#ifndef EVTELEM_FRAMEBLOCK_H
#define EVTELEM_FRAMEBLOCK_H

#include <stddef.h>
#include <stdint.h>

#include "candump.h"

#define FB_MAX_FRAMES 65536
#define FB_MAX_IFACES 16
#define FB_KEY_EXT 0x80000000u
#define FB_KEY_ERR 0x40000000u

/* One frame with its time and the way its log line was written (so that a candump log comes
 * back byte for byte: cd_format_line of fb_line gives the line read). */
typedef struct {
    int64_t t_ns;          /* receive time, nanoseconds */
    char iface[17];        /* its interface, NUL-terminated */
    cd_frame f;
    uint8_t frac9;         /* written with 9 fraction digits (else 6) */
    char direction;        /* 0, 'R' or 'T' */
    uint8_t sec_digits;    /* digits of the seconds (0: 10, candump's) */
    uint8_t iface_spaces;  /* spaces before the interface name (0: 1) */
} fb_frame;

typedef enum {
    FB_OK = 0,
    FB_ESPACE,   /* encode: the output does not fit */
    FB_EFORMAT,  /* decode: not a block of this format, or cut short, or inconsistent */
    FB_ETOOMANY  /* more frames than the caller has room for, or than FB_MAX_FRAMES, or
                    more interfaces than FB_MAX_IFACES */
} fb_status;

/* The largest encoding of n frames (for the output buffer). */
size_t fb_encode_bound(size_t n);
/* The scratch both sides need: this many uint32_t for n frames. */
size_t fb_scratch_words(size_t n);

/* Encodes frames[0..n) (1 <= n <= FB_MAX_FRAMES) into out[0..cap); *len gets the bytes used.
 * scratch holds fb_scratch_words(n) words. */
fb_status fb_encode(const fb_frame *frames, size_t n, uint8_t *out, size_t cap, size_t *len,
                    uint32_t *scratch);

/* Decodes a block into out[0..max) (*n frames); total over any bytes. scratch holds
 * fb_scratch_words(max) words. */
fb_status fb_decode(const uint8_t *in, size_t len, fb_frame *out, size_t max, size_t *n,
                    uint32_t *scratch);

/* The block's frame count and id dictionary without decoding it (ids may be NULL): for an
 * index of what a block holds. Returns FB_OK, or FB_EFORMAT. */
fb_status fb_peek(const uint8_t *in, size_t len, uint32_t *n, uint32_t *k, int64_t *t0_ns,
                  const uint8_t **ids);

/* The key of a frame in the dictionary: its id with FB_KEY_EXT and FB_KEY_ERR. */
uint32_t fb_key(const cd_frame *f);

/* The frame as its log line (for cd_format_line). */
void fb_line(const fb_frame *fr, cd_line *out);

#endif
