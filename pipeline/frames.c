/* frames: the archive's raw frames in blocks, built and read (see frames.h). */
#include "frames.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>
#include <zstd.h>

struct frames_builder {
    int64_t session;
    fb_frame *fr;          /* FRAMES_BLOCK_MAX */
    size_t n;
    int64_t first_ns, lo_ns, hi_ns;
    char ifaces[FB_MAX_IFACES][17];
    int n_ifaces;
    uint32_t *scratch;
    uint8_t *enc;          /* fb_encode_bound(FRAMES_BLOCK_MAX) */
    ZSTD_CCtx *cc;
};

void frames_block_free(struct frames_block *b)
{
    if (!b)
        return;
    free(b->ids);
    free(b->data);
    memset(b, 0, sizeof(*b));
}

struct frames_builder *frames_builder_create(void)
{
    struct frames_builder *b = calloc(1, sizeof(*b));
    if (!b)
        return NULL;
    b->fr = malloc(FRAMES_BLOCK_MAX * sizeof(*b->fr));
    b->scratch = malloc(fb_scratch_words(FRAMES_BLOCK_MAX) * sizeof(*b->scratch));
    b->enc = malloc(fb_encode_bound(FRAMES_BLOCK_MAX));
    b->cc = ZSTD_createCCtx();
    /* each block with zstd's checksum of its content (4 bytes): a reader checks every block it
     * decodes, since its open checks leave the frames' tables out (archive.h) */
    if (!b->fr || !b->scratch || !b->enc || !b->cc ||
        ZSTD_isError(ZSTD_CCtx_setParameter(b->cc, ZSTD_c_compressionLevel, FRAMES_ZSTD_LEVEL)) ||
        ZSTD_isError(ZSTD_CCtx_setParameter(b->cc, ZSTD_c_checksumFlag, 1))) {
        frames_builder_destroy(b);
        return NULL;
    }
    return b;
}

void frames_builder_destroy(struct frames_builder *b)
{
    if (!b)
        return;
    free(b->fr);
    free(b->scratch);
    free(b->enc);
    ZSTD_freeCCtx(b->cc);
    free(b);
}

size_t frames_builder_pending(const struct frames_builder *b)
{
    return b->n;
}

int frames_builder_finish(struct frames_builder *b, struct frames_block *done)
{
    size_t len, zcap;
    const uint8_t *ids;
    uint32_t n, k;
    int64_t t0;

    memset(done, 0, sizeof(*done));
    if (b->n == 0)
        return 0;
    if (fb_encode(b->fr, b->n, b->enc, fb_encode_bound(FRAMES_BLOCK_MAX), &len, b->scratch) != FB_OK ||
        fb_peek(b->enc, len, &n, &k, &t0, &ids) != FB_OK)
        goto fail;
    done->session = b->session;
    done->first_ns = b->lo_ns;
    done->last_ns = b->hi_ns;
    done->frames = n;
    done->raw_bytes = (uint32_t)len;
    done->ids_len = (size_t)k * 4;
    for (int j = 0; j < b->n_ifaces; j++)
        snprintf(done->ifaces + strlen(done->ifaces), sizeof(done->ifaces) - strlen(done->ifaces),
                 "%s%s", j ? "," : "", b->ifaces[j]);
    zcap = ZSTD_compressBound(len);
    done->ids = malloc(done->ids_len);
    done->data = malloc(zcap);
    if (!done->ids || !done->data)
        goto fail;
    memcpy(done->ids, ids, done->ids_len);
    done->len = ZSTD_compress2(b->cc, done->data, zcap, b->enc, len);
    if (ZSTD_isError(done->len))
        goto fail;
    b->n = 0;
    b->n_ifaces = 0;
    return 1;
fail:
    frames_block_free(done);
    b->n = 0;
    b->n_ifaces = 0;
    return -1;
}

int frames_builder_add(struct frames_builder *b, int64_t session, const fb_frame *fr,
                       struct frames_block *done)
{
    int j = 0, rc = 0;

