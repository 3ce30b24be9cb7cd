/* test_profile: the profile contract: complete profiles, presets and overrides, and an error
 * that names file, line and key for every kind of bad input. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "battery.h"
#include "powertrain.h"
#include "profile.h"
#include "units.h"

/* Every contract key, as an outside test would write them: a complete profile with the
 * advanced models and no preset. */
static const char *full =
    "[vehicle]\n"
    "name = Test car\n"
    "mass_unloaded_kg = 1100\n"
    "battery_mass_kg = 250\n"
    "passengers = 2\n"
    "payload_kg = 50\n"
    "frontal_height_m = 1.4\n"
    "frontal_width_m = 1.7\n"
    "cd = 0.33\n"
    "crr = 0.011\n"
    "tire = 205/55R16\n"
    "tire_pressure_kpa = 230\n"
    "[model]\n"
    "aero = advanced\n"
    "rolling = advanced\n"
    "battery = advanced\n"
    "[aero]\n"
    "a_d = 0.3\n"
    "b_d = 0.09\n"
    "k_d = 0.02\n"
    "[rolling]\n"
    "a_rr = 0.119\n"
    "b_rr = 0.00388\n"
    "d_rr = 0.0000204\n"
    "alpha = -0.292\n"
    "beta = 0.895\n"
    "[drivetrain]\n"
    "gear_ratios = 3.5, 2.0, 1.3\n"
    "shift_rpm = 5000, 5000\n"
    "final_drive = 4.1\n"
    "[motor]\n"
    "map = netgain-warp9\n"
    "current_limit_a = 300\n"
    "regen_ratio = 0.2\n"
    "regen_current_limit_a = 80\n"
    "[battery]\n"
    "series = 96\n"
    "parallel = 2\n"
    "cell_voltage_v = 3.7\n"
    "cell_capacity_ah = 50\n"
    "cell_resistance_ohm = 0.05\n"
    "peukert_k = 1.05\n"
    "alpha = 1.04\n"
    "beta = 1.2\n"
    "gamma = 1.01\n"
    "cr0_pct = 115\n"
    "initial_soc_pct = 95\n"
    "temperature_c = 10\n"
    "[accessories]\n"
    "total_w = 300\n"
    "[environment]\n"
    "air_temperature_c = 5\n"
    "pressure_kpa = 98\n";

static int load_text(struct ev_vehicle *v, const char *text, char *err)
{
    return profile_load_text(v, text, "car.ini", NULL, 0, err, 512);
}

static void complete_profile_with_every_key(void **state)
{
    static struct ev_vehicle v;
    char err[512] = "";
    (void)state;
    if (load_text(&v, full, err) != 0) {
        print_error("%s\n", err);
        fail();
    }
    assert_string_equal(v.name, "Test car");
    assert_near(v.body.frontal_area_m2, 0.85 * 1.4 * 1.7, 1e-12);
    assert_near(v.body.tire_radius_m, 16 * 0.0254 / 2 + 0.205 * 0.55, 1e-12);
    assert_int_equal(v.aero_model, EV_AERO_ADVANCED);
    assert_int_equal(v.battery_model, EV_BATTERY_ADVANCED);
    assert_int_equal(v.drivetrain.n_gears, 3);
    assert_near(v.drivetrain.shift_rpm[1], 5000, 0);
    assert_true(v.motor.use_map);
    assert_true(v.motor.eff_map.nx > 10);
    assert_near(v.body.battery_mass_kg, 250, 0); /* stated in the same file as the cells */
    assert_near(v.env.air_density_kg_m3, 98000.0 / (287.05 * 278.15), 1e-9);
    assert_near(v.accessory_w, 300, 0);
    assert_near(v.body.passengers * 75 + v.body.payload_kg, 200, 0);
}

