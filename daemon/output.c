/* output: JSON and text formatting helpers. */
#include <math.h>
#include <stdio.h>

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
