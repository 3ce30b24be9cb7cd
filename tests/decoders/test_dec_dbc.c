/* test_dec_dbc: DBC loader and decoder against cantools' vectors, cantools decodes of real
 * frames, every reference DBC, the NetGain layout and load-error positions. */
#include <dirent.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "dbc.h"
#include "json_mini.h"
#include "sigmap.h"

static dbc_db *load_path(const char *path)
{
    size_t n;
    char *text = read_file_all(path, &n);
    if (!text) {
        fprintf(stderr, "cannot read %s\n", path);
        return NULL;
    }
    dbc_db *db = NULL;
    dbc_error err;
    dbc_status st = dbc_load(text, n, path, &db, &err);
    if (st != DBC_OK)
        fprintf(stderr, "%s\n", err.text);
    free(text);
    return db;
}

static jv load_json(const char *path)
{
    size_t n;
    char *text = read_file_all(path, &n);
    assert_non_null(text);
    jv v;
    assert_true(jv_parse(text, n, &v));
    free(text);
    return v;
}

static size_t hex_bytes(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = 0;
    while (hex[0] && hex[1] && n < cap) {
        unsigned b;
        sscanf(hex, "%2x", &b);
        out[n++] = (uint8_t)b;
        hex += 2;
    }
    return n;
}

static bool close_enough(double got, double want)
{
    double tol = 1e-6 * fmax(1.0, fabs(want));
    return fabs(got - want) <= tol;
}

static void test_load_every_reference_dbc(void **state)
{
    (void)state;
    static const char *const dirs[] = {"cantools", "opendbc", "nissan-leaf", "ovms", "kelly"};
    size_t loaded = 0;
    for (size_t d = 0; d < sizeof dirs / sizeof *dirs; d++) {
        char dir[512];
        snprintf(dir, sizeof dir, "%s/dbc/%s", DEC_DATA_DIR, dirs[d]);
        DIR *dp = opendir(dir);
        assert_non_null(dp);
        struct dirent *de;
        while ((de = readdir(dp))) {
            size_t l = strlen(de->d_name);
            if (l < 4 || (strcmp(de->d_name + l - 4, ".dbc") && strcmp(de->d_name + l - 4, ".DBC")))
                continue;
            char path[1024];
            snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
            dbc_db *db = load_path(path);
            if (!db)
                fail_msg("failed to load %s", path);
            /* Every message is there: as many as lines starting with "BO_ ". */
            size_t n, bo = 0;
            char *text = read_file_all(path, &n);
            for (size_t i = 0; i + 4 <= n; i++)
                if ((i == 0 || text[i - 1] == '\n') && memcmp(text + i, "BO_ ", 4) == 0)
                    bo++;
            free(text);
            if (bo != dbc_message_count(db))
                fail_msg("%s: %zu messages, %zu BO_ lines", path, dbc_message_count(db), bo);
            loaded++;
            dbc_free(db);
        }
        closedir(dp);
    }
    printf("loaded %zu reference DBC files\n", loaded);
    assert_int_equal(loaded, 106);
}

