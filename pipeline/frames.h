/* frames: raw CAN frames in the archive's blocks (schema/005): built as they come, compressed
 * with zstd (libzstd: the format's own reference library, faster than zlib at a better ratio),
 * and read back in the order they came, by time range and id, from the blocks and from the rows
 * an earlier build stored one per frame (`frames`).
 *
 * One thread per builder or reader. Ownership: a builder owns its frames until a block is
 * finished into a struct frames_block, which then owns its buffers (frames_block_free); a
 * reader borrows the connection it is given. */
#ifndef EVTELEM_FRAMES_H
#define EVTELEM_FRAMES_H

#include <stddef.h>
#include <stdint.h>

#include "frameblock.h"

/* A block's bounds: 4,096 frames or 2 s of frames, whichever first (measured: on a busy
 * bus, 4.6 bytes a frame; 1,024 frames 5.9; 16,384 3.9 but 7 s a block; bench/raw.sh). */
#define FRAMES_BLOCK_MAX 4096
#define FRAMES_BLOCK_NS INT64_C(2000000000)
#define FRAMES_ZSTD_LEVEL 3
#define FRAMES_CODEC 1

/* A finished block, ready for its row. */
struct frames_block {
    int64_t session, first_ns, last_ns;
    uint32_t frames, raw_bytes;
    uint8_t *ids;           /* frames x 4-byte keys (frameblock's), malloc'd */
    size_t ids_len;
    char ifaces[FB_MAX_IFACES * 17];
    uint8_t *data;          /* the zstd frame, malloc'd */
    size_t len;
};
void frames_block_free(struct frames_block *b);

struct frames_builder;

/* Returns NULL without memory. */
struct frames_builder *frames_builder_create(void);
void frames_builder_destroy(struct frames_builder *b);

/* Adds fr, a frame of session. When it does not belong in the open block (another session,
 * the block full, FRAMES_BLOCK_NS past its first frame, a seventeenth interface) that block is
 * finished into *done first: returns 1 (the caller owns *done), 0 when nothing was finished,
 * -1 when finishing failed (no memory; the frames of that block are lost, said by the caller). */
int frames_builder_add(struct frames_builder *b, int64_t session, const fb_frame *fr,
                       struct frames_block *done);

/* Finishes the open block into *done: 1, 0 when there is none, -1 on a failure. */
int frames_builder_finish(struct frames_builder *b, struct frames_block *done);

/* Frames held in the open block. */
size_t frames_builder_pending(const struct frames_builder *b);

/* --- reading --- */

typedef struct sqlite3 sqlite3;
struct frames_reader;

/* The frames of session in db (borrowed, open for reading), in the order they were stored,
 * those with from_ns <= time <= to_ns and (keys != NULL) a key among keys[0..n_keys)
 * (fb_key: id | FB_KEY_EXT | FB_KEY_ERR). Returns 0, or -1 with err set. */
int frames_read_open(struct frames_reader **out, sqlite3 *db, int64_t session, int64_t from_ns,
                     int64_t to_ns, const uint32_t *keys, size_t n_keys, char *err, size_t len);
/* The next frame into *fr: 1, 0 at the end, -1 with err set (a damaged block names its
 * session and time). */
int frames_read_next(struct frames_reader *r, fb_frame *fr, char *err, size_t len);
void frames_read_close(struct frames_reader *r);

/* Blocks read and decoded so far (tests and bench/raw.sh: a range query decodes only its
 * range's blocks). */
long frames_read_blocks(const struct frames_reader *r);

#endif
