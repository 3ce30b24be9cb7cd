/* test_dec_nmea_frames: NMEA framing and units with checksums from an independent tool, never
 * from nmea_checksum(): each "*HH" below was computed when the test was written with
 *   python3 -c 'import functools,sys; print("%02X" % functools.reduce(lambda a, c: a ^ ord(c),
 *               sys.argv[1], 0))' 'WIMWV,45.0,T,10.0,S,A'
 * (the XOR of the bytes between '$' and '*'). Trailing bytes after the checksum, the MWV speed
 * units (S is statute miles per hour), hemispheres, the RMC year window, and fixes marked
 * valid with empty fields (NMEA_EEMPTY, never a NaN in a series). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "nmea.h"

#define RMC "$GPRMC,113258,A,3238.9148,N,10822.4466,W,005.3,247.1,181022,009.3,E"

static nmea_status dec(const char *s, nmea_msg *m)
{
    return nmea_decode(s, strlen(s), 0, m);
}

static void near(double a, double b, double tol)
{
    if (!(fabs(a - b) <= tol))
        fail_msg("%.12g, expected %.12g", a, b);
}

/* The checksum is the last thing on the line but its CR LF. */
static void trailing_bytes_after_checksum(void **state)
{
    static const char *bad[] = {
        RMC "*6B ",     RMC "*6BX",     RMC "*6B*6B", RMC "*6B\r\nX", RMC "*6B\t",
        RMC "*6B\r\r\nx", RMC "*6",     RMC "*",      RMC "*6B0",
    };
    nmea_msg m;
    (void)state;
    assert_int_equal(dec(RMC "*6B", &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_RMC);
    assert_int_equal(dec(RMC "*6B\r\n", &m), NMEA_OK);
    assert_int_equal(dec(RMC "*6B\n", &m), NMEA_OK);
    assert_int_equal(dec(RMC "*6b", &m), NMEA_OK); /* hex in either case */
    for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
        nmea_status st = dec(bad[i], &m);
        if (st != NMEA_EFRAME)
            fail_msg("\"%s\": %s, expected a framing error", bad[i], nmea_strerror(st));
    }
    assert_int_equal(dec(RMC "*6A", &m), NMEA_ECHECKSUM);
    /* DEL is no NMEA character (the checksum is right: python3 gives 14 with the DEL) */
    assert_int_equal(dec(RMC "\x7f*14", &m), NMEA_EFRAME);
}

