/* dbc: DBC tokenizer, parser, lookup table and signal extraction. Allocates only in dbc_load. */
#include "dbc.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- storage ---------------------------------------------------------------------------- */

typedef struct arena_chunk {
    struct arena_chunk *next;
    size_t used, cap;
    unsigned char mem[];
} arena_chunk;

typedef struct {
    dbc_signal s;
    dbc_choice *choices; /* growable until the load ends */
    size_t cap_choices;
    dbc_mux_range *ranges;
    size_t cap_ranges;
    bool has_ext_mux;
} sig_build;

typedef struct {
    dbc_message m;
    sig_build *sigs;
    size_t cap_sigs;
    uint16_t *order;
    uint32_t dbc_id; /* as written, to match CM_/VAL_/BA_ references */
} msg_build;

typedef struct {
    const char *name;
    dbc_choice *choices;
    size_t n, cap;
} val_table;

struct dbc_db {
    arena_chunk *arena;
    msg_build *msgs;
    size_t n_msgs, cap_msgs;
    val_table *tables;
    size_t n_tables, cap_tables;
    const dbc_message **hash; /* open addressing, capacity hash_mask + 1 */
    uint32_t hash_mask;
    size_t max_signals;
    size_t warnings;
};

static void *arena_alloc(dbc_db *db, size_t n)
{
    n = (n + 15u) & ~(size_t)15u;
    arena_chunk *c = db->arena;
    if (!c || c->cap - c->used < n) {
        size_t cap = n > 16384 ? n : 16384;
        c = malloc(sizeof *c + cap);
        if (!c)
            return NULL;
        c->next = db->arena;
        c->used = 0;
        c->cap = cap;
        db->arena = c;
    }
    void *p = c->mem + c->used;
    c->used += n;
    return p;
}

static bool utf8_valid(const unsigned char *s, size_t n)
{
    size_t i = 0;
    while (i < n) {
        unsigned char c = s[i];
        size_t k;
        if (c < 0x80) {
            i++;
            continue;
        } else if ((c & 0xE0) == 0xC0 && c >= 0xC2) {
            k = 1;
        } else if ((c & 0xF0) == 0xE0) {
            k = 2;
        } else if ((c & 0xF8) == 0xF0 && c <= 0xF4) {
            k = 3;
        } else {
            return false;
        }
        for (size_t j = 1; j <= k; j++)
            if (i + j >= n || (s[i + j] & 0xC0) != 0x80)
                return false;
        i += k + 1;
    }
    return true;
}

/* Copies src[0..n) into the arena as a NUL-terminated UTF-8 string, undoing \" and \\ escapes
 * when unescape is set and converting Latin-1 when the bytes are not UTF-8. */
static const char *arena_str(dbc_db *db, const char *src, size_t n, bool unescape)
{
    const unsigned char *s = (const unsigned char *)src;
    bool latin1 = !utf8_valid(s, n);
    char *out = arena_alloc(db, 2 * n + 1);
    if (!out)
        return NULL;
    size_t o = 0;
    for (size_t i = 0; i < n; i++) {
        unsigned char c = s[i];
        if (unescape && c == '\\' && i + 1 < n && (s[i + 1] == '"' || s[i + 1] == '\\'))
            c = s[++i];
        if (latin1 && c >= 0x80) {
            out[o++] = (char)(0xC0 | (c >> 6));
            out[o++] = (char)(0x80 | (c & 0x3F));
        } else {
            out[o++] = (char)c;
        }
    }
    out[o] = '\0';
    return out;
}

static bool grow(void **p, size_t *cap, size_t need, size_t elem)
{
    if (need <= *cap)
        return true;
    size_t nc = *cap ? *cap * 2 : 8;
    while (nc < need)
        nc *= 2;
    void *q = realloc(*p, nc * elem);
    if (!q)
        return false;
    *p = q;
    *cap = nc;
    return true;
}

/* ---- tokenizer --------------------------------------------------------------------------- */

typedef enum { T_EOF, T_IDENT, T_NUM, T_STR, T_PUNCT } tkind;

typedef struct {
    tkind kind;
    const char *p; /* T_STR: the content between the quotes */
    size_t n;
    int line, col;
    bool indented; /* first token of a line that starts with white space */
    bool first;    /* first token of its line */
} token;

typedef struct {
    const char *s;
    size_t len, pos;
    int line;
    size_t line_start;
    token tok; /* current (lookahead) token */
    const char *filename;
    dbc_error *err;
    dbc_status st;
    dbc_db *db;
    msg_build *cur; /* message receiving SG_ lines */
} parser;

static bool is_ident_char(unsigned char c)
{
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') ||
           c == '_' || c >= 0x80;
}

static bool is_digit(unsigned char c)
{
    return c >= '0' && c <= '9';
}

