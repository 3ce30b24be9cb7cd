/* test_feed: the built-in DBC and map (decoders/dbc/netgain.dbc, netgain.map) turn a frame
 * written here into the pipeline's channels, each value worked by hand from the DBC's layout:
 * NETGAIN_STATUS (29-bit 18FF10EF) has PackVoltage in bytes 0-1 (Intel, 0.1 V) and
 * PackCurrent in bytes 2-3 (Intel, signed, 0.1 A). Bytes 10 0E FA 00: 0x0E10 = 3600, 360.0 V;
 * 0x00FA = 250, 25.0 A. Each to its own channel (power is their product either way: only the
 * channels tell a swap). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "feed.h"

struct got {
    double v[PIPE_COUNT];
    int n[PIPE_COUNT];
};

static void push(void *ctx, enum pipe_ch ch, double t_s, double value)
{
    struct got *g = ctx;
    (void)t_s;
    g->v[ch] = value;
    g->n[ch]++;
}

static void pack_voltage_and_current(void **state)
{
    struct feed f;
    struct got g;
    cd_frame fr;
    char err[256], why[256];
    (void)state;
    if (feed_open(&f, NULL, NULL, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    memset(&g, 0, sizeof(g));
    memset(&fr, 0, sizeof(fr));
    fr.id = 0x18FF10EF;
    fr.extended = true;
    fr.len = 8;
    fr.data[0] = 0x10;
    fr.data[1] = 0x0E;
    fr.data[2] = 0xFA;
    fr.data[3] = 0x00;
    why[0] = 0;
    if (feed_frame(&f, &fr, 1.0, push, &g, NULL, NULL, why, sizeof(why)) != 1)
        fail_msg("not decoded: %s", why);
    assert_int_equal(g.n[PIPE_PACK_V], 1);
    assert_int_equal(g.n[PIPE_PACK_A], 1);
    assert_near(g.v[PIPE_PACK_V], 360.0, 1e-9);
    assert_near(g.v[PIPE_PACK_A], 25.0, 1e-9);
    feed_close(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(pack_voltage_and_current),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
