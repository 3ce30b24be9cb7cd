/* jsonscan: a strict JSON object check and top-level number reader (see jsonscan.h). */
#include <stdlib.h>
#include <string.h>

#include "jsonscan.h"

struct scan {
    const unsigned char *s;
    size_t n, i;
    const char *why;
};

static int fail(struct scan *c, const char *why)
{
    if (!c->why)
        c->why = why;
    return -1;
}

static void ws(struct scan *c)
{
    while (c->i < c->n && (c->s[c->i] == ' ' || c->s[c->i] == '\t' || c->s[c->i] == '\n' ||
                           c->s[c->i] == '\r'))
        c->i++;
}

static int hex4(struct scan *c, unsigned *v)
{
    *v = 0;
    for (int k = 0; k < 4; k++) {
        unsigned char h;
        if (c->i >= c->n)
            return fail(c, "a \\u escape cut short");
        h = c->s[c->i++];
        *v <<= 4;
        if (h >= '0' && h <= '9')
            *v |= (unsigned)(h - '0');
        else if (h >= 'a' && h <= 'f')
            *v |= (unsigned)(h - 'a' + 10);
        else if (h >= 'A' && h <= 'F')
            *v |= (unsigned)(h - 'A' + 10);
        else
            return fail(c, "a \\u escape with a non-hex digit");
    }
    return 0;
}

/* One UTF-8 sequence starting at c->i (a byte >= 0x80): well formed, shortest form, no
 * surrogates, at most U+10FFFF (RFC 3629). */
static int utf8(struct scan *c)
{
    unsigned char b = c->s[c->i];
    int more;
    unsigned cp, min;
    if (b >= 0xc2 && b <= 0xdf) {
        more = 1; cp = b & 0x1fu; min = 0x80;
    } else if (b >= 0xe0 && b <= 0xef) {
        more = 2; cp = b & 0x0fu; min = 0x800;
    } else if (b >= 0xf0 && b <= 0xf4) {
        more = 3; cp = b & 0x07u; min = 0x10000;
    } else
        return fail(c, "not UTF-8");
    for (int k = 1; k <= more; k++) {
        if (c->i + (size_t)k >= c->n || (c->s[c->i + (size_t)k] & 0xc0) != 0x80)
            return fail(c, "not UTF-8");
        cp = cp << 6 | (c->s[c->i + (size_t)k] & 0x3fu);
    }
    if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff))
        return fail(c, "not UTF-8");
    c->i += (size_t)more + 1;
    return 0;
}

/* A string at c->i (the opening quote); *start and *len: the raw bytes between the quotes. */
static int string(struct scan *c, size_t *start, size_t *len)
{
    c->i++;
    *start = c->i;
    while (c->i < c->n) {
        unsigned char b = c->s[c->i];
        if (b == '"') {
            *len = c->i - *start;
            c->i++;
            return 0;
        }
        if (b < 0x20)
            return fail(c, "a control character in a string");
        if (b == '\\') {
            unsigned char e;
            if (++c->i >= c->n)
                break;
            e = c->s[c->i++];
            if (e == 'u') {
                unsigned v, lo;
                if (hex4(c, &v) != 0)
                    return -1;
                if (v == 0)
                    return fail(c, "\\u0000 (jsonb cannot hold it)");
                if (v >= 0xdc00 && v <= 0xdfff)
                    return fail(c, "a lone low surrogate escape");
                if (v >= 0xd800 && v <= 0xdbff) { /* must pair with a low surrogate */
                    if (c->i + 2 > c->n || c->s[c->i] != '\\' || c->s[c->i + 1] != 'u')
                        return fail(c, "a lone high surrogate escape");
                    c->i += 2;
                    if (hex4(c, &lo) != 0)
                        return -1;
                    if (lo < 0xdc00 || lo > 0xdfff)
                        return fail(c, "a lone high surrogate escape");
                }
            } else if (!strchr("\"\\/bfnrt", e) || e == 0)
                return fail(c, "a bad escape");
            continue;
        }
        if (b >= 0x80) {
            if (utf8(c) != 0)
                return -1;
            continue;
        }
        c->i++;
    }
    return fail(c, "a string without its closing quote");
}

static int digits(struct scan *c)
{
    size_t s = c->i;
    while (c->i < c->n && c->s[c->i] >= '0' && c->s[c->i] <= '9')
        c->i++;
    return c->i > s ? 0 : fail(c, "a number without digits");
}