/* "complete for the models it selects, and only for those" */
static void minimal_traditional_profile(void **state)
{
    static struct ev_vehicle v;
    char err[512] = "";
    const char *minimal = "[vehicle]\nmass_unloaded_kg = 900\nbattery_mass_kg = 300\n"
                          "frontal_area_m2 = 1.9\ncd = 0.4\ncrr = 0.012\ntire_radius_m = 0.3\n"
                          "[drivetrain]\ngear_ratios = 7.2\nfinal_drive = 1\n"
                          "[motor]\nefficiency = 0.88\ncurrent_limit_a = 250\nregen_ratio = 0\n"
                          "[battery]\nseries = 40\nparallel = 1\ncell_voltage_v = 3.2\n"
                          "cell_capacity_ah = 100\ncell_resistance_ohm = 0.001\npeukert_k = 1.03\n";
    (void)state;
    if (load_text(&v, minimal, err) != 0) {
        print_error("%s\n", err);
        fail();
    }
    assert_false(v.motor.use_map);
    assert_near(v.motor.efficiency, 0.88, 0);
    assert_true(isinf(ev_motor_torque_limit_nm(&v.motor, 3000.0)));
    /* a preset's map replaced by a constant efficiency leaves no torque curve behind */
    {
        const char *eff[] = {"motor.efficiency=0.9"};
        assert_int_equal(profile_load(&v, "vw-beetle", eff, 1, err, sizeof(err)), 0);
        assert_true(isinf(ev_motor_torque_limit_nm(&v.motor, 7999.0)));
        assert_true(isinf(ev_motor_torque_limit_nm(&v.motor, 9000.0)));
        /* the capacity factor scales the SOC capacity, not the mass */
        const char *cf[] = {"battery.capacity_factor=0.8"};
        double m0, c0;
        assert_int_equal(profile_load(&v, "vw-beetle", NULL, 0, err, sizeof(err)), 0);
        m0 = ev_vehicle_mass_kg(&v);
        c0 = ev_pack_soc_capacity_ah(&v.pack, v.battery_model);
        assert_int_equal(profile_load(&v, "vw-beetle", cf, 1, err, sizeof(err)), 0);
        assert_near(ev_vehicle_mass_kg(&v), m0, 0.0);
        assert_near(ev_pack_soc_capacity_ah(&v.pack, v.battery_model), 0.8 * c0, 1e-9);
    }
}

/* Presets and overrides: layering, --set, pack change recomputes the Eq. 40 mass. */
static void presets_and_overrides(void **state)
{
    static struct ev_vehicle v;
    char err[512];
    const char *sets[] = {"vehicle.passengers=1", "battery.temperature_c=-10"};
    const char *over = "[vehicle]\npreset = vw-beetle\npassengers = 0\n[battery]\n"
                       "pack = calb-100\nseries = 44\n[model]\nbattery = advanced\n";
    (void)state;
    assert_int_equal(profile_load(&v, "vw-beetle", sets, 2, err, sizeof(err)), 0);
    assert_near(v.body.passengers, 1, 0);
    assert_near(v.pack.temperature_c, -10, 0);
    assert_near(v.body.mass_unloaded_kg, 907, 0);
    assert_near(v.drivetrain.final_drive, 4.125, 0);
    assert_near(v.motor.current_limit_a, 400, 0);
    assert_near(v.accessory_w, 135, 0);
    assert_true(profile_load_text(&v, over, "lfp.ini", NULL, 0, err, sizeof(err)) == 0);
    assert_near(v.body.passengers, 0, 0);
    assert_int_equal(v.pack.series, 44);
    assert_near(v.pack.cell_capacity_ah, 100, 0);
    /* the CALB 44S1P pack of Table 8: 14.08 kWh, Eq. 40 with 98.3 Wh/kg */
    assert_near(v.body.battery_mass_kg, 1.1 * 44 * 3.2 * 100 / 98.3, 1e-6);
    /* the Jimmy states its pack mass (Table 9: 343 kg) */
    assert_int_equal(profile_load(&v, "gmc-jimmy", NULL, 0, err, sizeof(err)), 0);
    assert_near(v.body.battery_mass_kg, 343, 0);
    assert_near(v.accessory_w, 600, 1e-9);
    {
        const char *ac[] = {"accessories.air_conditioner=2500,100"};
        assert_int_equal(profile_load(&v, "gmc-jimmy", ac, 1, err, sizeof(err)), 0);
        assert_near(v.accessory_w, 3100, 1e-9);
    }
}

struct bad {
    const char *text;
    const char *want; /* substring of the message */
};

