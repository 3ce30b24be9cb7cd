/* powertrain: transmission, motor, accessories, battery current, regen, charging. */
#include <math.h>

#include "powertrain.h"
#include "units.h"

double ev_transmission_efficiency(int n_gears)
{
    return pow(0.99, 2.0 + n_gears);
}

double ev_drivetrain_efficiency(const struct ev_drivetrain *d)
{
    return d->efficiency > 0.0 ? d->efficiency : ev_transmission_efficiency(d->n_gears);
}

double ev_motor_out_w(double p_wheel_w, double eta_transmission)
{
    if (p_wheel_w >= 0.0)
        return p_wheel_w / eta_transmission;
    return p_wheel_w * eta_transmission;
}

double ev_motor_speed_radps(double overall_ratio, double v_mps, double tire_radius_m)
{
    return overall_ratio * v_mps / tire_radius_m;
}

double ev_overall_ratio(const struct ev_drivetrain *d, int gear)
{
    if (gear < 0)
        gear = 0;
    if (gear >= d->n_gears)
        gear = d->n_gears - 1;
    return d->gear_ratio[gear] * d->final_drive;
}

static double rpm_in_gear(const struct ev_drivetrain *d, int gear, double v_mps, double r_m)
{
    return ev_motor_speed_radps(ev_overall_ratio(d, gear), v_mps, r_m) * EV_RADPS_TO_RPM;
}

int ev_gear_select(const struct ev_drivetrain *d, int gear, double v0_mps, double v1_mps,
                   double tire_radius_m)
{
    if (d->n_gears <= 1)
        return 0;
    if (gear < 0)
        gear = 0;
    if (gear >= d->n_gears)
        gear = d->n_gears - 1;
    while (gear < d->n_gears - 1 &&
           rpm_in_gear(d, gear, v1_mps, tire_radius_m) > d->shift_rpm[gear])
        gear++;
    if (v1_mps < v0_mps) {
        while (gear > 0) {
            double false_rpm = rpm_in_gear(d, gear - 1, v1_mps, tire_radius_m);
            if (false_rpm < d->shift_rpm[gear - 1] - d->downshift_hysteresis_rpm)
                gear--;
            else
                break;
        }
    }
    return gear;
}

double ev_motor_torque_limit_nm(const struct ev_motor *m, double speed_rpm)
{
    double s = fabs(speed_rpm);

    if (m->max_speed_rpm > 0.0 && s > m->max_speed_rpm)
        return 0.0;
    if (m->torque_max.n <= 0)
        return HUGE_VAL;
    return ev_table1_eval(&m->torque_max, s);
}

double ev_motor_efficiency(const struct ev_motor *m, double torque_nm, double speed_rpm)
{
    double eta;

    if (!m->use_map || m->eff_map.nx <= 0)
        return m->efficiency;
    eta = ev_table2_eval(&m->eff_map, fabs(speed_rpm), fabs(torque_nm));
    return eta < 0.05 ? 0.05 : eta;
}

double ev_accessory_power_w(const struct ev_accessory *list, int n)
{
    double p = 0.0;

    for (int i = 0; i < n; i++)
        p += list[i].power_w * list[i].usage_frac;
    return p;
}

int ev_battery_current_a(double v_pack_v, double r_ohm, double p_w, double *i_a)
{
    double disc;

    if (!(r_ohm > 0.0)) {
        *i_a = p_w / v_pack_v;
        return 0;
    }
    disc = v_pack_v * v_pack_v - 8.0 * r_ohm * p_w;
    if (disc < 0.0) {
        *i_a = v_pack_v / (4.0 * r_ohm);
        return -1;
    }
    /* Same root as Eq. 18, in the form that does not cancel when R P is small. */
    *i_a = 2.0 * p_w / (v_pack_v + sqrt(disc));
    return 0;
}

double ev_regen_power_w(double regen_ratio, double p_wheel_w, double soc, double soc_max)
{
    if (p_wheel_w >= 0.0 || soc >= soc_max)
        return 0.0;
    return regen_ratio * p_wheel_w;
}

double ev_charger_power_kw(double voltage_v, double current_a, double efficiency)
{
    return voltage_v * current_a / 1000.0 * efficiency;
}

double ev_charge_time_bulk_h(double energy_removed_kwh, double charger_kw)
{
    if (!(charger_kw > 0.0) || energy_removed_kwh <= 0.0)
        return 0.0;
    return energy_removed_kwh / charger_kw;
}

double ev_charge_time_total_h(double bulk_h)
{
    return 2.5 * bulk_h;
}
