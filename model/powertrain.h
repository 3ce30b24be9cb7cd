/* powertrain: wheels to battery terminals, thesis ch. 4 Eqs. 9-19 and sections 3.3-3.9. */
#ifndef EVTELEM_POWERTRAIN_H
#define EVTELEM_POWERTRAIN_H

#include "vehicle.h"

/* Transmission efficiency 0.99^(2 + N_gears), Eq. 11 (2 for the differential).
 * Example: one reduction gear: 0.99^3 = 0.970299. */
double ev_transmission_efficiency(int n_gears);

/* The drivetrain's transmission efficiency: [drivetrain] efficiency when the profile gives
 * one (a measured or published figure), else Eq. 11. */
double ev_drivetrain_efficiency(const struct ev_drivetrain *d);

/* Motor output power for a wheel power demand, Eq. 10 corrected: the motor supplies the
 * wheel power plus the transmission losses, P_motor_out = P_wheel / eta. (The thesis prints
 * a product, which would make the gearbox create energy.) For braking (P_wheel < 0) the
 * power flowing back through the gearbox is reduced: P_wheel * eta. */
double ev_motor_out_w(double p_wheel_w, double eta_transmission);

/* Motor speed omega = G V / r_tire [rad/s] (Eq. 13, whose printed constants are garbled),
 * G = gear ratio x final drive. Example: G 8.4975, 10 m/s, r 0.31725 m: 267.8 rad/s. */
double ev_motor_speed_radps(double overall_ratio, double v_mps, double tire_radius_m);

/* Overall ratio of gear index g (0-based) including the final drive. */
double ev_overall_ratio(const struct ev_drivetrain *d, int gear);

/* Gear to use at speed v1 coming from v0 in gear `gear`, ch. 4 section 3.5: upshift while
 * the motor speed is above the gear's shift point; when the motor speed has fallen, shift
 * down if the motor speed in the next lower gear ("false motor speed") would be more than
 * the hysteresis below that gear's shift point. */
int ev_gear_select(const struct ev_drivetrain *d, int gear, double v0_mps, double v1_mps,
                   double tire_radius_m);

/* Peak shaft torque available at a motor speed [N m]; +inf with a constant efficiency and
 * no torque curve. 0 above the motor's speed limit. */
double ev_motor_torque_limit_nm(const struct ev_motor *m, double speed_rpm);

/* Motor efficiency at a shaft torque and speed: bilinear in the map (absolute torque), or
 * the constant efficiency. Never below 0.05 so that a map's zero corner stays finite. */
double ev_motor_efficiency(const struct ev_motor *m, double torque_nm, double speed_rpm);

/* Accessory components, ch. 4 Eqs. 42-43: E_i = P_i t_i, P_acc = sum E_i / t_total, so with
 * usage given as the fraction of route time a component is on, P_acc = sum P_i u_i.
 * Example (ch. 5 Figure 9 defaults): 133 W. */
struct ev_accessory {
    double power_w;    /* average draw when on */
    double usage_frac; /* fraction of the route time on, 0..1 */
};
double ev_accessory_power_w(const struct ev_accessory *list, int n);

/* Battery current for a terminal power, Eq. 18: P = V I - 2 R I^2 (Eq. 17) solved for I,
 * I = (V - sqrt(V^2 - 8 R P)) / (4 R). For P < 0 (charging) the same root gives the negative
 * current. Returns 0 on success, -1 when the power exceeds the pack's maximum
 * (V^2 < 8 R P); *i_a is then the current at maximum power, V / (4 R). */
int ev_battery_current_a(double v_pack_v, double r_ohm, double p_w, double *i_a);

/* Regenerative power to the battery, Eq. 19: theta_regen F_TE V for a negative wheel power,
 * 0 at or above the SOC ceiling. Negative (into the battery) or 0. */
double ev_regen_power_w(double regen_ratio, double p_wheel_w, double soc, double soc_max);

/* Charger power [kW] and charge times [h], Eqs. 24-26. */
double ev_charger_power_kw(double voltage_v, double current_a, double efficiency);
double ev_charge_time_bulk_h(double energy_removed_kwh, double charger_kw);
double ev_charge_time_total_h(double bulk_h);

#endif
