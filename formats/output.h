/* output: small helpers for the command line tools' JSON and text output. */
#ifndef EVTELEM_OUTPUT_H
#define EVTELEM_OUTPUT_H

#include <stddef.h>
#include <stdio.h>

/* Writes x as a JSON number with up to 10 significant digits, or null when not finite. */
void out_json_num(FILE *f, double x);

/* Writes s as a JSON string (quotes and escapes included). */
void out_json_str(FILE *f, const char *s);

/* Copies s into dst[0..cap) escaped for the inside of a JSON string (quotes, backslashes,
 * control characters as \u00XX), cut at a whole escape when it does not fit. Returns dst. */
char *out_json_escape(char *dst, size_t cap, const char *s);

/* "%.*f" of x into buf, or "null" when x is not finite. Returns buf. */
char *out_json_fmt(char *buf, size_t cap, double x, int decimals);

/* Writes "  label ........ value" for the text reports; a non-finite value prints as "-". */
void out_text_row(FILE *f, const char *label, double x, int decimals);

#endif
