/* test_dec_isotp_long: an ISO-TP message longer than 255 bytes, built by hand (ISO 15765-2):
 * the first frame's 12-bit length 0x123 = 291 (PCI 0x11, then 0x23), 6 bytes in it, then 41
 * consecutive frames of 7 bytes whose sequence number runs 1..15, 0, 1, ... The message is
 * complete exactly at the 41st, with every byte in place. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "isotp.h"

static void length_over_255(void **state)
{
    static isotp_rx rx;
    uint8_t f[8];
    isotp_msg m;
    size_t sent = 0;
    (void)state;
    isotp_rx_init(&rx, 0);
    f[0] = 0x11; /* first frame, length bits 11..8 = 1 */
    f[1] = 0x23; /* length bits 7..0 */
    for (int i = 0; i < 6; i++)
        f[2 + i] = (uint8_t)sent++;
    assert_int_equal(isotp_rx_frame(&rx, 0x7E8, false, f, 8, 0, &m), ISOTP_NONE);
    for (int k = 1; k <= 41; k++) {
        isotp_status st;
        f[0] = (uint8_t)(0x20 | (k & 0x0F));
        for (int i = 0; i < 7; i++)
            f[1 + i] = (uint8_t)(sent < 291 ? sent++ : 0xAA); /* padding after the end */
        st = isotp_rx_frame(&rx, 0x7E8, false, f, 8, k * 1000000LL, &m);
        assert_int_equal(st, k < 41 ? ISOTP_NONE : ISOTP_DONE);
    }
    assert_int_equal(sent, 291);
    assert_int_equal(m.len, 291);
    assert_int_equal(m.id, 0x7E8);
    for (size_t i = 0; i < 291; i++)
        assert_int_equal(m.data[i], (uint8_t)i);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(length_over_255),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
