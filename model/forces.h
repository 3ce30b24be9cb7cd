/* forces: the road-load forces of the thesis, ch. 2 (coastdown model) and ch. 4 (Eqs. 1-8).
 * Every function is pure; SI units throughout (N, kg, m/s, rad, kPa for tire pressure). */
#ifndef EVTELEM_FORCES_H
#define EVTELEM_FORCES_H

#define EV_MAX_SLOPE 0.35 /* the grade clamp of ev_road_angle_rad (rise over run) */

/* Road angle from an elevation change over one step, ch. 4 Eq. 3 (ch. 2 Eq. 19):
 * theta = atan(d_elev / (0.5 (v0 + v1) dt)). Returns 0 when the vehicle does not move
 * (no horizontal distance). The slope is clamped to +-35 % (tan theta), steeper than any
 * public road: with whole-metre GPS elevation a 1 m step over a few decimetres of travel
 * would otherwise give a near-vertical "road".
 * Example: 1 m rise at 10 m/s over 1 s: atan(0.1) = 0.0997 rad. */
double ev_road_angle_rad(double elev0_m, double elev1_m, double v0_mps, double v1_mps,
                         double dt_s);

/* Gradation force m g sin(theta), ch. 4 Eq. 2. Positive uphill (opposes motion). */
double ev_force_grade_n(double mass_kg, double theta_rad);

/* Air speed components for wind of speed wind_mps blowing at wind_angle_rad relative to the
 * direction of travel, with the thesis's sign (ch. 2 Eq. 3): the wind is positive when it
 * assists, so angle 0 is a tailwind and angle pi a headwind.
 * v_x = V_eff cos(psi) = V - V_wind cos(phi)  (along the vehicle axis)
 * v_y = V_eff sin(psi) = V_wind sin(phi)      (crosswind), psi = atan2(v_y, v_x) is the yaw. */
struct ev_airflow {
    double v_x_mps;  /* relative air speed along the vehicle axis, V_eff cos psi */
    double yaw_rad;  /* yaw angle psi of the relative wind */
};
struct ev_airflow ev_airflow(double v_mps, double wind_mps, double wind_angle_rad);

/* Traditional drag 1/2 rho A C_D v_x |v_x|, ch. 4 Eq. 4 (with the relative air speed). */
double ev_force_drag_traditional_n(double rho_kg_m3, double area_m2, double cd,
                                   struct ev_airflow air);

/* Advanced drag coefficient, ch. 2 Eq. 7: C_D = a_D + b_D / (V_eff cos psi)
 * + k_D (1 - cos 6 psi). Undefined at v_x = 0 (returns a_D + yaw term there).
 * Example (ch. 2 Table 3, Figure 8): a_D 0.283, b_D 0.0891 at 30 m/s gives 0.286. */
double ev_cd_advanced(double a_d, double b_d_mps, double k_d, struct ev_airflow air);

/* Advanced drag force, ch. 2 Eq. 8 (ch. 4 Eq. 5 without wind and yaw):
 * 1/2 rho A [a_D v_x^2 + b_D v_x + k_D (1 - cos 6 psi) v_x^2], written without the division
 * so it is finite at v_x = 0, and signed with v_x (a tailwind faster than the car pushes). */
double ev_force_drag_advanced_n(double rho_kg_m3, double area_m2, double a_d, double b_d_mps,
                                double k_d, struct ev_airflow air);

/* Lift force, ch. 2 Eqs. 14-15: 1/2 rho A [a_L v_x^3 + b_L v_x^2 + c_L v_x
 * + k_L sin^2(3 psi) v_x^2], with the frontal area for the planform area (ch. 2 text).
 * Off by default in the vehicle model (Swift: F_L = 0). */
double ev_force_lift_n(double rho_kg_m3, double area_m2, double a_l, double b_l, double c_l_mps,
                       double k_l, struct ev_airflow air);

/* Normal load Z = m g cos(theta) - F_L, ch. 2 Eq. 10. */
double ev_normal_load_n(double mass_kg, double theta_rad, double lift_n);

/* Traditional rolling resistance mu Z (= mu m g cos theta without lift), ch. 4 Eq. 6. */
double ev_force_rolling_traditional_n(double crr, double normal_n);

/* Grover's rolling resistance, ch. 2 Eq. 17 with p_ref = 1 kPa and Z_ref = 1 N:
 * (p/p_ref)^alpha (Z/Z_ref)^beta (a_rr + b_rr V + d_rr V^2).
 * Example (ch. 2 Table 3 at 207 kPa, 1623 kg): 145.01 + 4.723 V + 0.02464 V^2 (Eq. 24). */
double ev_force_rolling_grover_n(double tire_pressure_kpa, double normal_n, double a_rr,
                                 double b_rr, double d_rr, double alpha, double beta,
                                 double v_mps);

/* Linear acceleration force by backward difference, ch. 4 Eq. 8: m (v1 - v0) / dt. */
double ev_force_accel_n(double mass_kg, double v0_mps, double v1_mps, double dt_s);

/* Frontal area, ch. 4 section 3.2. Method 1: 85 % of the bounding rectangle (Eq. 35).
 * Method 2: count grid squares on a photograph, one square being ref_length_m divided by
 * ref_squares (the Beetle: 30 squares = 42 in, 1052 squares = 2062 in^2). */
double ev_frontal_area_rect_m2(double height_m, double width_m);
double ev_frontal_area_grid_m2(double n_squares, double ref_length_m, double ref_squares);

/* Air density from temperature and pressure (ideal gas, dry air). */
double ev_air_density_kg_m3(double temperature_c, double pressure_kpa);

/* Tire rolling radius from an ISO size: rim / 2 + width * aspect.
 * Example: 195/65R15: 0.1905 + 0.12675 = 0.31725 m (ch. 5 Figure 2: 0.3175). */
double ev_tire_radius_m(double width_mm, double aspect_pct, double rim_in);

#endif
