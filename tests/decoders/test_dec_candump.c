/* test_dec_candump: candump log grammar, round trip over ICSim's real capture. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "candump.h"
#include "json_mini.h"

static void test_icsim_round_trip(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/candump/icsim-sample-can.log", &len);
    assert_non_null(text);
    size_t lines = 0;
    char *save = NULL;
    for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
        cd_line cl;
        if (cd_parse_line(l, strlen(l), &cl) != CD_OK)
            fail_msg("line %zu does not parse: %s", lines + 1, l);
        char out[256];
        int n = cd_format_line(&cl, out, sizeof out);
        assert_true(n > 0);
        if (strcmp(out, l) != 0)
            fail_msg("line %zu: '%s' formats as '%s'", lines + 1, l, out);
        lines++;
    }
    free(text);
    printf("icsim round trip: %zu/6158 lines\n", lines);
    assert_int_equal(lines, 6158);
}

static void ok_line(const char *l)
{
    cd_line cl;
    if (cd_parse_line(l, strlen(l), &cl) != CD_OK)
        fail_msg("does not parse: %s", l);
    char out[300];
    assert_true(cd_format_line(&cl, out, sizeof out) > 0);
    if (strcmp(out, l) != 0)
        fail_msg("'%s' formats as '%s'", l, out);
}

static void bad_line(const char *l)
{
    cd_line cl;
    if (cd_parse_line(l, strlen(l), &cl) != CD_ESYNTAX)
        fail_msg("accepted: %s", l);
}

static void test_grammar(void **state)
{
    (void)state;
    ok_line("(1398128223.803317) can0 166#D0320009");
    ok_line("(0000000001.000000)   vcan0 12345678#");
    ok_line("(1594172462.968006) vcan0 0C8#F000000000000000 T");
    ok_line("(1594172463.968006) vcan0 0C8#F000000000000000 R");
    ok_line("(1600000000.123456789) can1 7DF#R");
    ok_line("(1600000000.123456) can1 7DF#R3");
    ok_line("(1600000000.123456) can1 123##1" "00112233445566778899AABBCCDDEEFF");
    ok_line("(1600000000.123456) can1 123##3");
    ok_line("(1600000000.123456) can1 20000080#0000000000000000");
    ok_line("(1600000000.123456) can1 123#1122334455667788_E");

    cd_line cl;
    assert_int_equal(cd_parse_line("(1.000001) can0 123#11.22.33\r\n", strlen("(1.000001) can0 123#11.22.33\r\n"), &cl), CD_OK);
    assert_int_equal(cl.frame.len, 3);
    assert_int_equal(cl.frame.data[2], 0x33);
    assert_int_equal(cd_parse_line("(1.000001) can0 18ff10ef#aa", strlen("(1.000001) can0 18ff10ef#aa"), &cl), CD_OK);
    assert_true(cl.frame.extended);
    assert_int_equal(cl.frame.id, 0x18FF10EF);
    assert_int_equal(cl.frame.data[0], 0xAA);
    assert_true(cd_time_s(&cl) > 1.0000009 && cd_time_s(&cl) < 1.0000011);
    assert_int_equal(cd_time_ns(&cl), 1000001000);
    assert_int_equal(cd_parse_line("(1.000001) can0 20000004#0000000000000000", strlen("(1.000001) can0 20000004#0000000000000000"), &cl), CD_OK);
    assert_true(cl.frame.error);
    assert_int_equal(cl.frame.id, 4);

    assert_int_equal(cd_parse_line("", strlen(""), &cl), CD_SKIP);
    assert_int_equal(cd_parse_line("# comment", strlen("# comment"), &cl), CD_SKIP);
    assert_int_equal(cd_parse_line("  \r\n", strlen("  \r\n"), &cl), CD_SKIP);

    bad_line("(1.000001) can0 1234#11");         /* 4-digit id */
    bad_line("(1.000001) can0 800#11");          /* over 11 bits */
    bad_line("(1.000001) can0 123#112");         /* odd digit */
    bad_line("(1.000001) can0 123#112233445566778899"); /* 9 bytes */
    bad_line("(1.000001) can0 123##1112233445566778899"); /* FD length 9 */
    bad_line("(1.000001) can0 123##4");          /* bad FD flags */
    bad_line("(1.00001) can0 123#11");           /* 5 fraction digits */
    bad_line("(1.000001)can0 123#11");           /* no space */
    bad_line("(1.000001) can0 123#11 X");        /* bad direction */
    bad_line("(1.000001) can0 123#R9");
    bad_line("(1.000001) can0 123#11_E");        /* raw DLC needs 8 bytes */
    bad_line("(1.000001) can0");
    bad_line("1.000001 can0 123#11");
    bad_line("(1.000001) can0 5FFFFFFF#11");
}

static void test_format_space(void **state)
{
    (void)state;
    cd_line cl;
    assert_int_equal(cd_parse_line("(1398128223.803317) can0 166#D0320009", strlen("(1398128223.803317) can0 166#D0320009"), &cl), CD_OK);
    char small[10];
    assert_int_equal(cd_format_line(&cl, small, sizeof small), -1);
    assert_int_equal(small[9], '\0');
    char f[32];
    assert_int_equal(cd_format_frame(&cl.frame, f, sizeof f), 12);
    assert_string_equal(f, "166#D0320009");
}

static void test_kelly_log(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/dbc/kelly/sample.log", &len);
    assert_non_null(text);
    size_t ok = 0;
    char *save = NULL;
    for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
        cd_line cl;
        cd_status st = cd_parse_line(l, strlen(l), &cl);
        assert_true(st == CD_OK || st == CD_SKIP);
        ok += st == CD_OK;
    }
    free(text);
    assert_int_equal(ok, 26);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_icsim_round_trip),
        cmocka_unit_test(test_grammar),
        cmocka_unit_test(test_format_space),
        cmocka_unit_test(test_kelly_log),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
