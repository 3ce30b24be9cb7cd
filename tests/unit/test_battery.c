/* test_battery: pack configuration, Peukert and the ch. 3 extended model against the thesis's
 * figures and hand calculations. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "battery.h"
#include "profile.h"
#include "units.h"

static struct ev_pack pack(int s, int p, double v, double ah)
{
    struct ev_pack k;
    memset(&k, 0, sizeof(k));
    k.series = s;
    k.parallel = p;
    k.cell_voltage_v = v;
    k.cell_capacity_ah = ah;
    return k;
}

/* Eqs. 36-38 and 40 with the thesis's packs. */
static void pack_energy_and_mass(void **state)
{
    struct ev_pack beetle = pack(10, 1, 12, 115), kokam = pack(38, 2, 3.7, 60),
                   calb = pack(104, 1, 3.2, 100);
    (void)state;
    /* Table 4: 120 V, 115 Ah, "14" kWh (13.8 exactly) */
    assert_near(ev_pack_voltage_v(&beetle), 120.0, 1e-12);
    assert_near(ev_pack_capacity_ah(&beetle), 115.0, 1e-12);
    assert_near(ev_pack_energy_kwh(&beetle), 13.8, 1e-9);
    /* Eq. 40 by hand: 1.1 * 13800 Wh / 42.9 Wh/kg = 353.8 kg (Table 4: 354 kg) */
    assert_near(ev_pack_mass_kg(13.8, 42.9), 1.1 * 13800.0 / 42.9, 1e-9);
    assert_near(ev_pack_mass_kg(13.8, 42.9), 354.0, 0.5);
    /* ch. 4: Kokam 38S2P "140 VDC nominal voltage and 120 Ah ... 16.8 kWh"; the pack "weighs
     * roughly 250 pounds" (113 kg) with its chassis: Eq. 40 with the 1301 g cell of ch. 3
     * Table 1 (60 Ah * 3.7 V / 1.301 kg = 170.6 Wh/kg) must come within 10 % */
    assert_near(ev_pack_voltage_v(&kokam), 140.6, 1e-9);
    assert_near(ev_pack_capacity_ah(&kokam), 120.0, 1e-12);
    assert_near(ev_pack_energy_kwh(&kokam), 16.8, 0.1);
    assert_true(fabs(ev_pack_mass_kg(ev_pack_energy_kwh(&kokam), 222.0 / 1.301) - 113.4) < 11.3);
    /* Table 9: CALB 104S1P, "34" kWh */
    assert_near(ev_pack_energy_kwh(&calb), 33.28, 1e-9);
    assert_true(fabs(ev_pack_energy_kwh(&calb) - 34.0) / 34.0 < 0.03);
}

/* Eq. 23: C_total = (C20 / 20)^k 20; with k = 1 it is C20; a constant C20/20 current removes
 * exactly C_total in 20 h by Eq. 20. */
static void peukert_capacity(void **state)
{
    double c = ev_peukert_capacity_ah(115.0, 1.2), cr = 0.0;
    (void)state;
    assert_near(c, pow(5.75, 1.2) * 20.0, 1e-9);
    assert_near(ev_peukert_capacity_ah(115.0, 1.0), 115.0, 1e-12);
    for (int i = 0; i < 20 * 3600; i++)
        cr += ev_peukert_dcr_ah(5.75, 1.2, 1.0);
    assert_near(cr / c, 1.0, 1e-9);
    /* at 57.5 A (C/2) the delivered capacity is C_P / I^(k-1) = 72.6 Ah, by hand */
    assert_near(c / pow(57.5, 0.2), 115.0 * pow(0.1, 0.2), 1e-9);
}

/* Eq. 20 by hand and the linear return of charge while charging. */
static void peukert_step(void **state)
{
    (void)state;
    assert_near(ev_peukert_dcr_ah(100.0, 1.1, 1.0), pow(100.0, 1.1) / 3600.0, 1e-12);
    assert_near(ev_peukert_dcr_ah(-36.0, 1.1, 10.0), -0.1, 1e-12);
}

/* Eq. 21 needs the dt / 3600 of Eq. 20: 3600 steps of 1 s remove what one 1 h step does, and
 * an hour at 1 A and T_ref removes gamma ampere-hours. */
static void advanced_step_scales_with_dt(void **state)
{
    double a = 0.0;
    (void)state;
    for (int i = 0; i < 3600; i++)
        a += ev_advanced_dcr_ah(50.0, 273.15 + 5.0, 1.0486, 2.9988, 1.0259, 1.0);
    assert_near(a, ev_advanced_dcr_ah(50.0, 273.15 + 5.0, 1.0486, 2.9988, 1.0259, 3600.0),
                       1e-9);
    assert_near(ev_advanced_dcr_ah(1.0, EV_T_REF_K, 1.0486, 2.9988, 1.0259, 3600.0), 1.0259,
                       1e-12);
    /* colder removes more (beta > 0), more current removes more than proportionally */
    assert_true(ev_advanced_dcr_ah(50, 263.15, 1.05, 3.0, 1.0, 1) >
                ev_advanced_dcr_ah(50, 298.15, 1.05, 3.0, 1.0, 1));
    assert_true(ev_advanced_dcr_ah(100, 298.15, 1.05, 3.0, 1.0, 1) >
                2.0 * ev_advanced_dcr_ah(50, 298.15, 1.05, 3.0, 1.0, 1));
}

