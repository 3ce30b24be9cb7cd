/* test_drive: the drive table (formats/drive.c) against hand calculations: units by column
 * name, irregular rows averaged into seconds (headings as vectors), short silences bridged and
 * long ones made gaps, unknown columns listed once, refusals with file:line, a logger's zero
 * columns not measured, power from an energy counter, the wind turned into the car's frame,
 * the air density from temperature and pressure. */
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

#include "drive.h"

static int parse(struct drive *dr, const char *text, char *err)
{
    return drive_parse(dr, text, strlen(text), "d.csv", NULL, err, 512);
}

/* Rows at 0.0, 0.4 and 0.9 s fall in second 0 (their mean), 1.2 in second 1, 3.5 in second 3;
 * second 2 has no row but its neighbours are 2.3 s apart: bridged (interpolated). The next row
 * at 20.0 s leaves seconds 4..19 as a gap (16 s). km/h by name: 36 km/h = 10 m/s. Headings
 * 350 and 10 average to 0, not 180. */
static void resampling(void **state)
{
    struct drive dr;
    char err[512];
    const char *t = "# a logger\n"
                    "t_s,speed_kmh,heading_deg,power_kw,date\n"
                    "0.0,36,350,1,x\n0.4,36,10,2,x\n0.9,36,0,3,x\n"
                    "1.2,72,0,4,x\n3.5,36,0,6,x\n20.0,0,,,x\n";
    (void)state;
    assert_int_equal(parse(&dr, t, err), 0);
    assert_int_equal(dr.n, 21);
    assert_near(dr.ch[DRV_SPEED][0], 10.0, 1e-12);
    assert_near(dr.ch[DRV_POWER][0], 2000.0, 1e-9);   /* mean of 1, 2, 3 kW */
    assert_near(fmod(dr.ch[DRV_HEADING][0] + 180.0, 360.0) - 180.0, 0.0, 1e-9);
    assert_near(dr.ch[DRV_SPEED][1], 20.0, 1e-12);
    assert_near(dr.ch[DRV_SPEED][2], 15.0, 1e-12);    /* between 20 and 10 */
    assert_near(dr.ch[DRV_POWER][2], 5000.0, 1e-9);
    assert_int_equal(dr.valid[2], 1);
    for (size_t i = 4; i < 20; i++)
        assert_int_equal(dr.valid[i], 0);
    assert_near(dr.gap_s, 16.0, 1e-12);
    assert_string_equal(dr.ignored, "date");
    drive_free(&dr);
}

/* Refusals name the file and the line. */
static void refusals(void **state)
{
    struct drive dr;
    char err[512];
    (void)state;
    assert_int_equal(parse(&dr, "time,speed\n0,1\n", err), -1);
    assert_non_null(strstr(err, "d.csv:1: not a drive table"));
    assert_int_equal(parse(&dr, "t_s,power_kw\n0,1\n", err), -1);
    assert_non_null(strstr(err, "no speed column"));
    assert_int_equal(parse(&dr, "t_s,speed_mps\n0,1\n1,x1\n", err), -1);
    assert_non_null(strstr(err, "d.csv:3: speed_mps 'x1' is not a number"));
    assert_int_equal(parse(&dr, "t_s,speed_mps\n5,1\n4,1\n", err), -1);
    assert_non_null(strstr(err, "d.csv:3: time 4 is before"));
    assert_int_equal(parse(&dr, "t_s,speed_mps,speed_kmh\n0,1,3.6\n", err), -1);
    assert_non_null(strstr(err, "d.csv:1:"));
    assert_int_equal(parse(&dr, "t_s,speed_mps,speed_mps\n0,1,1\n", err), -1);
    assert_non_null(strstr(err, "appears twice"));
}

/* A logger's zero-filled voltage, current and power columns are not measured; with a SOC
 * that moves the drive is compared through its SOC, with a SOC that does not it is refused
 * and the message says what is missing. 200 rows of 10 m/s. */
