/* frameblock: CAN frames in columns and back (see frameblock.h). */
#include "frameblock.h"

#include <string.h>

static const uint8_t magic[4] = {'F', 'B', '1', 0};
#define HEAD 24 /* magic, n, k, t0, unit */

uint32_t fb_key(const cd_frame *f)
{
    return (f->id & 0x1FFFFFFFu) | (f->extended ? FB_KEY_EXT : 0u) | (f->error ? FB_KEY_ERR : 0u);
}

static size_t hash_size(size_t n)
{
    size_t h = 16;
    while (h < 2 * n)
        h *= 2;
    return h;
}

size_t fb_scratch_words(size_t n)
{
    /* dictionary n, index n, hash (<= 4n + 16), counts n + 1, order n */
    return 4 * n + 1 + hash_size(n);
}

size_t fb_encode_bound(size_t n)
{
    /* header, ids, index (2), times (10), seven byte columns, payloads (64 + a mode byte),
     * the interfaces' names */
    return HEAD + 1 + FB_MAX_IFACES * 17 + n * (4 + 2 + 10 + 7 + 64 + 1);
}

struct out {
    uint8_t *p;
    size_t cap, n;
    int full;
};

static void put(struct out *o, const void *b, size_t n)
{
    if (o->n + n > o->cap) {
        o->full = 1;
        return;
    }
    memcpy(o->p + o->n, b, n);
    o->n += n;
}

static void put_u8(struct out *o, unsigned v)
{
    uint8_t b = (uint8_t)v;
    put(o, &b, 1);
}

static void put_le(struct out *o, uint64_t v, int bytes)
{
    uint8_t b[8];
    for (int i = 0; i < bytes; i++)
        b[i] = (uint8_t)(v >> (8 * i));
    put(o, b, (size_t)bytes);
}

static void put_varint(struct out *o, uint64_t v)
{
    uint8_t b[10];
    size_t n = 0;
    do {
        b[n] = (uint8_t)(v & 0x7F);
        v >>= 7;
        if (v)
            b[n] |= 0x80;
        n++;
    } while (v);
    put(o, b, n);
}

static uint64_t zigzag(int64_t d)
{
    return ((uint64_t)d << 1) ^ (0u - ((uint64_t)d >> 63)); /* (all ones when d < 0) */
}

static int64_t unzigzag(uint64_t z)
{
    return (int64_t)(z >> 1) ^ -(int64_t)(z & 1);
}

static uint8_t format_byte(const fb_frame *fr)
{
    return (uint8_t)((fr->frac9 ? 1u : 0u) | (fr->direction == 'R' ? 2u : 0u) |
                     (fr->direction == 'T' ? 4u : 0u));
}

/* Frames grouped by dictionary index, each group in frame order: order[off[g] .. off[g+1]). */
static void group(const uint32_t *idx, size_t n, size_t k, uint32_t *off, uint32_t *order)
{
    memset(off, 0, (k + 1) * sizeof(*off));
    for (size_t i = 0; i < n; i++)
        off[idx[i] + 1]++;
    for (size_t g = 0; g < k; g++)
        off[g + 1] += off[g];
    for (size_t i = 0; i < n; i++)
        order[off[idx[i]]++] = (uint32_t)i;
    for (size_t g = k; g > 0; g--) /* (each off[g] advanced to the next group's start) */
        off[g] = off[g - 1];
    off[0] = 0;
}