    while (j < b->n_ifaces && strcmp(b->ifaces[j], fr->iface) != 0)
        j++;
    if (b->n > 0 && (session != b->session || b->n == FRAMES_BLOCK_MAX ||
                     fr->t_ns - b->first_ns >= FRAMES_BLOCK_NS ||
                     fr->t_ns - b->first_ns < -FRAMES_BLOCK_NS ||
                     (j == b->n_ifaces && j == FB_MAX_IFACES))) {
        rc = frames_builder_finish(b, done);
        j = 0;
    }
    if (b->n == 0) {
        b->session = session;
        b->first_ns = b->lo_ns = b->hi_ns = fr->t_ns;
    }
    while (j < b->n_ifaces && strcmp(b->ifaces[j], fr->iface) != 0)
        j++;
    if (j == b->n_ifaces) {
        snprintf(b->ifaces[j], sizeof(b->ifaces[j]), "%s", fr->iface);
        b->n_ifaces++;
    }
    b->fr[b->n++] = *fr;
    if (fr->t_ns < b->lo_ns)
        b->lo_ns = fr->t_ns;
    if (fr->t_ns > b->hi_ns)
        b->hi_ns = fr->t_ns;
    return rc;
}

/* --- reading --- */

/* SQLite's "the file is damaged" (archive.h's archive_rc_corrupt; not called: this file is
 * also built into the SQL extension, which has no archive.c) */
static int corrupt(int rc)
{
    return (rc & 0xff) == SQLITE_CORRUPT || (rc & 0xff) == SQLITE_NOTADB;
}

struct frames_reader {
    sqlite3_stmt *legacy, *blocks;
    int64_t from_ns, to_ns;
    uint32_t *keys;
    size_t n_keys;
    fb_frame *buf;         /* the decoded block */
    size_t n, at;
    uint32_t *scratch;
    uint8_t *raw;
    size_t raw_cap;
    ZSTD_DCtx *dc;
    int64_t session;
    long blocks_read;
};

static int wanted(const struct frames_reader *r, uint32_t key)
{
    if (!r->keys)
        return 1;
    for (size_t i = 0; i < r->n_keys; i++)
        if (r->keys[i] == key)
            return 1;
    return 0;
}

int frames_read_open(struct frames_reader **out, sqlite3 *db, int64_t session, int64_t from_ns,
                     int64_t to_ns, const uint32_t *keys, size_t n_keys, char *err, size_t len)
{
    struct frames_reader *r = calloc(1, sizeof(*r));
    int has_blocks;
    sqlite3_stmt *probe = NULL;

    *out = NULL;
    if (!r) {
        snprintf(err, len, "out of memory");
        return -1;
    }
    r->session = session;
    r->from_ns = from_ns;
    r->to_ns = to_ns;
    if (keys && n_keys) {
        r->keys = malloc(n_keys * sizeof(*keys));
        if (!r->keys)
            goto oom;
        memcpy(r->keys, keys, n_keys * sizeof(*keys));
        r->n_keys = n_keys;
    }
    /* an archive before schema 5 has no blocks (its frames are rows). The index finds the
     * session's blocks (a few thousand entries for 4 h: under a millisecond), their times are
     * compared entry by entry ("+": not a range seek on first_ns), so that an index damaged
     * in its order, which the readers' open checks do not look at (archive.h), cannot hide
     * blocks from a range */
    has_blocks = sqlite3_prepare_v2(db, "SELECT 1 FROM frame_blocks LIMIT 0", -1, &probe, NULL) ==
                 SQLITE_OK;
    sqlite3_finalize(probe);
    if (sqlite3_prepare_v2(db, "SELECT mono_ns, iface, can_id, flags, data FROM frames WHERE "
                               "session = ?1 AND mono_ns BETWEEN ?2 AND ?3 ORDER BY rowid",
                           -1, &r->legacy, NULL) != SQLITE_OK ||
        (has_blocks &&
         sqlite3_prepare_v2(db, "SELECT ids, data, raw_bytes, codec, first_ns, last_ns, frames "
                                "FROM frame_blocks "
                                "WHERE session = ?1 AND +first_ns <= ?3 AND +last_ns >= ?2 "
                                "ORDER BY rowid", -1, &r->blocks, NULL) != SQLITE_OK)) {
        snprintf(err, len, "reading the frames: %s", sqlite3_errmsg(db));
        frames_read_close(r);
        return -1;
    }
    sqlite3_bind_int64(r->legacy, 1, session);
    sqlite3_bind_int64(r->legacy, 2, from_ns);
    sqlite3_bind_int64(r->legacy, 3, to_ns);
    if (r->blocks) {
        sqlite3_bind_int64(r->blocks, 1, session);
        sqlite3_bind_int64(r->blocks, 2, from_ns);
        sqlite3_bind_int64(r->blocks, 3, to_ns);
    }
    r->buf = malloc(FRAMES_BLOCK_MAX * sizeof(*r->buf)); /* (the largest block written) */
    r->scratch = malloc(fb_scratch_words(FRAMES_BLOCK_MAX) * sizeof(*r->scratch));
    r->dc = ZSTD_createDCtx();
    if (!r->buf || !r->scratch || !r->dc)
        goto oom;
    *out = r;
    return 0;
oom:
    snprintf(err, len, "out of memory");
    frames_read_close(r);
    return -1;
}

