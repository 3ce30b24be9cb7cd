/* ini: a line-oriented INI reader over a buffer in memory, with line numbers.
 *
 * Grammar (one construct per line; CRLF or LF; no length limit):
 *   [section]            section names: letters, digits, '_', '-', '.'
 *   key = value          value trimmed; may be empty
 *   ; comment  # comment whole-line comments; " ;" or " #" after a value starts a comment
 * Keys before the first section have section "". Repeated keys are passed on each time
 * (efficiency map rows rely on it).
 *
 * (Debian's libinih was considered: its build cuts lines at 200 bytes and re-feeds the rest
 * as new lines, which silently corrupts a long map row, and its handler gets no line
 * number, which every profile error must name.) */
#ifndef EVTELEM_INI_H
#define EVTELEM_INI_H

#include <stddef.h>

/* Called for each key. section, key and value are NUL-terminated and valid only during the
 * call. Return 0 to go on, nonzero to stop (ini_parse then returns that value). */
typedef int (*ini_key_fn)(void *ctx, int line, const char *section, const char *key,
                          const char *value);

/* Parses len bytes of text. Returns 0, the handler's nonzero value, or -1 for a syntax error
 * with *bad_line set (a line that is neither a section, a key = value, a comment nor blank). */
int ini_parse(const char *text, size_t len, ini_key_fn fn, void *ctx, int *bad_line);

#endif
