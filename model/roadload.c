/* roadload: the coastdown polynomial as the road-load model. */
#include <math.h>

#include "roadload.h"
#include "units.h"

void ev_roadload_from_lbf(double a_lbf, double b_lbf_per_mph, double c_lbf_per_mph2,
                          double *a_n, double *b_n_per_mps, double *c_n_per_mps2)
{
    *a_n = a_lbf * EV_LBF_TO_N;
    *b_n_per_mps = b_lbf_per_mph * EV_LBF_TO_N / EV_MPH_TO_MPS;
    *c_n_per_mps2 = c_lbf_per_mph2 * EV_LBF_TO_N / (EV_MPH_TO_MPS * EV_MPH_TO_MPS);
}

double ev_roadload_rolling_n(const struct ev_roadload *rl, double v_mps, double mass_ratio,
                             double theta_rad)
{
    if (!(v_mps > 0.0))
        return 0.0;
    return rl->a_n * mass_ratio * cos(theta_rad) + rl->b_n_per_mps * v_mps;
}

double ev_roadload_aero_n(const struct ev_roadload *rl, double rho_kg_m3, struct ev_airflow air)
{
    double k = rl->rho_ref_kg_m3 > 0.0 ? rho_kg_m3 / rl->rho_ref_kg_m3 : 1.0;
    return rl->c_n_per_mps2 * k * air.v_x_mps * fabs(air.v_x_mps);
}
