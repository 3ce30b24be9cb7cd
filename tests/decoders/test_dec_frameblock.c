/* test_dec_frameblock: the block format of decoders/frameblock.h, byte for byte, against
 * encodings worked out by hand from the format's description (the header's column list), not
 * from the encoder's output; then the decoder's refusals (every cut, every column's bad
 * values), the bounds, and candump lines that come back as they were read. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "frameblock.h"

static fb_frame frame(int64_t t_ns, const char *iface, uint32_t id, int ext, const char *hex)
{
    fb_frame f;
    memset(&f, 0, sizeof(f));
    f.t_ns = t_ns;
    snprintf(f.iface, sizeof(f.iface), "%s", iface);
    f.f.id = id;
    f.f.extended = ext != 0;
    for (size_t i = 0; hex && hex[2 * i]; i++) {
        unsigned b;
        sscanf(hex + 2 * i, "%2x", &b);
        f.f.data[i] = (uint8_t)b;
        f.f.len = (uint8_t)(i + 1);
    }
    return f;
}

static void check_bytes(const uint8_t *got, size_t n, const uint8_t *want, size_t wn)
{
    if (n != wn)
        fail_msg("%zu bytes, %zu by hand", n, wn);
    for (size_t i = 0; i < n; i++)
        if (got[i] != want[i])
            fail_msg("byte %zu: %02X, %02X by hand", i, got[i], want[i]);
}

static uint32_t *scratch(size_t n)
{
    uint32_t *s = malloc(fb_scratch_words(n) * sizeof(*s));
    assert_non_null(s);
    return s;
}

/* Two frames of one id 250 us apart, candump -l's way: time unit 1000 ns, the delta 250 as
 * zigzag 500 = 0x1F4, LEB128 F4 03; one id of length 2: mode 1, byte 0 of both, then byte 1. */
static void two_frames_by_hand(void **state)
{
    static const uint8_t want[] = {
        'F', 'B', '1', 0, 2, 0, 0, 0, 1, 0, 0, 0,   /* magic, n = 2, k = 1 */
        0x00, 0xCA, 0x9A, 0x3B, 0, 0, 0, 0,         /* t0 = 1e9 ns = 0x3B9ACA00 */
        0xE8, 0x03, 0, 0,                           /* unit 1000 */
        0x23, 0x01, 0, 0,                           /* ids: 0x123 */
        1, 4, 'c', 'a', 'n', '0',                   /* one interface, "can0" */
        0, 0,                                       /* iface column */
        0, 0,                                       /* index column */
        0xF4, 0x03,                                 /* times: +250 us */
        0, 0, 2, 2, 0, 0, 0, 0, 10, 10, 1, 1,       /* flags, lengths, dlc, format, sec, spaces */
        1, 0x11, 0x11, 0x22, 0x33,                  /* payloads: mode 1, byte columns */
    };
    fb_frame in[2] = {frame(1000000000, "can0", 0x123, 0, "1122"),
                      frame(1000250000, "can0", 0x123, 0, "1133")}, out[2];
    uint8_t buf[512];
    uint32_t *s = scratch(2);
    size_t len, n;
    (void)state;
    assert_int_equal(fb_encode(in, 2, buf, sizeof(buf), &len, s), FB_OK);
    check_bytes(buf, len, want, sizeof(want));
    /* and the hand's bytes decode to the frames */
    assert_int_equal(fb_decode(want, sizeof(want), out, 2, &n, s), FB_OK);
    assert_int_equal(n, 2);
    assert_true(out[1].t_ns == 1000250000);
    assert_string_equal(out[1].iface, "can0");
    assert_int_equal(out[1].f.id, 0x123);
    assert_int_equal(out[1].f.len, 2);
    assert_int_equal(out[1].f.data[1], 0x33);
    assert_int_equal(out[0].sec_digits, 10);
    {
        /* the same with a second id no frame has (fuzz_frameblock found the decoder reading
         * past its frames for it): refused */
        static const uint8_t unused[] = {
            'F', 'B', '1', 0, 2, 0, 0, 0, 2, 0, 0, 0, 0x00, 0xCA, 0x9A, 0x3B, 0, 0, 0, 0,
            0xE8, 0x03, 0, 0, 0x23, 0x01, 0, 0, 0x56, 0x04, 0, 0, 1, 4, 'c', 'a', 'n', '0',
            0, 0, 0, 0, 0xF4, 0x03, 0, 0, 2, 2, 0, 0, 0, 0, 10, 10, 1, 1,
            1, 0x11, 0x11, 0x22, 0x33, 1,
        };
        assert_int_equal(fb_decode(unused, sizeof(unused), out, 2, &n, s), FB_EFORMAT);
    }
    free(s);
}

