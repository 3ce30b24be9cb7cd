/* battery: pack configuration (ch. 4 Eqs. 36-40), Peukert and the extended temperature model
 * (ch. 3 Eq. 10, ch. 4 Eqs. 20-23), SOC, and terminal voltage from a voltage map. */
#ifndef EVTELEM_BATTERY_H
#define EVTELEM_BATTERY_H

#include "vehicle.h"

/* Pack capacity n_parallel C_cell [Ah] (Eq. 36), nominal voltage n_series V_cell (Eq. 37),
 * energy V C / 1000 [kWh] (Eq. 38), mass 1.1 E / specific energy [kg] (Eq. 40).
 * Example: 10S1P of 12 V 115 Ah blocks: 1380 Wh... 13.8 kWh (Table 4 rounds to 14). */
double ev_pack_capacity_ah(const struct ev_pack *p);
double ev_pack_voltage_v(const struct ev_pack *p);
double ev_pack_energy_kwh(const struct ev_pack *p);
double ev_pack_mass_kg(double energy_kwh, double specific_energy_wh_kg);

/* Peukert capacity of one string from its 20-h capacity, Eq. 23: (C20 / 20)^k 20 [Ah with
 * I_ref = 1 A]. A constant C20/20 current empties it in exactly 20 h. */
double ev_peukert_capacity_ah(double c20_ah, double k);

/* Charge removed in one step by the traditional model, Eq. 20: I_ref (I / I_ref)^k dt / 3600.
 * i_a is the current of one string. Charging (i_a < 0) returns charge linearly, i_a dt/3600:
 * Peukert's exponent describes discharge losses and is undefined for negative currents. */
double ev_peukert_dcr_ah(double i_a, double k, double dt_s);

/* Charge removed in one step by the extended model, ch. 3 Eq. 10 / ch. 4 Eq. 21:
 * gamma (I / I_ref)^alpha (T_ref / T)^beta dt / 3600. The thesis prints Eq. 21 without the
 * dt / 3600 that Eq. 20 has: gamma is in ampere-hours per hour of discharge at 1 A (ch. 3), so
 * the step's share is dt / 3600 of it; without it a 1 s step would remove an hour's charge.
 * Charging returns charge linearly as in ev_peukert_dcr_ah. */
double ev_advanced_dcr_ah(double i_a, double temperature_k, double alpha, double beta,
                          double gamma, double dt_s);

/* SOC = 1 - CR / C_total, Eq. 22 (fractions). */
double ev_soc(double cr_ah, double c_total_ah);

/* Capacity C_total of one string that the SOC counts against: the Peukert capacity (Eq. 23)
 * or C_r^0 for the extended model (ch. 4 text after Eq. 23), times the capacity factor. */
double ev_pack_soc_capacity_ah(const struct ev_pack *p, enum ev_battery_model model);

/* Charge removed from one string in one step, by the selected model; i_pack_a is the pack
 * current, shared equally by the parallel strings. (Both models are calibrated on cells, so
 * the exponent applies to the string's current; the thesis's pack-level form is the same
 * for 1P packs.) */
double ev_pack_dcr_ah(const struct ev_pack *p, enum ev_battery_model model, double i_pack_a,
                      double dt_s);

/* Pack terminal-side voltage V_batt used in Eqs. 17-18: the voltage map at depth of
 * discharge 1 - soc and the string's C-rate (|I| / C_cell), times the series count; the
 * nominal voltage when the pack has no map. */
double ev_pack_map_voltage_v(const struct ev_pack *p, double soc, double i_pack_a);

/* R_batt of Eqs. 17-18, doubled while charging (ch. 4 text after Eq. 19). */
double ev_pack_resistance_ohm(const struct ev_pack *p, double i_or_p_sign);

#endif
