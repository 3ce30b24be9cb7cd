/* fuzz_ini: the INI reader on arbitrary bytes. Every key handed to the handler obeys the
 * grammar of ini.h; a handler that stops early stops the parse with its own value. */
#include <ctype.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "ini.h"

struct seen {
    int calls, last_line, stop_at, max_line;
};

/* ini.c trims ' ' and '\t' in front, and also '\r' and '\n' at the end (a leading '\r'
 * stays: a lone CR is no line end). */
static int lead_blank(char c)
{
    return c == ' ' || c == '\t';
}

static int trail_blank(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

static int on_key(void *ctx, int line, const char *section, const char *key, const char *value)
{
    struct seen *s = ctx;
    size_t kl = strlen(key), vl = strlen(value);

    if (line <= s->last_line || line > s->max_line)
        abort(); /* one key per line, lines counted from 1 */
    s->last_line = line;
    if (strlen(section) >= 128)
        abort();
    for (const char *p = section; *p; p++)
        if (!isalnum((unsigned char)*p) && *p != '_' && *p != '-' && *p != '.')
            abort();
    if (kl == 0 || lead_blank(key[0]) || trail_blank(key[kl - 1]) || strchr(key, '=') ||
        key[0] == '[' || key[0] == ';' || key[0] == '#' || strchr(key, '\n'))
        abort();
    if (vl > 0 && (lead_blank(value[0]) || trail_blank(value[vl - 1])))
        abort();
    if (strchr(value, '\n'))
        abort();
    s->calls++;
    return s->calls == s->stop_at ? 7 : 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const char *text = (const char *)data;
    struct seen all = {0, 0, -1, 1}, part;
    int bad = 0, rc, rc2;

    for (size_t i = 0; i < size; i++)
        if (data[i] == '\n')
            all.max_line++;
    rc = ini_parse(text, size, on_key, &all, &bad);
    if (rc != 0 && rc != -1)
        abort();
    if (rc == -1 && (bad < 1 || bad > all.max_line))
        abort();
    if (all.calls == 0)
        return 0;
    /* Stop after a key chosen by the input: the parse ends there with the handler's value. */
    part = all;
    part.calls = part.last_line = 0;
    part.stop_at = 1 + (size ? data[size - 1] : 0) % all.calls;
    bad = 0;
    rc2 = ini_parse(text, size, on_key, &part, &bad);
    if (rc2 != 7 || part.calls != part.stop_at)
        abort();
    return 0;
}