/* Time going back by 1 ns (unit 1 ns: not whole microseconds), a 29-bit id, an RTR, two
 * interfaces, a group of two lengths (mode 0: each frame's bytes in turn), nine fraction
 * digits and an 'R' direction. */
static void mixed_by_hand(void **state)
{
    static const uint8_t want[] = {
        'F', 'B', '1', 0, 3, 0, 0, 0, 2, 0, 0, 0,
        0x01, 0x94, 0x35, 0x77, 0, 0, 0, 0,         /* t0 = 2000000001 = 0x77359401 */
        1, 0, 0, 0,                                 /* unit 1 ns */
        0x10, 0xF1, 0xDA, 0x98,                     /* 0x18DAF110 | 0x80000000 */
        0xDF, 0x07, 0, 0,                           /* 0x7DF */
        2, 5, 'v', 'c', 'a', 'n', '1', 4, 'c', 'a', 'n', '0',
        0, 1, 0,                                    /* iface column */
        0, 1, 0,                                    /* index column */
        0x01, 0x06,                                 /* -1 -> zigzag 1, +3 -> zigzag 6 */
        0, 1, 0,                                    /* flags: RTR */
        3, 8, 1,                                    /* lengths (RTR: the requested 8) */
        0, 0, 0,                                    /* raw dlc */
        3, 0, 0,                                    /* format: 9 digits | 'R' */
        10, 10, 10, 1, 1, 1,                        /* seconds' digits, spaces */
        0, 0xAA, 0xBB, 0xCC, 0xDD,                  /* id 0: mode 0, 3 bytes then 1 */
        1,                                          /* id 1: mode 1, RTR: no bytes */
    };
    fb_frame in[3] = {frame(2000000001, "vcan1", 0x18DAF110, 1, "AABBCC"),
                      frame(2000000000, "can0", 0x7DF, 0, NULL),
                      frame(2000000003, "vcan1", 0x18DAF110, 1, "DD")}, out[3];
    uint8_t buf[512];
    uint32_t *s = scratch(3);
    size_t len, n;
    (void)state;
    in[0].frac9 = 1;
    in[0].direction = 'R';
    in[1].f.rtr = 1;
    in[1].f.len = 8;
    assert_int_equal(fb_encode(in, 3, buf, sizeof(buf), &len, s), FB_OK);
    check_bytes(buf, len, want, sizeof(want));
    assert_int_equal(fb_decode(buf, len, out, 3, &n, s), FB_OK);
    assert_int_equal(n, 3);
    for (int i = 0; i < 3; i++) {
        assert_true(out[i].t_ns == in[i].t_ns);
        assert_string_equal(out[i].iface, in[i].iface);
        assert_memory_equal(&out[i].f, &in[i].f, sizeof(cd_frame));
        assert_int_equal(out[i].frac9, in[i].frac9);
        assert_int_equal(out[i].direction, in[i].direction);
    }
    free(s);
}

/* fb_peek: what a block holds without decoding it */
static void peek(void **state)
{
    fb_frame in[3] = {frame(5000, "can0", 0x100, 0, "01"), frame(6000, "can0", 0x200, 0, "02"),
                      frame(7000, "can0", 0x100, 0, "03")};
    uint8_t buf[512];
    const uint8_t *ids;
    uint32_t *s = scratch(3), n, k;
    int64_t t0;
    size_t len;
    (void)state;
    assert_int_equal(fb_encode(in, 3, buf, sizeof(buf), &len, s), FB_OK);
    assert_int_equal(fb_peek(buf, len, &n, &k, &t0, &ids), FB_OK);
    assert_int_equal(n, 3);
    assert_int_equal(k, 2);
    assert_true(t0 == 5000);
    assert_int_equal(ids[0] | ids[1] << 8, 0x100);
    assert_int_equal(ids[4] | ids[5] << 8, 0x200);
    free(s);
}