/* A row of the frames table (one frame; builds before schema 5) as a frame: as candump -l
 * writes it (6 fraction digits, one space), which is what those rows held. */
static void legacy_frame(sqlite3_stmt *q, fb_frame *fr)
{
    uint32_t id = (uint32_t)sqlite3_column_int64(q, 2);
    unsigned flags = (unsigned)sqlite3_column_int64(q, 3);
    int n = sqlite3_column_bytes(q, 4);
    const char *ifc = (const char *)sqlite3_column_text(q, 1);
    memset(fr, 0, sizeof(*fr));
    fr->t_ns = sqlite3_column_int64(q, 0);
    snprintf(fr->iface, sizeof(fr->iface), "%s", ifc ? ifc : "");
    fr->f.extended = (id & 0x80000000u) != 0;
    fr->f.id = id & 0x1FFFFFFFu;
    fr->f.rtr = flags & 1u;
    fr->f.fd = (flags & 2u) != 0;
    fr->f.error = (flags & 4u) != 0;
    fr->f.fd_flags = (uint8_t)((flags >> 4) & 3u);
    fr->f.len = (uint8_t)(n > 64 ? 64 : n);
    if (n > 0)
        memcpy(fr->f.data, sqlite3_column_blob(q, 4), fr->f.len);
}

/* 1 when the decoded block (buf) is not what its row says: its count, its time range, its ids
 * (a row or its index damaged, or a block of another row). */
static int block_row_differs(const struct frames_reader *r, const uint8_t *ids, size_t nids)
{
    int64_t lo = INT64_MAX, hi = INT64_MIN;
    uint32_t n, k;
    int64_t t0;
    const uint8_t *dict;
    if ((int64_t)r->n != sqlite3_column_int64(r->blocks, 6) ||
        fb_peek(r->raw, (size_t)sqlite3_column_int64(r->blocks, 2), &n, &k, &t0, &dict) != FB_OK ||
        k != nids || memcmp(dict, ids, nids * 4) != 0)
        return 1;
    for (size_t i = 0; i < r->n; i++) {
        lo = r->buf[i].t_ns < lo ? r->buf[i].t_ns : lo;
        hi = r->buf[i].t_ns > hi ? r->buf[i].t_ns : hi;
    }
    return lo != sqlite3_column_int64(r->blocks, 4) || hi != sqlite3_column_int64(r->blocks, 5);
}

/* The next block that overlaps the range and holds a wanted id, decoded into buf: 1, 0 at
 * the end, -1 with err set. */