/* Capacity delivered by a constant-current discharge until C_r^0 is used, in 1 s steps. */
static double kokam_isothermal_ah(double current_a, double temp_k)
{
    const double cr0 = 1.2733 * 60.0; /* ch. 3 Table 4: C_r^0 127.33 % of 60 Ah */
    double cr = 0.0, t_s = 0.0;
    while (cr < cr0) {
        cr += ev_advanced_dcr_ah(current_a, temp_k, 1.0486, 2.9988, 1.0259, 1.0);
        t_s += 1.0;
    }
    return current_a * t_s / 3600.0;
}

/* ch. 3 section 4: the Kokam 0.5C and 1C tests modelled isothermally at 305 K predict
 * 66.08 Ah and 63.98 Ah, the 3C test 59.44 Ah; the chapter states the model is within 5 %.
 * (The thesis's tests used resistive loads whose current fell with the voltage; this
 * check uses the nominal constant currents 30, 60 and 180 A.) */
static void kokam_isothermal_example(void **state)
{
    (void)state;
    assert_true(fabs(kokam_isothermal_ah(30.0, 305.0) - 66.08) / 66.08 < 0.05);
    assert_true(fabs(kokam_isothermal_ah(60.0, 305.0) - 63.98) / 63.98 < 0.05);
    assert_true(fabs(kokam_isothermal_ah(180.0, 305.0) - 59.44) / 59.44 < 0.05);
    /* and in the same order: more current, less capacity */
    assert_true(kokam_isothermal_ah(30.0, 305.0) > kokam_isothermal_ah(60.0, 305.0));
    assert_true(kokam_isothermal_ah(60.0, 305.0) > kokam_isothermal_ah(180.0, 305.0));
}

/* Eq. 22, and the pack-level model: a 2P pack's strings share the current. */
static void soc_and_parallel_strings(void **state)
{
    struct ev_pack p = pack(38, 2, 3.7, 60);
    (void)state;
    assert_near(ev_soc(30.0, 120.0), 0.75, 1e-12);
    p.peukert_k = 1.05;
    assert_near(ev_pack_dcr_ah(&p, EV_BATTERY_PEUKERT, 100.0, 1.0),
                       ev_peukert_dcr_ah(50.0, 1.05, 1.0), 1e-15);
    p.cr0_pct = 127.33;
    assert_near(ev_pack_soc_capacity_ah(&p, EV_BATTERY_ADVANCED), 1.2733 * 60.0, 1e-9);
    assert_near(ev_pack_soc_capacity_ah(&p, EV_BATTERY_PEUKERT),
                       ev_peukert_capacity_ah(60.0, 1.05), 1e-12);
}

/* The voltage map: nominal voltage without one, the map times the series count with one, and
 * a pack voltage that falls with depth of discharge and load (preset data). */
static void voltage_map(void **state)
{
    static struct ev_vehicle v;
    char err[512];
    double full, empty, loaded;
    (void)state;
    assert_int_equal(profile_load(&v, "vw-beetle", NULL, 0, err, sizeof(err)), 0);
    full = ev_pack_map_voltage_v(&v.pack, 0.99, 0.0);
    empty = ev_pack_map_voltage_v(&v.pack, 0.10, 0.0);
    loaded = ev_pack_map_voltage_v(&v.pack, 0.99, 115.0);
    assert_true(full > empty);
    assert_true(full > loaded);
    assert_true(full > 120.0 && full < 130.0); /* 10 x 12.7 V blocks at rest */
    memset(&v.pack.vmap, 0, sizeof(v.pack.vmap));
    assert_near(ev_pack_map_voltage_v(&v.pack, 0.5, 50.0), 120.0, 1e-12);
    /* Eqs. 17-18: the charge resistance is doubled */
    v.pack.cell_resistance_ohm = 0.1;
    assert_near(ev_pack_resistance_ohm(&v.pack, -1.0), 0.2, 1e-12);
    assert_near(ev_pack_resistance_ohm(&v.pack, 1.0), 0.1, 1e-12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(pack_energy_and_mass),      cmocka_unit_test(peukert_capacity),
        cmocka_unit_test(peukert_step),              cmocka_unit_test(advanced_step_scales_with_dt),
        cmocka_unit_test(kokam_isothermal_example),  cmocka_unit_test(soc_and_parallel_strings),
        cmocka_unit_test(voltage_map),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