#if defined(__GNUC__)
static void fail_at(parser *ps, int line, int col, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
#endif

static void fail_at(parser *ps, int line, int col, const char *fmt, ...)
{
    if (ps->st != DBC_OK)
        return;
    ps->st = DBC_ESYNTAX;
    if (!ps->err)
        return;
    ps->err->line = line;
    ps->err->column = col;
    char why[160];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    snprintf(ps->err->text, sizeof ps->err->text, "%s:%d:%d: %s",
             ps->filename ? ps->filename : "<dbc>", line, col, why);
}

#define FAIL(ps, ...) fail_at((ps), (ps)->tok.line, (ps)->tok.col, __VA_ARGS__)

static size_t scan_number(const char *s, size_t len, size_t i)
{
    size_t j = i;
    if (j < len && (s[j] == '+' || s[j] == '-'))
        j++;
    size_t d0 = j;
    while (j < len && is_digit((unsigned char)s[j]))
        j++;
    if (j < len && s[j] == '.') {
        j++;
        while (j < len && is_digit((unsigned char)s[j]))
            j++;
    }
    if (j == d0 || (j == d0 + 1 && s[d0] == '.'))
        return i;
    if (j < len && (s[j] == 'e' || s[j] == 'E')) {
        size_t k = j + 1;
        if (k < len && (s[k] == '+' || s[k] == '-'))
            k++;
        if (k < len && is_digit((unsigned char)s[k])) {
            while (k < len && is_digit((unsigned char)s[k]))
                k++;
            j = k;
        }
    }
    return j;
}

static void next(parser *ps)
{
    const char *s = ps->s;
    size_t i = ps->pos;
    bool first = false;
    for (;;) {
        if (i >= ps->len)
            break;
        unsigned char c = (unsigned char)s[i];
        if (c == '\n') {
            ps->line++;
            ps->line_start = i + 1;
            i++;
            first = true;
        } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
            i++;
        } else if (c == '/' && i + 1 < ps->len && s[i + 1] == '/') {
            while (i < ps->len && s[i] != '\n')
                i++;
        } else {
            break;
        }
    }
    token *t = &ps->tok;
    t->first = first || i == 0 || ps->line_start == i ||
               (ps->line == 1 && ps->pos == 0);
    t->line = ps->line;
    t->col = (int)(i - ps->line_start) + 1;
    t->indented = t->first && i > ps->line_start;
    if (i >= ps->len) {
        t->kind = T_EOF;
        t->p = s + ps->len;
        t->n = 0;
        ps->pos = i;
        return;
    }
    unsigned char c = (unsigned char)s[i];
    if (c == '"') {
        size_t j = i + 1;
        while (j < ps->len && s[j] != '"') {
            if (s[j] == '\\' && j + 1 < ps->len)
                j++;
            if (s[j] == '\n') {
                ps->line++;
                ps->line_start = j + 1;
            }
            j++;
        }
        if (j >= ps->len) {
            t->kind = T_EOF;
            ps->pos = ps->len;
            fail_at(ps, t->line, t->col, "unterminated string");
            return;
        }
        t->kind = T_STR;
        t->p = s + i + 1;
        t->n = j - i - 1;
        ps->pos = j + 1;
        return;
    }
    size_t j = scan_number(s, ps->len, i);
    if (j > i && !(j < ps->len && is_ident_char((unsigned char)s[j]) && s[i] != '-' &&
                   s[i] != '+')) {
        t->kind = T_NUM;
        t->p = s + i;
        t->n = j - i;
        ps->pos = j;
        return;
    }
    if (is_ident_char(c)) {
        j = i;
        while (j < ps->len && is_ident_char((unsigned char)s[j]))
            j++;
        t->kind = T_IDENT;
        t->p = s + i;
        t->n = j - i;
        ps->pos = j;
        return;
    }
    t->kind = T_PUNCT;
    t->p = s + i;
    t->n = 1;
    ps->pos = i + 1;
}

static bool tok_is(const parser *ps, const char *word)
{
    size_t n = strlen(word);
    return ps->tok.kind == T_IDENT && ps->tok.n == n && memcmp(ps->tok.p, word, n) == 0;
}

static bool tok_punct(const parser *ps, char c)
{
    return ps->tok.kind == T_PUNCT && ps->tok.p[0] == c;
}

static bool expect_punct(parser *ps, char c)
{
    if (!tok_punct(ps, c)) {
        FAIL(ps, "expected '%c'", c);
        return false;
    }
    next(ps);
    return true;
}

static const char *take_ident(parser *ps, const char *what)
{
    if (ps->tok.kind != T_IDENT) {
        FAIL(ps, "expected %s", what);
        return NULL;
    }
    const char *r = arena_str(ps->db, ps->tok.p, ps->tok.n, false);
    if (!r) {
        ps->st = DBC_ENOMEM;
        return NULL;
    }
    next(ps);
    return r;
}

static const char *take_string(parser *ps, const char *what)
{
    if (ps->tok.kind != T_STR) {
        FAIL(ps, "expected %s (a quoted string)", what);
        return NULL;
    }
    const char *r = arena_str(ps->db, ps->tok.p, ps->tok.n, true);
    if (!r) {
        ps->st = DBC_ENOMEM;
        return NULL;
    }
    next(ps);
    return r;
}

static bool take_double(parser *ps, double *v, const char *what)
{
    if (ps->tok.kind != T_NUM || ps->tok.n >= 64) {
        FAIL(ps, "expected %s (a number)", what);
        return false;
    }
    char buf[64];
    memcpy(buf, ps->tok.p, ps->tok.n);
    buf[ps->tok.n] = '\0';
    *v = strtod(buf, NULL);
    next(ps);
    return true;
}