static void test_cantools_vectors(void **state)
{
    (void)state;
    jv all = load_json(DEC_DATA_DIR "/golden/cantools_vectors.json");
    assert_int_equal(all.type, JV_ARR);
    size_t passed = 0;
    for (size_t i = 0; i < all.n; i++) {
        const jv *v = &all.items[i];
        char path[512];
        snprintf(path, sizeof path, "%s/dbc/cantools/%s", DEC_DATA_DIR, jv_get(v, "dbc")->str);
        dbc_db *db = load_path(path);
        assert_non_null(db);
        const dbc_message *m = NULL;
        const jv *fid = jv_get(v, "frame_id");
        if (fid && fid->type == JV_NUM) {
            m = dbc_find(db, (uint32_t)fid->num, false);
            if (!m)
                m = dbc_find(db, (uint32_t)fid->num, true);
        } else {
            m = dbc_find_by_name(db, jv_get(v, "message")->str);
        }
        assert_non_null(m);
        uint8_t data[64];
        size_t n = hex_bytes(jv_get(v, "data")->str, data, sizeof data);
        bool trunc = jv_get(v, "allow_truncated")->b;
        bool choices = jv_get(v, "decode_choices")->b;
        bool scaling = jv_get(v, "scaling")->b;
        dbc_value out[256];
        assert_true(m->n_signals <= 256);
        /* cantools' decode ignores bytes past the message length. */
        unsigned flags = DBC_ALLOW_LONG | (trunc ? DBC_ALLOW_TRUNCATED : 0);
        if (dbc_decode(m, data, n, flags, out) != DBC_OK)
            fail_msg("vector %zu: decode failed", i);
        const jv *exp = jv_get(v, "expected");
        size_t present = 0;
        for (size_t k = 0; k < m->n_signals; k++)
            present += out[k].present;
        if (present != exp->n)
            fail_msg("vector %zu: %zu signals present, expected %zu", i, present, exp->n);
        for (size_t k = 0; k < exp->n; k++) {
            int si = dbc_signal_index(m, exp->keys[k]);
            if (si < 0 || !out[si].present)
                fail_msg("vector %zu: signal %s missing", i, exp->keys[k]);
            const jv *e = &exp->items[k];
            const dbc_signal *s = &m->signals[si];
            if (e->type == JV_STR) {
                assert_true(choices);
                const char *name = dbc_choice_name(s, (int64_t)out[si].raw);
                if (!name || strcmp(name, e->str) != 0)
                    fail_msg("vector %zu: %s = %s, expected %s", i, exp->keys[k],
                             name ? name : "(none)", e->str);
            } else {
                double got = scaling ? out[si].value : out[si].raw;
                if (!close_enough(got, e->num))
                    fail_msg("vector %zu: %s = %.17g, expected %.17g", i, exp->keys[k], got,
                             e->num);
            }
        }
        passed++;
        dbc_free(db);
    }
    printf("cantools vectors: %zu/%zu passed\n", passed, all.n);
    assert_int_equal(passed, 43);
    jv_free(&all);
}

static void test_derived_decodes(void **state)
{
    (void)state;
    size_t len;
    char *text = read_file_all(DEC_DATA_DIR "/golden/derived_cantools_decodes.jsonl", &len);
    assert_non_null(text);
    size_t passed = 0, lines = 0;
    char cur_dbc[256] = "";
    dbc_db *db = NULL;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
        jv v;
        assert_true(jv_parse(line, strlen(line), &v));
        lines++;
        const char *dbcname = jv_get(&v, "dbc")->str;
        if (strcmp(dbcname, cur_dbc) != 0) {
            dbc_free(db);
            const char *base = strrchr(dbcname, '/') + 1;
            char path[512];
            snprintf(path, sizeof path, "%s/dbc/%s/%s", DEC_DATA_DIR,
                     strstr(dbcname, "kls") ? "kelly" : "opendbc", base);
            db = load_path(path);
            assert_non_null(db);
            snprintf(cur_dbc, sizeof cur_dbc, "%s", dbcname);
        }
        const jv *ext = jv_get(&v, "extended");
        uint32_t id = (uint32_t)jv_get(&v, "frame_id")->num;
        const dbc_message *m = dbc_find(db, id, ext && ext->b);
        assert_non_null(m);
        assert_string_equal(m->name, jv_get(&v, "message")->str);
        uint8_t data[64];
        size_t n = hex_bytes(jv_get(&v, "data")->str, data, sizeof data);
        dbc_value out[256];
        assert_int_equal(dbc_decode(m, data, n, 0, out), DBC_OK);
        const jv *dec = jv_get(&v, "decoded");
        for (size_t k = 0; k < dec->n; k++) {
            int si = dbc_signal_index(m, dec->keys[k]);
            assert_true(si >= 0 && out[si].present);
            if (!close_enough(out[si].value, dec->items[k].num))
                fail_msg("line %zu: %s = %.17g, expected %.17g", lines, dec->keys[k],
                         out[si].value, dec->items[k].num);
        }
        passed++;
        jv_free(&v);
    }
    dbc_free(db);
    free(text);
    printf("derived cantools decodes: %zu/%zu passed\n", passed, lines);
    assert_int_equal(passed, 393);
}

