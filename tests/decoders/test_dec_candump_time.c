/* test_dec_candump_time: receive times are refused at or above CD_MAX_SEC (2^32 s), where a
 * double no longer keeps microseconds; below it every microsecond survives cd_time_s. (19
 * digits of seconds were accepted, and the ingest's grid, a double stepped by 1 s, stopped
 * advancing at 2^53: evtelem ingest spun forever.) */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "candump.h"

static cd_status parse(const char *s, cd_line *l)
{
    return cd_parse_line(s, strlen(s), l);
}

static void bound(void **state)
{
    static const char *too_big[] = {
        "(4294967296.000000) can0 123#11",         /* 2^32 */
        "(4294967296.000000000) can0 123#11",
        "(9999999999.999999) can0 123#11",
        "(1000000000000000000.000000) can0 123#11", /* 19 digits */
        "(9999999999999999999.000000) can0 123#11",
        "(9007199254740992.000000) can0 123#11",    /* 2^53 */
    };
    cd_line l;
    char out[64];
    (void)state;
    for (size_t i = 0; i < sizeof(too_big) / sizeof(too_big[0]); i++)
        if (parse(too_big[i], &l) != CD_ESYNTAX)
            fail_msg("%s: accepted", too_big[i]);
    assert_int_equal(parse("(4294967295.999999) can0 123#11", &l), CD_OK);
    assert_int_equal(l.sec, 4294967295u);
    /* the last microsecond below the bound is a distinct double, within half a microsecond */
    assert_true(fabs(cd_time_s(&l) - 4294967295.999999) < 0.5e-6);
    assert_true(cd_time_s(&l) < 4294967296.0);
    assert_int_equal(cd_time_ns(&l), INT64_C(4294967295999999000));
    /* leading zeros are digits, not value: 19 of them still parse and print back */
    assert_int_equal(parse("(0000000001700000000.000001) can0 123#11", &l), CD_OK);
    assert_int_equal(l.sec, 1700000000u);
    assert_int_equal(cd_format_line(&l, out, sizeof(out)), 40);
    assert_string_equal(out, "(0000000001700000000.000001) can0 123#11");
}

/* Every microsecond of a second near the bound comes back from the double. */
static void microseconds_survive(void **state)
{
    char s[64];
    cd_line l;
    (void)state;
    for (unsigned us = 0; us < 1000000; us += 997) {
        snprintf(s, sizeof(s), "(4294967290.%06u) can0 123#11", us);
        assert_int_equal(parse(s, &l), CD_OK);
        assert_int_equal((unsigned)llround((cd_time_s(&l) - 4294967290.0) * 1e6), us);
    }
}

/* Nine fraction digits are nanoseconds, six microseconds; a raw DLC is 9..F (8 is a plain
 * 8-byte frame and is written without one). */
static void fraction_digits_and_raw_dlc(void **state)
{
    cd_line l;
    (void)state;
    assert_int_equal(parse("(1600000000.123456789) can1 7DF#R", &l), CD_OK);
    assert_int_equal(cd_time_ns(&l), INT64_C(1600000000123456789));
    assert_true(fabs(cd_time_s(&l) - 1600000000.123456789) < 1e-6);
    assert_int_equal(parse("(1600000000.123456) can1 7DF#R", &l), CD_OK);
    assert_int_equal(cd_time_ns(&l), INT64_C(1600000000123456000));
    assert_true(fabs(cd_time_s(&l) - 1600000000.123456) < 1e-6);
    assert_int_equal(parse("(1.000001) can0 123#1122334455667788_9", &l), CD_OK);
    assert_int_equal(l.frame.raw_dlc, 9);
    assert_int_equal(parse("(1.000001) can0 123#1122334455667788_8", &l), CD_ESYNTAX);
    assert_int_equal(parse("(1.000001) can0 123#1122334455667788_0", &l), CD_ESYNTAX);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(bound),
        cmocka_unit_test(microseconds_survive),
        cmocka_unit_test(fraction_digits_and_raw_dlc),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
