/* test_dec_nmea: NMEA framing and decoders against gpsd's captures and expected TPV reports,
 * gpsd's and Signal K's wind vectors and real instrument feeds. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "json_mini.h"
#include "nmea.h"

#define DEG (180.0 / 3.14159265358979323846)

typedef struct {
    char key[32]; /* "YYYY-MM-DDTHH:MM:SS.sss" or "HH:MM:SS.sss" */
    double lat, lon, speed;
} fix;

static void utc_key(const nmea_utc *u, bool with_date, char *key, size_t n)
{
    if (with_date)
        snprintf(key, n, "%04u-%02u-%02uT%02u:%02u:%06.3f", u->year, u->month, u->day, u->hour,
                 u->minute, u->second);
    else
        snprintf(key, n, "%02u:%02u:%06.3f", u->hour, u->minute, u->second);
}

/* The decoded fix with this time that agrees with gpsd's, else the last one with the time
 * (captures where time goes backwards hold several). */
static const fix *find_fix(const fix *fx, size_t n, const char *key, double lat, double lon)
{
    const fix *any = NULL;
    for (size_t i = 0; i < n; i++)
        if (strcmp(fx[i].key, key) == 0) {
            any = &fx[i];
            if (fabs(fx[i].lat - lat) <= 1e-6 && fabs(fx[i].lon - lon) <= 1e-6)
                return any;
        }
    return any;
}

static void test_gpsd_captures(void **state)
{
    (void)state;
    static const char *const logs[] = {
        "ait250", "april6_2019", "bu353s4", "garmin15x", "humminbird-M37",
        "mt3339", "neo-m8n", "nl551e", "nmea-fuzzy-cases", "quectel-L70", "saab-r4",
        "tcp-test", "hemi", "sirfstarv-nmea",
        "skytraq-PX1172RH_DS", "st-teseo-liv3f", "ublox-zed-f9p-nmea", "nmea-rtk"};
    size_t total_pos = 0, total_speed = 0, total_sentences = 0;
    for (size_t li = 0; li < sizeof logs / sizeof *logs; li++) {
        char path[512];
        snprintf(path, sizeof path, "%s/nmea/gpsd/%s.log", DEC_DATA_DIR, logs[li]);
        size_t len;
        char *text = read_file_all(path, &len);
        assert_non_null(text);
        static fix rmc[4096], gga[4096];
        size_t n_rmc = 0, n_gga = 0;
        char *save = NULL;
        for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
            nmea_msg m;
            if (l[0] != '$' || nmea_decode(l, strlen(l), 0, &m) != NMEA_OK)
                continue;
            total_sentences++;
            if (m.kind == NMEA_RMC && m.u.rmc.valid && m.u.rmc.utc.has_date && n_rmc < 4096) {
                fix *f = &rmc[n_rmc++];
                utc_key(&m.u.rmc.utc, true, f->key, sizeof f->key);
                f->lat = m.u.rmc.lat_deg;
                f->lon = m.u.rmc.lon_deg;
                f->speed = m.u.rmc.speed_mps;
            } else if (m.kind == NMEA_GGA && m.u.gga.quality > 0 && n_gga < 4096) {
                fix *f = &gga[n_gga++];
                utc_key(&m.u.gga.utc, false, f->key, sizeof f->key);
                f->lat = m.u.gga.lat_deg;
                f->lon = m.u.gga.lon_deg;
                f->speed = ((double)NAN);
            } else if (m.kind == NMEA_GLL && m.u.gll.valid && m.u.gll.utc.has_time &&
                       n_gga < 4096) {
                fix *f = &gga[n_gga++];
                utc_key(&m.u.gll.utc, false, f->key, sizeof f->key);
                f->lat = m.u.gll.lat_deg;
                f->lon = m.u.gll.lon_deg;
                f->speed = ((double)NAN);
            }
        }
        free(text);
        snprintf(path, sizeof path, "%s/nmea/gpsd/%s.log.chk", DEC_DATA_DIR, logs[li]);
        text = read_file_all(path, &len);
        assert_non_null(text);
        size_t pos = 0, spd = 0;
        save = NULL;
        for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
            if (l[0] != '{' || !strstr(l, "\"TPV\""))
                continue;
            jv v;
            if (!jv_parse(l, strlen(l), &v))
                continue;
            const jv *t = jv_get(&v, "time"), *lat = jv_get(&v, "lat"), *lon = jv_get(&v, "lon");
            const jv *sp = jv_get(&v, "speed");
            if (t && lat && lon && t->type == JV_STR && strlen(t->str) >= 23) {
                char key[32];
                snprintf(key, sizeof key, "%.23s", t->str);
                const fix *f = find_fix(rmc, n_rmc, key, lat->num, lon->num);
                const fix *g = find_fix(gga, n_gga, key + 11, lat->num, lon->num);
                if (!f || (g && fabs(g->lat - lat->num) <= 1e-6 && fabs(g->lon - lon->num) <= 1e-6 &&
                           (fabs(f->lat - lat->num) > 1e-6 || fabs(f->lon - lon->num) > 1e-6)))
                    f = g; /* gpsd took this TPV's position from GGA or GLL */
                if (f) {
                    if (fabs(f->lat - lat->num) > 1e-6 || fabs(f->lon - lon->num) > 1e-6)
                        fail_msg("%s %s: position %.9f %.9f, gpsd %.9f %.9f", logs[li], key,
                                 f->lat, f->lon, lat->num, lon->num);
                    pos++;
                    if (sp && !isnan(f->speed)) {
                        if (fabs(f->speed - sp->num) > 6e-4)
                            fail_msg("%s %s: speed %.4f, gpsd %.4f", logs[li], key, f->speed,
                                     sp->num);
                        spd++;
                    }
                }
            }
            jv_free(&v);
        }
        free(text);
        printf("%-18s %4zu positions, %4zu speeds agree with gpsd\n", logs[li], pos, spd);
        if (pos == 0)
            fail_msg("%s: no TPV position checked", logs[li]);
        total_pos += pos;
        total_speed += spd;
    }
    printf("gpsd: %zu sentences decoded, %zu positions and %zu speeds checked\n",
           total_sentences, total_pos, total_speed);
}