/* An integer token (no fraction or exponent) within [lo, hi]. */
static bool take_int(parser *ps, int64_t lo, int64_t hi, int64_t *v, const char *what)
{
    if (ps->tok.kind != T_NUM || ps->tok.n >= 32) {
        FAIL(ps, "expected %s (an integer)", what);
        return false;
    }
    char buf[32];
    memcpy(buf, ps->tok.p, ps->tok.n);
    buf[ps->tok.n] = '\0';
    char *end;
    errno = 0;
    long long x;
    if (buf[0] == '-') {
        x = strtoll(buf, &end, 10);
    } else {
        unsigned long long u = strtoull(buf, &end, 10);
        x = u > (unsigned long long)INT64_MAX ? INT64_MAX : (long long)u;
    }
    if (*end != '\0' || errno == ERANGE || x < lo || x > hi) {
        FAIL(ps, "%s out of range or not an integer: %s", what, buf);
        return false;
    }
    *v = x;
    next(ps);
    return true;
}

/* Skips tokens up to and including the next ';'. */
static void skip_statement(parser *ps)
{
    while (ps->st == DBC_OK && ps->tok.kind != T_EOF && !tok_punct(ps, ';'))
        next(ps);
    if (tok_punct(ps, ';'))
        next(ps);
}

static void skip_line(parser *ps)
{
    int line = ps->tok.line;
    while (ps->st == DBC_OK && ps->tok.kind != T_EOF && ps->tok.line == line)
        next(ps);
}

static bool end_statement(parser *ps)
{
    if (tok_punct(ps, ';')) {
        next(ps);
        return true;
    }
    /* Tolerate a missing ';' when the next statement starts a new line. */
    if (ps->tok.kind == T_EOF || (ps->tok.first && ps->tok.kind == T_IDENT))
        return true;
    FAIL(ps, "expected ';'");
    return false;
}

/* ---- messages and signals ---------------------------------------------------------------- */

static msg_build *find_msg_dbc_id(dbc_db *db, int64_t dbc_id)
{
    for (size_t i = db->n_msgs; i-- > 0;)
        if (db->msgs[i].dbc_id == (uint32_t)dbc_id)
            return &db->msgs[i];
    return NULL;
}

static sig_build *find_sig(msg_build *m, const char *name, size_t n)
{
    for (size_t i = 0; i < m->m.n_signals; i++)
        if (strlen(m->sigs[i].s.name) == n && memcmp(m->sigs[i].s.name, name, n) == 0)
            return &m->sigs[i];
    return NULL;
}

static void parse_bo(parser *ps)
{
    int64_t id;
    int line = ps->tok.line;
    if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
        return;
    dbc_db *db = ps->db;
    if (!grow((void **)&db->msgs, &db->cap_msgs, db->n_msgs + 1, sizeof *db->msgs)) {
        ps->st = DBC_ENOMEM;
        return;
    }
    msg_build *mb = &db->msgs[db->n_msgs];
    memset(mb, 0, sizeof *mb);
    mb->dbc_id = (uint32_t)id;
    mb->m.cycle_time_ms = -1;
    mb->m.sender = "";
    uint32_t u = (uint32_t)id;
    if (u & 0x80000000u) {
        u &= 0x7FFFFFFFu;
        mb->m.extended = true;
        if (u > 0x1FFFFFFFu)
            mb->m.pseudo = true;
        mb->m.id = u & 0x1FFFFFFFu;
    } else if (u > 0x7FFu) {
        if (u > 0x1FFFFFFFu) {
            fail_at(ps, line, ps->tok.col, "id %u exceeds 29 bits and has no bit 31", u);
            return;
        }
        mb->m.extended = true; /* policy: see dbc.h */
        mb->m.id = u;
        db->warnings++;
    } else {
        mb->m.id = u;
    }
    if (!(mb->m.name = take_ident(ps, "message name")))
        return;
    if (!expect_punct(ps, ':'))
        return;
    int64_t dlc;
    if (!take_int(ps, 0, 64, &dlc, "message length"))
        return;
    mb->m.length = (uint8_t)dlc;
    if (ps->tok.kind == T_IDENT && ps->tok.line == line) {
        if (!(mb->m.sender = take_ident(ps, "sender")))
            return;
    }
    db->n_msgs++;
    ps->cur = mb;
}

static bool mux_token(const token *t, bool *is_mux, bool *muxed, uint64_t *val)
{
    const char *p = t->p;
    size_t n = t->n;
    if (n == 1 && p[0] == 'M') {
        *is_mux = true;
        return true;
    }
    if (n < 2 || p[0] != 'm')
        return false;
    size_t i = 1;
    uint64_t v = 0;
    while (i < n && is_digit((unsigned char)p[i])) {
        if (v > UINT64_MAX / 10 - 10)
            return false;
        v = v * 10 + (uint64_t)(p[i] - '0');
        i++;
    }
    if (i == 1)
        return false;
    if (i < n && !(i == n - 1 && p[i] == 'M'))
        return false;
    *is_mux = (i < n);
    *muxed = true;
    *val = v;
    return true;
}