/* Every cut of a block, and every byte of it changed to each of a few values, is refused or
 * decodes to no more frames than room was given (total: no read past the input). */
static void damaged(void **state)
{
    fb_frame in[3] = {frame(2000000001, "vcan1", 0x18DAF110, 1, "AABBCC"),
                      frame(2000000000, "can0", 0x7DF, 0, "11"),
                      frame(2000000003, "vcan1", 0x18DAF110, 1, "DD")}, out[3];
    static const uint8_t vals[] = {0x00, 0x01, 0x02, 0x0F, 0x10, 0x40, 0x7F, 0x80, 0xFF};
    uint8_t buf[512], bad[512];
    uint32_t *s = scratch(3);
    size_t len, n;
    (void)state;
    assert_int_equal(fb_encode(in, 3, buf, sizeof(buf), &len, s), FB_OK);
    for (size_t cut = 0; cut < len; cut++)
        if (fb_decode(buf, cut, out, 3, &n, s) != FB_EFORMAT)
            fail_msg("a block cut at %zu of %zu bytes decoded", cut, len);
    /* one byte more than the block */
    memcpy(bad, buf, len);
    bad[len] = 0;
    assert_int_equal(fb_decode(bad, len + 1, out, 3, &n, s), FB_EFORMAT);
    for (size_t i = 0; i < len; i++)
        for (size_t v = 0; v < sizeof(vals); v++) {
            fb_status st;
            memcpy(bad, buf, len);
            bad[i] = vals[v];
            st = fb_decode(bad, len, out, 3, &n, s);
            assert_true(st == FB_OK || st == FB_EFORMAT || st == FB_ETOOMANY);
            if (st == FB_OK)
                assert_true(n <= 3);
        }
    /* named refusals: the magic, a unit other than 1 and 1000, no room for the frames */
    memcpy(bad, buf, len);
    bad[2] = '2';
    assert_int_equal(fb_decode(bad, len, out, 3, &n, s), FB_EFORMAT);
    memcpy(bad, buf, len);
    bad[20] = 10;
    assert_int_equal(fb_decode(bad, len, out, 3, &n, s), FB_EFORMAT);
    assert_int_equal(fb_decode(buf, len, out, 2, &n, s), FB_ETOOMANY);
    free(s);
}

/* The output buffer one byte short: FB_ESPACE, never a write past it; no frames, or too many
 * interfaces: FB_ETOOMANY. */
static void bounds(void **state)
{
    fb_frame in[17];
    uint8_t *buf = malloc(fb_encode_bound(17) + 1);
    uint32_t *s = scratch(17);
    size_t len, len2;
    (void)state;
    for (int i = 0; i < 17; i++) {
        char name[8];
        snprintf(name, sizeof(name), "can%d", i);
        in[i] = frame(1000 * i, name, 0x10u + (unsigned)i, 0, "0102030405060708");
    }
    assert_int_equal(fb_encode(in, 0, buf, 100, &len, s), FB_ETOOMANY);
    assert_int_equal(fb_encode(in, 17, buf, fb_encode_bound(17), &len, s), FB_ETOOMANY);
    assert_int_equal(fb_encode(in, 16, buf, fb_encode_bound(16), &len, s), FB_OK);
    assert_true(len <= fb_encode_bound(16));
    buf[len - 1] = 0xEE;
    assert_int_equal(fb_encode(in, 16, buf, len - 1, &len2, s), FB_ESPACE);
    assert_int_equal(buf[len - 1], 0xEE);
    free(buf);
    free(s);
}

/* The largest frames at the bound: 4,096 CAN FD frames of 64 bytes, every one another id
 * (the index column is then 2 bytes a frame), fit fb_encode_bound and come back. */