static int number(struct scan *c, double *v)
{
    size_t s = c->i;
    char buf[64];
    if (c->s[c->i] == '-')
        c->i++;
    if (c->i < c->n && c->s[c->i] == '0')
        c->i++;
    else if (digits(c) != 0)
        return -1;
    if (c->i < c->n && c->s[c->i] == '.') {
        c->i++;
        if (digits(c) != 0)
            return -1;
    }
    if (c->i < c->n && (c->s[c->i] == 'e' || c->s[c->i] == 'E')) {
        c->i++;
        if (c->i < c->n && (c->s[c->i] == '+' || c->s[c->i] == '-'))
            c->i++;
        if (digits(c) != 0)
            return -1;
    }
    if (c->i - s < sizeof(buf)) {
        memcpy(buf, c->s + s, c->i - s);
        buf[c->i - s] = '\0';
        *v = strtod(buf, NULL);
    } else
        *v = 0.0; /* a 64-digit number is valid JSON, not one of the keys we read */
    return 0;
}

static int literal(struct scan *c, const char *w)
{
    size_t k = strlen(w);
    if (c->n - c->i < k || memcmp(c->s + c->i, w, k) != 0)
        return fail(c, "an unexpected character");
    c->i += k;
    return 0;
}

static int value(struct scan *c, int depth, double *num, int *is_num);

static int object_or_array(struct scan *c, int depth, int obj, struct jsonscan_key *keys,
                           int nkeys)
{
    unsigned char close = obj ? '}' : ']';
    if (depth > JSONSCAN_DEPTH)
        return fail(c, "nested too deeply");
    c->i++;
    ws(c);
    if (c->i < c->n && c->s[c->i] == close) {
        c->i++;
        return 0;
    }
    for (;;) {
        size_t ks = 0, kl = 0;
        double num = 0.0;
        int is_num = 0;
        ws(c);
        if (obj) {
            if (c->i >= c->n || c->s[c->i] != '"')
                return fail(c, "a key is not a string");
            if (string(c, &ks, &kl) != 0)
                return -1;
            ws(c);
            if (c->i >= c->n || c->s[c->i] != ':')
                return fail(c, "no ':' after a key");
            c->i++;
            ws(c);
        }
        if (value(c, depth + 1, &num, &is_num) != 0)
            return -1;
        for (int k = 0; k < nkeys; k++)
            if (strlen(keys[k].name) == kl && memcmp(keys[k].name, c->s + ks, kl) == 0) {
                keys[k].found = is_num ? 1 : 2;
                keys[k].value = num;
            }
        ws(c);
        if (c->i < c->n && c->s[c->i] == ',') {
            c->i++;
            continue;
        }
        if (c->i < c->n && c->s[c->i] == close) {
            c->i++;
            return 0;
        }
        return fail(c, obj ? "no ',' or '}' after a member" : "no ',' or ']' after an element");
    }
}

static int value(struct scan *c, int depth, double *num, int *is_num)
{
    size_t s, l;
    *is_num = 0;
    if (c->i >= c->n)
        return fail(c, "a value is missing");
    switch (c->s[c->i]) {
    case '{': return object_or_array(c, depth, 1, NULL, 0);
    case '[': return object_or_array(c, depth, 0, NULL, 0);
    case '"': return string(c, &s, &l);
    case 't': return literal(c, "true");
    case 'f': return literal(c, "false");
    case 'n': return literal(c, "null");
    default:
        if (c->s[c->i] == '-' || (c->s[c->i] >= '0' && c->s[c->i] <= '9')) {
            *is_num = 1;
            return number(c, num);
        }
        return fail(c, "an unexpected character");
    }
}

int jsonscan_object(const char *s, size_t n, struct jsonscan_key *keys, int nkeys,
                    size_t *err_off, const char **why)
{
    struct scan c = {(const unsigned char *)s, n, 0, NULL};
    for (int k = 0; k < nkeys; k++)
        keys[k].found = 0;
    ws(&c);
    if (c.i >= c.n || c.s[c.i] != '{')
        fail(&c, "not a JSON object");
    else if (object_or_array(&c, 1, 1, keys, nkeys) == 0) {
        ws(&c);
        if (c.i == c.n)
            return 0;
        fail(&c, "text after the object");
    }
    *err_off = c.i;
    *why = c.why;
    return -1;
}