static void parse_sg(parser *ps)
{
    int line = ps->tok.line;
    if (!ps->cur) {
        FAIL(ps, "SG_ before any BO_");
        return;
    }
    msg_build *mb = ps->cur;
    if (!grow((void **)&mb->sigs, &mb->cap_sigs, mb->m.n_signals + 1, sizeof *mb->sigs)) {
        ps->st = DBC_ENOMEM;
        return;
    }
    sig_build *sb = &mb->sigs[mb->m.n_signals];
    memset(sb, 0, sizeof *sb);
    dbc_signal *s = &sb->s;
    s->mux_switch = -1;
    s->unit = "";
    if (!(s->name = take_ident(ps, "signal name")))
        return;
    bool is_mux = false, muxed = false;
    uint64_t muxval = 0;
    if (ps->tok.kind == T_IDENT) {
        if (!mux_token(&ps->tok, &is_mux, &muxed, &muxval)) {
            FAIL(ps, "bad multiplexer indicator");
            return;
        }
        next(ps);
    }
    s->is_multiplexer = is_mux;
    if (!expect_punct(ps, ':'))
        return;
    int64_t start, len, order;
    if (!take_int(ps, 0, 64 * 8 - 1, &start, "start bit") || !expect_punct(ps, '|') ||
        !take_int(ps, 1, 64, &len, "signal length") || !expect_punct(ps, '@') ||
        !take_int(ps, 0, 1, &order, "byte order (0 or 1)"))
        return;
    if (tok_punct(ps, '+')) {
        s->is_signed = false;
    } else if (tok_punct(ps, '-')) {
        s->is_signed = true;
    } else {
        FAIL(ps, "expected '+' or '-'");
        return;
    }
    next(ps);
    s->start_bit = (uint16_t)start;
    s->length_bits = (uint8_t)len;
    s->little_endian = order == 1;
    if (!expect_punct(ps, '(') || !take_double(ps, &s->factor, "factor") ||
        !expect_punct(ps, ',') || !take_double(ps, &s->offset, "offset") ||
        !expect_punct(ps, ')') || !expect_punct(ps, '[') ||
        !take_double(ps, &s->minimum, "minimum") || !expect_punct(ps, '|') ||
        !take_double(ps, &s->maximum, "maximum") || !expect_punct(ps, ']'))
        return;
    if (!(s->unit = take_string(ps, "unit")))
        return;
    /* Receivers: names separated by commas, up to the end of the line. */
    while (ps->st == DBC_OK && ps->tok.line == line &&
           (ps->tok.kind == T_IDENT || tok_punct(ps, ',')))
        next(ps);
    if (ps->st != DBC_OK)
        return;
    /* Extraction extent: the last byte touched. */
    unsigned last;
    if (s->little_endian) {
        last = (unsigned)(start + len - 1) / 8;
    } else {
        /* Motorola: bits run down from start; count bytes forward. */
        unsigned bit = (unsigned)start % 8, byte = (unsigned)start / 8, rem = (unsigned)len;
        while (rem > bit + 1) {
            rem -= bit + 1;
            bit = 7;
            byte++;
        }
        last = byte;
    }
    if (last >= 64 && s->little_endian) {
        fail_at(ps, line, 1, "signal %s runs past 64 bytes", s->name);
        return;
    }
    if (last >= 64) {
        fail_at(ps, line, 1, "signal %s runs past 64 bytes", s->name);
        return;
    }
    s->need_bytes = (uint16_t)(last + 1);
    if (muxed) { /* allocated last: a signal that fails to parse owns nothing */
        if (!grow((void **)&sb->ranges, &sb->cap_ranges, 1, sizeof *sb->ranges)) {
            ps->st = DBC_ENOMEM;
            return;
        }
        sb->ranges[0].lo = sb->ranges[0].hi = muxval;
        s->n_mux_ranges = 1;
        s->mux_switch = -2; /* resolved at the end of the load */
    }
    if (s->need_bytes > mb->m.length && !mb->m.pseudo)
        ps->db->warnings++;
    mb->m.n_signals++;
}

static bool add_choice(parser *ps, dbc_choice **arr, size_t *n, size_t *cap)
{
    int64_t v;
    if (!take_int(ps, INT64_MIN, INT64_MAX, &v, "choice value"))
        return false;
    const char *name = take_string(ps, "choice name");
    if (!name)
        return false;
    if (!grow((void **)arr, cap, *n + 1, sizeof **arr)) {
        ps->st = DBC_ENOMEM;
        return false;
    }
    (*arr)[*n].value = v;
    (*arr)[*n].name = name;
    (*n)++;
    return true;
}

static void parse_val(parser *ps)
{
    if (ps->tok.kind != T_NUM) { /* VAL_ of an environment variable */
        skip_statement(ps);
        return;
    }
    int64_t id;
    if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
        return;
    if (ps->tok.kind != T_IDENT) {
        FAIL(ps, "expected signal name");
        return;
    }
    msg_build *mb = find_msg_dbc_id(ps->db, id);
    sig_build *sb = mb ? find_sig(mb, ps->tok.p, ps->tok.n) : NULL;
    next(ps);
    if (!sb) {
        ps->db->warnings++;
        skip_statement(ps);
        return;
    }
    sb->s.n_choices = 0; /* a later VAL_ replaces an earlier one */
    while (ps->st == DBC_OK && ps->tok.kind == T_NUM)
        if (!add_choice(ps, &sb->choices, &sb->s.n_choices, &sb->cap_choices))
            return;
    end_statement(ps);
}