fb_status fb_encode(const fb_frame *fr, size_t n, uint8_t *out, size_t cap, size_t *len,
                    uint32_t *scratch)
{
    uint32_t *dict = scratch, *idx = dict + n, *hash = idx + n, *off, *order;
    size_t hs = hash_size(n), k = 0;
    struct out o = {out, cap, 0, 0};
    uint64_t unit = 1000;

    *len = 0;
    if (n < 1 || n > FB_MAX_FRAMES)
        return FB_ETOOMANY;
    off = hash + hs;
    order = off + n + 1;
    memset(hash, 0, hs * sizeof(*hash));
    for (size_t i = 0; i < n; i++) {
        uint32_t key = fb_key(&fr[i].f), h = (key * 2654435761u) & (uint32_t)(hs - 1);
        while (hash[h] && dict[hash[h] - 1] != key)
            h = (h + 1) & (uint32_t)(hs - 1);
        if (!hash[h]) {
            dict[k] = key;
            hash[h] = (uint32_t)++k;
        }
        idx[i] = hash[h] - 1;
        /* whole microseconds within [0, 2^62]: deltas in us, exact (candump -l's times) */
        if (fr[i].t_ns < 0 || fr[i].t_ns > INT64_C(4611686018427387904) || fr[i].t_ns % 1000)
            unit = 1;
    }
    put(&o, magic, 4);
    put_le(&o, n, 4);
    put_le(&o, k, 4);
    put_le(&o, (uint64_t)fr[0].t_ns, 8);
    put_le(&o, unit, 4);
    for (size_t g = 0; g < k; g++)
        put_le(&o, dict[g], 4);
    {
        /* the interfaces: a dictionary of at most FB_MAX_IFACES names, then a column */
        const char *names[FB_MAX_IFACES] = {NULL};
        size_t m = 0, at = o.n;
        put_u8(&o, 0); /* (their count, set below) */
        for (size_t i = 0; i < n; i++) {
            size_t j = 0;
            while (j < m && strncmp(names[j], fr[i].iface, sizeof(fr[i].iface)) != 0)
                j++;
            if (j == m) {
                size_t l = strnlen(fr[i].iface, sizeof(fr[i].iface) - 1);
                if (m == FB_MAX_IFACES)
                    return FB_ETOOMANY;
                names[m++] = fr[i].iface;
                put_u8(&o, (unsigned)l);
                put(&o, fr[i].iface, l);
            }
        }
        if (!o.full)
            out[at] = (uint8_t)m;
        for (size_t i = 0; i < n; i++) {
            size_t j = 0;
            while (strncmp(names[j], fr[i].iface, sizeof(fr[i].iface)) != 0)
                j++;
            put_u8(&o, (unsigned)j);
        }
    }
    for (size_t i = 0; i < n; i++)
        put_le(&o, idx[i], k <= 256 ? 1 : 2);
    /* the difference taken unsigned (two's complement wraps, exactly undone by the decoder's
     * unsigned sum), divided signed: a log's time may go back (unit 1000 only within
     * [0, 2^62], where no difference wraps) */
    for (size_t i = 1; i < n; i++)
        put_varint(&o, zigzag((int64_t)((uint64_t)fr[i].t_ns - (uint64_t)fr[i - 1].t_ns) /
                              (int64_t)unit));
    for (size_t i = 0; i < n; i++)
        put_u8(&o, (fr[i].f.rtr ? 1u : 0u) | (fr[i].f.fd ? 2u : 0u) |
                       ((fr[i].f.fd_flags & CD_FD_BRS) ? 4u : 0u) |
                       ((fr[i].f.fd_flags & CD_FD_ESI) ? 8u : 0u));
    for (size_t i = 0; i < n; i++)
        put_u8(&o, fr[i].f.len);
    for (size_t i = 0; i < n; i++)
        put_u8(&o, fr[i].f.raw_dlc);
    for (size_t i = 0; i < n; i++)
        put_u8(&o, format_byte(&fr[i]));
    for (size_t i = 0; i < n; i++)
        put_u8(&o, fr[i].sec_digits ? fr[i].sec_digits : 10u);
    for (size_t i = 0; i < n; i++)
        put_u8(&o, fr[i].iface_spaces ? fr[i].iface_spaces : 1u);
    group(idx, n, k, off, order);
    for (size_t g = 0; g < k; g++) {
        size_t a = off[g], b = off[g + 1], L = fr[order[a]].f.rtr ? 0 : fr[order[a]].f.len;
        int same = 1;
        for (size_t j = a; j < b && same; j++)
            same = (fr[order[j]].f.rtr ? 0u : fr[order[j]].f.len) == L;
        put_u8(&o, same ? 1u : 0u);
        if (same) {
            for (size_t byte = 0; byte < L; byte++)
                for (size_t j = a; j < b; j++)
                    put_u8(&o, fr[order[j]].f.data[byte]);
        } else {
            for (size_t j = a; j < b; j++)
                if (!fr[order[j]].f.rtr)
                    put(&o, fr[order[j]].f.data, fr[order[j]].f.len);
        }
    }
    if (o.full)
        return FB_ESPACE;
    *len = o.n;
    return FB_OK;
}

