/* perf: vehicle performance, thesis ch. 4 Eqs. 27-31: acceleration runs at 90 % SOC limited
 * by the motor's torque curve or the battery current limit (whichever is lower), the same on
 * 4 % and 6 % grades, top speed, and the maximum grade by 0.1 degree steps. */
#ifndef EVTELEM_PERF_H
#define EVTELEM_PERF_H

#include "vehicle.h"

struct ev_perf_result {
    /* NAN where the run never reaches the speed (the thesis's Figure 14 prints 0). */
    double top_speed_mph;
    double t_0_30_s, t_0_50_s, t_30_40_s, t_0_70_s;
    double max_grade_pct;
    double t_0_30_grade4_s, t_0_30_grade6_s;
};

/* Shaft torque available at a vehicle speed in a gear [N m]: the lower of the torque curve
 * and the current-limited torque eta_motor P_max / omega, where P_max is the motor's share
 * of the battery power at the current limit and the 90 % SOC pack voltage. */
double ev_perf_available_torque_nm(const struct ev_vehicle *v, double p_motor_in_max_w,
                                   int gear, double v_mps);

/* Electrical power the motor may draw in the performance runs [W]: the current limit times
 * the 90 % SOC pack voltage, less the accessories. */
double ev_perf_motor_power_w(const struct ev_vehicle *v);

/* Time to accelerate from rest through the speeds of interest on a grade (percent), by
 * explicit Euler on Eq. 31 with dt_s (0.01 s); at most max_s (120 s, the thesis's default).
 * t_to[i] receives the time to reach speeds_mps[i], NAN if not reached. */
void ev_perf_accel_run(const struct ev_vehicle *v, double grade_pct, double dt_s, double max_s,
                       const double *speeds_mps, double *t_to, int n);

/* All of the above. Returns 0, or -1 if the vehicle cannot be simulated. */
int ev_performance(const struct ev_vehicle *v, struct ev_perf_result *r);

#endif