static void zeros_and_nothing(void **state)
{
    struct drive dr;
    char err[512], *t = malloc(64 * 1024);
    size_t k;
    (void)state;
    for (int pass = 0; pass < 2; pass++) {
        k = (size_t)sprintf(t, "t_s,speed_mps,pack_v,pack_a,power_kw,soc_pct\n");
        for (int i = 0; i < 200; i++)
            k += (size_t)sprintf(t + k, "%d,10,0,0,0,%.1f\n", i, pass ? 80.0 : 80.0 - i / 40.0);
        assert_int_equal(parse(&dr, t, err), 0);
        if (pass == 0) {
            assert_int_equal(drive_finish(&dr, 120.0, err, sizeof(err)), 0);
            assert_null(dr.m.d.power_w);
            assert_null(dr.m.d.current_a);
            assert_non_null(dr.m.d.soc);
            assert_near(dr.m.d.soc[40], (80.0 - 1.0) / 100.0, 1e-12);
            assert_non_null(strstr(dr.notes, "pack_a constant (0): not measured"));
        } else {
            assert_int_equal(drive_finish(&dr, 120.0, err, sizeof(err)), -1);
            assert_non_null(strstr(err, "nothing measured to compare"));
            assert_non_null(strstr(err, "soc_pct"));
        }
        drive_free(&dr);
    }
    free(t);
}

/* Power from an energy counter that rises 1 Wh a second: 3.6 kW. The air at 15 degC and
 * 101.325 kPa: 101325 / (287.05 x 288.15) = 1.2250 kg/m^3. A 5 m/s wind from the north
 * (wind_dir_deg 0) on a car heading north is a headwind: angle pi from the direction of
 * travel (ev_airflow: v_x = V + 5). The same wind as a vector blows south: u 0, v -5. */
static void derived_channels(void **state)
{
    struct drive dr;
    char err[512], *t = malloc(64 * 1024);
    size_t k;
    (void)state;
    for (int form = 0; form < 2; form++) {
        k = (size_t)sprintf(t, form ? "t_s,speed_mps,energy_kwh,air_temp_c,pressure_kpa,heading_deg,"
                                      "wind_u_mps,wind_v_mps\n"
                                    : "t_s,speed_mps,energy_kwh,air_temp_c,pressure_kpa,heading_deg,"
                                      "wind_mps,wind_dir_deg\n");
        for (int i = 0; i < 150; i++)
            k += (size_t)sprintf(t + k, form ? "%d,10,%.3f,15,101.325,0,0,-5\n"
                                             : "%d,10,%.3f,15,101.325,0,5,0\n",
                                 i, 0.001 * i);
        assert_int_equal(parse(&dr, t, err), 0);
        assert_int_equal(drive_finish(&dr, 120.0, err, sizeof(err)), 0);
        assert_near(dr.m.d.power_w[10], 3600.0, 1e-6);
        assert_near(dr.m.air_density_kg_m3[10], 1.22505, 1e-4);
        assert_near(dr.m.wind_mps[10], 5.0, 1e-9);
        assert_near(fabs(dr.m.wind_angle_rad[10]), 3.14159265358979, 1e-9);
        drive_free(&dr);
    }
    free(t);
}

/* A speed_mph column (issue 23): 1 mph is 0.44704 m/s exactly (1609.344 m / 3600 s), so 10 and
 * 45 mph are 4.4704 and 20.1168 m/s; the drive's distance over those two seconds is their
 * mean over the step, 12.2936 m. */
static void speed_in_mph(void **state)
{
    struct drive dr;
    char err[512];
    (void)state;
    assert_int_equal(parse(&dr, "t_s,speed_mph\n0,10\n1,45\n", err), 0);
    assert_int_equal(dr.n, 2);
    assert_near(dr.ch[DRV_SPEED][0], 4.4704, 1e-12);
    assert_near(dr.ch[DRV_SPEED][1], 20.1168, 1e-12);
    drive_free(&dr);
    assert_true(drive_is_table("t_s,speed_mph\n0,10\n", strlen("t_s,speed_mph\n0,10\n")));
}

/* The interpolation limit, DRIVE_BRIDGE_S = 5 s (issue 23): rows exactly 5 s apart are
 * bridged: seconds 1..4 between 10 and 20 m/s are 12, 14, 16, 18 m/s, valid, no gap. Rows
 * 6 s apart are not: seconds 1..5 are a gap of 5 s, not valid. */
