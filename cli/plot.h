/* plot: SVG figures for the command line tools (no plotting library needed for lines and
 * dots). */
#ifndef EVTELEM_PLOT_H
#define EVTELEM_PLOT_H

#include <stddef.h>

#include "loop.h"
#include "residual.h"

/* Residual (measured - predicted battery power, 10 s means) against time and against the
 * signal most correlated with it, before and after the identified effect. Returns 0, or -1
 * with a message in err. */
int plot_residual_svg(const char *path, const struct ev_vehicle *v, const struct ev_drive *d,
                      const struct ev_residual_opts *o, const struct ev_residual_report *r,
                      char *err, size_t len);

/* The same for the loop's report on one of its drives (m), after every named effect; on a
 * drive without measured power, the SOC residual. n_fit: where the held-out part starts. */
int plot_loop_svg(const char *path, const struct ev_vehicle *v, const struct ev_meas *m,
                  const struct ev_loop_report *r, size_t n_fit, char *err, size_t len);

#endif