static void parse_val_table(parser *ps)
{
    const char *name = take_ident(ps, "value table name");
    if (!name)
        return;
    dbc_db *db = ps->db;
    if (!grow((void **)&db->tables, &db->cap_tables, db->n_tables + 1, sizeof *db->tables)) {
        ps->st = DBC_ENOMEM;
        return;
    }
    val_table *vt = &db->tables[db->n_tables++];
    memset(vt, 0, sizeof *vt);
    vt->name = name;
    while (ps->st == DBC_OK && ps->tok.kind == T_NUM)
        if (!add_choice(ps, &vt->choices, &vt->n, &vt->cap))
            return;
    end_statement(ps);
}

static void parse_cm(parser *ps)
{
    msg_build *mb = NULL;
    sig_build *sb = NULL;
    bool target = false;
    if (tok_is(ps, "BO_") || tok_is(ps, "SG_")) {
        bool sg = tok_is(ps, "SG_");
        next(ps);
        int64_t id;
        if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
            return;
        mb = find_msg_dbc_id(ps->db, id);
        if (sg) {
            if (ps->tok.kind != T_IDENT) {
                FAIL(ps, "expected signal name");
                return;
            }
            sb = mb ? find_sig(mb, ps->tok.p, ps->tok.n) : NULL;
            next(ps);
            if (!sb)
                ps->db->warnings++;
        } else if (!mb) {
            ps->db->warnings++;
        }
        target = true;
    } else if (tok_is(ps, "BU_") || tok_is(ps, "EV_")) {
        next(ps);
        if (!take_ident(ps, "name"))
            return;
    }
    const char *text = take_string(ps, "comment");
    if (!text)
        return;
    if (target) {
        if (sb)
            sb->s.comment = text;
        else if (mb && !sb && mb->m.comment == NULL)
            mb->m.comment = text;
    }
    end_statement(ps);
}

static void parse_ba(parser *ps)
{
    if (ps->tok.kind != T_STR) {
        FAIL(ps, "expected attribute name");
        return;
    }
    bool cycle = ps->tok.n == 15 && memcmp(ps->tok.p, "GenMsgCycleTime", 15) == 0;
    next(ps);
    if (tok_is(ps, "BO_") && cycle) {
        next(ps);
        int64_t id;
        double ms;
        if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
            return;
        if (!take_double(ps, &ms, "cycle time"))
            return;
        msg_build *mb = find_msg_dbc_id(ps->db, id);
        if (mb && ms >= 0 && ms < 2147483647.0)
            mb->m.cycle_time_ms = (int32_t)ms;
        else
            ps->db->warnings++;
        end_statement(ps);
        return;
    }
    skip_statement(ps);
}

static void parse_sig_valtype(parser *ps)
{
    int64_t id, vt;
    if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
        return;
    if (ps->tok.kind != T_IDENT) {
        FAIL(ps, "expected signal name");
        return;
    }
    msg_build *mb = find_msg_dbc_id(ps->db, id);
    sig_build *sb = mb ? find_sig(mb, ps->tok.p, ps->tok.n) : NULL;
    next(ps);
    if (tok_punct(ps, ':'))
        next(ps);
    if (!take_int(ps, 0, 3, &vt, "value type"))
        return;
    if (!sb) {
        ps->db->warnings++;
    } else if ((vt == 1 && sb->s.length_bits == 32) || (vt == 2 && sb->s.length_bits == 64)) {
        sb->s.value_type = (uint8_t)vt;
    } else if (vt != 0) {
        ps->db->warnings++;
    }
    end_statement(ps);
}

static void parse_sg_mul_val(parser *ps)
{
    int64_t id;
    if (!take_int(ps, 0, UINT32_MAX, &id, "message id"))
        return;
    if (ps->tok.kind != T_IDENT) {
        FAIL(ps, "expected signal name");
        return;
    }
    msg_build *mb = find_msg_dbc_id(ps->db, id);
    sig_build *sb = mb ? find_sig(mb, ps->tok.p, ps->tok.n) : NULL;
    next(ps);
    if (ps->tok.kind != T_IDENT) {
        FAIL(ps, "expected multiplexer switch name");
        return;
    }
    sig_build *sw = mb ? find_sig(mb, ps->tok.p, ps->tok.n) : NULL;
    next(ps);
    if (!sb || !sw || sb == sw) {
        ps->db->warnings++;
        skip_statement(ps);
        return;
    }
    if (!sb->has_ext_mux)
        sb->s.n_mux_ranges = 0;
    sb->has_ext_mux = true;
    sb->s.mux_switch = (int32_t)(sw - mb->sigs);
    /* Ranges "a-b" arrive as the numbers a and -b. */
    while (ps->st == DBC_OK && ps->tok.kind == T_NUM) {
        int64_t lo, hi;
        if (!take_int(ps, 0, INT64_MAX, &lo, "range start"))
            return;
        if (ps->tok.kind != T_NUM || ps->tok.p[0] != '-') {
            FAIL(ps, "expected '-' and range end");
            return;
        }
        if (!take_int(ps, INT64_MIN + 1, 0, &hi, "range end"))
            return;
        hi = -hi;
        if (!grow((void **)&sb->ranges, &sb->cap_ranges, sb->s.n_mux_ranges + 1,
                  sizeof *sb->ranges)) {
            ps->st = DBC_ENOMEM;
            return;
        }
        sb->ranges[sb->s.n_mux_ranges].lo = (uint64_t)lo;
        sb->ranges[sb->s.n_mux_ranges].hi = (uint64_t)hi;
        sb->s.n_mux_ranges++;
        if (tok_punct(ps, ','))
            next(ps);
    }
    end_statement(ps);
}