static void test_netgain_layout(void **state)
{
    (void)state;
    dbc_db *db = load_path(NETGAIN_DBC);
    assert_non_null(db);
    assert_int_equal(dbc_db_warnings(db), 0);
    const dbc_message *st = dbc_find(db, 0x18FF10EF, true);
    const dbc_message *mo = dbc_find(db, 0x18FF11EF, true);
    assert_non_null(st);
    assert_non_null(mo);
    assert_null(dbc_find(db, 0x18FF10EF, false));
    assert_string_equal(st->name, "NETGAIN_STATUS");
    assert_int_equal(st->cycle_time_ms, 100);
    assert_int_equal(mo->cycle_time_ms, 100);
    /* 369.4 V, -12.3 A (charging), 2500 rpm, 25 degC, Regen + Reverse. */
    const uint8_t s1[8] = {0x6E, 0x0E, 0x85, 0xFF, 0xC4, 0x09, 65, 0x0A};
    dbc_value v[16];
    assert_int_equal(dbc_decode(st, s1, 8, 0, v), DBC_OK);
    assert_true(close_enough(v[dbc_signal_index(st, "PackVoltage")].value, 369.4));
    assert_true(close_enough(v[dbc_signal_index(st, "PackCurrent")].value, -12.3));
    assert_true(close_enough(v[dbc_signal_index(st, "MotorRPM")].value, 2500));
    assert_true(close_enough(v[dbc_signal_index(st, "ControllerTemp")].value, 25));
    assert_true(close_enough(v[dbc_signal_index(st, "Fault")].value, 0));
    assert_true(close_enough(v[dbc_signal_index(st, "Regen")].value, 1));
    assert_true(close_enough(v[dbc_signal_index(st, "Brake")].value, 0));
    assert_true(close_enough(v[dbc_signal_index(st, "Reverse")].value, 1));
    /* Motorola: 0x0123 = 29.1 A, 0x0E6E = 369.4 V; throttle 0xC8/2 = 100 %. */
    const uint8_t m1[8] = {0x01, 0x23, 0x0E, 0x6E, 0xC8, 80, 60, 0xF7};
    assert_int_equal(dbc_decode(mo, m1, 8, 0, v), DBC_OK);
    assert_true(close_enough(v[dbc_signal_index(mo, "MotorCurrent")].value, 29.1));
    assert_true(close_enough(v[dbc_signal_index(mo, "MotorVoltage")].value, 369.4));
    assert_true(close_enough(v[dbc_signal_index(mo, "Throttle")].value, 100));
    assert_true(close_enough(v[dbc_signal_index(mo, "MotorTemp")].value, 40));
    assert_true(close_enough(v[dbc_signal_index(mo, "BatteryTemp")].value, 20));
    assert_true(close_enough(v[dbc_signal_index(mo, "Counter")].value, 7));
    /* Wrong sizes are statuses. */
    assert_int_equal(dbc_decode(mo, m1, 7, 0, v), DBC_ESHORT);
    assert_int_equal(dbc_decode(mo, m1, 8, 0, NULL), DBC_EINVAL);
    dbc_free(db);
}

static void expect_error(const char *text, int line, int col, const char *needle)
{
    dbc_db *db = (dbc_db *)1;
    dbc_error err;
    dbc_status st = dbc_load(text, strlen(text), "t.dbc", &db, &err);
    if (st != DBC_ESYNTAX)
        fail_msg("expected a syntax error for: %s", text);
    assert_null(db);
    if (err.line != line || err.column != col || !strstr(err.text, needle))
        fail_msg("got '%s' (%d:%d), expected %d:%d '%s'", err.text, err.line, err.column, line,
                 col, needle);
    assert_true(strncmp(err.text, "t.dbc:", 6) == 0);
}

