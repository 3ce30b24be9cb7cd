/* test_output: the one JSON writer (formats/output.c). Expected texts are written out by hand
 * from RFC 8259 (escapes, null for what is not a number) and RFC 3629 (which byte sequences
 * are UTF-8); each case is one a plausible slip in the writer gets wrong. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "output.h"

static void numbers_not_finite_are_null(void **state)
{
    char buf[256];
    struct jbuf b;
    (void)state;
    jb_init(&b, buf, sizeof(buf));
    jb_begin(&b, NULL);
    jb_num(&b, "a", NAN, 2);
    jb_num(&b, "b", INFINITY, 3);
    jb_num(&b, "c", -INFINITY, -1);
    jb_num(&b, "d", 1.005, 2);   /* %.2f of 1.005 (a double just below): 1.00 */
    jb_num(&b, "e", -0.0, 1);    /* no "-0.0" */
    jb_num(&b, "f", 1234567.0, -1);
    jb_int(&b, "g", -9007199254740993LL);
    jb_end(&b);
    assert_true(jb_ok(&b));
    assert_string_equal(buf, "{\"a\": null, \"b\": null, \"c\": null, \"d\": 1.00, \"e\": 0.0, "
                             "\"f\": 1.23457e+06, \"g\": -9007199254740993}");
}

static void nesting_and_separators(void **state)
{
    char buf[256];
    struct jbuf b;
    (void)state;
    jb_init(&b, buf, sizeof(buf));
    jb_begin(&b, NULL);
    jb_begin(&b, "o");
    jb_end(&b);                  /* an empty object: no stray comma */
    jb_abegin(&b, "a");
    jb_int(&b, NULL, 1);
    jb_str(&b, NULL, NULL);
    jb_bool(&b, NULL, 0);
    jb_begin(&b, NULL);
    jb_null(&b, "n");
    jb_end(&b);
    jb_aend(&b);
    jb_raw(&b, "r", "{\"x\": 1}");
    jb_members(&b, "\"m\": 2, \"k\": 3");
    jb_members(&b, "");
    jb_end(&b);
    assert_true(jb_ok(&b));
    assert_string_equal(buf, "{\"o\": {}, \"a\": [1, null, false, {\"n\": null}], \"r\": {\"x\": 1}, "
                             "\"m\": 2, \"k\": 3}");
}

static void members_without_braces(void **state)
{
    char buf[64];
    struct jbuf b;
    (void)state;
    jb_init(&b, buf, sizeof(buf)); /* members for another object (the summary's extra) */
    jb_num(&b, "gps_offset_s", 2.5, 2);
    jb_int(&b, "parse_errors", 0);
    assert_string_equal(buf, "\"gps_offset_s\": 2.50, \"parse_errors\": 0");
}

/* Escapes of RFC 8259 section 7, and U+FFFD for every byte that is not UTF-8 (RFC 3629
 * section 4's syntax): a lone continuation, a truncated sequence, an overlong NUL, a
 * surrogate, a code point past U+10FFFF, 0xFF. */
static void strings_escaped_and_utf8(void **state)
{
    static const struct {
        const char *in, *out;
    } cases[] = {
        {"a\"b\\c", "\"a\\\"b\\\\c\""},
        {"\n\t\x01\x1b\x7f", "\"\\u000a\\u0009\\u0001\\u001b\\u007f\""},
        {"caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x97", "\"caf\xc3\xa9 \xe2\x82\xac \xf0\x9f\x9a\x97\""},
        {"\x80", "\"\\ufffd\""},
        {"a\xc3", "\"a\\ufffd\""},
        {"\xc0\x80", "\"\\ufffd\\ufffd\""},
        {"\xe0\x80\xaf", "\"\\ufffd\\ufffd\\ufffd\""},
        {"\xed\xa0\x80", "\"\\ufffd\\ufffd\\ufffd\""},
        {"\xf4\x90\x80\x80", "\"\\ufffd\\ufffd\\ufffd\\ufffd\""},
        {"\xf4\x8f\xbf\xbf", "\"\xf4\x8f\xbf\xbf\""}, /* U+10FFFF itself is valid */
        {"x\xffy", "\"x\\ufffdy\""},
    };
    (void)state;
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        char buf[128];
        struct jbuf b;
        jb_init(&b, buf, sizeof(buf));
        jb_str(&b, NULL, cases[i].in);
        if (strcmp(buf, cases[i].out) != 0) {
            print_error("case %zu: %s, expected %s\n", i, buf, cases[i].out);
            fail();
        }
        /* the FILE writer and the escape into a buffer say the same */
        {
            char fb[128], eb[128];
            FILE *f = fmemopen(fb, sizeof(fb), "w");
            out_json_str(f, cases[i].in);
            fclose(f);
            assert_string_equal(fb, cases[i].out);
            snprintf(fb, sizeof(fb), "\"%s\"", out_json_escape(eb, sizeof(eb), cases[i].in));
            assert_string_equal(fb, cases[i].out);
        }
    }
}

static void utf8_validity(void **state)
{
    size_t at = 99;
    (void)state;
    assert_true(out_utf8_valid("plain", 5, &at));
    assert_true(out_utf8_valid("\xc3\xa9", 2, NULL));
    assert_false(out_utf8_valid("ab\xc3", 3, &at));
    assert_int_equal(at, 2);
    assert_false(out_utf8_valid("a\xed\xbf\xbf", 4, &at)); /* a surrogate */
    assert_int_equal(at, 1);
    assert_false(out_utf8_valid("\xe0\x9f\xbf", 3, &at)); /* overlong U+07FF */
    assert_int_equal(at, 0);
}

/* A text that does not fit is said (jb_ok 0), still NUL-terminated inside the buffer. */
static void cut_is_said(void **state)
{
    char buf[12];
    struct jbuf b;
    (void)state;
    memset(buf, 'x', sizeof(buf));
    jb_init(&b, buf, sizeof(buf));
    jb_begin(&b, NULL);
    jb_str(&b, "key", "a long value");
    jb_end(&b);
    assert_false(jb_ok(&b));
    assert_int_equal(strlen(buf), sizeof(buf) - 1);
    jb_init(&b, buf, sizeof(buf));
    jb_begin(&b, NULL);
    jb_int(&b, "k", 1);
    jb_end(&b);
    assert_true(jb_ok(&b)); /* 10 bytes and the NUL: exactly fits */
    assert_string_equal(buf, "{\"k\": 1}");
}

/* Terminals: C0, DEL, C1 (U+0080..U+009F, where ESC-like CSI lives) and bad bytes become '?';
 * other UTF-8 stays. */
static void text_for_terminals(void **state)
{
    char buf[64];
    (void)state;
    assert_string_equal(out_text_safe(buf, sizeof(buf), "a\x1b[2Jb\x07"), "a?[2Jb?");
    assert_string_equal(out_text_safe(buf, sizeof(buf), "\xc2\x9b" "31m\xc2\xa0\xc3\xa9"),
                        "?31m\xc2\xa0\xc3\xa9");
    assert_string_equal(out_text_safe(buf, sizeof(buf), "x\xff\x7fy"), "x??y");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(numbers_not_finite_are_null),
        cmocka_unit_test(nesting_and_separators),
        cmocka_unit_test(members_without_braces),
        cmocka_unit_test(strings_escaped_and_utf8),
        cmocka_unit_test(utf8_validity),
        cmocka_unit_test(cut_is_said),
        cmocka_unit_test(text_for_terminals),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