/* Every error names the file, line and key; nothing given is silently defaulted. */
static void errors_name_file_line_key(void **state)
{
    static struct ev_vehicle v;
    static const struct bad cases[] = {
        {"[vehicle]\npreset = vw-beetle\ncolour = red\n", "car.ini:3: [vehicle] colour: unknown key"},
        {"[vehicle]\npreset = vw-beetle\n[wings]\nspan = 2\n", "car.ini:4: [wings] span: unknown section"},
        {"[vehicle]\npreset = vw-beetle\ncd = abc\n", "car.ini:3: [vehicle] cd: 'abc' is not a number"},
        {"[vehicle]\npreset = vw-beetle\ncd = 0.3x\n", "car.ini:3: [vehicle] cd: '0.3x' is not a number"},
        {"[vehicle]\npreset = vw-beetle\ncd = \n", "car.ini:3: [vehicle] cd: '' is not a number"},
        {"[vehicle]\npreset = vw-beetle\nmass_unloaded_kg = -5\n", "car.ini:3: [vehicle] mass_unloaded_kg: -5 out of range"},
        {"[vehicle]\npreset = vw-beetle\n[battery]\nseries = 10.5\n", "car.ini:4: [battery] series: '10.5' is not a whole number"},
        {"[vehicle]\npreset = vw-beetle\n[battery]\npeukert_k = 0.8\n", "car.ini:4: [battery] peukert_k: 0.8 out of range"},
        {"[vehicle]\npreset = vw-beetle\n[model]\naero = fancy\n", "car.ini:4: [model] aero: 'fancy' is not traditional or advanced"},
        {"[vehicle]\npreset = vw-beetle\ntire = 195-65-15\n", "car.ini:3: [vehicle] tire: '195-65-15' is not a tire size"},
        {"[vehicle]\npreset = vw-beetle\n[drivetrain]\ngear_ratios = 3.8, x\n", "car.ini:4: [drivetrain] gear_ratios: value 2 'x' is not a number"},
        {"[vehicle]\npreset = no-such-car\n", "car.ini:2: [vehicle] preset: 'no-such-car' is neither a preset"},
        {"[vehicle]\npreset = vw-beetle\n[motor]\nmap = warp99\n", "car.ini:4: [motor] map: 'warp99' is neither a preset"},
        {"[vehicle]\npreset = vw-beetle\nthis line is wrong\n", "car.ini:3: syntax error"},
        {"[vehicle\npreset = vw-beetle\n", "car.ini:1: syntax error"},
        {"mass = 3\n", "car.ini:1: [] mass: key outside any section"},
        {"[vehicle]\npreset = gmc-jimmy\n[model]\naero = advanced\n[aero]\na_d = 0.3\n", "car.ini: [aero] b_d: missing (required with aero = advanced)"},
        {"[vehicle]\npreset = vw-beetle\n[drivetrain]\ngear_ratios = 3.8, 2.06\n", "car.ini: [drivetrain] shift_rpm: missing (required with 2 gears)"},
        {"[vehicle]\npreset = vw-beetle\n[drivetrain]\ngear_ratios = 3.8, 2.06\nshift_rpm = 4000, 4000, 4000\n", "shift_rpm: 3 values for 2 gears"},
        {"[vehicle]\npreset = vw-beetle\n[model]\nbattery = advanced\n", "car.ini: [battery] alpha: missing (required with battery = advanced)"},
        {"[vehicle]\npreset = vw-beetle\n[motor]\nregen_ratio = 0.3\n", "car.ini: [motor] regen_current_limit_a: missing (required with regen_ratio above 0)"},
        {"[vehicle]\nmass_unloaded_kg = 900\n", "car.ini: [vehicle] frontal_area_m2: missing"},
        {"[vehicle]\nfrontal_area_m2 = 2\n", "car.ini: [vehicle] mass_unloaded_kg: missing (required)"},
        {"[vehicle]\npreset = vw-beetle\n[environment]\nair_temperature_c = 5\n", "[environment] pressure_kpa: missing"},
        {"[vehicle]\npreset = vw-beetle\n[accessories]\nheater = 2000, 150\n", "car.ini:4: [accessories] heater: usage 150 % is above 100 %"},
        {"[vehicle]\npreset = vw-beetle\n[efficiency_map]\nefficiency = 0.9\n", "car.ini:4: [efficiency_map] efficiency: row before both axes"},
        /* a new pack does not inherit the old one's coefficients (review finding) */
        {"[vehicle]\npreset = gmc-jimmy\n[battery]\npack = discover-ev31a\n", "[battery] alpha: missing (required with battery = advanced)"},
        /* new curve speeds need new torques */
        {"[vehicle]\npreset = vw-beetle\n[torque_curve]\nspeed_rpm = 0, 1000, 2000\n", "[torque_curve] torque_nm: missing after a new speed_rpm"},
    };
    (void)state;
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        char err[512] = "";
        int rc = load_text(&v, cases[i].text, err);
        if (rc == 0 || !strstr(err, cases[i].want)) {
            print_error("case %zu: rc %d, got '%s', want '%s'\n", i, rc, err, cases[i].want);
            fail();
        }
    }
}

