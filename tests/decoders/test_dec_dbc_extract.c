/* test_dec_dbc_extract: dbc_extract() on signals made by hand (the public struct), by hand:
 * what dbc_load never makes (0 bits, no bytes needed, no payload) is refused rather than read
 * out of bounds or shifted by -1 (static analysis found those paths); bits by hand otherwise. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "dbc.h"

static void hand_made_signals(void **state)
{
    static const uint8_t data[8] = {0xA5, 0x3C, 0, 0, 0, 0, 0, 0x81};
    dbc_signal s;
    uint64_t bits = 7;
    (void)state;
    memset(&s, 0, sizeof(s));
    /* 0 bits, 0 bytes: refused */
    assert_false(dbc_extract(&s, data, 8, &bits));
    /* 8 bits but need_bytes 0 (not set): refused */
    s.length_bits = 8;
    s.little_endian = true;
    assert_false(dbc_extract(&s, data, 8, &bits));
    /* a proper little-endian byte 1: 0x3C; with no payload: refused */
    s.start_bit = 8;
    s.need_bytes = 2;
    assert_true(dbc_extract(&s, data, 8, &bits));
    assert_int_equal(bits, 0x3C);
    assert_false(dbc_extract(&s, NULL, 0, &bits));
    assert_false(dbc_extract(&s, data, 1, &bits));
    /* 12 bits little-endian from bit 4: 0x3C << 4 | 0xA5 >> 4 = 0x3CA */
    s.start_bit = 4;
    s.length_bits = 12;
    assert_true(dbc_extract(&s, data, 8, &bits));
    assert_int_equal(bits, 0x3CA);
    /* big-endian (Motorola) 16 bits from bit 7 of byte 0: 0xA53C */
    s.little_endian = false;
    s.start_bit = 7;
    s.length_bits = 16;
    assert_true(dbc_extract(&s, data, 8, &bits));
    assert_int_equal(bits, 0xA53C);
    /* the last byte's top bit: little-endian bit 63 */
    s.little_endian = true;
    s.start_bit = 63;
    s.length_bits = 1;
    s.need_bytes = 8;
    assert_true(dbc_extract(&s, data, 8, &bits));
    assert_int_equal(bits, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(hand_made_signals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
