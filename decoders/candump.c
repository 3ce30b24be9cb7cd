/* candump: the can-utils log line grammar, both ways. No allocation. */
#include "candump.h"

#include <string.h>

/* Hex digit value + 1 (0: not a hex digit). A table, because random payload digits make
 * comparisons mispredict on the per-line hot path. */
static const uint8_t hex_plus1[256] = {
    ['0'] = 1, ['1'] = 2, ['2'] = 3, ['3'] = 4, ['4'] = 5, ['5'] = 6, ['6'] = 7, ['7'] = 8,
    ['8'] = 9, ['9'] = 10, ['A'] = 11, ['B'] = 12, ['C'] = 13, ['D'] = 14, ['E'] = 15,
    ['F'] = 16, ['a'] = 11, ['b'] = 12, ['c'] = 13, ['d'] = 14, ['e'] = 15, ['f'] = 16};

static int hexval(unsigned char c)
{
    return (int)hex_plus1[c] - 1;
}

static bool fd_len_ok(unsigned n)
{
    return n <= 8 || n == 12 || n == 16 || n == 20 || n == 24 || n == 32 || n == 48 || n == 64;
}

static cd_status parse_frame(const char *s, size_t len, unsigned flags, cd_frame *out);

cd_status cd_parse_frame(const char *s, size_t len, cd_frame *out)
{
    return parse_frame(s, len, 0, out);
}

static cd_status parse_frame(const char *s, size_t len, unsigned flags, cd_frame *out)
{
    if (!s || !out)
        return CD_ESYNTAX;
    memset(out, 0, sizeof *out);
    size_t i = 0;
    uint32_t id = 0;
    while (i < len && s[i] != '#') {
        int h = hexval((unsigned char)s[i]);
        if (h < 0 || i >= 8)
            return CD_ESYNTAX;
        id = id << 4 | (uint32_t)h;
        i++;
    }
    if (i == len || (i != 3 && i != 8))
        return CD_ESYNTAX;
    if (i == 3) {
        if (id > 0x7FF)
            return CD_ESYNTAX;
    } else {
        if (id & CD_ERR_FLAG) {
            out->error = true;
            id &= ~CD_ERR_FLAG;
        }
        if (id > 0x1FFFFFFF)
            return CD_ESYNTAX;
        out->extended = true;
    }
    out->id = id;
    i++; /* '#' */
    unsigned maxlen = (flags & CD_LENIENT_LENGTH) ? 64 : 8;
    if (i < len && s[i] == '#') {
        if (out->error)
            return CD_ESYNTAX;
        i++;
        int fl = i < len ? hexval((unsigned char)s[i]) : -1;
        if (fl < 0 || fl > 3)
            return CD_ESYNTAX;
        out->fd = true;
        out->fd_flags = (uint8_t)fl;
        maxlen = 64;
        i++;
    } else if (i < len && (s[i] == 'R' || s[i] == 'r')) {
        if (out->error)
            return CD_ESYNTAX;
        out->rtr = true;
        i++;
        if (i < len) {
            int d = hexval((unsigned char)s[i]);
            if (d < 0 || d > 8)
                return CD_ESYNTAX;
            out->len = (uint8_t)d;
            i++;
        }
        return i == len ? CD_OK : CD_ESYNTAX;
    }
    unsigned n = 0;
    while (i < len && s[i] != '_') {
        if (s[i] == '.') {
            i++;
            continue;
        }
        if (i + 1 >= len)
            return CD_ESYNTAX;
        int hi = hexval((unsigned char)s[i]), lo = hexval((unsigned char)s[i + 1]);
        if (hi < 0 || lo < 0 || n >= maxlen)
            return CD_ESYNTAX;
        out->data[n++] = (uint8_t)(hi << 4 | lo);
        i += 2;
    }
    if (out->fd && !fd_len_ok(n))
        return CD_ESYNTAX;
    out->len = (uint8_t)n;
    if (i < len) { /* "_X": raw DLC of an 8-byte classic frame */
        if (out->fd || n != 8 || i + 2 != len)
            return CD_ESYNTAX;
        int d = hexval((unsigned char)s[i + 1]);
        if (d < 9)
            return CD_ESYNTAX;
        out->raw_dlc = (uint8_t)d;
    }
    return CD_OK;
}

cd_status cd_parse_line(const char *line, size_t len, cd_line *out)
{
    return cd_parse_line_ex(line, len, 0, out);
}