static const char *const skipped_keywords[] = {
    "BA_DEF_", "BA_DEF_DEF_", "BA_DEF_REL_", "BA_DEF_DEF_REL_", "BA_REL_", "BA_DEF_SGTYPE_",
    "BA_SGTYPE_", "EV_", "ENVVAR_DATA_", "SGTYPE_", "SGTYPE_VAL_", "SIG_GROUP_",
    "SIG_TYPE_REF_", "BO_TX_BU_", "CAT_DEF_", "CAT_", "FILTER", "BU_SG_REL_", "BU_EV_REL_",
    "BU_BO_REL_", "SIGTYPE_VALTYPE_", "EV_DATA_", "NS_DESC_"};

static void parse_file(parser *ps)
{
    next(ps);
    while (ps->st == DBC_OK && ps->tok.kind != T_EOF) {
        if (ps->tok.kind != T_IDENT) {
            FAIL(ps, "expected a keyword");
            return;
        }
        if (tok_is(ps, "VERSION")) {
            next(ps);
            if (!take_string(ps, "version"))
                return;
        } else if (tok_is(ps, "NS_")) {
            int line = ps->tok.line;
            next(ps);
            if (tok_punct(ps, ':'))
                next(ps);
            while (ps->st == DBC_OK && ps->tok.kind == T_IDENT &&
                   (ps->tok.line == line || ps->tok.indented || !ps->tok.first)) {
                next(ps);
            }
        } else if (tok_is(ps, "BS_")) {
            skip_line(ps);
        } else if (tok_is(ps, "BU_")) {
            int line = ps->tok.line;
            next(ps);
            if (!expect_punct(ps, ':'))
                return;
            while (ps->st == DBC_OK && ps->tok.kind == T_IDENT &&
                   (ps->tok.line == line || ps->tok.indented) && !tok_is(ps, "BO_") &&
                   !tok_is(ps, "VAL_TABLE_") && !tok_is(ps, "BO_TX_BU_"))
                next(ps);
        } else if (tok_is(ps, "BO_")) {
            next(ps);
            parse_bo(ps);
        } else if (tok_is(ps, "SG_")) {
            next(ps);
            parse_sg(ps);
        } else if (tok_is(ps, "CM_")) {
            next(ps);
            parse_cm(ps);
        } else if (tok_is(ps, "BA_")) {
            next(ps);
            parse_ba(ps);
        } else if (tok_is(ps, "VAL_")) {
            next(ps);
            parse_val(ps);
        } else if (tok_is(ps, "VAL_TABLE_")) {
            next(ps);
            parse_val_table(ps);
        } else if (tok_is(ps, "SIG_VALTYPE_")) {
            next(ps);
            parse_sig_valtype(ps);
        } else if (tok_is(ps, "SG_MUL_VAL_")) {
            next(ps);
            parse_sg_mul_val(ps);
        } else {
            bool known = false;
            for (size_t i = 0; i < sizeof skipped_keywords / sizeof *skipped_keywords; i++)
                if (tok_is(ps, skipped_keywords[i]))
                    known = true;
            if (!known) {
                FAIL(ps, "unknown keyword '%.*s'", (int)(ps->tok.n > 40 ? 40 : ps->tok.n),
                     ps->tok.p);
                return;
            }
            next(ps);
            skip_statement(ps);
        }
    }
}

/* ---- finishing: mux resolution, evaluation order, hash table ----------------------------- */

static uint32_t hash_key(uint32_t id, bool ext)
{
    uint32_t k = id | (ext ? 0x80000000u : 0);
    return (k * 2654435761u) ^ (k >> 16);
}