static int next_block(struct frames_reader *r, char *err, size_t len)
{
    int rc;
    while ((rc = sqlite3_step(r->blocks)) == SQLITE_ROW) {
        const uint8_t *ids = sqlite3_column_blob(r->blocks, 0);
        size_t nids = (size_t)sqlite3_column_bytes(r->blocks, 0) / 4, raw;
        const void *z = sqlite3_column_blob(r->blocks, 1);
        size_t zl = (size_t)sqlite3_column_bytes(r->blocks, 1), got;
        int64_t raw_bytes = sqlite3_column_int64(r->blocks, 2);
        int any = !r->keys;
        for (size_t i = 0; i < nids && !any; i++)
            any = wanted(r, (uint32_t)ids[4 * i] | (uint32_t)ids[4 * i + 1] << 8 |
                                (uint32_t)ids[4 * i + 2] << 16 | (uint32_t)ids[4 * i + 3] << 24);
        if (!any)
            continue;
        if (sqlite3_column_int(r->blocks, 3) != FRAMES_CODEC || raw_bytes <= 0 ||
            raw_bytes > (int64_t)fb_encode_bound(FB_MAX_FRAMES)) {
            snprintf(err, len, "session %lld: a frame block at %lld ns of codec %d: not one this "
                     "build reads", (long long)r->session,
                     (long long)sqlite3_column_int64(r->blocks, 4), sqlite3_column_int(r->blocks, 3));
            return -1;
        }
        raw = (size_t)raw_bytes;
        if (raw > r->raw_cap) {
            uint8_t *nb = realloc(r->raw, raw);
            if (!nb) {
                snprintf(err, len, "out of memory");
                return -1;
            }
            r->raw = nb;
            r->raw_cap = raw;
        }
        got = ZSTD_decompressDCtx(r->dc, r->raw, raw, z, zl);
        if (ZSTD_isError(got) || got != raw ||
            fb_decode(r->raw, raw, r->buf, FRAMES_BLOCK_MAX, &r->n, r->scratch) != FB_OK) {
            snprintf(err, len, "session %lld: the frame block at %lld ns is damaged (%s)",
                     (long long)r->session, (long long)sqlite3_column_int64(r->blocks, 4),
                     ZSTD_isError(got) ? ZSTD_getErrorName(got) : "its columns do not decode");
            return -1;
        }
        if (block_row_differs(r, ids, nids)) {
            snprintf(err, len, "session %lld: the frame block at %lld ns is damaged (its row's "
                     "count, times or ids are not its frames')", (long long)r->session,
                     (long long)sqlite3_column_int64(r->blocks, 4));
            return -1;
        }
        r->at = 0;
        r->blocks_read++;
        return 1;
    }
    if (rc != SQLITE_DONE) {
        snprintf(err, len, "reading the frame blocks: %s%s",
                 sqlite3_errmsg(sqlite3_db_handle(r->blocks)),
                 corrupt(rc) ? " (the archive is damaged; restore it from a copy)" : "");
        return -1;
    }
    return 0;
}

int frames_read_next(struct frames_reader *r, fb_frame *fr, char *err, size_t len)
{
    int rc;
    while (r->legacy) {
        rc = sqlite3_step(r->legacy);
        if (rc == SQLITE_ROW) {
            legacy_frame(r->legacy, fr);
            if (wanted(r, fb_key(&fr->f)))
                return 1;
            continue;
        }
        if (rc != SQLITE_DONE) {
            snprintf(err, len, "reading the frames: %s%s",
                     sqlite3_errmsg(sqlite3_db_handle(r->legacy)),
                     corrupt(rc) ? " (the archive is damaged; restore it from a copy)"
                                            : "");
            return -1;
        }
        sqlite3_finalize(r->legacy);
        r->legacy = NULL;
    }
    while (r->blocks) {
        while (r->at < r->n) {
            const fb_frame *x = &r->buf[r->at++];
            if (x->t_ns >= r->from_ns && x->t_ns <= r->to_ns && wanted(r, fb_key(&x->f))) {
                *fr = *x;
                return 1;
            }
        }
        if ((rc = next_block(r, err, len)) <= 0)
            return rc;
    }
    return 0;
}

void frames_read_close(struct frames_reader *r)
{
    if (!r)
        return;
    sqlite3_finalize(r->legacy);
    sqlite3_finalize(r->blocks);
    free(r->keys);
    free(r->buf);
    free(r->scratch);
    free(r->raw);
    ZSTD_freeDCtx(r->dc);
    free(r);
}

long frames_read_blocks(const struct frames_reader *r)
{
    return r->blocks_read;
}