cd_status cd_parse_line_ex(const char *line, size_t len, unsigned flags, cd_line *out)
{
    if (!line || !out)
        return CD_ESYNTAX;
    memset(out, 0, sizeof *out);
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        len--;
    size_t i = 0;
    while (i < len && (line[i] == ' ' || line[i] == '\t'))
        i++;
    if (i == len || line[i] == '#')
        return CD_SKIP;
    if (i != 0 || line[0] != '(')
        return CD_ESYNTAX;
    i = 1;
    uint64_t sec = 0;
    size_t d0 = i;
    while (i < len && line[i] >= '0' && line[i] <= '9') {
        if (i - d0 >= 19)
            return CD_ESYNTAX;
        sec = sec * 10 + (uint64_t)(line[i] - '0');
        i++;
    }
    if (i == d0 || i >= len || line[i] != '.' || sec >= CD_MAX_SEC)
        return CD_ESYNTAX;
    out->sec = sec;
    out->sec_digits = (uint8_t)(i - d0);
    i++;
    size_t f0 = i;
    uint32_t frac = 0;
    while (i < len && line[i] >= '0' && line[i] <= '9' && i - f0 < 9) {
        frac = frac * 10 + (uint32_t)(line[i] - '0');
        i++;
    }
    if ((i - f0 != 6 && i - f0 != 9) || i >= len || line[i] != ')')
        return CD_ESYNTAX;
    out->frac = frac;
    out->frac_digits = (uint8_t)(i - f0);
    i++;
    size_t s0 = i;
    while (i < len && line[i] == ' ')
        i++;
    if (i == s0 || i - s0 > 255)
        return CD_ESYNTAX;
    out->iface_spaces = (uint8_t)(i - s0);
    size_t n0 = i;
    while (i < len && line[i] != ' ' && line[i] != '\t') {
        if ((unsigned char)line[i] <= 0x20 || (unsigned char)line[i] == 0x7F)
            return CD_ESYNTAX; /* interface names are printable */
        i++;
    }
    if (i == n0 || i - n0 > 16 || i >= len)
        return CD_ESYNTAX;
    memcpy(out->iface, line + n0, i - n0);
    out->iface[i - n0] = '\0';
    if (line[i] != ' ')
        return CD_ESYNTAX;
    i++;
    size_t fr0 = i;
    while (i < len && line[i] != ' ')
        i++;
    size_t fr1 = i;
    if (i < len) {
        if (i + 2 != len || (line[i + 1] != 'R' && line[i + 1] != 'T'))
            return CD_ESYNTAX;
        out->direction = line[i + 1];
    }
    return parse_frame(line + fr0, fr1 - fr0, flags, &out->frame);
}

static bool is_blank(char c)
{
    return c == ' ' || c == '\t';
}

cd_status cd_parse_screen_line(const char *line, size_t len, cd_line *out)
{
    if (!line || !out)
        return CD_ESYNTAX;
    memset(out, 0, sizeof *out);
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        len--;
    size_t i = 0;
    while (i < len && is_blank(line[i]))
        i++;
    if (i == len)
        return CD_SKIP;
    if (line[i] == '(') {
        while (i < len && line[i] != ')')
            i++;
        if (i == len)
            return CD_ESYNTAX;
        i++;
        size_t s0 = i;
        while (i < len && is_blank(line[i]))
            i++;
        if (i == s0)
            return CD_ESYNTAX;
    }
    size_t n0 = i;
    while (i < len && !is_blank(line[i])) {
        if ((unsigned char)line[i] < 0x20 || (unsigned char)line[i] == 0x7F)
            return CD_ESYNTAX;
        i++;
    }
    if (i == n0 || i - n0 > 16)
        return CD_ESYNTAX;
    memcpy(out->iface, line + n0, i - n0);
    out->iface_spaces = 1;
    size_t b0 = i;
    while (i < len && is_blank(line[i]))
        i++;
    if (i == b0)
        return CD_ESYNTAX;
    size_t id0 = i;
    uint32_t id = 0;
    while (i < len && hexval((unsigned char)line[i]) >= 0 && i - id0 < 8)
        id = id << 4 | (uint32_t)hexval((unsigned char)line[i++]);
    size_t idn = i - id0;
    if ((idn != 3 && idn != 8) || (idn == 3 && id > 0x7FF) || id > 0x1FFFFFFF)
        return CD_ESYNTAX;
    out->frame.id = id;
    out->frame.extended = idn == 8;
    while (i < len && is_blank(line[i]))
        i++;
    if (i >= len || line[i] != '[')
        return CD_ESYNTAX;
    i++;
    unsigned n = 0;
    size_t d0 = i;
    while (i < len && line[i] >= '0' && line[i] <= '9' && i - d0 < 2)
        n = n * 10 + (unsigned)(line[i++] - '0');
    if (i == d0 || i >= len || line[i] != ']' || n > 64)
        return CD_ESYNTAX;
    i++;
    for (unsigned k = 0; k < n; k++) {
        size_t w0 = i;
        while (i < len && is_blank(line[i]))
            i++;
        if (i == w0 || i + 2 > len)
            return CD_ESYNTAX;
        int hi = hexval((unsigned char)line[i]), lo = hexval((unsigned char)line[i + 1]);
        if (hi < 0 || lo < 0)
            return CD_ESYNTAX;
        out->frame.data[k] = (uint8_t)(hi << 4 | lo);
        i += 2;
    }
    while (i < len && is_blank(line[i]))
        i++;
    if (i != len)
        return CD_ESYNTAX;
    out->frame.len = (uint8_t)n;
    out->frame.fd = n > 8;
    return CD_OK;
}