static void test_gpsd_wind_vectors(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/golden/gpsd_wind_vectors.json", &len);
    jv all;
    assert_true(jv_parse(text, len, &all));
    free(text);
    const jv *pairs = jv_get(&all, "pairs");
    size_t ok = 0;
    for (size_t i = 0; i < pairs->n; i++) {
        const jv *p = &pairs->items[i], *tpv = jv_get(p, "tpv");
        const char *mwv = jv_get(p, "mwv")->str, *mwd = jv_get(p, "mwd")->str;
        nmea_msg a, b;
        assert_int_equal(nmea_decode(mwv, strlen(mwv), 0, &a), NMEA_OK);
        assert_int_equal(nmea_decode(mwd, strlen(mwd), 0, &b), NMEA_OK);
        assert_int_equal(a.kind, NMEA_MWV);
        assert_int_equal(b.kind, NMEA_MWD);
        assert_true(a.u.mwv.relative && a.u.mwv.valid);
        assert_true(fabs(a.u.mwv.angle_deg - jv_get(tpv, "wangler")->num) < 1e-9);
        /* gpsd rounds the relative speed to 0.1 m/s. */
        assert_true(fabs(round(a.u.mwv.speed_mps * 10) / 10 - jv_get(tpv, "wspeedr")->num) < 1e-9);
        assert_true(fabs(b.u.mwd.dir_true_deg - jv_get(tpv, "wanglet")->num) < 1e-9);
        assert_true(fabs(b.u.mwd.dir_mag_deg - jv_get(tpv, "wanglem")->num) < 1e-9);
        assert_true(fabs(b.u.mwd.speed_mps - jv_get(tpv, "wspeedt")->num) < 1e-9);
        ok++;
    }
    printf("gpsd wind vectors: %zu/%zu\n", ok, pairs->n);
    assert_int_equal(ok, 113);
    jv_free(&all);
}

