/* test_export_comparison: `evtelem export --format comparison` (the thesis's comparison file,
 * ch. 5 section 3.2) against values worked by hand from rows written here: per second, speed in
 * mph, elevation, the distance by the trapezoid rule in miles, SOC, voltage, and current and
 * power with discharge negative (ch. 5 Figure 5's sign), energy. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "export.h"
#include "store.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "export");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

/* 10 s at 10 m/s, 360 V, 20 A out for 5 s, then 10 A back; one row a second. */
static void comparison_by_hand(void **state)
{
    char path[128], err[512], line[256];
    struct store *st;
    struct store_opts so = {path, 0, 0, 0};
    struct store_session ss = {NULL, "car", NULL, "test", NULL, NULL, 0, NAN};
    int64_t id;
    FILE *f;
    double energy = 0.0;
    int k = 0;
    (void)state;
    snprintf(path, sizeof(path), "%s/e.db", dir);
    if (store_open(&st, &so, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    assert_int_equal(store_session_begin(st, &ss, &id), 0);
    for (int i = 0; i < 10; i++) {
        double amps = i < 5 ? 20.0 : -10.0;
        struct store_sample x = {(int64_t)i * 1000000000, NAN, 10.0, NAN, NAN, 300.0, NAN, NAN,
                                 NAN, NAN, NAN, NAN, 360.0, amps, 0.36 * amps, 0.0, 80.0, NAN,
                                 NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN, NAN};
        energy += 0.36 * amps / 3600.0;
        x.energy_kwh = energy;
        assert_int_equal(store_add_sample(st, id, &x), 0);
    }
    assert_int_equal(store_session_end(st, id, 9000000000LL, NAN, NULL), 0);
    store_close(st);

    f = tmpfile();
    assert_non_null(f);
    if (export_session(path, id, EXPORT_COMPARISON, f, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    rewind(f);
    assert_non_null(fgets(line, sizeof(line), f)); /* # evtelem export: ... */
    assert_non_null(fgets(line, sizeof(line), f));
    assert_string_equal(line, "speed_mph\televation_m\tdistance_mi\tsoc_pct\tvoltage_v\t"
                              "current_a\tpower_kw\tenergy_kwh\n");
    energy = 0.0;
    while (fgets(line, sizeof(line), f)) {
        double c[8];
        double amps = k < 5 ? 20.0 : -10.0;
        assert_int_equal(sscanf(line, "%lf %lf %lf %lf %lf %lf %lf %lf", &c[0], &c[1], &c[2],
                                &c[3], &c[4], &c[5], &c[6], &c[7]),
                         8);
        energy += 0.36 * amps / 3600.0;
        assert_near(c[0], 10.0 / 0.44704, 0.0005);            /* 22.369 mph */
        assert_near(c[1], 300.0, 0.05);
        assert_near(c[2], 10.0 * k / 1609.344, 0.00005);      /* 10 m a second after the first */
        assert_near(c[3], 80.0, 0.005);
        assert_near(c[4], 360.0, 0.005);
        assert_near(c[5], -amps, 0.005);                      /* discharge negative */
        assert_near(c[6], -0.36 * amps, 0.0005);
        assert_near(c[7], energy, 0.00005);
        k++;
    }
    fclose(f);
    assert_int_equal(k, 10);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(comparison_by_hand),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