static void largest(void **state)
{
    const size_t n = 4096;
    fb_frame *in = calloc(n, sizeof(*in)), *out = calloc(n, sizeof(*out));
    size_t cap = fb_encode_bound(n), len, m;
    uint8_t *buf = malloc(cap);
    uint32_t *s = scratch(n);
    (void)state;
    for (size_t i = 0; i < n; i++) {
        in[i].t_ns = (int64_t)(i * 7919u) * 1000003; /* neither whole microseconds nor ordered */
        if (i % 3 == 1)
            in[i].t_ns = -in[i].t_ns;
        snprintf(in[i].iface, sizeof(in[i].iface), "%s", "sixteen-chars-ab");
        in[i].f.id = (uint32_t)i * 131u & 0x1FFFFFFFu;
        in[i].f.extended = 1;
        in[i].f.fd = 1;
        in[i].f.fd_flags = CD_FD_BRS | CD_FD_ESI;
        in[i].f.len = 64;
        for (int b = 0; b < 64; b++)
            in[i].f.data[b] = (uint8_t)(i * 31u + (unsigned)b * 17u);
    }
    assert_int_equal(fb_encode(in, n, buf, cap, &len, s), FB_OK);
    assert_int_equal(fb_decode(buf, len, out, n, &m, s), FB_OK);
    assert_int_equal(m, n);
    for (size_t i = 0; i < n; i++) {
        assert_true(out[i].t_ns == in[i].t_ns);
        assert_memory_equal(&out[i].f, &in[i].f, sizeof(cd_frame));
    }
    free(in);
    free(out);
    free(buf);
    free(s);
}

/* Lines of candump -l and their variants come back byte for byte through a block: the
 * format columns (digits, direction, spaces, "_X" DLC) are what makes that so. */
static void lines_back(void **state)
{
    static const char *lines[] = {
        "(1398128223.803317) can0 166#D0320009",
        "(1398128223.803317) can0 18FF10EF#6E0E85FFC4094100 R",
        "(1398128223.803318) can0 123##1AABBCCDD",
        "(1398128223.803319) vcan0 7DF#R",
        "(1398128223.803319) vcan0 7DF#R3",
        "(0000000001.000000) can1 20000088#0000080000000000",
        "(12.000000001)  can0 001#11 T",
        "(1398128223.803300) can0 123#0011223344556677_C",
        "(1398128223.000000) can0 5A1#",
    };
    const size_t n = sizeof(lines) / sizeof(lines[0]);
    fb_frame in[16], out[16];
    uint8_t buf[4096];
    uint32_t *s = scratch(n);
    size_t len, m;
    (void)state;
    for (size_t i = 0; i < n; i++) {
        cd_line l;
        if (cd_parse_line(lines[i], strlen(lines[i]), &l) != CD_OK)
            fail_msg("%s: not parsed", lines[i]);
        memset(&in[i], 0, sizeof(in[i]));
        in[i].t_ns = cd_time_ns(&l);
        memcpy(in[i].iface, l.iface, sizeof(in[i].iface));
        in[i].f = l.frame;
        in[i].frac9 = l.frac_digits == 9;
        in[i].direction = l.direction;
        in[i].sec_digits = l.sec_digits;
        in[i].iface_spaces = l.iface_spaces;
    }
    assert_int_equal(fb_encode(in, n, buf, sizeof(buf), &len, s), FB_OK);
    assert_int_equal(fb_decode(buf, len, out, n, &m, s), FB_OK);
    for (size_t i = 0; i < n; i++) {
        cd_line l;
        char text[256];
        fb_line(&out[i], &l);
        assert_true(cd_format_line(&l, text, sizeof(text)) > 0);
        assert_string_equal(text, lines[i]);
    }
    free(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(two_frames_by_hand), cmocka_unit_test(mixed_by_hand),
        cmocka_unit_test(peek),               cmocka_unit_test(damaged),
        cmocka_unit_test(bounds),             cmocka_unit_test(largest),
        cmocka_unit_test(lines_back),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
