/* plain_car: the profile text of the tests' hand-calculated car, written once. 1200 kg (1000
 * + a 200 kg pack), C_D A 0.3 x 2 m^2, mu 0.01, 0.3 m tyres, one gear of 8:1 (eta_t 0.99^3 by
 * the model's three reductions), a constant 90 % motor with a current limit that never binds,
 * 100 cells of 3.6 V and 100 Ah in series (360 V), no resistance, Peukert k 1, no accessories.
 * A test appends what it changes: keys of [motor] right after PLAIN_CAR_MOTOR (before
 * PLAIN_CAR_BATTERY opens [battery]), the initial SOC after PLAIN_CAR_BATTERY. */
#ifndef EVTELEM_TEST_PLAIN_CAR_H
#define EVTELEM_TEST_PLAIN_CAR_H

#define PLAIN_CAR_MOTOR                                                                    \
    "[vehicle]\n"                                                                          \
    "mass_unloaded_kg = 1000\n"                                                            \
    "battery_mass_kg = 200\n"                                                              \
    "frontal_area_m2 = 2.0\n"                                                              \
    "cd = 0.3\n"                                                                           \
    "crr = 0.01\n"                                                                         \
    "tire_radius_m = 0.3\n"                                                                \
    "[drivetrain]\n"                                                                       \
    "gear_ratios = 1\n"                                                                    \
    "final_drive = 8\n"                                                                    \
    "[motor]\n"                                                                            \
    "efficiency = 0.9\n"                                                                   \
    "current_limit_a = 100000\n"

#define PLAIN_CAR_BATTERY                                                                  \
    "[battery]\n"                                                                          \
    "series = 100\n"                                                                       \
    "parallel = 1\n"                                                                       \
    "cell_voltage_v = 3.6\n"                                                               \
    "cell_capacity_ah = 100\n"                                                             \
    "cell_resistance_ohm = 0\n"                                                            \
    "peukert_k = 1.0\n"

#endif
