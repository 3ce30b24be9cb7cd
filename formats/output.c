/* output: JSON and text formatting helpers. */
#include <math.h>
#include <stdio.h>

#include <string.h>

#include "output.h"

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

void out_json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; p++) {
        if (*p == '"' || *p == '\\')
            fprintf(f, "\\%c", *p);
        else if (*p < 0x20)
            fprintf(f, "\\u%04x", *p);
        else
            fputc(*p, f);
    }
    fputc('"', f);
}

void out_text_row(FILE *f, const char *label, double x, int decimals)
{
    if (isfinite(x))
        fprintf(f, "  %-42s %.*f\n", label, decimals, x);
    else
        fprintf(f, "  %-42s %s\n", label, "not reached");
}

char *out_json_escape(char *dst, size_t cap, const char *s)
{
    size_t k = 0;
    if (cap == 0)
        return dst;
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        char e[8];
        size_t n;
        if (c == '"' || c == '\\')
            snprintf(e, sizeof(e), "\\%c", c);
        else if (c < 0x20)
            snprintf(e, sizeof(e), "\\u%04x", c);
        else {
            e[0] = (char)c;
            e[1] = '\0';
        }
        n = strlen(e);
        if (k + n >= cap)
            break;
        memcpy(dst + k, e, n);
        k += n;
    }
    dst[k] = '\0';
    return dst;
}

char *out_json_fmt(char *buf, size_t cap, double x, int decimals)
{
    if (isfinite(x))
        snprintf(buf, cap, "%.*f", decimals, x);
    else
        snprintf(buf, cap, "null");
    return buf;
}
