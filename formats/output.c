/* output: the JSON writer and the text helpers (see output.h). */
#include "output.h"

#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <string.h>

/* The length of the valid UTF-8 sequence at p (1 to 4), or 0 when p[0] does not begin one
 * (RFC 3629: no overlong forms, no surrogates, nothing past U+10FFFF). */
static size_t utf8_seq(const unsigned char *p, size_t left)
{
    unsigned c = p[0];
    size_t n;
    unsigned lo = 0x80, hi = 0xBF;
    if (c < 0x80)
        return 1;
    if (c >= 0xC2 && c <= 0xDF)
        n = 2;
    else if (c >= 0xE0 && c <= 0xEF) {
        n = 3;
        if (c == 0xE0)
            lo = 0xA0; /* overlong */
        else if (c == 0xED)
            hi = 0x9F; /* surrogates */
    } else if (c >= 0xF0 && c <= 0xF4) {
        n = 4;
        if (c == 0xF0)
            lo = 0x90; /* overlong */
        else if (c == 0xF4)
            hi = 0x8F; /* past U+10FFFF */
    } else
        return 0;
    if (left < n || p[1] < lo || p[1] > hi)
        return 0;
    for (size_t k = 2; k < n; k++)
        if (p[k] < 0x80 || p[k] > 0xBF)
            return 0;
    return n;
}

int out_utf8_valid(const char *s, size_t len, size_t *bad_at)
{
    const unsigned char *p = (const unsigned char *)s;
    for (size_t i = 0; i < len;) {
        size_t n = utf8_seq(p + i, len - i);
        if (n == 0) {
            if (bad_at)
                *bad_at = i;
            return 0;
        }
        i += n;
    }
    return 1;
}

/* The escaped form of the sequence at p (what a JSON string holds for it) into e (at least
 * 8 bytes); returns the bytes of s it took. */
static size_t escape_one(const unsigned char *p, size_t left, char *e)
{
    size_t n = utf8_seq(p, left);
    if (n == 0) {
        strcpy(e, "\\ufffd");
        return 1;
    }
    if (n > 1) {
        memcpy(e, p, n);
        e[n] = '\0';
        return n;
    }
    if (*p == '"' || *p == '\\')
        snprintf(e, 8, "\\%c", *p);
    else if (*p < 0x20 || *p == 0x7f)
        snprintf(e, 8, "\\u%04x", *p);
    else {
        e[0] = (char)*p;
        e[1] = '\0';
    }
    return 1;
}

void out_json_num(FILE *f, double x)
{
    if (!isfinite(x)) {
        fputs("null", f);
        return;
    }
    if (x == 0.0)
        x = 0.0; /* no "-0" */
    fprintf(f, "%.10g", x);
}

static void json_str(FILE *f, const char *s, int html)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t left;
    if (!s) {
        fputs("null", f);
        return;
    }
    left = strlen(s);
    fputc('"', f);
    while (left) {
        char e[8];
        size_t n;
        if (html && (*p == '<' || *p == '>' || *p == '&')) {
            fprintf(f, "\\u%04x", *p);
            n = 1;
        } else {
            n = escape_one(p, left, e);
            fputs(e, f);
        }
        p += n;
        left -= n;
    }
    fputc('"', f);
}

void out_json_str(FILE *f, const char *s)
{
    json_str(f, s, 0);
}

void out_json_str_html(FILE *f, const char *s)
{
    json_str(f, s, 1);
}

char *out_json_escape(char *dst, size_t cap, const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t k = 0, left = strlen(s);
    if (cap == 0)
        return dst;
    while (left) {
        char e[8];
        size_t n = escape_one(p, left, e), el = strlen(e);
        if (k + el >= cap)
            break;
        memcpy(dst + k, e, el);
        k += el;
        p += n;
        left -= n;
    }
    dst[k] = '\0';
    return dst;
}

char *out_json_fmt(char *buf, size_t cap, double x, int decimals)
{
    if (isfinite(x))
        snprintf(buf, cap, "%.*f", decimals, x == 0.0 ? 0.0 : x);
    else
        snprintf(buf, cap, "null");
    return buf;
}

char *out_text_safe(char *dst, size_t cap, const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t k = 0, left = strlen(s);
    if (cap == 0)
        return dst;
    while (left && k + 4 < cap) {
        size_t n = utf8_seq(p, left);
        /* C1 controls are U+0080..U+009F: C2 80..C2 9F in UTF-8 */
        if (n == 0 || (n == 1 && (*p < 0x20 || *p == 0x7f)) ||
            (n == 2 && p[0] == 0xC2 && p[1] < 0xA0)) {
            dst[k++] = '?';
            n = n ? n : 1;
        } else {
            memcpy(dst + k, p, n);
            k += n;
        }
        p += n;
        left -= n;
    }
    dst[k] = '\0';
    return dst;
}

