/* perf: acceleration, top speed and grade performance (ch. 4 Eqs. 27-31). */
#include <math.h>

#include "battery.h"
#include "forces.h"
#include "perf.h"
#include "powertrain.h"
#include "roadload.h"
#include "sim.h"
#include "units.h"

#define PERF_SOC 0.90
#define TIRE_GRIP 1.0 /* mu of tire on road: bounds a motor that has no torque curve */

double ev_perf_motor_power_w(const struct ev_vehicle *v)
{
    const struct ev_pack *p = &v->pack;
    double i_lim = v->motor.current_limit_a;

    /* "the power available from the specified current limit and the pack voltage associated
     * with a 90% SOC" (ch. 4): V(90 %, C-rate of the limit) x I_limit, less the accessories,
     * which the current limit includes (ch. 5 section 3.3). */
    return ev_pack_map_voltage_v(p, PERF_SOC, i_lim) * i_lim - v->accessory_w;
}

double ev_perf_available_torque_nm(const struct ev_vehicle *v, double p_motor_in_max_w,
                                   int gear, double v_mps)
{
    const struct ev_motor *m = &v->motor;
    double g = ev_overall_ratio(&v->drivetrain, gear);
    double omega = ev_motor_speed_radps(g, v_mps, v->body.tire_radius_m);
    double rpm = omega * EV_RADPS_TO_RPM;
    double t_curve = ev_motor_torque_limit_nm(m, rpm);
    double t = t_curve;

    if (omega > 1e-6 && isfinite(p_motor_in_max_w)) {
        /* The thesis applies eta_motor to the torque (Eq. 30); a torque curve is already
         * shaft torque, so the efficiency belongs only to the electrical limit. Its value
         * depends on the torque: a few fixed-point passes settle it. */
        double t_e = t_curve;
        for (int k = 0; k < 4; k++) {
            double eta = ev_motor_efficiency(m, isfinite(t_e) ? t_e : 0.0, rpm);
            t_e = eta * p_motor_in_max_w / omega;
            if (t_e > t_curve)
                t_e = t_curve;
        }
        t = t_e;
    }
    return t > 0.0 ? t : 0.0;
}

/* Wheel force available, including the gearbox losses and the grip bound. */
static double tractive_n(const struct ev_vehicle *v, double eta_t, double pmax, int gear,
                         double v_mps, double mass_kg, double theta)
{
    double g = ev_overall_ratio(&v->drivetrain, gear);
    double f = ev_perf_available_torque_nm(v, pmax, gear, v_mps) * g * eta_t /
               v->body.tire_radius_m;
    double grip = TIRE_GRIP * ev_normal_load_n(mass_kg, theta, 0.0);
    return f < grip ? f : grip;
}

static double road_load_n(const struct ev_vehicle *v, double mass_kg, double theta,
                          double v_mps)
{
    struct ev_airflow air = ev_airflow(v_mps, v->env.wind_mps, v->env.wind_angle_deg * EV_PI / 180.0);
    double z = ev_normal_load_n(mass_kg, theta, 0.0), f;

    if (v->roadload.enabled) /* the coastdown polynomial replaces both models */
        return ev_roadload_aero_n(&v->roadload, v->env.air_density_kg_m3, air) +
               ev_roadload_rolling_n(&v->roadload, fmax(v_mps, 1e-6), 1.0, theta) +
               ev_force_grade_n(mass_kg, theta);
    if (v->aero_model == EV_AERO_ADVANCED)
        f = ev_force_drag_advanced_n(v->env.air_density_kg_m3, v->body.frontal_area_m2, v->aero.a_d,
                                     v->aero.b_d_mps, v->aero.k_d, air);
    else
        f = ev_force_drag_traditional_n(v->env.air_density_kg_m3, v->body.frontal_area_m2,
                                        v->body.cd, air);
    if (v->rolling_model == EV_ROLLING_ADVANCED)
        f += ev_force_rolling_grover_n(v->body.tire_pressure_kpa, z, v->rolling.a_rr,
                                       v->rolling.b_rr, v->rolling.d_rr, v->rolling.alpha,
                                       v->rolling.beta, v_mps);
    else
        f += ev_force_rolling_traditional_n(v->body.crr, z);
    return f + ev_force_grade_n(mass_kg, theta);
}

static int upshift(const struct ev_vehicle *v, int gear, double v_mps)
{
    const struct ev_drivetrain *d = &v->drivetrain;
    while (gear < d->n_gears - 1) {
        double rpm = ev_motor_speed_radps(ev_overall_ratio(d, gear), v_mps, v->body.tire_radius_m) *
                     EV_RADPS_TO_RPM;
        if (rpm <= d->shift_rpm[gear])
            break;
        gear++;
    }
    return gear;
}

