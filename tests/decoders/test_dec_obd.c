/* test_dec_obd: ISO 15765-2 reassembly and J1979 mode 01 PIDs against python-OBD's vectors. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "isotp.h"
#include "json_mini.h"
#include "obd.h"

static size_t hex_bytes(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (*hex && n < cap) {
        while (*hex == ' ')
            hex++;
        if (!hex[0] || !hex[1])
            break;
        unsigned b;
        if (sscanf(hex, "%2x", &b) != 1)
            break;
        out[n++] = (uint8_t)b;
        hex += 2;
    }
    return n;
}

static void test_pid_vectors(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/golden/obd_pid_vectors.json", &len);
    assert_non_null(text);
    jv all;
    assert_true(jv_parse(text, len, &all));
    free(text);
    size_t vectors = 0, checks = 0;
    for (size_t i = 0; i < all.n; i++) {
        const jv *v = &all.items[i];
        const jv *pl = jv_get(v, "pids"), *exp = jv_get(v, "expected"), *tol = jv_get(v, "tol");
        const char *unit = jv_get(v, "unit")->str;
        uint8_t data[8];
        size_t n = hex_bytes(jv_get(v, "data")->str, data, sizeof data);
        for (size_t k = 0; k < pl->n; k++) {
            uint8_t pid = (uint8_t)strtoul(pl->items[k].str, NULL, 16);
            const uint8_t *d = data;
            size_t dn = n;
            /* python-OBD feeds PID 0D two bytes; on the wire it has one (the last here). */
            if (pid == 0x0D && n == 2) {
                d = data + 1;
                dn = 1;
            }
            obd_value out;
            obd_status st = obd_decode_pid(pid, d, dn, &out);
            if (strncmp(unit, "enum", 4) == 0) {
                if (exp->type == JV_NULL) {
                    if (st != OBD_EVALUE)
                        fail_msg("vector %zu pid %02X: accepted an undefined code", i, pid);
                } else if (st != OBD_OK) {
                    fail_msg("vector %zu pid %02X: %s", i, pid, obd_strerror(st));
                }
            } else if (strcmp(unit, "bool") == 0) {
                assert_int_equal(st, OBD_OK);
                assert_true(out.value == (exp->b ? 1.0 : 0.0));
            } else if (strcmp(unit, "bits") == 0) {
                assert_int_equal(st, OBD_OK);
                for (unsigned b = 0; b < 32; b++)
                    assert_int_equal((out.bitmap >> (31 - b)) & 1u, exp->str[b] == '1');
                assert_true(obd_pid_supported(pid, out.bitmap, (uint8_t)(pid + 1)) ==
                            (exp->str[0] == '1'));
            } else {
                if (st != OBD_OK)
                    fail_msg("vector %zu pid %02X: %s", i, pid, obd_strerror(st));
                double t = tol && tol->type == JV_NUM ? tol->num * fmax(1, fabs(exp->num))
                                                      : 1e-9 * fmax(1, fabs(exp->num));
                if (fabs(out.value - exp->num) > t)
                    fail_msg("vector %zu pid %02X: %.9g, expected %.9g", i, pid, out.value,
                             exp->num);
                if (strcmp(out.unit, unit) != 0)
                    fail_msg("vector %zu pid %02X: unit %s, expected %s", i, pid, out.unit, unit);
            }
            checks++;
        }
        vectors++;
    }
    printf("obd pid vectors: %zu/75 vectors, %zu PID checks\n", vectors, checks);
    assert_int_equal(vectors, 75);
    jv_free(&all);
}

