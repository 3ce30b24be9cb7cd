/* profile: loads a vehicle profile (INI) into struct ev_vehicle, once, at start-up.
 *
 * A profile is an INI file. It may name a preset ([vehicle] preset = vw-beetle) and override
 * any key; a profile that names no preset must be complete for the models it selects. The
 * keys of the contract (docs/profile.md lists them all, with units and ranges):
 *
 *   [vehicle]     name, mass_unloaded_kg, battery_mass_kg, passengers, payload_kg,
 *                 frontal_height_m, frontal_width_m, frontal_area_m2, cd, crr,
 *                 tire_radius_m | tire = 195/65R15, tire_pressure_kpa
 *   [model]       aero = traditional|advanced, rolling = traditional|advanced,
 *                 battery = peukert|advanced
 *   [aero]        a_d, b_d, k_d            [rolling]  a_rr, b_rr, d_rr, alpha, beta
 *   [drivetrain]  gear_ratios = 3.8, 2.06, ..., shift_rpm = ..., final_drive
 *   [motor]       map = NAME|FILE | efficiency = 0.9, current_limit_a, regen_ratio,
 *                 regen_current_limit_a
 *   [battery]     pack = NAME|FILE | series, parallel, cell_voltage_v, cell_capacity_ah,
 *                 cell_resistance_ohm, peukert_k, alpha, beta, gamma, cr0_pct,
 *                 initial_soc_pct, temperature_c
 *   [accessories] total_w | one key per component: coolant_pump = 20, 100 (W, usage %)
 *   [environment] air_density_kg_m3 | air_temperature_c and pressure_kpa
 *   [roadload]    a_n, b_n_per_mps, c_n_per_mps2 | a_lbf, b_lbf_per_mph, c_lbf_per_mph2
 *                 (the coastdown polynomial; replaces the aero and rolling models)
 *   issue 13:     [drivetrain] efficiency, [battery] usable_kwh with nominal_v,
 *                 [motor] regen_through_drivetrain
 *
 * Example:
 *   [vehicle]
 *   preset = vw-beetle
 *   passengers = 1
 *   [battery]
 *   pack = calb-100
 *   series = 44
 *
 * Every error names the file, the line and the key ("beetle.ini:12: [vehicle] cd: 'abc' is
 * not a number"); unknown sections and keys are errors; a key that was given but cannot be
 * parsed is never replaced by a default. */
#ifndef EVTELEM_PROFILE_H
#define EVTELEM_PROFILE_H

#include <stddef.h>

#include "vehicle.h"

/* Loads spec (a preset name or a profile file path) into v, then applies the n_sets
 * overrides "section.key=value" in order (strings owned by the caller). Returns 0, or -1 with
 * a one-line message in err (len bytes). v is fully overwritten either way. */
int profile_load(struct ev_vehicle *v, const char *spec, const char *const *sets, int n_sets,
                 char *err, size_t len);

/* Loads a profile from text in memory; name is used in messages. Same contract. */
int profile_load_text(struct ev_vehicle *v, const char *text, const char *name,
                      const char *const *sets, int n_sets, char *err, size_t len);

/* The overrides as one text, "section.key=value" per line (malloc'd; NULL when n is 0 or
 * without memory), as the archive stores them with a session. */
char *profile_sets_join(const char *const *sets, int n);

/* Splits such a text into at most max pointers into buf (a copy the caller frees). Returns
 * the count; *buf is NULL when text is NULL or empty. */
int profile_sets_split(const char *text, char **buf, const char **sets, int max);

/* Parses an ISO tire size "195/65R15" into a rolling radius [m]. Returns 0 or -1. */
int profile_parse_tire(const char *s, double *radius_m);

#endif
