/* grade: the one conditioning of GPS elevation into a road grade, shared by shadow mode
 * (evtelem ingest, evtelemd), sim, residual and fit, so that every command drives the same
 * road. Whole-metre GPS elevation differenced over one second of travel gives grades of
 * 10-100 % (the thesis's largest residual, ch. 2 section 4.2.1): the grade is instead the
 * least-squares slope of elevation against travelled distance over EV_GRADE_WINDOW_M of
 * road, with a point every EV_GRADE_POINT_M of travel (standing still adds nothing, so the
 * GPS's wandering at a stop cannot make a hill). Live, the window is the last 150 m (causal);
 * on a recorded drive it is centred on each sample (the same estimate, 75 m earlier). Pure. */
#ifndef EVTELEM_GRADE_H
#define EVTELEM_GRADE_H

#include <stddef.h>

#define EV_GRADE_WINDOW_M 150.0
#define EV_GRADE_POINT_M 2.0
#define EV_GRADE_RING 512 /* points of the causal window: 1 km at 2 m */

/* The causal estimator (no allocation). Zero-initialise, then push every sample. */
struct ev_grade {
    double x[EV_GRADE_RING], z[EV_GRADE_RING];
    size_t head, n;
};

/* Adds the sample at travelled distance x_m (non-decreasing) with elevation z_m (NAN: none)
 * and returns the grade (rise over run) of the last EV_GRADE_WINDOW_M, 0 until half a window
 * of road is known, NAN for a NAN elevation. */
double ev_grade_push(struct ev_grade *g, double x_m, double z_m);

/* The batch conditioning: writes to out (n) an elevation profile whose Eq. 3 grade between
 * samples i-1 and i is the mean of the centred least-squares slopes at the two samples (so
 * the model keeps reading elevations), anchored at the first finite elevation. x_m: the
 * travelled distance of each sample, non-decreasing from 0; NAN elevations are skipped.
 * scratch: n doubles. out may not alias the inputs. */
void ev_grade_condition_x(const double *x_m, const double *elev_m, size_t n, double *out,
                          double *scratch);

/* The same from speeds at a fixed step (x is the trapezoid of the speeds). */
void ev_grade_condition(const double *speed_mps, const double *elev_m, size_t n, double dt_s,
                        double *out, double *scratch);

/* Steps of a route at which the model's grade clamp (EV_MAX_SLOPE, forces.h) would act: a warning
 * for the user that the elevation does not fit the distance travelled. */
size_t ev_grade_clamped(const double *speed_mps, const double *elev_m, size_t n, double dt_s);

#endif
