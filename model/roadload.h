/* roadload: the coastdown polynomial F = a + b V + c V^2 (SAE J2263, the EPA's published
 * "target coefficients"), as an alternative to the thesis's aero and rolling models, and the
 * conversion from the EPA's units (lbf, lbf/mph, lbf/mph^2). Pure; SI units. */
#ifndef EVTELEM_ROADLOAD_H
#define EVTELEM_ROADLOAD_H

#include "forces.h"
#include "vehicle.h"

#define EV_LBF_TO_N 4.4482216152605 /* exact: 0.45359237 kg x 9.80665 m/s^2 */

/* The EPA's coefficients in SI: a [N], b [N/(m/s)], c [N/(m/s)^2].
 * Example: 30 lbf, 0.2 lbf/mph, 0.02 lbf/mph^2 -> 133.45 N, 1.990 N/(m/s), 0.4452 N/(m/s)^2. */
void ev_roadload_from_lbf(double a_lbf, double b_lbf_per_mph, double c_lbf_per_mph2,
                          double *a_n, double *b_n_per_mps, double *c_n_per_mps2);

/* The rolling part a (m / m_ref) cos(theta) + b V at ground speed V > 0 (0 at rest, where no
 * wheel turns). mass_ratio is the step's mass over the mass the coefficients hold for. */
double ev_roadload_rolling_n(const struct ev_roadload *rl, double v_mps, double mass_ratio,
                             double theta_rad);

/* The aerodynamic part c (rho / rho_ref) v_x |v_x| with the relative air speed (ev_airflow):
 * signed like the drag, so a tailwind faster than the car pushes. */
double ev_roadload_aero_n(const struct ev_roadload *rl, double rho_kg_m3, struct ev_airflow air);

#endif
