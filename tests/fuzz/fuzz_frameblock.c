/* fuzz_frameblock: the block decoder on any bytes (refused, or frames that encode and decode
 * back to themselves), and frames made from the bytes through encode and decode unchanged. */
#include <stdlib.h>
#include <string.h>

#include "frameblock.h"
#include "fuzz.h"

#define MAXF 256

static fb_frame a[MAXF], b[MAXF];
static uint32_t scratch[4 * MAXF + 1 + 4 * MAXF + 16];
static uint8_t enc[24 + 1 + 16 * 17 + MAXF * 88];

static int same(const fb_frame *x, const fb_frame *y, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        cd_line lx, ly;
        if (x[i].t_ns != y[i].t_ns || strcmp(x[i].iface, y[i].iface) != 0 ||
            memcmp(&x[i].f, &y[i].f, sizeof(cd_frame)) != 0)
            return 0;
        fb_line(&x[i], &lx);
        fb_line(&y[i], &ly);
        if (lx.sec != ly.sec || lx.frac != ly.frac || lx.direction != ly.direction ||
            lx.sec_digits != ly.sec_digits || lx.iface_spaces != ly.iface_spaces)
            return 0;
    }
    return 1;
}

/* frames from bytes: 12 bytes a frame (time delta, iface, id, flags, length), payload bytes
 * taken from what follows */
static size_t make(const uint8_t *d, size_t n)
{
    size_t k = 0, at = 0;
    int64_t t = 0;
    while (k < MAXF && at + 12 <= n) {
        const uint8_t *p = d + at;
        fb_frame *f = &a[k];
        memset(f, 0, sizeof(*f));
        t += (int64_t)(int8_t)p[0] * (p[1] & 1 ? 1000 : 1) * (int64_t)(p[1] >> 1);
        f->t_ns = t;
        f->iface[0] = (char)('a' + (p[2] & 15));
        f->iface[1] = (char)('0' + (p[2] >> 4));
        f->f.id = ((uint32_t)p[3] | (uint32_t)p[4] << 8 | (uint32_t)p[5] << 16 |
                   (uint32_t)p[6] << 24) & 0x1FFFFFFFu;
        f->f.extended = p[7] & 1;
        f->f.error = (p[7] & 2) != 0;
        f->f.fd = (p[7] & 4) != 0;
        f->f.rtr = !f->f.fd && (p[7] & 8);
        f->f.fd_flags = f->f.fd ? (uint8_t)((p[7] >> 4) & 3) : 0;
        f->f.len = (uint8_t)(p[8] % (f->f.fd ? 65 : 9));
        f->f.raw_dlc = !f->f.fd && f->f.len == 8 && (p[9] & 0x80) ? (uint8_t)(9 + (p[9] & 3)) : 0;
        f->frac9 = p[9] & 1;
        f->direction = (p[9] & 6) == 2 ? 'R' : (p[9] & 6) == 4 ? 'T' : 0;
        f->sec_digits = (uint8_t)(1 + p[10] % 19);
        f->iface_spaces = (uint8_t)(1 + p[11] % 3);
        at += 12;
        if (!f->f.rtr) {
            for (size_t j = 0; j < f->f.len; j++)
                f->f.data[j] = at + j < n ? d[at + j] : (uint8_t)j;
            at += f->f.len;
        }
        k++;
    }
    return k;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t n, len, m;
    if (size < 1)
        return 0;
    if (data[0] & 1) {
        /* any bytes as a block */
        if (fb_decode(data + 1, size - 1, a, MAXF, &n, scratch) != FB_OK)
            return 0;
        if (fb_encode(a, n, enc, sizeof(enc), &len, scratch) != FB_OK)
            abort(); /* what decodes encodes */
        if (fb_decode(enc, len, b, MAXF, &m, scratch) != FB_OK || m != n || !same(a, b, n))
            abort();
        for (size_t i = 0; i < n; i++) {
            cd_line l;
            char text[300];
            fb_line(&a[i], &l);
            cd_format_line(&l, text, sizeof(text));
        }
        return 0;
    }
    if ((n = make(data + 1, size - 1)) == 0)
        return 0;
    {
        size_t ni = 0;
        char seen[16][17];
        for (size_t i = 0; i < n; i++) { /* more than 16 interfaces: refused */
            size_t j = 0;
            while (j < ni && strcmp(seen[j], a[i].iface) != 0)
                j++;
            if (j == ni) {
                if (ni == 16) {
                    if (fb_encode(a, n, enc, sizeof(enc), &len, scratch) != FB_ETOOMANY)
                        abort();
                    return 0;
                }
                memcpy(seen[ni++], a[i].iface, 17);
            }
        }
    }
    if (fb_encode(a, n, enc, sizeof(enc), &len, scratch) != FB_OK || len > fb_encode_bound(n))
        abort();
    if (fb_decode(enc, len, b, MAXF, &m, scratch) != FB_OK || m != n || !same(a, b, n))
        abort();
    return 0;
}
