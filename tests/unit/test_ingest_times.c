/* test_ingest_times: receive times at the edge. A bundle whose logs are stamped 10^17 s (19
 * digits fit the candump grammar) made `evtelem ingest` spin forever: its grid steps a double
 * by 1 s, which stops advancing at 2^53. Such lines are now bad lines with file:line, in the
 * CAN log and in an NMEA log's "(seconds)" prefix alike, and the ingest ends with a message.
 * Just below the bound (2^32 s) a drive ingests with every grid point. */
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
    return check_tmpdir_make(dir, sizeof(dir), "times");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

/* The first n lines of the sample drive's log, their "(seconds.frac)" prefix moved so that
 * 1700000000 becomes base (written as an integer number of seconds, frac kept). */
static void shifted(const char *name, const char *bundle, long n, const char *base_digits,
                    long long base_minus)
{
    char src[512], dst[512], line[512];
    FILE *in, *out;
    snprintf(src, sizeof(src), "%s/data/sample/beetle-drive/%s", SOURCE_DIR, name);
    snprintf(dst, sizeof(dst), "%s/%s", bundle, name);
    in = fopen(src, "r");
    out = fopen(dst, "w");
    assert_non_null(in);
    assert_non_null(out);
    for (long k = 0; k < n && fgets(line, sizeof(line), in); k++) {
        long long sec;
        char *dot = strchr(line, '.');
        assert_true(line[0] == '(' && dot);
        sec = strtoll(line + 1, NULL, 10) - 1700000000LL;
        /* base_digits then the offset from 1700000000, as a sum: base + sec */
        if (base_digits)
            fprintf(out, "(%s%06lld%s", base_digits, sec + base_minus, dot);
        else
            fprintf(out, "(%lld%s", 4294960000LL + sec, dot);
    }
    fclose(in);
    assert_int_equal(fclose(out), 0);
}

static int ingest(const char *bundle, struct ingest_summary *sum, char *err, size_t len)
{
    char db[512];
    struct store *st;
    struct store_opts so = {db, 0, 0, 0};
    struct ingest_opts io;
    int rc;
    snprintf(db, sizeof(db), "%s.db", bundle);
    if (store_open(&st, &so, err, len) != 0)
        fail_msg("%s", err);
    memset(&io, 0, sizeof(io));
    io.bundle = bundle;
    io.grid_hz = 10.0;
    rc = ingest_bundle(st, &io, sum, err, len);
    store_close(st);
    return rc;
}

/* 10^17 s: refused line by line, and the ingest says there is nothing to use. */
static void far_future_refused(void **state)
{
    char b[256], err[512], want[400];
    struct ingest_summary sum;
    (void)state;
    snprintf(b, sizeof(b), "%s/big", dir);
    assert_int_equal(mkdir(b, 0700), 0);
    /* "(100000000000" "000002.530000)": 10^17 + 2.53 s */
    shifted("can.log", b, 400, "100000000000", 100000);
    shifted("gps.nmea", b, 100, "100000000000", 100000);
    assert_int_equal(ingest(b, &sum, err, sizeof(err)), -1);
    printf("%s; %ld bad lines, the first: %s\n", err, sum.parse_errors, sum.first_error);
    assert_non_null(strstr(err, "no decodable CAN signals and no GPS fixes"));
    assert_int_equal(sum.parse_errors, 500);
    snprintf(want, sizeof(want), "%s/can.log:1: not a candump -l line", b);
    assert_string_equal(sum.first_error, want);
    /* the GPS log alone */
    snprintf(b, sizeof(b), "%s/big-gps", dir);
    assert_int_equal(mkdir(b, 0700), 0);
    shifted("gps.nmea", b, 100, "100000000000", 100000);
    assert_int_equal(ingest(b, &sum, err, sizeof(err)), -1);
    assert_int_equal(sum.parse_errors, 100);
    snprintf(want, sizeof(want), "%s/gps.nmea:1: bad receive time: not (seconds) below 2^32", b);
    assert_string_equal(sum.first_error, want);
}

/* Just below 2^32 s: 60 s of the drive, every 0.1 s grid point. */
static void near_the_bound_ingests(void **state)
{
    char b[256], err[512];
    struct ingest_summary sum;
    (void)state;
    snprintf(b, sizeof(b), "%s/edge", dir);
    assert_int_equal(mkdir(b, 0700), 0);
    shifted("can.log", b, 1200, NULL, 0); /* 20 frames a second: 60 s */
    shifted("gps.nmea", b, 600, NULL, 0); /* 10 lines a second: 60 s */
    if (ingest(b, &sum, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    printf("%ld samples over %.1f s, %ld bad lines\n", sum.samples, sum.duration_s, sum.parse_errors);
    assert_int_equal(sum.parse_errors, 0);
    assert_true(sum.duration_s > 55.0 && sum.duration_s < 65.0);
    assert_true(fabs((double)sum.samples - sum.duration_s * 10.0) <= 2.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(far_future_refused),
        cmocka_unit_test(near_the_bound_ingests),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
