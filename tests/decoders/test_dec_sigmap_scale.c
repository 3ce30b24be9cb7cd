/* test_dec_sigmap_scale: a signal map's scale and offset by hand: input = value x scale +
 * offset (decoders/sigmap.h), on a DBC written here: BMS (0x123) carries Current, 16 bits
 * signed little-endian from bit 0, factor 0.1 A. The payload 0xFF38 is -200 raw, -20.0 A; the
 * map's "-1 5" makes it 25.0 (not (-20 + 5) x -1 = 15). */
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(scale_then_offset),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
