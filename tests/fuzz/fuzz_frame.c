/* fuzz_frame: frame decoding with a fixed database covering every signal layout. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "dbc.h"
#include "fuzz.h"

static const char layout[] =
    "BO_ 2566852847 NETGAIN_STATUS: 8 NETGAIN\n"
    " SG_ PackVoltage : 0|16@1+ (0.1,0) [0|6553.5] \"V\" X\n"
    " SG_ PackCurrent : 16|16@1- (0.1,0) [-3276.8|3276.7] \"A\" X\n"
    " SG_ MotorRPM : 32|16@1+ (1,0) [0|65535] \"rpm\" X\n"
    " SG_ Temp : 48|8@1+ (1,-40) [-40|215] \"degC\" X\n"
    " SG_ Bits : 56|4@1+ (1,0) [0|15] \"\" X\n"
    "BO_ 2566853103 NETGAIN_MOTOR: 8 NETGAIN\n"
    " SG_ MotorCurrent : 7|16@0+ (0.1,0) [0|6553.5] \"A\" X\n"
    " SG_ MotorVoltage : 23|16@0- (0.1,0) [0|6553.5] \"V\" X\n"
    " SG_ Odd : 44|13@0+ (1,0) [0|1] \"\" X\n"
    " SG_ Wide : 60|64@0- (1,0) [0|1] \"\" X\n"
    "BO_ 100 MUX: 8 X\n"
    " SG_ Sel M : 0|8@1+ (1,0) [0|0] \"\" X\n"
    " SG_ A m0 : 8|16@1+ (1,0) [0|0] \"\" X\n"
    " SG_ B m1M : 8|8@1+ (1,0) [0|0] \"\" X\n"
    " SG_ C m2 : 16|8@1+ (1,0) [0|0] \"\" X\n"
    " SG_ F : 32|32@1- (1,0) [0|0] \"\" X\n"
    "BO_ 101 DBL: 8 X\n"
    " SG_ D : 0|64@1- (1,0) [0|0] \"\" X\n"
    "BO_ 102 FD: 64 X\n"
    " SG_ Last : 504|8@1+ (1,0) [0|0] \"\" X\n"
    " SG_ Across : 250|64@1+ (1,0) [0|0] \"\" X\n"
    " SG_ MotoLong : 383|64@0+ (1,0) [0|0] \"\" X\n"
    "SIG_VALTYPE_ 100 F : 1;\n"
    "SIG_VALTYPE_ 101 D : 2;\n"
    "SG_MUL_VAL_ 100 C B 3-7, 9-9;\n"
    "VAL_ 100 Sel 0 \"zero\" 1 \"one\" ;\n";

static dbc_db *db;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!db && dbc_load(layout, sizeof layout - 1, "layout", &db, NULL) != DBC_OK)
        abort();
    if (size < 2)
        return 0;
    size_t n = dbc_message_count(db);
    const dbc_message *m = dbc_message_at(db, data[0] % n);
    unsigned flags = data[1] & 3u;
    const uint8_t *payload = data + 2;
    size_t len = size - 2 > 64 ? 64 : size - 2;
    dbc_value vals[16];
    if (dbc_decode(m, payload, len, flags, vals) == DBC_OK) {
        for (size_t i = 0; i < m->n_signals; i++) {
            const dbc_signal *s = &m->signals[i];
            if (vals[i].present && s->value_type == DBC_VT_INT && !isfinite(vals[i].value))
                abort();
            if (vals[i].present && s->length_bits < 64 && (vals[i].bits >> s->length_bits))
                abort(); /* no bits beyond the signal */
        }
    }
    uint32_t id = 0;
    for (size_t i = 0; i < 4 && i < len; i++)
        id = id << 8 | payload[i];
    dbc_find(db, id & 0x1FFFFFFFu, (id >> 31) != 0);
    return 0;
}
