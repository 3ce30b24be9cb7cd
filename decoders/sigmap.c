/* sigmap: a line parser for signal maps and their binding to a loaded DBC. */
#include "sigmap.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const input_names[SIGMAP_N_INPUTS] = {
    "pack_voltage_v", "pack_current_a", "motor_rpm", "motor_current_a", "motor_voltage_v",
    "battery_temp_c", "motor_temp_c", "controller_temp_c", "throttle_pct", "regen", "brake",
    "reverse", "fault", "speed_kmh", "soc_pct", "air_temp_c", "aux_kw"};

const char *sigmap_input_name(sigmap_input in)
{
    return (unsigned)in < SIGMAP_N_INPUTS ? input_names[in] : NULL;
}

static bool is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r';
}

static bool is_name_char(char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
           c == '_' || (unsigned char)c >= 0x80;
}

static bool fail(sigmap_error *err, const char *file, int line, const char *key, const char *why)
{
    if (err)
        snprintf(err->text, sizeof err->text, "%s:%d: %s: %s", file ? file : "<map>", line,
                 key, why);
    return false;
}

/* A number token: copies at most 63 characters for strtod. */
static bool number(const char *p, size_t n, double *v)
{
    char buf[64];
    if (n == 0 || n >= sizeof buf)
        return false;
    memcpy(buf, p, n);
    buf[n] = '\0';
    char *end;
    *v = strtod(buf, &end);
    return *end == '\0';
}

bool sigmap_parse(const char *text, size_t len, const char *filename, sigmap *out,
                  sigmap_error *err)
{
    if (!out || (!text && len))
        return fail(err, filename, 0, "-", "no input");
    memset(out, 0, sizeof *out);
    size_t pos = 0;
    int line = 0;
    while (pos < len) {
        size_t s = pos, e = pos;
        while (e < len && text[e] != '\n')
            e++;
        pos = e + 1;
        line++;
        /* Strip the comment, then white space. */
        for (size_t i = s; i < e; i++)
            if (text[i] == '#' || text[i] == ';') {
                e = i;
                break;
            }
        while (s < e && is_space(text[s]))
            s++;
        while (e > s && is_space(text[e - 1]))
            e--;
        if (s == e || text[s] == '[')
            continue;
        size_t k = s;
        while (k < e && is_name_char(text[k]))
            k++;
        char key[64];
        size_t kl = k - s < sizeof key - 1 ? k - s : sizeof key - 1;
        memcpy(key, text + s, kl);
        key[kl] = '\0';
        if (kl == 0)
            return fail(err, filename, line, "-", "expected an input name");
        int input = -1;
        for (int i = 0; i < SIGMAP_N_INPUTS; i++)
            if (strcmp(key, input_names[i]) == 0)
                input = i;
        if (input < 0)
            return fail(err, filename, line, key, "unknown model input");
        for (size_t i = 0; i < out->n; i++)
            if ((int)out->e[i].input == input)
                return fail(err, filename, line, key, "given twice");
        while (k < e && is_space(text[k]))
            k++;
        if (k >= e || text[k] != '=')
            return fail(err, filename, line, key, "expected '='");
        k++;
        while (k < e && is_space(text[k]))
            k++;
        sigmap_entry *en = &out->e[out->n];
        en->input = (sigmap_input)input;
        en->scale = 1.0;
        en->line = line;
        en->sig_index = -1;
        size_t m0 = k;
        while (k < e && is_name_char(text[k]))
            k++;
        if (k == m0 || k >= e || text[k] != '.' || k - m0 >= sizeof en->message)
            return fail(err, filename, line, key, "expected MESSAGE.SIGNAL");
        memcpy(en->message, text + m0, k - m0);
        k++;
        size_t s0 = k;
        while (k < e && is_name_char(text[k]))
            k++;
        if (k == s0 || k - s0 >= sizeof en->signal)
            return fail(err, filename, line, key, "expected MESSAGE.SIGNAL");
        memcpy(en->signal, text + s0, k - s0);
        double nums[2];
        int nn = 0;
        while (k < e) {
            while (k < e && is_space(text[k]))
                k++;
            if (k >= e)
                break;
            size_t t0 = k;
            while (k < e && !is_space(text[k]))
                k++;
            if (nn >= 2 || !number(text + t0, k - t0, &nums[nn]))
                return fail(err, filename, line, key, "expected [scale [offset]] numbers");
            nn++;
        }
        if (nn >= 1)
            en->scale = nums[0];
        if (nn >= 2)
            en->offset = nums[1];
        out->n++;
    }
    return true;
}

bool sigmap_bind(sigmap *map, const dbc_db *db, const char *filename, sigmap_error *err)
{
    if (!map || !db)
        return fail(err, filename, 0, "-", "no map or database");
    for (size_t i = 0; i < map->n; i++) {
        sigmap_entry *en = &map->e[i];
        const char *key = input_names[en->input];
        en->msg = dbc_find_by_name(db, en->message);
        if (!en->msg)
            return fail(err, filename, en->line, key, "message not in the DBC");
        en->sig_index = dbc_signal_index(en->msg, en->signal);
        if (en->sig_index < 0)
            return fail(err, filename, en->line, key, "signal not in that message");
    }
    return true;
}

int sigmap_out_of_range(const dbc_signal *s, double value)
{
    double tol = fabs(s->factor) / 2.0;
    if (s->minimum == 0.0 && s->maximum == 0.0) /* the DBC's "no range" */
        return 0;
    return !(value >= s->minimum - tol && value <= s->maximum + tol);
}

size_t sigmap_apply(const sigmap *map, const dbc_message *m, const dbc_value *values,
                    double inputs[SIGMAP_N_INPUTS], bool have[SIGMAP_N_INPUTS],
                    bool out_of_range[SIGMAP_N_INPUTS])
{
    size_t n = 0;
    for (size_t i = 0; i < map->n; i++) {
        const sigmap_entry *en = &map->e[i];
        if (en->msg != m || en->sig_index < 0 || !values[en->sig_index].present)
            continue;
        if (sigmap_out_of_range(&m->signals[en->sig_index], values[en->sig_index].value)) {
            if (out_of_range)
                out_of_range[en->input] = true;
            continue;
        }
        inputs[en->input] = values[en->sig_index].value * en->scale + en->offset;
        have[en->input] = true;
        n++;
    }
    return n;
}