static void test_isotp_python_obd_cases(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/golden/isotp_python_obd_cases.json", &len);
    assert_non_null(text);
    jv all;
    assert_true(jv_parse(text, len, &all));
    free(text);
    size_t cases = 0;
    for (size_t i = 0; i < all.n; i++) {
        const jv *c = &all.items[i], *lines = jv_get(c, "lines"), *exp = jv_get(c, "expect");
        static isotp_rx rx;
        isotp_rx_init(&rx, 0);
        size_t done = 0;
        uint8_t got[64][64];
        size_t got_len[64];
        uint32_t got_id[64];
        size_t ff_len = 0;
        for (size_t k = 0; k < lines->n; k++) {
            const char *l = lines->items[k].str;
            uint32_t id = (uint32_t)strtoul(l, NULL, 16);
            uint8_t d[8];
            size_t n = hex_bytes(l + 4, d, sizeof d);
            if (k == 0 && n >= 2 && (d[0] >> 4) == 1)
                ff_len = (size_t)(d[0] & 0x0F) << 8 | d[1];
            isotp_msg m;
            isotp_status st = isotp_rx_frame(&rx, id, false, d, n, (int64_t)k * 1000000, &m);
            if (st == ISOTP_DONE && done < 64) {
                memcpy(got[done], m.data, m.len < 64 ? m.len : 64);
                got_len[done] = m.len;
                got_id[done] = m.id;
                done++;
            }
        }
        if (exp->type == JV_NULL) {
            assert_int_equal(done, 0);
        } else if (exp->type == JV_STR) { /* three ECUs */
            assert_int_equal(done, 3);
            assert_int_equal(got_id[0], 0x7E8);
            assert_int_equal(got_id[1], 0x7EB);
            assert_int_equal(got_id[2], 0x7EA);
        } else {
            uint8_t want[64];
            size_t wn = hex_bytes(jv_get(exp, "data")->str, want, sizeof want);
            if (ff_len > wn) {
                /* python-OBD truncates; a strict reassembler waits, then times out. */
                assert_int_equal(done, 0);
                assert_int_equal(isotp_rx_expire(&rx, 2000000000), 1);
            } else {
                assert_int_equal(done, 1);
                assert_int_equal(got_len[0], wn);
                assert_memory_equal(got[0], want, wn);
                const jv *ecu = jv_get(exp, "ecu_tx_id");
                if (ecu)
                    assert_int_equal(got_id[0], strtoul(ecu->str, NULL, 16));
            }
        }
        cases++;
    }
    printf("isotp python-OBD cases: %zu/9\n", cases);
    assert_int_equal(cases, 9);
    jv_free(&all);
}

static isotp_status feed(isotp_rx *rx, uint32_t id, bool ext, const char *hex, int64_t t_ms,
                         isotp_msg *m)
{
    uint8_t d[64];
    size_t n = hex_bytes(hex, d, sizeof d);
    return isotp_rx_frame(rx, id, ext, d, n, t_ms * 1000000, m);
}

