/* output: small helpers for the command line tools' JSON and text output. */
#ifndef EVTELEM_OUTPUT_H
#define EVTELEM_OUTPUT_H

#include <stdio.h>

/* Writes x as a JSON number with up to 10 significant digits, or null when not finite. */
void out_json_num(FILE *f, double x);

/* Writes s as a JSON string (quotes and escapes included). */
void out_json_str(FILE *f, const char *s);

/* Writes "  label ........ value" for the text reports; a non-finite value prints as "-". */
void out_text_row(FILE *f, const char *label, double x, int decimals);

#endif
