/* output: the one JSON writer for everything that leaves the program (snapshots, events,
 * summaries, health, `sessions --json`, `residual --json`, the reports' data, the fleet's
 * rows), and the text helpers of the command line tools.
 *
 * JSON as RFC 8259 has it: a number that is not finite is written null (never nan or inf); a
 * string is escaped (quotes, backslashes, control characters and DEL as \u00XX) and valid
 * UTF-8 (a byte that does not begin a valid sequence, an overlong form, a surrogate or a code
 * point past U+10FFFF is written as U+FFFD, one per byte). Two ways to write: to a FILE
 * (out_json_*) and into a caller's buffer (struct jbuf, for messages). */
#ifndef EVTELEM_OUTPUT_H
#define EVTELEM_OUTPUT_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

/* Writes x as a JSON number with up to 10 significant digits, or null when not finite. */
void out_json_num(FILE *f, double x);

/* Writes s as a JSON string (quotes and escapes included; NULL as null). */
void out_json_str(FILE *f, const char *s);

/* The same for JSON inside an HTML <script> (the reports): <, > and & as \u00XX too, so that
 * no string can close the script element. */
void out_json_str_html(FILE *f, const char *s);

/* Copies s into dst[0..cap) escaped for the inside of a JSON string, cut at a whole escape
 * when it does not fit. Returns dst. */
char *out_json_escape(char *dst, size_t cap, const char *s);

/* "%.*f" of x into buf, or "null" when x is not finite. Returns buf. */
char *out_json_fmt(char *buf, size_t cap, double x, int decimals);

/* 1 when s[0..len) is valid UTF-8 (no overlong forms, surrogates or code points past
 * U+10FFFF); *bad_at gets the offset of the first bad byte (may be NULL). */
int out_utf8_valid(const char *s, size_t len, size_t *bad_at);

/* Copies s into dst[0..cap) for a terminal: control characters (C0, DEL, C1: ESC sequences
 * among them) and invalid UTF-8 bytes become '?'. Returns dst. Example: "a\x1b[2Jb" gives
 * "a?[2Jb". */
char *out_text_safe(char *dst, size_t cap, const char *s);

/* Writes "  label ........ value" for the text reports; a non-finite value prints as "-". */
void out_text_row(FILE *f, const char *label, double x, int decimals);

/* A JSON text built in a caller's buffer. Objects and arrays nest up to JB_DEPTH; a member's
 * key is given with its value (NULL inside an array, or for the outermost value). The text is
 * always NUL-terminated; when it does not fit, jb_ok() is 0 and the text is cut (callers treat
 * that as a bug of their buffer's size: the messages have fixed shapes).
 * Example: jb_init(&b, buf, sizeof(buf)); jb_begin(&b, NULL); jb_num(&b, "x", NAN, 2);
 * jb_str(&b, "s", "a\"b"); jb_end(&b);  gives {"x": null, "s": "a\"b"}. */
#define JB_DEPTH 8
struct jbuf {
    char *buf;      /* the caller's */
    size_t cap;     /* bytes of buf */
    size_t len;     /* bytes the text has (may pass cap: then it was cut) */
    int depth;
    unsigned char first[JB_DEPTH + 1]; /* no member written yet at that depth */
};
void jb_init(struct jbuf *b, char *buf, size_t cap);
void jb_begin(struct jbuf *b, const char *key);   /* { */
void jb_end(struct jbuf *b);                      /* } */
void jb_abegin(struct jbuf *b, const char *key);  /* [ */
void jb_aend(struct jbuf *b);                     /* ] */
/* x with decimals digits after the point ("%.*f"), or with 6 significant digits when
 * decimals < 0 ("%.6g"); null when not finite; -0 as 0. */
void jb_num(struct jbuf *b, const char *key, double x, int decimals);
void jb_int(struct jbuf *b, const char *key, int64_t v);
void jb_str(struct jbuf *b, const char *key, const char *s);   /* NULL as null */
void jb_bool(struct jbuf *b, const char *key, int v);
void jb_null(struct jbuf *b, const char *key);
/* A value that is JSON already (an object another writer made), written as it is. */
void jb_raw(struct jbuf *b, const char *key, const char *json);
/* Members that are JSON already (", "-separated "key": value pairs), added to the open
 * object; "" adds nothing. */
void jb_members(struct jbuf *b, const char *members);
int jb_ok(const struct jbuf *b);

#endif
