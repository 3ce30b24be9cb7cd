/* forces: road-load forces (thesis ch. 2 and ch. 4). */
#include <math.h>

#include "forces.h"
#include "units.h"

double ev_road_angle_rad(double elev0_m, double elev1_m, double v0_mps, double v1_mps,
                         double dt_s)
{
    double run_m = 0.5 * (v0_mps + v1_mps) * dt_s;
    double slope;

    if (!(run_m > 1e-9))
        return 0.0;
    slope = (elev1_m - elev0_m) / run_m;
    if (slope > EV_MAX_SLOPE)
        slope = EV_MAX_SLOPE;
    else if (slope < -EV_MAX_SLOPE)
        slope = -EV_MAX_SLOPE;
    return atan(slope);
}

double ev_force_grade_n(double mass_kg, double theta_rad)
{
    return mass_kg * EV_G_MPS2 * sin(theta_rad);
}

struct ev_airflow ev_airflow(double v_mps, double wind_mps, double wind_angle_rad)
{
    struct ev_airflow a;
    double vy = wind_mps * sin(wind_angle_rad);

    a.v_x_mps = v_mps - wind_mps * cos(wind_angle_rad);
    a.yaw_rad = (vy == 0.0) ? 0.0 : atan2(vy, a.v_x_mps);
    return a;
}

double ev_force_drag_traditional_n(double rho_kg_m3, double area_m2, double cd,
                                   struct ev_airflow air)
{
    return 0.5 * rho_kg_m3 * area_m2 * cd * air.v_x_mps * fabs(air.v_x_mps);
}

static double yaw_drag(double k_d, double yaw_rad)
{
    return k_d * (1.0 - cos(6.0 * yaw_rad));
}

double ev_cd_advanced(double a_d, double b_d_mps, double k_d, struct ev_airflow air)
{
    double cd = a_d + yaw_drag(k_d, air.yaw_rad);

    if (fabs(air.v_x_mps) > 1e-9)
        cd += b_d_mps / fabs(air.v_x_mps);
    return cd;
}

double ev_force_drag_advanced_n(double rho_kg_m3, double area_m2, double a_d, double b_d_mps,
                                double k_d, struct ev_airflow air)
{
    double vx = air.v_x_mps;
    double quad = (a_d + yaw_drag(k_d, air.yaw_rad)) * vx * fabs(vx);

    return 0.5 * rho_kg_m3 * area_m2 * (quad + b_d_mps * vx);
}

double ev_force_lift_n(double rho_kg_m3, double area_m2, double a_l, double b_l, double c_l_mps,
                       double k_l, struct ev_airflow air)
{
    double vx = fabs(air.v_x_mps);
    double s = sin(3.0 * air.yaw_rad);

    return 0.5 * rho_kg_m3 * area_m2 *
           (a_l * vx * vx * vx + (b_l + k_l * s * s) * vx * vx + c_l_mps * vx);
}

double ev_normal_load_n(double mass_kg, double theta_rad, double lift_n)
{
    return mass_kg * EV_G_MPS2 * cos(theta_rad) - lift_n;
}

double ev_force_rolling_traditional_n(double crr, double normal_n)
{
    return crr * normal_n;
}

double ev_force_rolling_grover_n(double tire_pressure_kpa, double normal_n, double a_rr,
                                 double b_rr, double d_rr, double alpha, double beta,
                                 double v_mps)
{
    double v = fabs(v_mps);

    if (!(normal_n > 0.0) || !(tire_pressure_kpa > 0.0))
        return 0.0;
    return pow(tire_pressure_kpa, alpha) * pow(normal_n, beta) * (a_rr + b_rr * v + d_rr * v * v);
}

double ev_force_accel_n(double mass_kg, double v0_mps, double v1_mps, double dt_s)
{
    return mass_kg * (v1_mps - v0_mps) / dt_s;
}

double ev_frontal_area_rect_m2(double height_m, double width_m)
{
    return 0.85 * height_m * width_m;
}

double ev_frontal_area_grid_m2(double n_squares, double ref_length_m, double ref_squares)
{
    double side_m = ref_length_m / ref_squares;
    return n_squares * side_m * side_m;
}

double ev_air_density_kg_m3(double temperature_c, double pressure_kpa)
{
    return pressure_kpa * 1000.0 / (EV_R_AIR_J_KGK * (temperature_c + EV_KELVIN_OFFSET));
}

double ev_tire_radius_m(double width_mm, double aspect_pct, double rim_in)
{
    return rim_in * EV_IN_TO_M / 2.0 + width_mm * aspect_pct / 100.0 / 1000.0;
}
