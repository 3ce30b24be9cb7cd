/* test_dec_sigmap_scale: a signal map's scale and offset by hand: input = value x scale +
 * offset (decoders/sigmap.h), on a DBC written here: BMS (0x123) carries Current, 16 bits
 * signed little-endian from bit 0, factor 0.1 A. The payload 0xFF38 is -200 raw, -20.0 A; the
 * map's "-1 5" makes it 25.0 (not (-20 + 5) x -1 = 15). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "dbc.h"
#include "sigmap.h"

static const char dbc_text[] = "VERSION \"\"\n\n"
                               "BU_: BMS\n\n"
                               "BO_ 291 BMS: 8 BMS\n"
                               " SG_ Current : 0|16@1- (0.1,0) [-3276.8|3276.7] \"A\" Vector__XXX\n";

static void scale_then_offset(void **state)
{
    static const char map_text[] = "pack_current_a = BMS.Current -1 5\n";
    static const uint8_t payload[8] = {0x38, 0xFF, 0, 0, 0, 0, 0, 0};
    dbc_db *db;
    dbc_error derr;
    sigmap map;
    sigmap_error merr;
    dbc_value vals[4];
    double in[SIGMAP_N_INPUTS];
    bool have[SIGMAP_N_INPUTS] = {0};
    const dbc_message *m;
    (void)state;
    if (dbc_load(dbc_text, strlen(dbc_text), "t.dbc", &db, &derr) != DBC_OK)
        fail_msg("%s", derr.text);
    assert_true(sigmap_parse(map_text, strlen(map_text), "t.map", &map, &merr));
    assert_true(sigmap_bind(&map, db, "t.map", &merr));
    m = dbc_find(db, 0x123, false);
    assert_non_null(m);
    assert_int_equal(dbc_decode(m, payload, 8, 0, vals), DBC_OK);
    assert_true(vals[0].present);
    assert_true(vals[0].value > -20.0 - 1e-9 && vals[0].value < -20.0 + 1e-9);
    assert_int_equal(sigmap_apply(&map, m, vals, in, have, NULL), 1);
    assert_true(have[SIGMAP_PACK_CURRENT_A]);
    assert_true(in[SIGMAP_PACK_CURRENT_A] > 25.0 - 1e-9 && in[SIGMAP_PACK_CURRENT_A] < 25.0 + 1e-9);
    dbc_free(db);
}

/* The declared range bounds the physical value (issue 19), by hand: Voltage 16 bits unsigned,
 * factor 0.1, [0|6553.5]: raw 65535 is 65535 x 0.1, a double just above 6553.5, and inside
 * (within half a raw step); Temp 8 bits, factor 1, offset -40, [-40|100]: raw 140 = 100
 * inside, raw 141 = 101 outside, refused; Rpm [0|0]: no range, 65535 taken. */
static void declared_range(void **state)
{
    static const char text[] = "VERSION \"\"\n\nBU_: INV\n\n"
                               "BO_ 292 INV: 8 INV\n"
                               " SG_ Voltage : 0|16@1+ (0.1,0) [0|6553.5] \"V\" Vector__XXX\n"
                               " SG_ Temp : 16|8@1+ (1,-40) [-40|100] \"degC\" Vector__XXX\n"
                               " SG_ Rpm : 24|16@1+ (1,0) [0|0] \"rpm\" Vector__XXX\n";
    static const char map_text[] = "pack_voltage_v = INV.Voltage\nbattery_temp_c = INV.Temp\n"
                                   "motor_rpm = INV.Rpm\n";
    uint8_t payload[8] = {0xFF, 0xFF, 140, 0xFF, 0xFF, 0, 0, 0};
    dbc_db *db;
    dbc_error derr;
    sigmap map;
    sigmap_error merr;
    dbc_value vals[4];
    double in[SIGMAP_N_INPUTS];
    bool have[SIGMAP_N_INPUTS] = {0}, out[SIGMAP_N_INPUTS] = {0};
    const dbc_message *m;
    (void)state;
    if (dbc_load(text, strlen(text), "r.dbc", &db, &derr) != DBC_OK)
        fail_msg("%s", derr.text);
    assert_true(sigmap_parse(map_text, strlen(map_text), "r.map", &map, &merr));
    assert_true(sigmap_bind(&map, db, "r.map", &merr));
    m = dbc_find(db, 0x124, false);
    assert_int_equal(dbc_decode(m, payload, 8, 0, vals), DBC_OK);
    assert_int_equal(sigmap_apply(&map, m, vals, in, have, out), 3);
    assert_true(have[SIGMAP_PACK_VOLTAGE_V] && !out[SIGMAP_PACK_VOLTAGE_V]);
    assert_true(have[SIGMAP_BATTERY_TEMP_C] && !out[SIGMAP_BATTERY_TEMP_C]);
    assert_true(have[SIGMAP_MOTOR_RPM] && in[SIGMAP_MOTOR_RPM] == 65535.0);
    payload[2] = 141; /* 101 degC: past the declared 100 */
    memset(have, 0, sizeof(have));
    assert_int_equal(dbc_decode(m, payload, 8, 0, vals), DBC_OK);
    assert_int_equal(sigmap_apply(&map, m, vals, in, have, out), 2);
    assert_true(!have[SIGMAP_BATTERY_TEMP_C] && out[SIGMAP_BATTERY_TEMP_C]);
    assert_false(out[SIGMAP_PACK_VOLTAGE_V] || out[SIGMAP_MOTOR_RPM]);
    /* half a step below the minimum is in; a whole step is out; NAN is out */
    assert_int_equal(sigmap_out_of_range(&m->signals[1], -40.4), 0);
    assert_int_equal(sigmap_out_of_range(&m->signals[1], -41.0), 1);
    assert_int_equal(sigmap_out_of_range(&m->signals[1], (double)NAN), 1);
    assert_int_equal(sigmap_out_of_range(&m->signals[2], 1e300), 0);
    dbc_free(db);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scale_then_offset),
        cmocka_unit_test(declared_range),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
