/* json_mini: recursive-descent JSON reader for test vectors. */
#include "json_mini.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    const char *s;
    size_t len, pos;
} jp;

static void ws(jp *p)
{
    while (p->pos < p->len && strchr(" \t\r\n", p->s[p->pos]) && p->s[p->pos])
        p->pos++;
}

static bool value(jp *p, jv *out, int depth);

static bool string(jp *p, char **out)
{
    if (p->pos >= p->len || p->s[p->pos] != '"')
        return false;
    p->pos++;
    char *b = malloc(p->len - p->pos + 1);
    size_t o = 0;
    while (p->pos < p->len && p->s[p->pos] != '"') {
        char c = p->s[p->pos++];
        if (c == '\\' && p->pos < p->len) {
            char e = p->s[p->pos++];
            if (e == 'n') c = '\n';
            else if (e == 't') c = '\t';
            else if (e == 'r') c = '\r';
            else if (e == 'u' && p->pos + 4 <= p->len) {
                char hex[5] = {0};
                memcpy(hex, p->s + p->pos, 4);
                p->pos += 4;
                unsigned cp = (unsigned)strtoul(hex, NULL, 16);
                if (cp < 0x80) {
                    c = (char)cp;
                } else if (cp < 0x800) {
                    b[o++] = (char)(0xC0 | (cp >> 6));
                    c = (char)(0x80 | (cp & 0x3F));
                } else {
                    b[o++] = (char)(0xE0 | (cp >> 12));
                    b[o++] = (char)(0x80 | ((cp >> 6) & 0x3F));
                    c = (char)(0x80 | (cp & 0x3F));
                }
            } else c = e;
        }
        b[o++] = c;
    }
    b[o] = '\0';
    if (p->pos >= p->len) {
        free(b);
        return false;
    }
    p->pos++;
    *out = b;
    return true;
}

static bool value(jp *p, jv *out, int depth)
{
    memset(out, 0, sizeof *out);
    ws(p);
    if (p->pos >= p->len || depth > 64)
        return false;
    char c = p->s[p->pos];
    if (c == '{' || c == '[') {
        bool obj = c == '{';
        out->type = obj ? JV_OBJ : JV_ARR;
        p->pos++;
        size_t cap = 0;
        for (;;) {
            ws(p);
            if (p->pos < p->len && p->s[p->pos] == (obj ? '}' : ']')) {
                p->pos++;
                return true;
            }
            if (out->n) {
                if (p->pos >= p->len || p->s[p->pos] != ',')
                    return false;
                p->pos++;
                ws(p);
            }
            if (out->n == cap) {
                cap = cap ? cap * 2 : 8;
                out->items = realloc(out->items, cap * sizeof *out->items);
                if (obj)
                    out->keys = realloc(out->keys, cap * sizeof *out->keys);
            }
            if (obj) {
                if (!string(p, &out->keys[out->n]))
                    return false;
                ws(p);
                if (p->pos >= p->len || p->s[p->pos] != ':') {
                    free(out->keys[out->n]);
                    return false;
                }
                p->pos++;
            }
            if (!value(p, &out->items[out->n], depth + 1)) {
                out->n++;
                return false;
            }
            out->n++;
        }
    }
    if (c == '"') {
        out->type = JV_STR;
        return string(p, &out->str);
    }
    if (strncmp(p->s + p->pos, "null", 4) == 0) {
        p->pos += 4;
        return true;
    }
    if (strncmp(p->s + p->pos, "true", 4) == 0) {
        out->type = JV_BOOL;
        out->b = true;
        p->pos += 4;
        return true;
    }
    if (strncmp(p->s + p->pos, "false", 5) == 0) {
        out->type = JV_BOOL;
        p->pos += 5;
        return true;
    }
    char *end;
    out->type = JV_NUM;
    out->num = strtod(p->s + p->pos, &end);
    if (end == p->s + p->pos)
        return false;
    p->pos = (size_t)(end - p->s);
    return true;
}

bool jv_parse(const char *text, size_t len, jv *out)
{
    jp p = {text, len, 0};
    bool ok = value(&p, out, 0);
    if (!ok)
        jv_free(out);
    return ok;
}

void jv_free(jv *v)
{
    if (!v)
        return;
    free(v->str);
    for (size_t i = 0; i < v->n; i++) {
        jv_free(&v->items[i]);
        if (v->keys)
            free(v->keys[i]);
    }
    free(v->items);
    free(v->keys);
    memset(v, 0, sizeof *v);
}

const jv *jv_get(const jv *obj, const char *key)
{
    if (!obj || obj->type != JV_OBJ)
        return NULL;
    for (size_t i = 0; i < obj->n; i++)
        if (strcmp(obj->keys[i], key) == 0)
            return &obj->items[i];
    return NULL;
}

char *read_file_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 65536, n = 0;
    char *b = malloc(cap);
    size_t r;
    if (!b) {
        fclose(f);
        return NULL;
    }
    while ((r = fread(b + n, 1, cap - n - 1, f)) > 0) {
        n += r;
        if (cap - n < 2) {
            char *nb = realloc(b, cap * 2);
            if (!nb) {
                free(b);
                fclose(f);
                return NULL;
            }
            b = nb;
            cap *= 2;
        }
    }
    fclose(f);
    b[n] = '\0';
    if (len)
        *len = n;
    return b;
}
