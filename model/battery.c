/* battery: pack, Peukert, extended capacity model, voltage. */
#include <math.h>

#include "battery.h"
#include "units.h"

double ev_pack_capacity_ah(const struct ev_pack *p)
{
    return p->parallel * p->cell_capacity_ah;
}

double ev_pack_voltage_v(const struct ev_pack *p)
{
    return p->series * p->cell_voltage_v;
}

double ev_pack_energy_kwh(const struct ev_pack *p)
{
    return ev_pack_voltage_v(p) * ev_pack_capacity_ah(p) / 1000.0;
}

double ev_pack_mass_kg(double energy_kwh, double specific_energy_wh_kg)
{
    if (!(specific_energy_wh_kg > 0.0))
        return 0.0;
    return 1.1 * energy_kwh * 1000.0 / specific_energy_wh_kg;
}

double ev_peukert_capacity_ah(double c20_ah, double k)
{
    return pow(c20_ah / 20.0, k) * 20.0;
}

double ev_peukert_dcr_ah(double i_a, double k, double dt_s)
{
    if (i_a <= 0.0)
        return i_a * dt_s / 3600.0;
    return EV_I_REF_A * pow(i_a / EV_I_REF_A, k) * dt_s / 3600.0;
}

double ev_advanced_dcr_ah(double i_a, double temperature_k, double alpha, double beta,
                          double gamma, double dt_s)
{
    if (i_a <= 0.0)
        return i_a * dt_s / 3600.0;
    return gamma * pow(i_a / EV_I_REF_A, alpha) * pow(EV_T_REF_K / temperature_k, beta) * dt_s /
           3600.0;
}

double ev_soc(double cr_ah, double c_total_ah)
{
    return 1.0 - cr_ah / c_total_ah;
}

double ev_pack_soc_capacity_ah(const struct ev_pack *p, enum ev_battery_model model)
{
    double c = model == EV_BATTERY_ADVANCED ? p->cr0_pct / 100.0 * p->cell_capacity_ah
                                            : ev_peukert_capacity_ah(p->cell_capacity_ah, p->peukert_k);
    return c * (p->capacity_factor > 0.0 ? p->capacity_factor : 1.0);
}

double ev_pack_dcr_ah(const struct ev_pack *p, enum ev_battery_model model, double i_pack_a,
                      double dt_s)
{
    double i_string_a = i_pack_a / p->parallel;

    if (model == EV_BATTERY_ADVANCED)
        return ev_advanced_dcr_ah(i_string_a, p->temperature_c + EV_KELVIN_OFFSET, p->alpha,
                                  p->beta, p->gamma, dt_s);
    return ev_peukert_dcr_ah(i_string_a, p->peukert_k, dt_s);
}

double ev_pack_map_voltage_v(const struct ev_pack *p, double soc, double i_pack_a)
{
    double c_rate, dod;

    if (p->vmap.nx <= 0)
        return ev_pack_voltage_v(p);
    /* Charging reads the open-circuit row; the charge resistance does the rest (Eq. 17). */
    c_rate = i_pack_a > 0.0 ? i_pack_a / p->parallel / p->cell_capacity_ah : 0.0;
    dod = 1.0 - soc;
    return p->series * ev_table2_eval(&p->vmap, dod, c_rate);
}

double ev_pack_resistance_ohm(const struct ev_pack *p, double i_or_p_sign)
{
    return i_or_p_sign < 0.0 ? 2.0 * p->cell_resistance_ohm : p->cell_resistance_ohm;
}
