/* ini: minimal INI reader with line numbers (see ini.h for the grammar). */
#include <ctype.h>
#include <stdlib.h>
#include <string.h>

#include "ini.h"

static char *trim(char *s)
{
    char *e;

    while (*s == ' ' || *s == '\t' || *s == '\r')
        s++;
    e = s + strlen(s);
    while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r' || e[-1] == '\n'))
        *--e = '\0';
    return s;
}

static void cut_inline_comment(char *v)
{
    for (char *p = v; *p; p++) {
        if ((*p == ';' || *p == '#') && p > v && (p[-1] == ' ' || p[-1] == '\t')) {
            *p = '\0';
            return;
        }
    }
}

static int valid_section(const char *s)
{
    if (!*s)
        return 0;
    for (; *s; s++)
        if (!isalnum((unsigned char)*s) && *s != '_' && *s != '-' && *s != '.')
            return 0;
    return 1;
}

int ini_parse(const char *text, size_t len, ini_key_fn fn, void *ctx, int *bad_line)
{
    char section[128] = "";
    char *buf = NULL;
    size_t cap = 0, pos = 0;
    int line = 0, rc = 0;

    if (len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0)
        pos = 3; /* a UTF-8 byte order mark (Windows editors write one) */
    while (pos < len && rc == 0) {
        const char *nl = memchr(text + pos, '\n', len - pos);
        size_t n = nl ? (size_t)(nl - (text + pos)) : len - pos;
        char *s, *eq;

        line++;
        if (n >= cap) { /* room for n and the NUL (n + 1 could wrap) */
            char *nb = realloc(buf, n + 1);
            if (!nb) {
                rc = -1;
                *bad_line = line;
                break;
            }
            buf = nb;
            cap = n + 1;
        }
        if (memchr(text + pos, '\0', n) != NULL) {
            rc = -1; /* a NUL byte: not a text file */
            *bad_line = line;
            break;
        }
        memcpy(buf, text + pos, n);
        buf[n] = '\0';
        pos += n + (nl ? 1 : 0);
        s = buf;
        if (line == 1 && n >= 3 && (unsigned char)s[0] == 0xEF && (unsigned char)s[1] == 0xBB &&
            (unsigned char)s[2] == 0xBF)
            s += 3; /* UTF-8 byte order mark */
        s = trim(s);
        if (*s == '\0' || *s == ';' || *s == '#')
            continue;
        if (*s == '[') {
            char *close = strchr(s, ']');
            char *rest;
            if (!close) {
                rc = -1;
                *bad_line = line;
                break;
            }
            *close = '\0';
            rest = trim(close + 1);
            if (*rest && *rest != ';' && *rest != '#') {
                rc = -1;
                *bad_line = line;
                break;
            }
            s = trim(s + 1);
            if (!valid_section(s) || strlen(s) >= sizeof(section)) {
                rc = -1;
                *bad_line = line;
                break;
            }
            strcpy(section, s);
            continue;
        }
        eq = strchr(s, '=');
        if (!eq || eq == s) {
            rc = -1;
            *bad_line = line;
            break;
        }
        *eq = '\0';
        {
            char *key = trim(s), *val = eq + 1;
            cut_inline_comment(val);
            val = trim(val);
            if (!*key) {
                rc = -1;
                *bad_line = line;
                break;
            }
            rc = fn(ctx, line, section, key, val);
        }
    }
    free(buf);
    return rc;
}