static void test_signalk_wind_vectors(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/golden/signalk_wind_vectors.json", &len);
    jv all;
    assert_true(jv_parse(text, len, &all));
    free(text);
    const jv *vec = jv_get(&all, "vectors");
    size_t checked = 0, skipped = 0;
    for (size_t i = 0; i < vec->n; i++) {
        const jv *v = &vec->items[i];
        const char *s = jv_get(v, "sentence")->str;
        const jv *path = jv_get(v, "path"), *val = jv_get(v, "value"), *tol = jv_get(v, "tol");
        double t = tol ? tol->num : 1e-6;
        nmea_msg m;
        nmea_status st = nmea_decode(s, strlen(s), 0, &m);
        if (strstr(s, "MWV") == NULL && strstr(s, "MWD") == NULL) {
            skipped++; /* VWR, VWT, MTW, RPM: not decoded by evtelem */
            continue;
        }
        assert_int_equal(st, NMEA_OK);
        if (!path) { /* "$IIMWV,,,,": nothing usable */
            assert_int_equal(m.kind, NMEA_MWV);
            assert_false(m.u.mwv.valid);
            assert_true(isnan(m.u.mwv.speed_mps));
            checked++;
            continue;
        }
        const char *p = path->str;
        if (strstr(p, "angleApparent") || strstr(p, "angleTrueWater")) {
            assert_int_equal(m.kind, NMEA_MWV);
            assert_int_equal(m.u.mwv.relative, strstr(p, "Apparent") != NULL);
            double want = fmod(val->num * DEG + 360.0, 360.0);
            assert_true(fabs(m.u.mwv.angle_deg - want) < 1e-6);
        } else if (strstr(p, "speedTrue") && m.kind == NMEA_MWV) {
            assert_true(fabs(m.u.mwv.speed_mps - val->num) <= t);
        } else if (strstr(p, "speedTrue") && m.kind == NMEA_MWD) {
            assert_true(fabs(m.u.mwd.speed_mps - val->num) <= t);
        } else if (strstr(p, "directionMagnetic")) {
            assert_int_equal(m.kind, NMEA_MWD);
            assert_true(fabs(m.u.mwd.dir_mag_deg / DEG - val->num) <= t);
        } else {
            fail_msg("unexpected vector %s", p);
        }
        checked++;
    }
    printf("signalk wind vectors: %zu checked, %zu outside evtelem's sentences\n", checked,
           skipped);
    assert_int_equal(checked, 7);
    jv_free(&all);
}

static size_t count_kind(const char *path, nmea_kind kind, unsigned flags, size_t *bad)
{
    size_t len, n = 0;
    char *text = read_file_all(path, &len);
    assert_non_null(text);
    char *save = NULL;
    *bad = 0;
    for (char *l = strtok_r(text, "\n", &save); l; l = strtok_r(NULL, "\n", &save)) {
        nmea_msg m;
        if (l[0] != '$')
            continue;
        nmea_status st = nmea_decode(l, strlen(l), flags, &m);
        if (st != NMEA_OK) {
            (*bad)++;
            continue;
        }
        n += m.kind == kind;
    }
    free(text);
    return n;
}

static void test_real_feeds(void **state)
{
    (void)state;
    size_t bad;
    size_t n = count_kind(DEC_DATA_DIR "/nmea/signalk/gofree-merrimac.log", NMEA_MWV, 0, &bad);
    printf("gofree-merrimac: %zu MWV, %zu lines rejected\n", n, bad);
    assert_int_equal(n, 282);
    assert_int_equal(bad, 0);
    n = count_kind(DEC_DATA_DIR "/nmea/signalk/n2kd-183-merrimac.log", NMEA_MWV, 0, &bad);
    printf("n2kd-183-merrimac: %zu MWV (no status field), %zu lines rejected\n", n, bad);
    assert_true(n > 0);
    assert_int_equal(bad, 0);
    n = count_kind(DEC_DATA_DIR "/nmea/signalk/gps.log", NMEA_RMC, 0, &bad);
    printf("signalk gps.log: %zu RMC, %zu lines rejected\n", n, bad);
    assert_int_equal(n, 1201);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/bundg_zeus_9.log", NMEA_XDR, 0, &bad);
    printf("bundg_zeus_9: %zu XDR, %zu lines rejected\n", n, bad);
    assert_int_equal(n, 148);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/bundg_zeus_9.log", NMEA_ZDA, 0, &bad);
    assert_int_equal(n, 154);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/bundg_zeus_9.log", NMEA_GLL, 0, &bad);
    assert_int_equal(n, 147);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/bundg_zeus_9.log", NMEA_MWV, 0, &bad);
    assert_int_equal(n, 300);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/pypilot.log", NMEA_XDR, 0, &bad);
    assert_int_equal(n, 15);
    assert_int_equal(bad, 0);
    n = count_kind(DEC_DATA_DIR "/nmea/gpsd/tnt-revolution.log", NMEA_XDR, 0, &bad);
    printf("pypilot 15 XDR; tnt-revolution: %zu XDR, %zu lines rejected\n", n, bad);
    assert_int_equal(n, 10);
}

