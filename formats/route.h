/* route: route files (thesis ch. 5 section 3.2) and the embedded standard cycles.
 *
 * A route file has speed [mph] in column 1 and elevation [m] in column 2, one row per second;
 * fields are separated by commas, tabs or spaces; an optional header row (first field not a
 * number) may come first; '#' lines are comments. Further columns are ignored here, except
 * that when every row has the eight columns of a comparison file (speed mph, elevation m,
 * distance mi, SOC %, voltage V, current A, power kW, energy kWh) they are kept.
 *   speed_mph,elevation_m        0 310 0 99 322 -6 -1.93 0.001
 *   0,310                        1 310 0 99 322 -6 -1.93 0.004
 */
#ifndef EVTELEM_ROUTE_H
#define EVTELEM_ROUTE_H

#include <stddef.h>

#define ROUTE_COMPARISON_COLS 8

/* The comparison file's columns (ch. 5 section 3.2), in cmp[]: speed mph, elevation m,
 * distance mi, SOC %, voltage V, current A, power kW, energy kWh. */
enum { ROUTE_C_SPEED, ROUTE_C_ELEV, ROUTE_C_DIST, ROUTE_C_SOC, ROUTE_C_VOLT, ROUTE_C_CURR,
       ROUTE_C_POWER, ROUTE_C_ENERGY };

struct route_data {
    char name[256];          /* file path or cycle name, for messages */
    size_t n;                /* rows */
    double *speed_mps;       /* n values; owned, route_free() releases */
    double *elevation_m;     /* n values; owned */
    double *cmp[ROUTE_COMPARISON_COLS]; /* comparison columns when has_comparison (index
                                           with ROUTE_C_*); owned */
    int has_comparison;
    int bad_cmp_line, bad_cmp_col;     /* first row whose columns 3-8 were not all numbers */
};

/* Parses len bytes of route text. On error returns -1 with "name:line: why" in err. */
int route_parse(const char *text, size_t len, const char *name, struct route_data *r,
                char *err, size_t errlen);

/* Reads and parses a route file. */
int route_load_file(const char *path, struct route_data *r, char *err, size_t errlen);

/* Loads an embedded standard cycle by name (udds, ftp75, hwfet, us06, nedc, nycc, sfuds,
 * csc); names are case-insensitive and "ftp-75", "nedcl" are accepted. */
int route_load_cycle(const char *name, struct route_data *r, char *err, size_t errlen);

void route_free(struct route_data *r);

/* Splits s in place into at most max fields: on each comma or semicolon when the line has one
 * (so an empty CSV cell stays an empty field), else on runs of tabs and spaces. Returns the
 * count (0 for a blank line). */
int route_split(char *s, char **f, int max);

/* A text's lines, one at a time, for the table readers: text[0..len) from *pos. The next line
 * goes into *buf (grown as needed, NUL-terminated; the caller frees it), *pos and *line (1 for
 * the first) advance. Returns 1 with a line, 0 at the end, -1 with err set to "NAME:LINE: why"
 * on a NUL byte (not a text file) or out of memory. */
int route_next_line(const char *text, size_t len, size_t *pos, int *line, char **buf,
                    size_t *bufcap, const char *name, char *err, size_t errlen);

/* The one grade conditioning (model/grade.h) on the route's elevation, in place: what sim,
 * residual and fit drive on. *clamped_raw receives how many steps of the raw elevation would
 * hit the model's 35 % grade clamp; returns how many of the conditioned profile still do, or
 * -1 without memory (the route unchanged). */
long route_condition_grade(struct route_data *r, size_t *clamped_raw);

#endif