static dbc_status finish(dbc_db *db)
{
    size_t real = 0;
    for (size_t i = 0; i < db->n_msgs; i++) {
        msg_build *mb = &db->msgs[i];
        size_t n = mb->m.n_signals;
        /* Simple multiplexing: mN signals without SG_MUL_VAL_ hang on the message's M. */
        int32_t simple_mux = -1;
        for (size_t k = 0; k < n; k++)
            if (mb->sigs[k].s.is_multiplexer && simple_mux < 0)
                simple_mux = (int32_t)k;
        for (size_t k = 0; k < n; k++) {
            dbc_signal *s = &mb->sigs[k].s;
            if (s->mux_switch == -2) {
                s->mux_switch = simple_mux;
                if (simple_mux < 0 || simple_mux == (int32_t)k) {
                    s->mux_switch = -1;
                    db->warnings++;
                }
            }
        }
        /* Evaluation order: repeatedly take signals whose switch is already placed; a cycle
         * leaves the rest always absent (their switch is never reached). */
        mb->order = arena_alloc(db, (n ? n : 1) * sizeof *mb->order);
        dbc_signal *arr = arena_alloc(db, (n ? n : 1) * sizeof *arr);
        if (!mb->order || !arr)
            return DBC_ENOMEM;
        bool *placed = calloc(n ? n : 1, 1);
        if (!placed)
            return DBC_ENOMEM;
        size_t cnt = 0;
        for (bool progress = true; progress && cnt < n;) {
            progress = false;
            for (size_t k = 0; k < n; k++) {
                int32_t sw = mb->sigs[k].s.mux_switch;
                if (!placed[k] && (sw < 0 || placed[sw])) {
                    placed[k] = true;
                    mb->order[cnt++] = (uint16_t)k;
                    progress = true;
                }
            }
        }
        for (size_t k = 0; k < n; k++)
            if (!placed[k]) {
                mb->sigs[k].s.mux_switch = (int32_t)k; /* self-dependent: never present */
                mb->order[cnt++] = (uint16_t)k;
                db->warnings++;
            }
        free(placed);
        for (size_t k = 0; k < n; k++) {
            sig_build *sb = &mb->sigs[k];
            sb->s.choices = sb->choices;
            sb->s.mux_ranges = sb->ranges;
            arr[k] = sb->s;
        }
        mb->m.signals = arr;
        mb->m.eval_order = mb->order;
        if (n > db->max_signals)
            db->max_signals = n;
        if (!mb->m.pseudo)
            real++;
    }
    uint32_t cap = 16;
    while (cap < 2 * real + 1)
        cap *= 2;
    db->hash = calloc(cap, sizeof *db->hash); /* NOLINT(bugprone-sizeof-expression): of pointers */
    if (!db->hash)
        return DBC_ENOMEM;
    db->hash_mask = cap - 1;
    for (size_t i = 0; i < db->n_msgs; i++) {
        const dbc_message *m = &db->msgs[i].m;
        if (m->pseudo)
            continue;
        uint32_t h = hash_key(m->id, m->extended) & db->hash_mask;
        while (db->hash[h] && !(db->hash[h]->id == m->id && db->hash[h]->extended == m->extended))
            h = (h + 1) & db->hash_mask;
        if (db->hash[h])
            db->warnings++; /* duplicate id: the later message wins, as in cantools */
        db->hash[h] = m;
    }
    return DBC_OK;
}

void dbc_free(dbc_db *db)
{
    if (!db)
        return;
    for (size_t i = 0; i < db->n_msgs; i++) {
        msg_build *mb = &db->msgs[i];
        for (size_t k = 0; k < mb->m.n_signals; k++) {
            free(mb->sigs[k].choices);
            free(mb->sigs[k].ranges);
        }
        free(mb->sigs);
    }
    for (size_t i = 0; i < db->n_tables; i++)
        free(db->tables[i].choices);
    free(db->tables);
    free(db->msgs);
    free(db->hash);
    while (db->arena) {
        arena_chunk *c = db->arena;
        db->arena = c->next;
        free(c);
    }
    free(db);
}

dbc_status dbc_load(const char *text, size_t len, const char *filename, dbc_db **out,
                    dbc_error *err)
{
    if (err) {
        err->line = err->column = 0;
        err->text[0] = '\0';
    }
    if (!out || (!text && len))
        return DBC_EINVAL;
    *out = NULL;
    dbc_db *db = calloc(1, sizeof *db);
    if (!db)
        return DBC_ENOMEM;
    parser ps = {.s = text ? text : "", .len = len, .line = 1, .filename = filename,
                 .err = err, .st = DBC_OK, .db = db};
    /* A UTF-8 byte order mark is not part of the grammar. */
    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0)
        ps.pos = ps.line_start = 3;
    parse_file(&ps);
    dbc_status st = ps.st;
    if (st == DBC_OK)
        st = finish(db);
    if (st != DBC_OK) {
        if (st == DBC_ENOMEM && err)
            snprintf(err->text, sizeof err->text, "%s: out of memory",
                     filename ? filename : "<dbc>");
        dbc_free(db);
        return st;
    }
    *out = db;
    return DBC_OK;
}

/* ---- queries ----------------------------------------------------------------------------- */

size_t dbc_message_count(const dbc_db *db)
{
    return db ? db->n_msgs : 0;
}

const dbc_message *dbc_message_at(const dbc_db *db, size_t i)
{
    return db && i < db->n_msgs ? &db->msgs[i].m : NULL;
}

size_t dbc_max_signals(const dbc_db *db)
{
    return db ? db->max_signals : 0;
}

size_t dbc_db_warnings(const dbc_db *db)
{
    return db ? db->warnings : 0;
}

const dbc_message *dbc_find(const dbc_db *db, uint32_t id, bool extended)
{
    if (!db || !db->hash)
        return NULL;
    uint32_t h = hash_key(id, extended) & db->hash_mask;
    for (;;) {
        const dbc_message *m = db->hash[h];
        if (!m)
            return NULL;
        if (m->id == id && m->extended == extended)
            return m;
        h = (h + 1) & db->hash_mask;
    }
}