static void test_grammar(void **state)
{
    (void)state;
    nmea_msg m;
    const char *rmc = "$GPRMC,113258,A,3238.9148,N,10822.4466,W,005.3,247.1,181022,009.3,E*6B\r\n";
    assert_int_equal(nmea_decode(rmc, strlen(rmc), 0, &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_RMC);
    assert_string_equal(m.talker, "GP");
    assert_true(fabs(m.u.rmc.lat_deg - 32.64858) < 1e-9);
    assert_true(fabs(m.u.rmc.lon_deg + 108.37411) < 1e-9);
    assert_int_equal(m.u.rmc.utc.year, 2022);
    assert_int_equal(m.u.rmc.utc.hour, 11);
    /* Lower-case checksum digits. */
    const char *lc = "$IIVWR,024,L,018,N,,,,*5e";
    assert_int_equal(nmea_decode(lc, strlen(lc), 0, &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_UNKNOWN);
    /* Wrong checksum, missing checksum with and without permission. */
    const char *badck = "$WIMWV,57.5,R,13.0,N,A*27";
    assert_int_equal(nmea_decode(badck, strlen(badck), 0, &m), NMEA_ECHECKSUM);
    const char *nock = "$WIMWV,57.5,R,13.0,N,A";
    assert_int_equal(nmea_decode(nock, strlen(nock), 0, &m), NMEA_ECHECKSUM);
    assert_int_equal(nmea_decode(nock, strlen(nock), NMEA_ALLOW_NO_CHECKSUM, &m), NMEA_OK);
    assert_true(m.u.mwv.valid && m.u.mwv.relative);
    assert_true(fabs(m.u.mwv.speed_mps - 13.0 * 1852 / 3600) < 1e-12);
    /* Theoretical wind, units K, M, S; status V. */
    const char *k = "$IIMWV,074,T,36.0,K,V*33";
    char buf[128];
    snprintf(buf, sizeof buf, "$IIMWV,074,T,36.0,K,V*%02X", nmea_checksum(k, strlen(k)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_OK);
    assert_false(m.u.mwv.relative);
    assert_false(m.u.mwv.valid);
    assert_true(fabs(m.u.mwv.speed_mps - 10.0) < 1e-12);
    /* Numeric talker, MWV without the status field. */
    const char *num = "$02MWV,327.6,R,1.89,N*62";
    assert_int_equal(nmea_decode(num, strlen(num), 0, &m), NMEA_OK);
    assert_string_equal(m.talker, "02");
    assert_true(m.u.mwv.valid && !m.u.mwv.has_status);
    /* XDR: temperature and pressure in SI. */
    const char *x = "$IIXDR,C,,C,AIRTEMP,A,-1.0,D,HEEL,P,1.0132,B,BARO*00";
    snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(x) - 2, x, nmea_checksum(x, strlen(x)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_XDR);
    assert_int_equal(m.u.xdr.n, 3);
    assert_true(isnan(m.u.xdr.item[0].value));
    assert_string_equal(m.u.xdr.item[1].name, "HEEL");
    assert_true(fabs(m.u.xdr.item[2].value_si - 101320.0) < 1e-6);
    /* MDA: pressure in bar preferred, wind speed from the m/s field. */
    const char *mda = "$IIMDA,30.12,I,1.020,B,15.5,C,12.0,C,65.0,,8.9,C,270.0,T,268.0,M,10.0,N,5.1,M*00";
    snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(mda) - 2, mda, nmea_checksum(mda, strlen(mda)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_OK);
    assert_int_equal(m.kind, NMEA_MDA);
    assert_true(fabs(m.u.mda.pressure_pa - 102000.0) < 1e-6);
    assert_true(fabs(m.u.mda.air_temp_c - 15.5) < 1e-12);
    assert_true(fabs(m.u.mda.humidity_pct - 65.0) < 1e-12);
    assert_true(fabs(m.u.mda.wind_dir_true_deg - 270.0) < 1e-12);
    assert_true(fabs(m.u.mda.wind_speed_mps - 5.1) < 1e-12);
    /* Humidity in XDR stays a percentage. */
    const char *hx = "$WIXDR,H,45.5,P,RH*00";
    snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(hx) - 2, hx, nmea_checksum(hx, strlen(hx)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_OK);
    assert_true(m.u.xdr.n == 1 && m.u.xdr.item[0].type == 'H');
    assert_true(fabs(m.u.xdr.item[0].value_si - 45.5) < 1e-12);
    /* Malformed fields and frames. */
    const char *bf = "$GPGGA,1x3258,3238.9148,N,10822.4466,W,2,08,1.1,1577.4,M,-24.6,M,,*00";
    snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(bf) - 2, bf, nmea_checksum(bf, strlen(bf)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_EFIELD);
    /* Coordinates beyond the poles and the antimeridian: the whole angle is checked,
     * not only the degrees (9030.0 is 90 deg 30 min = 90.5 deg; found by fuzz_nmea). */
    const char *far[] = {
        "$GPRMC,113258,A,9030.0000,N,10822.4466,W,005.3,247.1,181022,,*00",
        "$GPRMC,113258,A,3238.9148,N,18000.6000,W,005.3,247.1,181022,,*00",
    };
    for (size_t i = 0; i < 2; i++) {
        snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(far[i]) - 2, far[i],
                 nmea_checksum(far[i], strlen(far[i])));
        assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_EFIELD);
    }
    /* Exactly the pole and the antimeridian are coordinates. */
    const char *edge = "$GPRMC,113258,A,9000.0000,S,18000.0000,E,005.3,247.1,181022,,*00";
    snprintf(buf, sizeof buf, "%.*s%02X", (int)strlen(edge) - 2, edge, nmea_checksum(edge, strlen(edge)));
    assert_int_equal(nmea_decode(buf, strlen(buf), 0, &m), NMEA_OK);
    assert_true(m.u.rmc.lat_deg == -90.0 && m.u.rmc.lon_deg == 180.0);
    assert_int_equal(nmea_decode("GPGGA,1", 7, 0, &m), NMEA_EFRAME);
    assert_int_equal(nmea_decode("$GPGGA,1*0", 10, 0, &m), NMEA_EFRAME);
    assert_int_equal(nmea_decode("$GP\x01GA,1*00", 11, 0, &m), NMEA_EFRAME);
    assert_int_equal(nmea_decode(NULL, 0, 0, &m), NMEA_EFRAME);
}

static void test_framer(void **state)
{
    (void)state;
    nmea_framer fr;
    nmea_framer_init(&fr);
    const char *stream = "$A*00\r\n$GPRMC,1\n";
    const char *line;
    size_t len, lines = 0;
    for (const char *p = stream; *p; p++)
        if (nmea_framer_push(&fr, *p, &line, &len)) {
            lines++;
            if (lines == 1)
                assert_string_equal(line, "$A*00");
        }
    assert_int_equal(lines, 2);
    for (int i = 0; i < 300; i++)
        assert_false(nmea_framer_push(&fr, 'x', &line, &len));
    assert_false(nmea_framer_push(&fr, '\n', &line, &len));
    assert_int_equal(fr.dropped, 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gpsd_captures),
        cmocka_unit_test(test_gpsd_wind_vectors),
        cmocka_unit_test(test_signalk_wind_vectors),
        cmocka_unit_test(test_real_feeds),
        cmocka_unit_test(test_grammar),
        cmocka_unit_test(test_framer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