void out_text_row(FILE *f, const char *label, double x, int decimals)
{
    if (isfinite(x))
        fprintf(f, "  %-42s %.*f\n", label, decimals, x);
    else
        fprintf(f, "  %-42s %s\n", label, "not reached");
}

/* --- the buffer writer --- */

static void put(struct jbuf *b, const char *s, size_t n)
{
    if (b->len < b->cap) {
        size_t room = b->cap - 1 - b->len, k = n < room ? n : room;
        memcpy(b->buf + b->len, s, k);
        b->buf[b->len + k] = '\0';
    }
    b->len += n;
}

static void puts_(struct jbuf *b, const char *s)
{
    put(b, s, strlen(s));
}

static void putf(struct jbuf *b, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void putf(struct jbuf *b, const char *fmt, ...)
{
    char tmp[512]; /* "%.17f" of 1e308 is 327 characters */
    va_list ap;
    int n;
    va_start(ap, fmt);
    n = vsnprintf(tmp, sizeof(tmp), fmt, ap);
    va_end(ap);
    if (n > 0)
        put(b, tmp, (size_t)n < sizeof(tmp) ? (size_t)n : sizeof(tmp) - 1);
}

static void put_str(struct jbuf *b, const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    size_t left = strlen(s);
    put(b, "\"", 1);
    while (left) {
        char e[8];
        size_t n = escape_one(p, left, e);
        puts_(b, e);
        p += n;
        left -= n;
    }
    put(b, "\"", 1);
}

/* The separator and the key of the next value at this depth. */
static void member(struct jbuf *b, const char *key)
{
    if (!b->first[b->depth])
        put(b, ", ", 2);
    b->first[b->depth] = 0;
    if (key) {
        put_str(b, key);
        put(b, ": ", 2);
    }
}

void jb_init(struct jbuf *b, char *buf, size_t cap)
{
    memset(b, 0, sizeof(*b));
    b->buf = buf;
    b->cap = cap;
    b->first[0] = 1;
    if (cap)
        buf[0] = '\0';
}

static void open_(struct jbuf *b, const char *key, const char *c)
{
    member(b, key);
    puts_(b, c);
    if (b->depth < JB_DEPTH)
        b->depth++;
    else
        b->len = b->cap + 1; /* too deep: a bug, reported as a cut text */
    b->first[b->depth] = 1;
}

void jb_begin(struct jbuf *b, const char *key)
{
    open_(b, key, "{");
}

void jb_abegin(struct jbuf *b, const char *key)
{
    open_(b, key, "[");
}

void jb_end(struct jbuf *b)
{
    puts_(b, "}");
    if (b->depth > 0)
        b->depth--;
}

void jb_aend(struct jbuf *b)
{
    puts_(b, "]");
    if (b->depth > 0)
        b->depth--;
}

void jb_num(struct jbuf *b, const char *key, double x, int decimals)
{
    member(b, key);
    if (!isfinite(x))
        puts_(b, "null");
    else if (decimals >= 0)
        putf(b, "%.*f", decimals > 17 ? 17 : decimals, x == 0.0 ? 0.0 : x);
    else
        putf(b, "%.6g", x == 0.0 ? 0.0 : x);
}

void jb_int(struct jbuf *b, const char *key, int64_t v)
{
    member(b, key);
    putf(b, "%" PRId64, v);
}

void jb_str(struct jbuf *b, const char *key, const char *s)
{
    member(b, key);
    if (s)
        put_str(b, s);
    else
        puts_(b, "null");
}

void jb_bool(struct jbuf *b, const char *key, int v)
{
    member(b, key);
    puts_(b, v ? "true" : "false");
}

void jb_null(struct jbuf *b, const char *key)
{
    member(b, key);
    puts_(b, "null");
}

void jb_raw(struct jbuf *b, const char *key, const char *json)
{
    member(b, key);
    puts_(b, json && *json ? json : "null");
}

void jb_members(struct jbuf *b, const char *members)
{
    if (!members || !*members)
        return;
    if (!b->first[b->depth])
        put(b, ", ", 2);
    b->first[b->depth] = 0;
    puts_(b, members);
}

int jb_ok(const struct jbuf *b)
{
    return b->len < b->cap;
}
