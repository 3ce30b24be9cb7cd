/* obd: a table of J1979 mode 01 PIDs: length, formula, unit. */
#include "obd.h"

#include <string.h>

typedef enum {
    F_A,        /* A * k + c */
    F_AB,       /* (256A + B) * k + c */
    F_CD,       /* (256C + D) * k + c */
    F_ABCD,     /* 32-bit * k + c */
    F_BITMAP,
    F_BIT1,     /* exactly one bit set in A (B may be 0 or one bit too for PID 03) */
    F_ENUM_MAX, /* A <= k */
    F_BIT7      /* bit 7 of A */
} formula;

typedef struct {
    uint8_t pid, len;
    uint8_t f;
    double k, c;
    const char *unit, *name;
} pid_def;

static const pid_def pids[] = {
    {0x00, 4, F_BITMAP, 0, 0, "", "pids_supported_01_20"},
    {0x03, 2, F_BIT1, 0, 0, "", "fuel_system_status"},
    {0x04, 1, F_A, 100.0 / 255, 0, "%", "engine_load"},
    {0x05, 1, F_A, 1, -40, "degC", "coolant_temp"},
    {0x06, 1, F_A, 100.0 / 128, -100, "%", "short_fuel_trim_1"},
    {0x07, 1, F_A, 100.0 / 128, -100, "%", "long_fuel_trim_1"},
    {0x08, 1, F_A, 100.0 / 128, -100, "%", "short_fuel_trim_2"},
    {0x09, 1, F_A, 100.0 / 128, -100, "%", "long_fuel_trim_2"},
    {0x0A, 1, F_A, 3, 0, "kPa", "fuel_pressure"},
    {0x0B, 1, F_A, 1, 0, "kPa", "intake_pressure"},
    {0x0C, 2, F_AB, 0.25, 0, "rpm", "engine_rpm"},
    {0x0D, 1, F_A, 1, 0, "km/h", "vehicle_speed"},
    {0x0E, 1, F_A, 0.5, -64, "deg", "timing_advance"},
    {0x0F, 1, F_A, 1, -40, "degC", "intake_temp"},
    {0x10, 2, F_AB, 0.01, 0, "g/s", "maf"},
    {0x11, 1, F_A, 100.0 / 255, 0, "%", "throttle_pos"},
    {0x12, 1, F_BIT1, 0, 0, "", "air_status"},
    {0x14, 2, F_A, 1.0 / 200, 0, "V", "o2_b1s1"},
    {0x15, 2, F_A, 1.0 / 200, 0, "V", "o2_b1s2"},
    {0x16, 2, F_A, 1.0 / 200, 0, "V", "o2_b1s3"},
    {0x17, 2, F_A, 1.0 / 200, 0, "V", "o2_b1s4"},
    {0x18, 2, F_A, 1.0 / 200, 0, "V", "o2_b2s1"},
    {0x19, 2, F_A, 1.0 / 200, 0, "V", "o2_b2s2"},
    {0x1A, 2, F_A, 1.0 / 200, 0, "V", "o2_b2s3"},
    {0x1B, 2, F_A, 1.0 / 200, 0, "V", "o2_b2s4"},
    {0x1C, 1, F_ENUM_MAX, 0x21, 0, "", "obd_compliance"},
    {0x1E, 1, F_BIT7, 0, 0, "", "aux_input_status"},
    {0x1F, 2, F_AB, 1, 0, "s", "run_time"},
    {0x20, 4, F_BITMAP, 0, 0, "", "pids_supported_21_40"},
    {0x21, 2, F_AB, 1, 0, "km", "distance_with_mil"},
    {0x22, 2, F_AB, 0.079, 0, "kPa", "fuel_rail_pressure_vac"},
    {0x23, 2, F_AB, 10, 0, "kPa", "fuel_rail_pressure_direct"},
    {0x24, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s1_wr_voltage"},
    {0x25, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s2_wr_voltage"},
    {0x26, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s3_wr_voltage"},
    {0x27, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s4_wr_voltage"},
    {0x28, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s5_wr_voltage"},
    {0x29, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s6_wr_voltage"},
    {0x2A, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s7_wr_voltage"},
    {0x2B, 4, F_CD, 8.0 / 65535, 0, "V", "o2_s8_wr_voltage"},
    {0x2C, 1, F_A, 100.0 / 255, 0, "%", "commanded_egr"},
    {0x2D, 1, F_A, 100.0 / 128, -100, "%", "egr_error"},
    {0x2E, 1, F_A, 100.0 / 255, 0, "%", "evaporative_purge"},
    {0x2F, 1, F_A, 100.0 / 255, 0, "%", "fuel_level"},
    {0x31, 2, F_AB, 1, 0, "km", "distance_since_dtc_clear"},
    {0x33, 1, F_A, 1, 0, "kPa", "barometric_pressure"},
    {0x34, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s1_wr_current"},
    {0x35, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s2_wr_current"},
    {0x36, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s3_wr_current"},
    {0x37, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s4_wr_current"},
    {0x38, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s5_wr_current"},
    {0x39, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s6_wr_current"},
    {0x3A, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s7_wr_current"},
    {0x3B, 4, F_CD, 1.0 / 256, -128, "mA", "o2_s8_wr_current"},
    {0x3C, 2, F_AB, 0.1, -40, "degC", "catalyst_temp_b1s1"},
    {0x3D, 2, F_AB, 0.1, -40, "degC", "catalyst_temp_b2s1"},
    {0x3E, 2, F_AB, 0.1, -40, "degC", "catalyst_temp_b1s2"},
    {0x3F, 2, F_AB, 0.1, -40, "degC", "catalyst_temp_b2s2"},
    {0x40, 4, F_BITMAP, 0, 0, "", "pids_supported_41_60"},
    {0x42, 2, F_AB, 0.001, 0, "V", "control_module_voltage"},
    {0x43, 2, F_AB, 100.0 / 255, 0, "%", "absolute_load"},
    {0x44, 2, F_AB, 2.0 / 65536, 0, "ratio", "commanded_equiv_ratio"},
    {0x45, 1, F_A, 100.0 / 255, 0, "%", "relative_throttle_pos"},
    {0x46, 1, F_A, 1, -40, "degC", "ambient_air_temp"},
    {0x47, 1, F_A, 100.0 / 255, 0, "%", "throttle_pos_b"},
    {0x48, 1, F_A, 100.0 / 255, 0, "%", "throttle_pos_c"},
    {0x49, 1, F_A, 100.0 / 255, 0, "%", "accelerator_pos_d"},
    {0x4A, 1, F_A, 100.0 / 255, 0, "%", "accelerator_pos_e"},
    {0x4B, 1, F_A, 100.0 / 255, 0, "%", "accelerator_pos_f"},
    {0x4C, 1, F_A, 100.0 / 255, 0, "%", "throttle_actuator"},
    {0x4D, 2, F_AB, 1, 0, "min", "run_time_mil"},
    {0x4E, 2, F_AB, 1, 0, "min", "time_since_dtc_cleared"},
    {0x50, 4, F_A, 10, 0, "g/s", "max_maf"},
    {0x51, 1, F_ENUM_MAX, 0x17, 0, "", "fuel_type"},
    {0x52, 1, F_A, 100.0 / 255, 0, "%", "ethanol_percent"},
    {0x53, 2, F_AB, 1.0 / 200, 0, "kPa", "evap_vapor_pressure_abs"},
    {0x54, 2, F_AB, 1, -32767, "Pa", "evap_vapor_pressure_alt"},
    {0x55, 2, F_A, 100.0 / 128, -100, "%", "short_o2_trim_b1"},
    {0x56, 2, F_A, 100.0 / 128, -100, "%", "long_o2_trim_b1"},
    {0x57, 2, F_A, 100.0 / 128, -100, "%", "short_o2_trim_b2"},
    {0x58, 2, F_A, 100.0 / 128, -100, "%", "long_o2_trim_b2"},
    {0x59, 2, F_AB, 10, 0, "kPa", "fuel_rail_pressure_abs"},
    {0x5A, 1, F_A, 100.0 / 255, 0, "%", "relative_accel_pos"},
    {0x5B, 1, F_A, 100.0 / 255, 0, "%", "hybrid_battery_remaining"},
    {0x5C, 1, F_A, 1, -40, "degC", "oil_temp"},
    {0x5D, 2, F_AB, 1.0 / 128, -210, "deg", "fuel_inject_timing"},
    {0x5E, 2, F_AB, 0.05, 0, "L/h", "fuel_rate"},
    {0x60, 4, F_BITMAP, 0, 0, "", "pids_supported_61_80"},
    {0x80, 4, F_BITMAP, 0, 0, "", "pids_supported_81_a0"},
    {0xA0, 4, F_BITMAP, 0, 0, "", "pids_supported_a1_c0"},
    {0xA6, 4, F_ABCD, 0.1, 0, "km", "odometer"},
    {0xC0, 4, F_BITMAP, 0, 0, "", "pids_supported_c1_e0"},
};

static const pid_def *find(uint8_t pid)
{
    for (size_t i = 0; i < sizeof pids / sizeof *pids; i++)
        if (pids[i].pid == pid)
            return &pids[i];
    return NULL;
}

size_t obd_pid_length(uint8_t pid)
{
    const pid_def *d = find(pid);
    return d ? d->len : 0;
}

static bool one_bit(unsigned v)
{
    return v != 0 && (v & (v - 1)) == 0;
}

obd_status obd_decode_pid(uint8_t pid, const uint8_t *data, size_t len, obd_value *out)
{
    if (!out || (!data && len))
        return OBD_EINVAL;
    memset(out, 0, sizeof *out);
    out->pid = pid;
    const pid_def *d = find(pid);
    if (!d)
        return OBD_EUNKNOWN;
    out->unit = d->unit;
    out->name = d->name;
    /* Bytes the formula reads; the wire length (d->len) may be longer (PIDs 14-1B, 55-58). */
    size_t used = d->f == F_AB ? 2 : d->f == F_CD || d->f == F_ABCD || d->f == F_BITMAP ? 4
                : d->f == F_BIT1 ? d->len : 1;
    if (len < used)
        return OBD_ELEN;
    unsigned a = data[0], b = used > 1 ? data[1] : 0;
    unsigned c = used > 2 ? data[2] : 0, dd = used > 3 ? data[3] : 0;
    switch ((formula)d->f) {
    case F_A: out->value = a * d->k + d->c; break;
    case F_AB: out->value = (256.0 * a + b) * d->k + d->c; break;
    case F_CD: out->value = (256.0 * c + dd) * d->k + d->c; break;
    case F_ABCD:
        out->value = ((double)((uint32_t)a << 24 | b << 16 | c << 8 | dd)) * d->k + d->c;
        break;
    case F_BITMAP:
        out->bitmap = (uint32_t)a << 24 | b << 16 | c << 8 | dd;
        out->value = (double)out->bitmap;
        break;
    case F_BIT1:
        if (!one_bit(a) || (d->len == 2 && b != 0 && !one_bit(b)))
            return OBD_EVALUE;
        out->value = a + 256.0 * b;
        break;
    case F_ENUM_MAX:
        if (a > d->k)
            return OBD_EVALUE;
        out->value = a;
        break;
    case F_BIT7: out->value = (a & 0x80) ? 1 : 0; break;
    }
    return OBD_OK;
}

obd_status obd_decode_reply(const uint8_t *msg, size_t len, obd_value *out, size_t max,
                            size_t *n)
{
    if (!msg || !out || !n)
        return OBD_EINVAL;
    *n = 0;
    if (len >= 3 && msg[0] == 0x7F) {
        if (max > 0) {
            memset(out, 0, sizeof *out);
            out->value = msg[2];
            out->pid = msg[1];
        }
        return OBD_ENEGATIVE;
    }
    if (len < 2 || msg[0] != 0x41)
        return OBD_EMODE;
    size_t off = 1;
    while (off < len && *n < max) {
        uint8_t pid = msg[off];
        size_t plen = obd_pid_length(pid);
        if (plen == 0)
            return OBD_EUNKNOWN;
        if (off + 1 + plen > len)
            return OBD_ELEN;
        obd_status st = obd_decode_pid(pid, msg + off + 1, plen, &out[*n]);
        if (st != OBD_OK && st != OBD_EVALUE)
            return st;
        if (st == OBD_OK)
            (*n)++;
        off += 1 + plen;
    }
    return OBD_OK;
}

bool obd_pid_supported(uint8_t base, uint32_t bitmap, uint8_t pid)
{
    if (pid <= base || pid > base + 32)
        return false;
    return (bitmap >> (32 - (pid - base))) & 1u;
}

size_t obd_encode_request(const uint8_t *p, size_t n, uint8_t pad, uint8_t frame[8])
{
    if (!p || n == 0 || n > 6)
        return 0;
    memset(frame, pad, 8);
    frame[0] = (uint8_t)(n + 1);
    frame[1] = 0x01;
    memcpy(frame + 2, p, n);
    return 8;
}

const char *obd_strerror(obd_status st)
{
    switch (st) {
    case OBD_OK: return "ok";
    case OBD_EUNKNOWN: return "PID not decoded";
    case OBD_ELEN: return "too few data bytes";
    case OBD_EVALUE: return "value not defined by J1979";
    case OBD_ENEGATIVE: return "negative response";
    case OBD_EMODE: return "not a mode 01 reply";
    case OBD_EINVAL: return "invalid argument";
    }
    return "unknown status";
}