static void test_isotp_state_machine(void **state)
{
    (void)state;
    static isotp_rx rx;
    isotp_rx_init(&rx, 0);
    isotp_msg m;
    /* VIN reply (20 bytes), interleaved with a second ECU's SF, the tester's FC seen passively. */
    assert_int_equal(feed(&rx, 0x7E8, false, "10 14 49 02 01 31 44 34", 0, &m), ISOTP_NONE);
    assert_int_equal(feed(&rx, 0x7E0, false, "30 00 00 00 00 00 00 00", 1, &m), ISOTP_FLOW);
    assert_int_equal(m.kind, ISOTP_ID_REQUEST);
    assert_int_equal(m.fc_status, 0);
    assert_int_equal(feed(&rx, 0x7E9, false, "04 41 0D 32 00 00 00 00", 2, &m), ISOTP_DONE);
    assert_int_equal(m.ecu, 1);
    assert_int_equal(m.len, 4);
    assert_int_equal(feed(&rx, 0x7E8, false, "21 47 48 35 38 35 41 45", 3, &m), ISOTP_NONE);
    assert_int_equal(feed(&rx, 0x7E8, false, "22 33 31 38 33 35 37 37", 4, &m), ISOTP_DONE);
    assert_int_equal(m.len, 20);
    assert_memory_equal(m.data, "\x49\x02\x01" "1D4GH585AE3183577", 20);
    /* Sequence error. */
    assert_int_equal(feed(&rx, 0x7E8, false, "10 14 49 02 01 31 44 34", 10, &m), ISOTP_NONE);
    assert_int_equal(feed(&rx, 0x7E8, false, "22 47 48 35 38 35 41 45", 11, &m), ISOTP_ESEQ);
    assert_int_equal(feed(&rx, 0x7E8, false, "23 47 48 35 38 35 41 45", 12, &m),
                     ISOTP_EUNEXPECTED);
    /* Timeout driven by the time stamps: 1.5 s gap. */
    assert_int_equal(feed(&rx, 0x7E8, false, "10 14 49 02 01 31 44 34", 20, &m), ISOTP_NONE);
    assert_int_equal(feed(&rx, 0x7E8, false, "21 47 48 35 38 35 41 45", 1520, &m),
                     ISOTP_ETIMEOUT);
    /* A new FF replaces an unfinished one. */
    assert_int_equal(feed(&rx, 0x7E8, false, "10 14 49 02 01 31 44 34", 2000, &m), ISOTP_NONE);
    assert_int_equal(feed(&rx, 0x7E8, false, "10 09 49 02 01 31 44 34", 2001, &m), ISOTP_EABORTED);
    assert_int_equal(feed(&rx, 0x7E8, false, "21 47 48 AA AA AA AA AA", 2002, &m), ISOTP_DONE);
    assert_int_equal(m.len, 9);
    /* 29-bit addressing: ECU 0x10 answers the tester F1; sequence number wraps 15 -> 0. */
    assert_int_equal(feed(&rx, 0x18DAF110, true, "10 76 49 02 01 00 00 00", 3000, &m), ISOTP_NONE);
    int t = 3001;
    for (unsigned sn = 1; sn <= 16; sn++) {
        char hex[32];
        snprintf(hex, sizeof hex, "%X%X 01 02 03 04 05 06 07", 2, sn & 0xF);
        isotp_status st = feed(&rx, 0x18DAF110, true, hex, t++, &m);
        assert_int_equal(st, sn < 16 ? ISOTP_NONE : ISOTP_DONE);
    }
    assert_int_equal(m.len, 0x76);
    assert_int_equal(m.ecu, 0x10);
    assert_int_equal(m.kind, ISOTP_ID_RESPONSE);
    /* Passive listening: another tool's functional request. */
    assert_int_equal(feed(&rx, 0x7DF, false, "02 01 0C 55 55 55 55 55", 4000, &m), ISOTP_DONE);
    assert_int_equal(m.kind, ISOTP_ID_REQUEST);
    assert_int_equal(m.ecu, 0xFF);
    assert_int_equal(feed(&rx, 0x18DB33F1, true, "02 01 0D", 4001, &m), ISOTP_DONE);
    assert_int_equal(m.kind, ISOTP_ID_REQUEST);
    /* Not diagnostic, malformed. */
    assert_int_equal(feed(&rx, 0x123, false, "02 01 0C", 5000, &m), ISOTP_EIGNORED);
    assert_int_equal(feed(&rx, 0x7E8, false, "", 5000, &m), ISOTP_EFRAME);
    assert_int_equal(feed(&rx, 0x7E8, false, "05 41 0C", 5000, &m), ISOTP_EFRAME);
    assert_int_equal(feed(&rx, 0x7E8, false, "10 05 41 0C 00 00 00 00", 5000, &m), ISOTP_EFRAME);
    assert_int_equal(feed(&rx, 0x7E8, false, "40 00", 5000, &m), ISOTP_EFRAME);
    assert_int_equal(feed(&rx, 0x7E8, false, "33 00 00", 5000, &m), ISOTP_EFRAME);
    /* CAN FD single frame escape. */
    assert_int_equal(feed(&rx, 0x7E8, false,
                          "00 0A 41 00 01 02 03 04 05 06 07 08 00 00 00 00 00 00 00 00", 6000, &m),
                     ISOTP_DONE);
    assert_int_equal(m.len, 10);
}