void ev_perf_accel_run(const struct ev_vehicle *v, double grade_pct, double dt_s, double max_s,
                       const double *speeds_mps, double *t_to, int n)
{
    double eta_t = ev_drivetrain_efficiency(&v->drivetrain);
    double pmax = ev_perf_motor_power_w(v), mass = ev_vehicle_mass_kg(v);
    double theta = atan(grade_pct / 100.0), vel = 0.0, t = 0.0;
    int gear = 0, reached = 0;

    for (int i = 0; i < n; i++)
        t_to[i] = (double)NAN;
    while (t < max_s && reached < n) {
        double f, a, vnext;
        gear = upshift(v, gear, vel);
        f = tractive_n(v, eta_t, pmax, gear, vel, mass, theta);
        a = (f - road_load_n(v, mass, theta, vel)) / mass; /* Eq. 31, resistances subtract */
        if (a <= 0.0 && vel <= 0.0)
            break; /* cannot move off */
        vnext = vel + a * dt_s;
        for (int i = 0; i < n; i++) {
            if (isnan(t_to[i]) && vnext >= speeds_mps[i] && a > 0.0) {
                /* interpolate inside the step */
                t_to[i] = t + (speeds_mps[i] - vel) / a;
                reached++;
            }
        }
        if (a <= 1e-4 && vnext <= vel + 1e-9)
            break; /* at its top speed for this grade */
        vel = vnext;
        t += dt_s;
    }
}

/* Highest speed on level ground where the tractive force still meets the road load. */
static double top_speed_mps(const struct ev_vehicle *v, double v_cap)
{
    double eta_t = ev_drivetrain_efficiency(&v->drivetrain);
    double pmax = ev_perf_motor_power_w(v), mass = ev_vehicle_mass_kg(v), top = 0.0;

    for (double vel = 0.05; vel <= 150.0 && vel <= v_cap + 1e-9; vel += 0.01) {
        double best = 0.0;
        for (int g = 0; g < v->drivetrain.n_gears; g++) {
            double f = tractive_n(v, eta_t, pmax, g, vel, mass, 0.0);
            if (f > best)
                best = f;
        }
        if (best < road_load_n(v, mass, 0.0, vel))
            break;
        top = vel;
    }
    return top;
}

static double max_grade_pct(const struct ev_vehicle *v)
{
    double eta_t = ev_drivetrain_efficiency(&v->drivetrain);
    double pmax = ev_perf_motor_power_w(v), mass = ev_vehicle_mass_kg(v), peak = 0.0;
    double best_deg = 0.0;

    /* Peak of the combined torque profile in first gear, at crawling speeds upwards; the
     * tires' grip on the slope bounds it (a motor without a torque curve is grip-limited). */
    for (int k = 0; k < 800; k++) { /* 0.01 to 39.96 m/s (a double counter would drift) */
        double f = tractive_n(v, eta_t, pmax, 0, 0.01 + 0.05 * k, mass, 0.0);
        if (f > peak)
            peak = f;
    }
    for (int k = 0; k <= 600; k++) { /* 0 to 60 degrees in tenths */
        double deg = 0.1 * k, th = deg * EV_PI / 180.0;
        double f = fmin(peak, TIRE_GRIP * ev_normal_load_n(mass, th, 0.0));
        if (f <= road_load_n(v, mass, th, 0.01))
            break;
        best_deg = deg;
    }
    return 100.0 * tan(best_deg * EV_PI / 180.0);
}

int ev_performance(const struct ev_vehicle *v, struct ev_perf_result *r)
{
    struct ev_derived d;
    const double sp[4] = {30 * EV_MPH_TO_MPS, 40 * EV_MPH_TO_MPS, 50 * EV_MPH_TO_MPS,
                          70 * EV_MPH_TO_MPS};
    double t[4], tg[1];

    if (ev_derive(v, &d) != 0)
        return -1;
    ev_perf_accel_run(v, 0.0, 0.01, 120.0, sp, t, 4);
    r->t_0_30_s = t[0];
    r->t_30_40_s = (isnan(t[0]) || isnan(t[1])) ? (double)NAN : t[1] - t[0];
    r->t_0_50_s = t[2];
    r->t_0_70_s = t[3];
    ev_perf_accel_run(v, 4.0, 0.01, 120.0, sp, tg, 1);
    r->t_0_30_grade4_s = tg[0];
    ev_perf_accel_run(v, 6.0, 0.01, 120.0, sp, tg, 1);
    r->t_0_30_grade6_s = tg[0];
    r->top_speed_mph = top_speed_mps(v, d.speed_cap_mps) / EV_MPH_TO_MPS;
    r->max_grade_pct = max_grade_pct(v);
    return 0;
}