/* MWV speed units: K km/h, M m/s, N knots, S statute mph (IEC 61162-1). */
static void mwv_units(void **state)
{
    nmea_msg m;
    (void)state;
    assert_int_equal(dec("$WIMWV,45.0,T,10.0,S,A*38", &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_MWV);
    assert_int_equal(m.u.mwv.unit, 'S');
    near(m.u.mwv.speed_mps, 10.0 * 1609.344 / 3600.0, 1e-12); /* 4.4704 m/s */
    assert_false(m.u.mwv.relative);
    assert_true(m.u.mwv.valid);
    assert_int_equal(dec("$WIMWV,45.0,T,36.0,K,A*24", &m), NMEA_OK);
    near(m.u.mwv.speed_mps, 10.0, 1e-12);
    assert_int_equal(dec("$WIMWV,45.0,R,7.5,M,A*13", &m), NMEA_OK);
    near(m.u.mwv.speed_mps, 7.5, 0.0);
    assert_true(m.u.mwv.relative);
    assert_int_equal(dec("$WIMWV,45.0,R,10.0,N,A*23", &m), NMEA_OK);
    near(m.u.mwv.speed_mps, 10.0 * 1852.0 / 3600.0, 1e-12);
    /* 360 degrees is the bow, as 0 is */
    assert_int_equal(dec("$WIMWV,360.0,R,3.0,M,A*26", &m), NMEA_OK);
    near(m.u.mwv.angle_deg, 0.0, 0.0);
    assert_int_equal(dec("$WIMWV,0.0,T,3.0,M,A*25", &m), NMEA_OK);
    near(m.u.mwv.angle_deg, 0.0, 0.0);
}

/* Hemispheres and the RMC two-digit year (1980-2079). */
static void hemispheres_and_years(void **state)
{
    nmea_msg m;
    (void)state;
    assert_int_equal(dec("$GPRMC,000000,A,3238.9148,S,10822.4466,E,010.0,000.0,010179,,,A*65", &m),
                     NMEA_OK);
    near(m.u.rmc.lat_deg, -(32.0 + 38.9148 / 60.0), 1e-12);
    near(m.u.rmc.lon_deg, 108.0 + 22.4466 / 60.0, 1e-12);
    near(m.u.rmc.speed_mps, 10.0 * 1852.0 / 3600.0, 1e-12);
    assert_int_equal(m.u.rmc.utc.year, 2079);
    assert_int_equal(dec("$GPRMC,000000,A,3238.9148,N,10822.4466,W,010.0,000.0,010180,,,A*6C", &m),
                     NMEA_OK);
    near(m.u.rmc.lat_deg, 32.0 + 38.9148 / 60.0, 1e-12);
    near(m.u.rmc.lon_deg, -(108.0 + 22.4466 / 60.0), 1e-12);
    assert_int_equal(m.u.rmc.utc.year, 1980);
    assert_int_equal(dec("$GPGGA,113258,3238.9148,S,10822.4466,E,1,08,1.1,1577.4,M,-24.6,M,,*41", &m),
                     NMEA_OK);
    near(m.u.gga.lat_deg, -(32.0 + 38.9148 / 60.0), 1e-12);
    near(m.u.gga.alt_msl_m, 1577.4, 1e-9);
}

/* A fix marked valid with empty fields is refused (issue 15: one such RMC put a NaN into the
 * speed series and disabled the GPS clock alignment); the same without a valid mark is fine. */
static void valid_fix_with_empty_fields(void **state)
{
    nmea_msg m;
    (void)state;
    assert_int_equal(dec("$GPRMC,113258,A,,,,,,,181022,,,A*4F", &m), NMEA_EEMPTY);
    assert_int_equal(m.kind, NMEA_UNKNOWN);
    assert_int_equal(dec("$GPRMC,113258,A,3238.9148,N,10822.4466,W,,247.1,181022,,,A*4F", &m),
                     NMEA_EEMPTY); /* no speed */
    assert_int_equal(dec("$GPGGA,113258,,,,,1,08,1.1,1577.4,M,-24.6,M,,*60", &m), NMEA_EEMPTY);
    assert_int_equal(dec("$WIMWV,45.0,R,,M,A*3F", &m), NMEA_EEMPTY);
    assert_string_equal(nmea_strerror(NMEA_EEMPTY), "a fix marked valid with empty fields");
    /* not valid: decoded, and nothing claims to be a fix */
    assert_int_equal(dec("$GPRMC,113258,V,,,,,,,181022,,,N*57", &m), NMEA_OK);
    assert_false(m.u.rmc.valid);
    assert_int_equal(dec("$GPGGA,113258,,,,,0,00,,,M,,M,,*6A", &m), NMEA_OK);
    assert_int_equal(m.u.gga.quality, 0);
    assert_int_equal(dec("$WIMWV,45.0,R,,M,V*28", &m), NMEA_OK);
    assert_false(m.u.mwv.valid);
    /* a stationary receiver leaves the course out; a 2D fix the altitude: both fine */
    assert_int_equal(dec("$GPRMC,113258,A,3238.9148,N,10822.4466,W,005.3,,181022,,,A*49", &m),
                     NMEA_OK);
    assert_true(m.u.rmc.valid && isnan(m.u.rmc.course_deg));
    assert_int_equal(dec("$GPGGA,113258,3238.9148,N,10822.4466,W,1,08,1.1,,M,-24.6,M,,*50", &m),
                     NMEA_OK);
    assert_true(isnan(m.u.gga.alt_msl_m));
    /* a malformed field is reported as such, not as empty */
    assert_int_equal(dec("$GPRMC,113258,A,32x8.9148,N,10822.4466,W,005.3,247.1,181022,,,A*2C", &m),
                     NMEA_EFIELD);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(trailing_bytes_after_checksum),
        cmocka_unit_test(mwv_units),
        cmocka_unit_test(hemispheres_and_years),
        cmocka_unit_test(valid_fix_with_empty_fields),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
