/* test_ingest_empty_fix: one RMC sentence with status A and empty fields (and one MWV with
 * status A and no speed) in the bundled drive: each is counted as a bad line with its file and
 * line, nothing of it reaches a series, and the GPS clock offset is still found by the
 * cross-correlation (issue 15: such a sentence put a NaN into the speed series and the
 * correlation came out as -2). The bundle is data/sample/beetle-drive, whose bundle.ini
 * states the truth: the GPS logger's clock runs +2.50 s from the CAN logger's. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <cmocka.h>

#include "check.h"

#include "ingest.h"
#include "store.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "emptyfix");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

/* Copies src to dst, with extra written before line insert_at (1-based; 0: none). */
static void copy(const char *src, const char *dst, long insert_at, const char *extra)
{
    FILE *in = fopen(src, "r"), *out = fopen(dst, "w");
    char line[512];
    long n = 0;
    assert_non_null(in);
    assert_non_null(out);
    while (fgets(line, sizeof(line), in)) {
        if (++n == insert_at)
            fputs(extra, out);
        fputs(line, out);
    }
    fclose(in);
    assert_int_equal(fclose(out), 0);
}

static void empty_fix_is_a_bad_line(void **state)
{
    char src[512], dst[512], err[512];
    struct store *st;
    struct store_opts so = {dst, 0, 0, 0};
    struct ingest_opts io;
    struct ingest_summary sum;
    (void)state;
    static const char *const files[] = {"can.log", "bundle.ini"};
    snprintf(dst, sizeof(dst), "%s/b", dir);
    assert_int_equal(mkdir(dst, 0700), 0);
    for (int i = 0; i < 2; i++) {
        snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/%s", SOURCE_DIR, files[i]);
        snprintf(dst, sizeof(dst), "%s/b/%s", dir, files[i]);
        copy(src, dst, 0, NULL);
    }
    /* between two good fixes, at 19.7 m/s: the checksums from python3 (XOR of the bytes
     * between '$' and '*'), "GPRMC,221639.90,A,,,,,,,141123,,,A" -> 65 and
     * "WIMWV,330.0,T,,M,A" -> 08 */
    snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/gps.nmea", SOURCE_DIR);
    snprintf(dst, sizeof(dst), "%s/b/gps.nmea", dir);
    copy(src, dst, 2000, "(1700000202.430000) $GPRMC,221639.90,A,,,,,,,141123,,,A*65\n");
    snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/wind.nmea", SOURCE_DIR);
    snprintf(dst, sizeof(dst), "%s/b/wind.nmea", dir);
    copy(src, dst, 300, "(1700000300.800000) $WIMWV,330.0,T,,M,A*08\n");

    snprintf(dst, sizeof(dst), "%s/a.db", dir);
    if (store_open(&st, &so, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    memset(&io, 0, sizeof(io));
    snprintf(src, sizeof(src), "%s/b", dir);
    io.bundle = src;
    io.grid_hz = 10.0;
    if (ingest_bundle(st, &io, &sum, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    store_close(st);
    printf("offset %.3f s, correlation %.4f; %ld bad lines, the first: %s\n", sum.gps_offset_s,
           sum.gps_offset_corr, sum.parse_errors, sum.first_error);
    assert_true(sum.gps_offset_estimated);
    assert_false(sum.gps_offset_rejected);
    assert_true(sum.gps_offset_corr >= 0.7);
    assert_true(fabs(sum.gps_offset_s - 2.5) <= 0.1);
    assert_int_equal(sum.parse_errors, 2);
    assert_int_equal(sum.gps_fixes, 6001); /* the bundle's 6001 good RMC fixes, not 6002 */
    snprintf(dst, sizeof(dst), "%s/b/gps.nmea:2000: a fix marked valid with empty fields", dir);
    assert_string_equal(sum.first_error, dst);
}

/* The GPS logger 30 s further off (+32.5 s in all): beyond the +-30 s search, whose best is
 * then at its edge, however well it correlates. Not trusted: the offset is 0 and said so. */
static void offset_beyond_the_search_not_trusted(void **state)
{
    char src[512], dst[512], line[512], err[512];
    struct store *st;
    struct store_opts so = {dst, 0, 0, 0};
    struct ingest_opts io;
    struct ingest_summary sum;
    FILE *in, *out;
    (void)state;
    snprintf(dst, sizeof(dst), "%s/far", dir);
    assert_int_equal(mkdir(dst, 0700), 0);
    snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/can.log", SOURCE_DIR);
    snprintf(dst, sizeof(dst), "%s/far/can.log", dir);
    copy(src, dst, 0, NULL);
    snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/gps.nmea", SOURCE_DIR);
    snprintf(dst, sizeof(dst), "%s/far/gps.nmea", dir);
    in = fopen(src, "r");
    out = fopen(dst, "w");
    assert_non_null(in);
    assert_non_null(out);
    while (fgets(line, sizeof(line), in)) { /* "(1700000002.530000) $GP..." + 30 s */
        char *close = strchr(line, ')');
        assert_true(line[0] == '(' && close);
        fprintf(out, "(%.6f%s", strtod(line + 1, NULL) + 30.0, close);
    }
    fclose(in);
    assert_int_equal(fclose(out), 0);
    snprintf(dst, sizeof(dst), "%s/far.db", dir);
    if (store_open(&st, &so, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    memset(&io, 0, sizeof(io));
    snprintf(src, sizeof(src), "%s/far", dir);
    io.bundle = src;
    io.grid_hz = 10.0;
    io.vehicle = "vw-beetle";
    if (ingest_bundle(st, &io, &sum, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    store_close(st);
    printf("offset %.3f s, correlation %.4f, rejected %d\n", sum.gps_offset_s,
           sum.gps_offset_corr, sum.gps_offset_rejected);
    assert_true(sum.gps_offset_estimated);
    assert_true(sum.gps_offset_rejected);
    assert_near(sum.gps_offset_s, 0.0, 0.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(empty_fix_is_a_bad_line),
        cmocka_unit_test(offset_beyond_the_search_not_trusted),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