static const char hexdig[] = "0123456789ABCDEF";

typedef struct {
    char *buf;
    size_t cap, n;
} outbuf;

static void put(outbuf *o, char c)
{
    if (o->n + 1 < o->cap)
        o->buf[o->n] = c;
    o->n++;
}

static void put_hex(outbuf *o, uint32_t v, int digits)
{
    for (int k = digits - 1; k >= 0; k--)
        put(o, hexdig[(v >> (4 * k)) & 0xF]);
}

static void put_dec(outbuf *o, uint64_t v, int min_digits)
{
    char tmp[24];
    int n = 0;
    do {
        tmp[n++] = (char)('0' + v % 10);
        v /= 10;
    } while (v && n < 24);
    while (n < min_digits && n < 24)
        tmp[n++] = '0';
    while (n > 0)
        put(o, tmp[--n]);
}

static int finish(outbuf *o)
{
    if (o->cap == 0)
        return -1;
    if (o->n + 1 > o->cap) {
        o->buf[o->cap - 1] = '\0';
        return -1;
    }
    o->buf[o->n] = '\0';
    return (int)o->n;
}

static void frame_out(outbuf *o, const cd_frame *f)
{
    if (f->extended || f->error)
        put_hex(o, (f->id & 0x1FFFFFFFu) | (f->error ? CD_ERR_FLAG : 0), 8);
    else
        put_hex(o, f->id & 0x7FFu, 3);
    put(o, '#');
    if (f->rtr) {
        put(o, 'R');
        if (f->len)
            put(o, hexdig[f->len & 0xF]);
        return;
    }
    if (f->fd) {
        put(o, '#');
        put(o, hexdig[f->fd_flags & 0xF]);
    }
    unsigned n = f->len > 64 ? 64 : f->len;
    for (unsigned k = 0; k < n; k++) {
        put(o, hexdig[f->data[k] >> 4]);
        put(o, hexdig[f->data[k] & 0xF]);
    }
    if (f->raw_dlc >= 9 && !f->fd && n == 8) {
        put(o, '_');
        put(o, hexdig[f->raw_dlc & 0xF]);
    }
}

int cd_format_frame(const cd_frame *f, char *buf, size_t cap)
{
    outbuf o = {buf, cap, 0};
    frame_out(&o, f);
    return finish(&o);
}

int cd_format_line(const cd_line *l, char *buf, size_t cap)
{
    outbuf o = {buf, cap, 0};
    put(&o, '(');
    put_dec(&o, l->sec, l->sec_digits);
    put(&o, '.');
    put_dec(&o, l->frac, l->frac_digits == 9 ? 9 : 6);
    put(&o, ')');
    for (unsigned k = 0; k < (l->iface_spaces ? l->iface_spaces : 1u); k++)
        put(&o, ' ');
    for (size_t k = 0; k < sizeof l->iface && l->iface[k]; k++)
        put(&o, l->iface[k]);
    put(&o, ' ');
    frame_out(&o, &l->frame);
    if (l->direction == 'R' || l->direction == 'T') {
        put(&o, ' ');
        put(&o, l->direction);
    }
    return finish(&o);
}

double cd_time_s(const cd_line *l)
{
    double scale = l->frac_digits == 9 ? 1e9 : 1e6;
    return (double)l->sec + (double)l->frac / scale;
}

int64_t cd_time_ns(const cd_line *l)
{
    int64_t ns = l->frac_digits == 9 ? (int64_t)l->frac : (int64_t)l->frac * 1000;
    return (int64_t)(l->sec % 9000000000u) * 1000000000 + ns;
}
