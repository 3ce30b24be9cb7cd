/* test_pipeline_grade: the causal road grade (pipeline.c: the least-squares slope of elevation
 * over the last 150 m of travel, given once half of that has been travelled, with a point every
 * 2 m at most), by hand on a 5 % ramp at 10 m/s and 1 Hz, and the model's grade force on it.
 * The distance at row k is 10 (k + 1) m (the first row counts its own second), the elevation
 * 100 + 0.05 x. Rows 0-7 span under 75 m (80 m from row 8 on): grade 0 there, then exactly
 * 0.05, and the model climbs: m g sin(atan 0.05) more at the wheels. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "check.h"
#include "plain_car.h"

#include "pipeline.h"
#include "profile.h"
#include "store.h"

#define N 20

static const char *profile = PLAIN_CAR_MOTOR
                             PLAIN_CAR_BATTERY
                             "initial_soc_pct = 90\n";

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "grade");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

static void ramp_by_hand(void **state)
{
    static struct ev_vehicle v;
    struct store *st;
    char path[128], err[512];
    struct store_opts so = {path, 0, 0, 0};
    struct pipeline_opts po;
    struct pipeline *p;
    sqlite3 *db;
    sqlite3_stmt *s;
    int k = 0;
    (void)state;
    snprintf(path, sizeof(path), "%s/g.db", dir);
    if (profile_load_text(&v, profile, "test.ini", NULL, 0, err, sizeof(err)) != 0 ||
        store_open(&st, &so, err, sizeof(err)) != 0)
        fail_msg("%s", err);
    memset(&po, 0, sizeof(po));
    po.veh = &v;
    po.source = "test";
    po.grid_hz = 1.0;
    po.st = st;
    p = pipeline_create(&po, err, sizeof(err));
    assert_non_null(p);
    for (int i = 0; i < N; i++) {
        pipeline_push(p, PIPE_SPEED, i, 10.0);
        pipeline_push(p, PIPE_ALT, i, 100.0 + 0.05 * 10.0 * (i + 1));
    }
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        pipeline_end_channel(p, (enum pipe_ch)ch);
    assert_int_equal(pipeline_run(p, HUGE_VAL, N - 1), N);
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);

    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT s.grade, m.power_kw FROM samples s JOIN model m "
                                            "USING (session, mono_ns) ORDER BY mono_ns",
                                        -1, &s, NULL),
                     SQLITE_OK);
    while (sqlite3_step(s) == SQLITE_ROW) {
        double grade = sqlite3_column_double(s, 0), p_kw = sqlite3_column_double(s, 1);
        if (k < 8) {
            assert_near(grade, 0.0, 0.0);
        } else {
            /* cruising at 10 m/s: (drag + rolling + climbing) x 10 / (0.99^3 x 0.9) */
            double th = atan(0.05);
            double f = 0.5 * 1.225 * 0.6 * 100.0 + 0.01 * 1200.0 * 9.81 * cos(th) +
                       1200.0 * 9.81 * sin(th);
            assert_near(grade, 0.05, 1e-9);
            assert_near(p_kw, f * 10.0 / (0.99 * 0.99 * 0.99 * 0.9) / 1000.0, 1e-9);
        }
        k++;
    }
    sqlite3_finalize(s);
    sqlite3_close(db);
    assert_int_equal(k, N);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(ramp_by_hand),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