struct in {
    const uint8_t *p;
    size_t len, n;
    int bad;
};

static const uint8_t *take(struct in *in, size_t n)
{
    const uint8_t *p;
    if (in->bad || n > in->len - in->n) {
        in->bad = 1;
        return NULL;
    }
    p = in->p + in->n;
    in->n += n;
    return p;
}

static uint64_t get_le(struct in *in, int bytes)
{
    const uint8_t *b = take(in, (size_t)bytes);
    uint64_t v = 0;
    for (int i = 0; b && i < bytes; i++)
        v |= (uint64_t)b[i] << (8 * i);
    return v;
}

static uint64_t get_varint(struct in *in)
{
    uint64_t v = 0;
    for (int shift = 0; shift < 70; shift += 7) {
        const uint8_t *b = take(in, 1);
        if (!b)
            return 0;
        if (shift == 63 && (*b & 0x7E)) { /* more than 64 bits */
            in->bad = 1;
            return 0;
        }
        v |= (uint64_t)(*b & 0x7F) << shift;
        if (!(*b & 0x80))
            return v;
    }
    in->bad = 1;
    return 0;
}

fb_status fb_peek(const uint8_t *p, size_t len, uint32_t *n, uint32_t *k, int64_t *t0_ns,
                  const uint8_t **ids)
{
    struct in in = {p, len, 0, 0};
    const uint8_t *m = take(&in, 4);
    uint64_t nn, kk, t0, unit;
    if (!m || memcmp(m, magic, 4) != 0)
        return FB_EFORMAT;
    nn = get_le(&in, 4);
    kk = get_le(&in, 4);
    t0 = get_le(&in, 8);
    unit = get_le(&in, 4);
    if (in.bad || nn < 1 || nn > FB_MAX_FRAMES || kk < 1 || kk > nn || (unit != 1 && unit != 1000))
        return FB_EFORMAT;
    if (ids && !(*ids = take(&in, (size_t)kk * 4)))
        return FB_EFORMAT;
    *n = (uint32_t)nn;
    *k = (uint32_t)kk;
    *t0_ns = (int64_t)t0;
    return FB_OK;
}

