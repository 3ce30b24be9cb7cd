/* plot: SVG figures for the command line tools (no plotting library needed for lines and
 * dots). */
#ifndef EVTELEM_PLOT_H
#define EVTELEM_PLOT_H

#include <stddef.h>

#include "residual.h"

/* Residual (measured - predicted battery power, 10 s means) against time and against the
 * signal most correlated with it, before and after the identified effect. Returns 0, or -1
 * with a message in err. */
int plot_residual_svg(const char *path, const struct ev_vehicle *v, const struct ev_drive *d,
                      const struct ev_residual_opts *o, const struct ev_residual_report *r,
                      char *err, size_t len);

#endif