static void test_obd_reply_and_request(void **state)
{
    (void)state;
    const uint8_t reply[] = {0x41, 0x0C, 0x1A, 0xF8, 0x0D, 0x32, 0xA6, 0x00, 0x01, 0xE2, 0x40};
    obd_value v[6];
    size_t n;
    assert_int_equal(obd_decode_reply(reply, sizeof reply, v, 6, &n), OBD_OK);
    assert_int_equal(n, 3);
    assert_true(fabs(v[0].value - 1726) < 1e-9);
    assert_string_equal(v[0].unit, "rpm");
    assert_true(fabs(v[1].value - 50) < 1e-9);
    assert_true(fabs(v[2].value - 12345.6) < 1e-9);
    assert_string_equal(v[2].name, "odometer");
    const uint8_t neg[] = {0x7F, 0x01, 0x12};
    assert_int_equal(obd_decode_reply(neg, 3, v, 6, &n), OBD_ENEGATIVE);
    assert_true(v[0].value == 0x12);
    const uint8_t shortr[] = {0x41, 0x0C, 0x1A};
    assert_int_equal(obd_decode_reply(shortr, 3, v, 6, &n), OBD_ELEN);
    const uint8_t unk[] = {0x41, 0x0D, 0x10, 0xFE, 0x00};
    assert_int_equal(obd_decode_reply(unk, 5, v, 6, &n), OBD_EUNKNOWN);
    assert_int_equal(n, 1);
    assert_int_equal(obd_decode_reply(unk, 5, v, 6, &n) == OBD_EUNKNOWN, 1);
    const uint8_t mode2[] = {0x42, 0x0C, 0x00};
    assert_int_equal(obd_decode_reply(mode2, 3, v, 6, &n), OBD_EMODE);
    /* Every PID the issue lists is decoded. */
    static const uint8_t listed[] = {0x00, 0x20, 0x40, 0x04, 0x05, 0x0C, 0x0D, 0x0F, 0x10, 0x11,
                                     0x1F, 0x2F, 0x31, 0x33, 0x42, 0x46, 0x49, 0x5B, 0x5C, 0x5E,
                                     0xA6};
    const uint8_t zeros[4] = {0};
    for (size_t i = 0; i < sizeof listed; i++)
        assert_int_equal(obd_decode_pid(listed[i], zeros, 4, v), OBD_OK);
    assert_int_equal(obd_decode_pid(0x0C, zeros, 1, v), OBD_ELEN);
    /* Request encoder. */
    uint8_t f[8];
    const uint8_t p[] = {0x0C, 0x0D};
    assert_int_equal(obd_encode_request(p, 2, 0xCC, f), 8);
    assert_memory_equal(f, "\x03\x01\x0C\x0D\xCC\xCC\xCC\xCC", 8);
    assert_int_equal(obd_encode_request(p, 0, 0, f), 0);
    assert_int_equal(obd_encode_request(p, 7, 0, f), 0);
    assert_int_equal(isotp_encode_fc(0, 0, 0, 0x00, f), 8);
    assert_memory_equal(f, "\x30\x00\x00\x00\x00\x00\x00\x00", 8);
    assert_int_equal(isotp_encode_sf(p, 2, 0x55, f), 8);
    assert_memory_equal(f, "\x02\x0C\x0D\x55\x55\x55\x55\x55", 8);
    assert_int_equal(isotp_encode_sf(p, 8, 0x55, f), 0);
    assert_true(obd_pid_supported(0x00, 0x80000001u, 0x01));
    assert_true(obd_pid_supported(0x00, 0x80000001u, 0x20));
    assert_false(obd_pid_supported(0x00, 0x80000001u, 0x02));
    assert_false(obd_pid_supported(0x20, 0xFFFFFFFFu, 0x20));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pid_vectors),
        cmocka_unit_test(test_isotp_python_obd_cases),
        cmocka_unit_test(test_isotp_state_machine),
        cmocka_unit_test(test_obd_reply_and_request),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