static void test_load_errors(void **state)
{
    (void)state;
    expect_error("BO_ 100 A: 8 X\n SG_ S : 0|8@2+ (1,0) [0|1] \"\" X\n", 2, 14, "byte order");
    expect_error("BO_ 100 A: 8 X\r\n SG_ S : 0|8@1+ (1,0 [0|1] \"\" X\r\n", 2, 22, "expected ')'");
    expect_error("SG_ S : 0|8@1+ (1,0) [0|1] \"\" X\n", 1, 5, "before any BO_");
    expect_error("BO_ 100 A: 65 X\n", 1, 12, "message length");
    expect_error("BO_ 1073741824 A: 8 X\n", 1, 16, "29 bits");
    expect_error("\nFOO_ 1;\n", 2, 1, "unknown keyword");
    expect_error("CM_ \"abc;\n", 1, 5, "unterminated");
    expect_error("BO_ 100 A: 8 X\n SG_ S : 0|8@1+ (1,0) [0|1] \"\" X\n SG_ T m1x : 0|8@1+ (1,0) "
                 "[0|1] \"\" X\n",
                 3, 8, "multiplexer");
}

static void test_policy_and_odd_inputs(void **state)
{
    (void)state;
    /* Headerless, CRLF, Latin-1 unit, id over 11 bits without bit 31, pseudo message. */
    const char *text = "BO_ 506855454 A: 1 X\r\n SG_ T : 0|8@1- (1,-40) [0|1] \"\xB0" "C\" X\r\n"
                       "BO_ 3221225472 VECTOR__INDEPENDENT_SIG_MSG: 0 Vector__XXX\r\n"
                       " SG_ Z : 0|8@1+ (1,0) [0|1] \"\" X\r\n";
    dbc_db *db;
    dbc_error err;
    assert_int_equal(dbc_load(text, strlen(text), "t.dbc", &db, &err), DBC_OK);
    assert_int_equal(dbc_db_warnings(db), 1);
    const dbc_message *m = dbc_find(db, 506855454, true);
    assert_non_null(m);
    assert_string_equal(m->signals[0].unit, "\xC2\xB0" "C");
    assert_null(dbc_find(db, 0, true));
    assert_true(dbc_message_at(db, 1)->pseudo);
    const uint8_t d[1] = {0xFF};
    dbc_value v[1];
    assert_int_equal(dbc_decode(m, d, 1, 0, v), DBC_OK);
    assert_true(close_enough(v[0].value, -41));
    dbc_free(db);
    /* Totality on an empty text. */
    assert_int_equal(dbc_load("", 0, NULL, &db, NULL), DBC_OK);
    assert_int_equal(dbc_message_count(db), 0);
    assert_null(dbc_find(db, 1, false));
    dbc_free(db);
}