static void set_errors(void **state)
{
    static struct ev_vehicle v;
    char err[512];
    const char *bad1[] = {"vehicle.cd=abc"};
    const char *bad2[] = {"vehicle-cd"};
    const char *bad3[] = {"vehicle.wings=2"};
    const char *bad4[] = {"bogus.pack=calb-100"};
    (void)state;
    assert_int_equal(profile_load(&v, "vw-beetle", bad1, 1, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "--set vehicle.cd=abc: cd: 'abc' is not a number"));
    assert_int_equal(profile_load(&v, "vw-beetle", bad2, 1, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "expected section.key=value"));
    assert_int_equal(profile_load(&v, "vw-beetle", bad3, 1, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "wings: unknown key"));
    assert_int_equal(profile_load(&v, "vw-beetle", bad4, 1, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "unknown section"));
    assert_int_equal(profile_load(&v, "/no/such/file.ini", NULL, 0, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "/no/such/file.ini: No such file"));
}

static void tire_sizes(void **state)
{
    double r;
    (void)state;
    assert_int_equal(profile_parse_tire("195/65R15", &r), 0);
    assert_near(r, 0.31725, 1e-12);
    assert_int_equal(profile_parse_tire("185/75R16 91H", &r), 0);
    assert_int_equal(profile_parse_tire("195/65R15x", &r), -1);
    assert_int_equal(profile_parse_tire("R15", &r), -1);
    assert_int_equal(profile_parse_tire("1950/65R15", &r), -1);
}

/* The profile file on disk, relative map paths, CRLF line ends. */
static void file_with_crlf_and_relative_map(void **state)
{
    static struct ev_vehicle v;
    char err[512], dir[] = "/tmp/evtelem-profile-XXXXXX", path[256], mpath[256];
    FILE *f;
    (void)state;
    assert_non_null(mkdtemp(dir));
    snprintf(mpath, sizeof(mpath), "%s/motor.ini", dir);
    f = fopen(mpath, "w");
    assert_non_null(f);
    fputs("[motor]\r\nmax_speed_rpm = 6000\r\n[torque_curve]\r\nspeed_rpm = 0, 6000\r\n"
          "torque_nm = 150, 50\r\n[efficiency_map]\r\nspeed_rpm = 0, 6000\r\ntorque_nm = 0, 150\r\n"
          "efficiency = 0.8, 0.85\r\nefficiency = 0.85, 0.9\r\n",
          f);
    fclose(f);
    snprintf(path, sizeof(path), "%s/car.ini", dir);
    f = fopen(path, "w");
    assert_non_null(f);
    fputs("[vehicle]\r\npreset = vw-beetle\r\n[motor]\r\nmap = motor.ini ; my motor\r\n", f);
    fclose(f);
    if (profile_load(&v, path, NULL, 0, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    assert_near(v.motor.max_speed_rpm, 6000, 0);
    assert_near(ev_motor_torque_limit_nm(&v.motor, 3000), 100, 1e-9);
    assert_near(ev_motor_efficiency(&v.motor, 75, 3000), (0.8 + 0.85 + 0.85 + 0.9) / 4, 1e-9);
    remove(mpath);
    remove(path);
    remove(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(complete_profile_with_every_key),
        cmocka_unit_test(minimal_traditional_profile),
        cmocka_unit_test(presets_and_overrides),
        cmocka_unit_test(errors_name_file_line_key),
        cmocka_unit_test(set_errors),
        cmocka_unit_test(tire_sizes),
        cmocka_unit_test(file_with_crlf_and_relative_map),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
