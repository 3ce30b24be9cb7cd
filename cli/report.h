/* report: the self-contained HTML reports of `evtelem report` (an archived session) and
 * `evtelem sim --report` (a simulation).
 *
 * A report is the template dashboard/report.html, built with every script and style inline
 * (dashboard/CMakeLists.txt) and embedded in the binary (cmake/embed.cmake), with one JSON
 * object, the report's data, in place of its marker: it opens offline and needs no install
 * path at run time. The page draws the plots from that object with the dashboard's chart code
 * (dashboard/report.js lists the plots and the columns each needs). A build configured
 * without node_modules has no template; rj_open() then fails with a message that says so.
 *
 * The data object: {"kind": "sim"|"session", "title", "subtitle", "units": {"speed",
 * "distance"}, "tables": [{"title", "key", "rows": [[label, value, field, decimals]]}],
 * "cols": {name: [values]} (t_s, dist, speed, ...; null where unknown), "model_cols": [names
 * of columns the model computed], "pie": [{"label", "kwh"}], "accel": {"t_s", "series":
 * [{"label", "v"}]}, "summary", "events", "notes"}.
 *
 * Ownership: the writer owns its FILE; it writes FILE.tmp and renames it over the target on
 * rj_close(), so a failed report leaves no partial file. Column tables own their arrays. */
#ifndef EVTELEM_REPORT_H
#define EVTELEM_REPORT_H

#include <stddef.h>
#include <stdio.h>

#include "perf.h"
#include "route.h"
#include "sim.h"
#include "vehicle.h"

#define RJ_DEPTH 16

struct rjson {
    FILE *f;
    const char *tail;     /* the template after the marker */
    char path[1024], tmp[1040];
    int depth, first[RJ_DEPTH];
};

/* Starts a report at path (the template up to the data). Returns 0, or -1 with a message. */
int rj_open(struct rjson *j, const char *path, char *err, size_t len);
/* Ends the data, writes the rest of the template and renames the file into place. Returns 0,
 * or -1 with a message (the partial file removed). */
int rj_close(struct rjson *j, char *err, size_t len);
/* Gives up: closes and removes the partial file. */
void rj_abort(struct rjson *j);

/* Members (key given) or array elements (key NULL). Non-finite numbers are written as null;
 * prec is the %g precision. Strings are escaped for JSON inside an HTML script element. */
void rj_begin_obj(struct rjson *j, const char *key);
void rj_end_obj(struct rjson *j);
void rj_begin_arr(struct rjson *j, const char *key);
void rj_end_arr(struct rjson *j);
void rj_num(struct rjson *j, const char *key, double x, int prec);
void rj_str(struct rjson *j, const char *key, const char *s); /* NULL: null */
/* A JSON value written as it is (NULL or "": null); it must be valid JSON. '<' is escaped. */
void rj_raw(struct rjson *j, const char *key, const char *json);
/* A table row [label, value, field, decimals]; rj_row_text for a text value. */
void rj_row(struct rjson *j, const char *label, double value, const char *field, int decimals);
void rj_row_text(struct rjson *j, const char *label, const char *value, const char *field);

/* Columns of equal length, grown a row at a time (NAN = missing). */
#define RC_MAX 48
struct rcols {
    size_t n, cap;
    int ncol;
    const char *name[RC_MAX];
    int prec[RC_MAX], model[RC_MAX];
    double *v[RC_MAX];
};
/* Adds a column (before the first row); returns its index, or -1 if there are too many. */
int rc_add(struct rcols *t, const char *name, int prec, int is_model);
/* Appends a row of NANs; returns its index, or -1 out of memory. */
long rc_row(struct rcols *t);
/* Keeps every other row (the first, third, ...): a long run's columns stay bounded. */
void rc_halve(struct rcols *t);
/* Writes "cols": {...} with every stride-th row, and "model_cols": [...]. */
void rc_write(struct rjson *j, const struct rcols *t, size_t stride);
void rc_free(struct rcols *t);

/* "accel": the acceleration runs of ch. 4 (ev_perf_accel_run) on 0, 4 and 6 % grades at
 * 90 % SOC: speed against time, in mph (metric = 0) or km/h. */
void report_accel(struct rjson *j, const struct ev_vehicle *v, int metric);

/* `evtelem sim --report`: the collector (cmd_sim.c hands it every step) and the writer. */
struct report_sim;
/* Checks that a report can be written (the template is built in) before the simulation runs. */
struct report_sim *report_sim_begin(const char *path, const struct ev_vehicle *v,
                                    const struct route_data *route, char *err, size_t len);
/* An ev_step_fn: ctx is the struct report_sim. */
void report_sim_step(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o);
/* Writes the report (and frees r). Returns 0, or -1 with a message. */
int report_sim_finish(struct report_sim *r, const char *route_name, const struct ev_sim_result *res,
                      const struct ev_perf_result *perf, char *err, size_t len);
void report_sim_free(struct report_sim *r);

#endif