const dbc_message *dbc_find_by_name(const dbc_db *db, const char *name)
{
    if (!db || !name)
        return NULL;
    for (size_t i = 0; i < db->n_msgs; i++)
        if (strcmp(db->msgs[i].m.name, name) == 0)
            return &db->msgs[i].m;
    return NULL;
}

int dbc_signal_index(const dbc_message *m, const char *name)
{
    if (!m || !name)
        return -1;
    for (size_t i = 0; i < m->n_signals; i++)
        if (strcmp(m->signals[i].name, name) == 0)
            return (int)i;
    return -1;
}

const char *dbc_choice_name(const dbc_signal *s, int64_t raw)
{
    if (!s)
        return NULL;
    for (size_t i = 0; i < s->n_choices; i++)
        if (s->choices[i].value == raw)
            return s->choices[i].name;
    return NULL;
}

size_t dbc_value_table_count(const dbc_db *db)
{
    return db ? db->n_tables : 0;
}

const char *dbc_value_table_at(const dbc_db *db, size_t i, const dbc_choice **choices, size_t *n)
{
    if (!db || i >= db->n_tables)
        return NULL;
    if (choices)
        *choices = db->tables[i].choices;
    if (n)
        *n = db->tables[i].n;
    return db->tables[i].name;
}

const char *dbc_strerror(dbc_status st)
{
    switch (st) {
    case DBC_OK: return "ok";
    case DBC_ENOMEM: return "out of memory";
    case DBC_ESYNTAX: return "syntax error";
    case DBC_EUNKNOWN: return "unknown frame id";
    case DBC_ESHORT: return "payload shorter than the message";
    case DBC_ELONG: return "payload longer than the message";
    case DBC_EINVAL: return "invalid argument";
    }
    return "unknown status";
}

/* ---- decoding ---------------------------------------------------------------------------- */

bool dbc_extract(const dbc_signal *s, const uint8_t *data, size_t len, uint64_t *bits)
{
    /* (dbc_load makes 1 to 64 bits and need_bytes >= 1; a signal made by hand may not) */
    if (s->need_bytes > len || s->need_bytes == 0 || s->length_bits == 0 || !data)
        return false;
    unsigned n = s->length_bits;
    uint64_t v = 0;
    if (s->little_endian) {
        unsigned pos = s->start_bit, got = 0;
        while (got < n) {
            unsigned bit = pos & 7u, take = 8 - bit;
            if (take > n - got)
                take = n - got;
            uint64_t chunk = ((uint64_t)data[pos >> 3] >> bit) & ((1u << take) - 1u);
            v |= chunk << got;
            got += take;
            pos += take;
        }
    } else {
        unsigned byte = s->start_bit >> 3, bit = s->start_bit & 7u, rem = n;
        while (rem > 0) {
            unsigned take = bit + 1 < rem ? bit + 1 : rem;
            uint64_t chunk = ((uint64_t)data[byte] >> (bit + 1 - take)) & ((1u << take) - 1u);
            v = (v << take) | chunk;
            rem -= take;
            byte++;
            bit = 7;
        }
    }
    *bits = v;
    return true;
}

static double raw_number(const dbc_signal *s, uint64_t bits)
{
    if (s->value_type == DBC_VT_FLOAT32) {
        uint32_t u = (uint32_t)bits;
        float f;
        memcpy(&f, &u, sizeof f);
        return (double)f;
    }
    if (s->value_type == DBC_VT_FLOAT64) {
        double d;
        memcpy(&d, &bits, sizeof d);
        return d;
    }
    unsigned n = s->length_bits;
    if (s->is_signed && n >= 1 && n < 64 && (bits >> (n - 1)) & 1u)
        return (double)(int64_t)(bits | ~((UINT64_C(1) << n) - 1u));
    if (s->is_signed)
        return (double)(int64_t)bits;
    return (double)bits;
}

dbc_status dbc_decode(const dbc_message *m, const uint8_t *data, size_t len, unsigned flags,
                      dbc_value *out)
{
    if (!m || !out || (!data && len))
        return DBC_EINVAL;
    if (len < m->length && !(flags & DBC_ALLOW_TRUNCATED))
        return DBC_ESHORT;
    if (len > m->length && !(flags & DBC_ALLOW_LONG))
        return DBC_ELONG;
    for (size_t k = 0; k < m->n_signals; k++) {
        size_t i = m->eval_order[k];
        const dbc_signal *s = &m->signals[i];
        dbc_value *v = &out[i];
        v->present = false;
        if (s->mux_switch >= 0) {
            const dbc_value *sw = &out[s->mux_switch];
            if ((size_t)s->mux_switch == i || !sw->present)
                continue;
            bool in = false;
            if (sw->raw < 0) /* a signed switch below zero selects nothing, as in cantools */
                continue;
            for (size_t r = 0; r < s->n_mux_ranges; r++)
                if (sw->bits >= s->mux_ranges[r].lo && sw->bits <= s->mux_ranges[r].hi)
                    in = true;
            if (!in)
                continue;
        }
        if (!dbc_extract(s, data, len, &v->bits))
            continue;
        v->raw = raw_number(s, v->bits);
        v->value = v->raw * s->factor + s->offset;
        v->present = true;
    }
    return DBC_OK;
}
