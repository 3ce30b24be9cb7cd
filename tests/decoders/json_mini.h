/* json_mini: a small JSON reader for the decoder tests' golden files (test code only). */
#ifndef EVTELEM_JSON_MINI_H
#define EVTELEM_JSON_MINI_H

#include <stdbool.h>
#include <stddef.h>

typedef enum { JV_NULL, JV_BOOL, JV_NUM, JV_STR, JV_ARR, JV_OBJ } jv_type;

typedef struct jv {
    jv_type type;
    bool b;
    double num;
    char *str;         /* JV_STR: UTF-8, NUL-terminated */
    size_t n;          /* JV_ARR/JV_OBJ: number of items */
    struct jv *items;  /* JV_ARR/JV_OBJ */
    char **keys;       /* JV_OBJ */
} jv;

/* Parses text[0..len) into *out (caller frees with jv_free). Returns false on bad JSON. */
bool jv_parse(const char *text, size_t len, jv *out);
void jv_free(jv *v);
/* Member of an object, or NULL. */
const jv *jv_get(const jv *obj, const char *key);
/* Reads a whole file into a malloc'd NUL-terminated buffer (test helper). */
char *read_file_all(const char *path, size_t *len);

#endif