fb_status fb_decode(const uint8_t *p, size_t len, fb_frame *out, size_t max, size_t *n_out,
                    uint32_t *scratch)
{
    struct in in = {p, len, 0, 0};
    uint32_t n, k, *dict = scratch, *idx, *off, *order;
    int64_t t0;
    uint64_t unit, t;
    const uint8_t *ids, *col;

    *n_out = 0;
    if (fb_peek(p, len, &n, &k, &t0, &ids) != FB_OK)
        return FB_EFORMAT;
    if (n > max)
        return FB_ETOOMANY;
    idx = dict + n;
    off = idx + n + hash_size(n); /* (the encoder's layout; the hash is not used here) */
    order = off + n + 1;
    take(&in, HEAD + (size_t)k * 4);
    for (size_t g = 0; g < k; g++)
        dict[g] = (uint32_t)ids[4 * g] | (uint32_t)ids[4 * g + 1] << 8 |
                  (uint32_t)ids[4 * g + 2] << 16 | (uint32_t)ids[4 * g + 3] << 24;
    /* (the time unit at bytes 20..23; fb_peek checked it is 1 or 1000) */
    unit = (uint64_t)p[20] | (uint64_t)p[21] << 8 | (uint64_t)p[22] << 16 | (uint64_t)p[23] << 24;
    memset(out, 0, (size_t)n * sizeof(*out));
    {
        char names[FB_MAX_IFACES][17];
        const uint8_t *m = take(&in, 1), *col_if;
        if (!m || *m < 1 || *m > FB_MAX_IFACES)
            return FB_EFORMAT;
        for (unsigned j = 0; j < *m; j++) {
            const uint8_t *l = take(&in, 1), *name;
            if (!l || *l > 16 || !(name = take(&in, *l)))
                return FB_EFORMAT;
            memcpy(names[j], name, *l);
            names[j][*l] = '\0';
        }
        if (!(col_if = take(&in, n)))
            return FB_EFORMAT;
        for (uint32_t i = 0; i < n; i++) {
            if (col_if[i] >= *m)
                return FB_EFORMAT;
            memcpy(out[i].iface, names[col_if[i]], sizeof(out[i].iface));
        }
    }
    for (uint32_t i = 0; i < n; i++) {
        idx[i] = (uint32_t)get_le(&in, k <= 256 ? 1 : 2);
        if (idx[i] >= k)
            return FB_EFORMAT;
    }
    t = (uint64_t)t0;
    for (uint32_t i = 0; i < n; i++) {
        if (i > 0)
            t += (uint64_t)unzigzag(get_varint(&in)) * unit;
        out[i].t_ns = (int64_t)t;
        out[i].f.id = dict[idx[i]] & 0x1FFFFFFFu;
        out[i].f.extended = (dict[idx[i]] & FB_KEY_EXT) != 0;
        out[i].f.error = (dict[idx[i]] & FB_KEY_ERR) != 0;
    }
    if (in.bad || !(col = take(&in, (size_t)n * 6)))
        return FB_EFORMAT;
    for (uint32_t i = 0; i < n; i++) {
        unsigned fl = col[i], L = col[n + i], dlc = col[2 * n + i], fm = col[3 * n + i];
        cd_frame *f = &out[i].f;
        if (fl & ~15u || L > 64 || (dlc && (dlc < 9 || dlc > 15)) || fm & ~7u || (fm & 6u) == 6u ||
            col[4 * n + i] < 1 || col[4 * n + i] > 19 || col[5 * n + i] < 1 ||
            ((fl & 12u) && !(fl & 2u)))
            return FB_EFORMAT;
        f->rtr = fl & 1u;
        f->fd = (fl & 2u) != 0;
        f->fd_flags = (uint8_t)(((fl & 4u) ? CD_FD_BRS : 0u) | ((fl & 8u) ? CD_FD_ESI : 0u));
        f->len = (uint8_t)L;
        f->raw_dlc = (uint8_t)dlc;
        out[i].frac9 = fm & 1u;
        out[i].direction = (fm & 2u) ? 'R' : (fm & 4u) ? 'T' : 0;
        out[i].sec_digits = col[4 * n + i];
        out[i].iface_spaces = col[5 * n + i];
    }
    group(idx, n, k, off, order);
    for (uint32_t g = 0; g < k; g++) {
        const uint8_t *mode = take(&in, 1);
        size_t a = off[g], b = off[g + 1];
        if (!mode || *mode > 1 || a == b) /* (an id no frame has: not an encoder's block) */
            return FB_EFORMAT;
        if (*mode == 1) {
            size_t L = out[order[a]].f.rtr ? 0 : out[order[a]].f.len;
            for (size_t j = a; j < b; j++)
                if ((out[order[j]].f.rtr ? 0u : out[order[j]].f.len) != L)
                    return FB_EFORMAT;
            for (size_t byte = 0; byte < L; byte++) {
                const uint8_t *c = take(&in, b - a);
                if (!c)
                    return FB_EFORMAT;
                for (size_t j = a; j < b; j++)
                    out[order[j]].f.data[byte] = c[j - a];
            }
        } else {
            for (size_t j = a; j < b; j++) {
                cd_frame *f = &out[order[j]].f;
                const uint8_t *c = f->rtr ? NULL : take(&in, f->len);
                if (!f->rtr && !c)
                    return FB_EFORMAT;
                if (c)
                    memcpy(f->data, c, f->len);
            }
        }
    }
    if (in.bad || in.n != len)
        return FB_EFORMAT;
    *n_out = n;
    return FB_OK;
}

void fb_line(const fb_frame *fr, cd_line *out)
{
    uint64_t t = (uint64_t)fr->t_ns;
    memset(out, 0, sizeof(*out));
    out->sec = t / 1000000000u;
    out->frac_digits = fr->frac9 ? 9 : 6;
    out->frac = (uint32_t)(fr->frac9 ? t % 1000000000u : t % 1000000000u / 1000u);
    out->sec_digits = fr->sec_digits ? fr->sec_digits : 10;
    out->iface_spaces = fr->iface_spaces ? fr->iface_spaces : 1;
    memcpy(out->iface, fr->iface, sizeof(out->iface));
    out->iface[sizeof(out->iface) - 1] = '\0';
    out->direction = fr->direction;
    out->frame = fr->f;
}