static void test_netgain_map(void **state)
{
    (void)state;
    dbc_db *db = load_path(NETGAIN_DBC);
    assert_non_null(db);
    size_t n;
    char *text = read_file_all(NETGAIN_MAP, &n);
    assert_non_null(text);
    sigmap map;
    sigmap_error err;
    if (!sigmap_parse(text, n, "netgain.map", &map, &err) ||
        !sigmap_bind(&map, db, "netgain.map", &err))
        fail_msg("%s", err.text);
    free(text);
    assert_int_equal(map.n, 13);
    const dbc_message *st = dbc_find(db, 0x18FF10EF, true);
    const uint8_t s1[8] = {0x6E, 0x0E, 0x85, 0xFF, 0xC4, 0x09, 65, 0x0A};
    dbc_value v[16];
    assert_int_equal(dbc_decode(st, s1, 8, 0, v), DBC_OK);
    double in[SIGMAP_N_INPUTS] = {0};
    bool have[SIGMAP_N_INPUTS] = {0};
    assert_int_equal(sigmap_apply(&map, st, v, in, have, NULL), 8);
    assert_true(have[SIGMAP_PACK_VOLTAGE_V] && have[SIGMAP_PACK_CURRENT_A]);
    assert_false(have[SIGMAP_BATTERY_TEMP_C]);
    assert_true(close_enough(in[SIGMAP_PACK_VOLTAGE_V], 369.4));
    assert_true(close_enough(in[SIGMAP_PACK_CURRENT_A], -12.3));
    assert_true(close_enough(in[SIGMAP_REGEN], 1));

    /* Scale/offset, sections, comments, errors as file:line: key: why. */
    const char *ok = "[signals]\n; c\npack_current_a = NETGAIN_STATUS.PackCurrent -1 0.5 # x\n";
    assert_true(sigmap_parse(ok, strlen(ok), "m", &map, &err));
    assert_true(sigmap_bind(&map, db, "m", &err));
    assert_true(close_enough(map.e[0].scale, -1) && close_enough(map.e[0].offset, 0.5));
    static const struct {
        const char *text, *msg;
    } bad[] = {
        {"\nspeed = A.B\n", "m:2: speed: unknown model input"},
        {"motor_rpm A.B\n", "m:1: motor_rpm: expected '='"},
        {"motor_rpm = AB\n", "m:1: motor_rpm: expected MESSAGE.SIGNAL"},
        {"motor_rpm = A.B x\n", "m:1: motor_rpm: expected [scale [offset]] numbers"},
        {"motor_rpm = A.B\nmotor_rpm = A.B\n", "m:2: motor_rpm: given twice"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        assert_false(sigmap_parse(bad[i].text, strlen(bad[i].text), "m", &map, &err));
        assert_string_equal(err.text, bad[i].msg);
    }
    const char *unbound = "motor_rpm = NETGAIN_STATUS.Nope\n";
    assert_true(sigmap_parse(unbound, strlen(unbound), "m", &map, &err));
    assert_false(sigmap_bind(&map, db, "m", &err));
    assert_string_equal(err.text, "m:1: motor_rpm: signal not in that message");
    dbc_free(db);
}

static void expect_present(const dbc_message *m, const dbc_value *v, const char *const *names,
                           size_t n)
{
    size_t present = 0;
    for (size_t i = 0; i < m->n_signals; i++)
        present += v[i].present;
    assert_int_equal(present, n);
    for (size_t i = 0; i < n; i++) {
        int k = dbc_signal_index(m, names[i]);
        if (k < 0 || !v[k].present)
            fail_msg("%s not present", names[i]);
    }
}

static void test_extended_multiplexing(void **state)
{
    (void)state;
    dbc_db *db = load_path(DEC_DATA_DIR "/dbc/cantools/issue_184_extended_mux_cascaded.dbc");
    assert_non_null(db);
    const dbc_message *m = dbc_find(db, 1, true);
    assert_non_null(m);
    dbc_value v[8];
    const uint8_t a1[8] = {1, 5, 6, 7};
    assert_int_equal(dbc_decode(m, a1, 8, 0, v), DBC_OK);
    expect_present(m, v, (const char *const[]){"MUX_A", "muxed_A_1"}, 2);
    const uint8_t a2b0[8] = {2, 0, 0xFE, 7};
    assert_int_equal(dbc_decode(m, a2b0, 8, 0, v), DBC_OK);
    expect_present(m, v, (const char *const[]){"MUX_A", "muxed_A_2_MUX_B", "muxed_B_0"}, 3);
    assert_true(close_enough(v[dbc_signal_index(m, "muxed_B_0")].value, -2));
    const uint8_t a2b1[8] = {2, 1, 0, 0x85};
    assert_int_equal(dbc_decode(m, a2b1, 8, 0, v), DBC_OK);
    expect_present(m, v, (const char *const[]){"MUX_A", "muxed_A_2_MUX_B", "muxed_B_1"}, 3);
    dbc_free(db);

    db = load_path(DEC_DATA_DIR "/dbc/cantools/issue_184_extended_mux_multiple_values.dbc");
    assert_non_null(db);
    m = dbc_find(db, 1, true);
    for (unsigned sel = 0; sel < 8; sel++) {
        const uint8_t d[8] = {(uint8_t)sel, 9};
        assert_int_equal(dbc_decode(m, d, 8, 0, v), DBC_OK);
        const char *want = sel == 1 ? "muxed_1" : sel == 2 ? "muxed_2"
                         : (sel == 0 || (sel >= 3 && sel <= 5)) ? "muxed_0_3_4_5" : NULL;
        if (want)
            expect_present(m, v, (const char *const[]){"MUX", want}, 2);
        else
            expect_present(m, v, (const char *const[]){"MUX"}, 1);
    }
    const uint8_t neg[8] = {0xFF, 9}; /* the signed switch reads -1: nothing selected */
    assert_int_equal(dbc_decode(m, neg, 8, 0, v), DBC_OK);
    expect_present(m, v, (const char *const[]){"MUX"}, 1);
    dbc_free(db);
}

/* Property: extraction equals a bit-by-bit reading of the DBC definition, for random layouts
 * (Intel and Motorola, every start bit and length) and random 64-byte payloads. */
static int payload_bit(const uint8_t *d, int b)
{
    return (d[b / 8] >> (b % 8)) & 1;
}

static void test_extract_property(void **state)
{
    (void)state;
    uint32_t x = 2026;
    size_t checked = 0, rejected = 0;
    for (int iter = 0; iter < 20000; iter++) {
        x = x * 1664525u + 1013904223u;
        int intel = (x >> 8) & 1, len = 1 + (int)((x >> 9) % 64), start = (int)((x >> 16) % 512);
        uint8_t d[64];
        for (int i = 0; i < 64; i++) {
            x = x * 1664525u + 1013904223u;
            d[i] = (uint8_t)(x >> 24);
        }
        /* Reference: walk the bits the definition names. */
        uint64_t want = 0;
        bool fits = true;
        int pos = start;
        for (int i = 0; i < len; i++) {
            if (pos < 0 || pos >= 512) {
                fits = false;
                break;
            }
            if (intel) {
                want |= (uint64_t)payload_bit(d, pos) << i;
                pos++;
            } else {
                want |= (uint64_t)payload_bit(d, pos) << (len - 1 - i);
                pos = pos % 8 == 0 ? pos + 15 : pos - 1;
            }
        }
        char text[128];
        snprintf(text, sizeof text, "BO_ 1 M: 64 X\n SG_ S : %d|%d@%d- (1,0) [0|0] \"\" X\n", start,
                 len, intel);
        dbc_db *db;
        dbc_status st = dbc_load(text, strlen(text), "p.dbc", &db, NULL);
        if (!fits) {
            assert_int_equal(st, DBC_ESYNTAX);
            rejected++;
            continue;
        }
        assert_int_equal(st, DBC_OK);
        const dbc_message *m = dbc_message_at(db, 0);
        dbc_value v[1];
        assert_int_equal(dbc_decode(m, d, 64, 0, v), DBC_OK);
        assert_true(v[0].present);
        if (v[0].bits != want)
            fail_msg("start %d len %d %s: %llx, want %llx", start, len, intel ? "Intel" : "Motorola",
                     (unsigned long long)v[0].bits, (unsigned long long)want);
        /* Signed: the top bit extends. */
        double sv = (len < 64 && (want >> (len - 1)) & 1u)
                        ? -(double)((UINT64_C(1) << len) - want) : (double)(int64_t)want;
        if (len < 64)
            assert_true(v[0].raw == sv);
        /* One byte short of the signal: not present with ALLOW_TRUNCATED. */
        assert_int_equal(dbc_decode(m, d, m->signals[0].need_bytes - 1u, DBC_ALLOW_TRUNCATED, v),
                         DBC_OK);
        assert_false(v[0].present);
        dbc_free(db);
        checked++;
    }
    printf("extraction property: %zu layouts agree, %zu out of the frame rejected\n", checked,
           rejected);
    assert_true(checked > 10000);
}

static void test_can_fd_payloads(void **state)
{
    (void)state;
    dbc_db *db = load_path(DEC_DATA_DIR "/dbc/cantools/foobar.dbc");
    assert_non_null(db);
    const dbc_message *m = dbc_find_by_name(db, "CanFd");
    assert_non_null(m);
    assert_int_equal(m->length, 64);
    assert_true(m->extended);
    uint8_t d[64] = {0};
    for (int i = 0; i < 16; i++)
        d[i] = (uint8_t)(0xF0 + i);
    dbc_value v[4];
    assert_int_equal(dbc_decode(m, d, 64, 0, v), DBC_OK);
    assert_true(v[dbc_signal_index(m, "Fie")].bits == UINT64_C(0xF7F6F5F4F3F2F1F0));
    assert_true(v[dbc_signal_index(m, "Fas")].bits == UINT64_C(0xFFFEFDFCFBFAF9F8));
    assert_int_equal(dbc_decode(m, d, 8, 0, v), DBC_ESHORT);
    dbc_free(db);
    db = load_path(DEC_DATA_DIR "/dbc/opendbc/hyundai_canfd_generator_source.dbc");
    assert_non_null(db);
    m = dbc_find(db, 53, false);
    assert_non_null(m);
    assert_int_equal(m->length, 32);
    memset(d, 0, sizeof d);
    d[24] = 0x05; /* GEAR: bits 192-194 */
    d[5] = 0x80;  /* ACCELERATOR_PEDAL: bits 40-47 */
    dbc_value w[16];
    assert_true(m->n_signals <= 16);
    assert_int_equal(dbc_decode(m, d, 32, 0, w), DBC_OK);
    assert_true(close_enough(w[dbc_signal_index(m, "GEAR")].value, 5));
    assert_true(close_enough(w[dbc_signal_index(m, "ACCELERATOR_PEDAL")].value, 128));
    dbc_free(db);
}

static void test_ovms_crtd_decodes(void **state)
{
    (void)state;
    dbc_db *db = load_path(DEC_DATA_DIR "/dbc/ovms/vwegolf.dbc");
    assert_non_null(db);
    jv all = load_json(DEC_DATA_DIR "/golden/ovms_vwegolf_crtd_decodes.json");
    const jv *frames = jv_get(&all, "frames");
    size_t ok = 0;
    for (size_t i = 0; i < frames->n; i++) {
        const jv *f = &frames->items[i];
        /* CRTD: "<ts> <bus><R|T><11|29> <id hex> <data bytes>" */
        const char *line = jv_get(f, "line")->str;
        char bus[16];
        unsigned id;
        int off = 0;
        assert_int_equal(sscanf(line, "%*s %15s %x%n", bus, &id, &off), 2);
        uint8_t d[8];
        size_t n = 0;
        unsigned b;
        int used;
        while (n < 8 && sscanf(line + off, " %2x%n", &b, &used) == 1) {
            d[n++] = (uint8_t)b;
            off += used;
        }
        const dbc_message *m = dbc_find(db, id, strstr(bus, "29") != NULL);
        assert_non_null(m);
        assert_string_equal(m->name, jv_get(f, "message")->str);
        dbc_value v[64];
        assert_true(m->n_signals <= 64);
        assert_int_equal(dbc_decode(m, d, n, 0, v), DBC_OK);
        const jv *dec = jv_get(f, "decoded");
        for (size_t k = 0; k < dec->n; k++) {
            int si = dbc_signal_index(m, dec->keys[k]);
            assert_true(si >= 0 && v[si].present);
            if (!close_enough(v[si].value, dec->items[k].num))
                fail_msg("%s.%s = %.10g, expected %.10g", m->name, dec->keys[k], v[si].value,
                         dec->items[k].num);
        }
        ok++;
    }
    printf("ovms vwegolf crtd decodes: %zu/%zu\n", ok, frames->n);
    assert_true(ok > 0 && ok == frames->n);
    jv_free(&all);
    dbc_free(db);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_load_every_reference_dbc),
        cmocka_unit_test(test_cantools_vectors),
        cmocka_unit_test(test_derived_decodes),
        cmocka_unit_test(test_ovms_crtd_decodes),
        cmocka_unit_test(test_netgain_layout),
        cmocka_unit_test(test_netgain_map),
        cmocka_unit_test(test_extended_multiplexing),
        cmocka_unit_test(test_extract_property),
        cmocka_unit_test(test_can_fd_payloads),
        cmocka_unit_test(test_load_errors),
        cmocka_unit_test(test_policy_and_odd_inputs),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
