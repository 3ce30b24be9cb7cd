/* test_jsonscan: the collector's payload check against RFC 8259 and what PostgreSQL's jsonb
 * refuses (\u0000, broken UTF-8), with the offsets of the errors counted by hand. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "jsonscan.h"

static int scan(const char *s, size_t *off, const char **why)
{
    return jsonscan_object(s, strlen(s), NULL, 0, off, why);
}

static void valid_objects(void **state)
{
    (void)state;
    static const char *ok[] = {
        "{}", " {} \n", "{\"a\": 1}", "{\"a\": -0.5e+3, \"b\": [1, 2, {\"c\": null}], \"d\": true}",
        "{\"s\": \"tab\\t quote\\\" slash\\/ u\\u00e9 pair\\ud83d\\ude00\"}",
        "{\"utf8\": \"\xc3\xa9 \xe2\x82\xac \xf0\x9f\x98\x80\"}", "{\"n\": 0, \"m\": -0, \"e\": 1E5}",
        "{\"clock\": {\"source\": \"gps\", \"quality\": \"gps\"}}",
    };
    size_t off;
    const char *why;
    for (size_t i = 0; i < sizeof(ok) / sizeof(ok[0]); i++) {
        if (scan(ok[i], &off, &why) != 0)
            print_error("%s: refused at %zu: %s\n", ok[i], off, why);
        assert_int_equal(scan(ok[i], &off, &why), 0);
    }
}

static void invalid_with_offsets(void **state)
{
    (void)state;
    static const struct {
        const char *s;
        size_t off;
    } bad[] = {
        {"", 0},                        /* not an object */
        {"[1]", 0},                     /* an array, not an object */
        {"not json", 0},
        {"{\"a\": 01}", 7},             /* a leading zero: the number ends at 0, then '1' */
        {"{\"a\": 1.}", 8},             /* no digit after the point */
        {"{\"a\": -}", 7},
        {"{\"a\": 1,}", 8},             /* a trailing comma: the next key is missing */
        {"{\"a\" 1}", 5},               /* no colon */
        {"{\"a\": tru}", 6},
        {"{\"a\": \"\\u0000\"}", 13},    /* jsonb cannot hold it: after the 4 hex digits */
        {"{\"a\": \"\\ud800x\"}", 13},   /* a lone high surrogate */
        {"{\"a\": \"\\udc00\"}", 13},    /* a lone low surrogate */
        {"{\"a\": \"\\q\"}", 9},         /* a bad escape */
        {"{\"a\": \"\xc3\"}", 7},        /* a UTF-8 sequence cut short */
        {"{\"a\": \"\xc0\xaf\"}", 7},    /* an overlong '/' */
        {"{\"a\": \"\xed\xa0\x80\"}", 7}, /* a surrogate in UTF-8 */
        {"{\"a\": \"x\ty\"}", 8},        /* a raw control character */
        {"{\"a\": \"open}", 12},         /* no closing quote: the end */
        {"{} x", 3},                    /* text after the object */
    };
    size_t off;
    const char *why;
    for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
        int rc = scan(bad[i].s, &off, &why);
        if (rc == 0 || off != bad[i].off)
            print_error("case %zu: rc %d at %zu (%s), expected the error at %zu\n", i, rc, off,
                        rc ? why : "-", bad[i].off);
        assert_int_not_equal(rc, 0);
        assert_int_equal(off, bad[i].off);
        assert_non_null(why);
    }
}

/* {"a": [[...]]} with k arrays: the object is depth 1, the arrays 2..k+1 */
static size_t deep(char *buf, int k)
{
    size_t n = (size_t)sprintf(buf, "{\"a\": ");
    for (int d = 0; d < k; d++)
        buf[n++] = '[';
    for (int d = 0; d < k; d++)
        buf[n++] = ']';
    buf[n++] = '}';
    return n;
}

static void nul_byte_and_depth(void **state)
{
    (void)state;
    char buf[128];
    size_t off, n;
    const char *why;
    /* a NUL inside a string: the payload is bytes, not a C string */
    assert_int_not_equal(jsonscan_object("{\"a\": \"x\0\"}", 11, NULL, 0, &off, &why), 0);
    assert_int_equal(off, 8);
    /* 32 levels are fine, 33 are not (the limit keeps a hostile payload off the stack) */
    n = deep(buf, JSONSCAN_DEPTH - 1);
    assert_int_equal(jsonscan_object(buf, n, NULL, 0, &off, &why), 0);
    n = deep(buf, JSONSCAN_DEPTH);
    assert_int_not_equal(jsonscan_object(buf, n, NULL, 0, &off, &why), 0);
    assert_string_equal(why, "nested too deeply");
    assert_int_equal(off, 6 + JSONSCAN_DEPTH - 1); /* the 33rd opening bracket */
}

static void top_level_keys(void **state)
{
    (void)state;
    const char *s = "{\"ts\": 1700000001.5, \"session\": 3, \"clock\": {\"seq\": 99}, "
                    "\"name\": \"seq\", \"seq\": 41}";
    struct jsonscan_key k[] = {{"seq", 0, 0}, {"session", 0, 0}, {"ts", 0, 0}, {"clock", 0, 0},
                               {"absent", 0, 0}};
    size_t off;
    const char *why;
    assert_int_equal(jsonscan_object(s, strlen(s), k, 5, &off, &why), 0);
    assert_int_equal(k[0].found, 1); /* the top-level seq, not clock.seq, not the string "seq" */
    assert_true(k[0].value == 41.0);
    assert_true(k[1].value == 3.0);
    assert_true(k[2].value == 1700000001.5);
    assert_int_equal(k[3].found, 2); /* present, not a number */
    assert_int_equal(k[4].found, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(valid_objects),
        cmocka_unit_test(invalid_with_offsets),
        cmocka_unit_test(nul_byte_and_depth),
        cmocka_unit_test(top_level_keys),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