static void bridge_limit(void **state)
{
    struct drive dr;
    char err[512];
    (void)state;
    assert_int_equal(parse(&dr, "t_s,speed_mps\n0,10\n5,20\n6,20\n", err), 0);
    assert_int_equal(dr.n, 7);
    for (int i = 1; i <= 4; i++) {
        assert_near(dr.ch[DRV_SPEED][i], 10.0 + 2.0 * i, 1e-12);
        assert_int_equal(dr.valid[i], 1);
    }
    assert_near(dr.gap_s, 0.0, 1e-12);
    drive_free(&dr);
    assert_int_equal(parse(&dr, "t_s,speed_mps\n0,10\n6,20\n7,20\n", err), 0);
    assert_int_equal(dr.n, 8);
    for (int i = 1; i <= 5; i++)
        assert_int_equal(dr.valid[i], 0);
    assert_int_equal(dr.valid[6], 1);
    assert_near(dr.gap_s, 5.0, 1e-12);
    drive_free(&dr);
}

/* sim --route tells a drive table from a route file by its header. */
static void sniffing(void **state)
{
    (void)state;
    assert_true(drive_is_table("# x\nt_s,speed_kmh\n", 18));
    assert_false(drive_is_table("speed_mph,elevation_m\n0,300\n", 28));
    assert_false(drive_is_table("0 300\n", 6));
}

/* The archive's grade integrated over the distance (drive_rows, as the archive readers fill a
 * drive), by hand: 10 m/s up 5 % is 0.5 m a second. A gap (no rows 5..12 s) adds no distance:
 * steps 1..4 and 14..19 are 10 s of travel, 5 m, from the measured 100 m; one NaN speed once
 * made every later elevation NaN. A grade column with no value (a central archive's
 * snapshots carry none) leaves the measured elevation, 100 + t m, not a flat road. */
static void archive_grade(void **state)
{
    int present[DRV_COUNT] = {0};
    double v[DRV_COUNT];
    char err[512];
    struct drive dr;
    struct drive_rows *w;
    (void)state;
    present[DRV_SPEED] = present[DRV_GRADE] = present[DRV_ELEV] = present[DRV_POWER] = 1;
    assert_non_null(w = drive_rows_begin(&dr, "grade", 1.0, present));
    for (int t = 0; t < 20; t++) {
        if (t >= 5 && t <= 12)
            continue;
        for (int c = 0; c < DRV_COUNT; c++)
            v[c] = NAN;
        v[DRV_SPEED] = 10.0;
        v[DRV_GRADE] = 0.05;
        v[DRV_ELEV] = 100.0;
        v[DRV_POWER] = 5000.0 + 10.0 * t;
        assert_int_equal(drive_rows_push(w, t, v), 0);
    }
    assert_int_equal(drive_rows_end(w, 1, err, sizeof(err)), 0);
    assert_int_equal(drive_finish(&dr, 0.0, err, sizeof(err)), 0);
    assert_int_equal(dr.n, 20);
    for (size_t i = 0; i < dr.n; i++)
        assert_true(isfinite(dr.elev[i]));
    assert_near(dr.elev[0], 100.0, 1e-9);
    assert_near(dr.elev[4], 102.0, 1e-9);
    assert_near(dr.elev[19], 105.0, 1e-9);
    drive_free(&dr);

    assert_non_null(w = drive_rows_begin(&dr, "no grade", 1.0, present));
    for (int t = 0; t < 10; t++) {
        for (int c = 0; c < DRV_COUNT; c++)
            v[c] = NAN;
        v[DRV_SPEED] = 10.0;
        v[DRV_ELEV] = 100.0 + t;
        v[DRV_POWER] = 5000.0 + 10.0 * t;
        assert_int_equal(drive_rows_push(w, t, v), 0);
    }
    assert_int_equal(drive_rows_end(w, 1, err, sizeof(err)), 0);
    assert_int_equal(drive_finish(&dr, 0.0, err, sizeof(err)), 0);
    assert_near(dr.elev[0], 100.0, 1e-9);
    assert_near(dr.elev[9], 109.0, 1e-9);
    drive_free(&dr);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(resampling),        cmocka_unit_test(refusals),
        cmocka_unit_test(zeros_and_nothing), cmocka_unit_test(derived_channels),
        cmocka_unit_test(sniffing),          cmocka_unit_test(archive_grade),
        cmocka_unit_test(speed_in_mph),      cmocka_unit_test(bridge_limit),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
