/* profile: vehicle profiles (INI) -> struct ev_vehicle. See profile.h for the contract. */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "battery.h"
#include "fileio.h"
#include "forces.h"
#include "ini.h"
#include "powertrain.h"
#include "presets.h"
#include "profile.h"
#include "roadload.h"
#include "units.h"

enum ktype {
    K_DOUBLE,   /* double at off */
    K_INT,      /* int at off */
    K_BOOL,     /* int at off: yes/no, on/off, true/false, 1/0 */
    K_AERO,     /* the enums: aero_model, rolling_model, battery_model, payload_profile */
    K_ROLLING,
    K_BATTERY,
    K_PAYPROF,
    K_NAME,     /* char[EV_NAME_MAX] at off */
    K_INFO,     /* accepted and ignored (informational) */
    K_TIRE,     /* tire size -> body.tire_radius_m */
    K_GEARS,    /* comma list -> drivetrain.gear_ratio, n_gears */
    K_SHIFTS,   /* comma list -> drivetrain.shift_rpm */
    K_MOTORMAP, /* [motor] map: handled in the first pass */
    K_PACK,     /* [battery] pack: first pass */
    K_PRESET,   /* [vehicle] preset: first pass */
    K_EFF,      /* [motor] efficiency: constant, clears use_map */
    K_ACC,      /* accessory component "W[, usage %]" */
    K_LIST,     /* table axis (see list_target) */
    K_ROW,      /* table row (see list_target) */
    K_MPH,      /* double at off, given in mph, stored in m/s */
    K_PCT,      /* double at off, given in %, stored as fraction */
};

struct key {
    const char *section, *name;
    enum ktype type;
    size_t off;
    double min, max; /* inclusive unless open_min */
    int open_min;
};

#define V(f) offsetof(struct ev_vehicle, f)
#define BIG 1e9

static const struct key keys[] = {
    {"vehicle", "preset", K_PRESET, 0, 0, 0, 0},
    {"vehicle", "name", K_NAME, V(name), 0, 0, 0},
    {"vehicle", "mass_unloaded_kg", K_DOUBLE, V(body.mass_unloaded_kg), 0, 50000, 1},
    {"vehicle", "battery_mass_kg", K_DOUBLE, V(body.battery_mass_kg), 0, 20000, 0},
    {"vehicle", "passengers", K_DOUBLE, V(body.passengers), 0, 100, 0},
    {"vehicle", "payload_kg", K_DOUBLE, V(body.payload_kg), 0, 50000, 0},
    {"vehicle", "payload_pct_gvwr", K_DOUBLE, 0, 0, 100, 0},
    {"vehicle", "payload_profile", K_PAYPROF, V(opt.payload_profile), 0, 0, 0},
    {"vehicle", "gvwr_kg", K_DOUBLE, V(body.gvwr_kg), 0, 100000, 0},
    {"vehicle", "wheelbase_m", K_INFO, 0, 0, 0, 0},
    {"vehicle", "frontal_height_m", K_DOUBLE, 0, 0, 10, 1},
    {"vehicle", "frontal_width_m", K_DOUBLE, 0, 0, 10, 1},
    {"vehicle", "frontal_area_m2", K_DOUBLE, V(body.frontal_area_m2), 0, 50, 1},
    {"vehicle", "cd", K_DOUBLE, V(body.cd), 0, 3, 1},
    {"vehicle", "crr", K_DOUBLE, V(body.crr), 0, 0.5, 0},
    {"vehicle", "tire_radius_m", K_DOUBLE, V(body.tire_radius_m), 0.05, 2, 0},
    {"vehicle", "tire", K_TIRE, 0, 0, 0, 0},
    {"vehicle", "tire_pressure_kpa", K_DOUBLE, V(body.tire_pressure_kpa), 0, 2000, 1},
    {"model", "aero", K_AERO, V(aero_model), 0, 0, 0},
    {"model", "rolling", K_ROLLING, V(rolling_model), 0, 0, 0},
    {"model", "battery", K_BATTERY, V(battery_model), 0, 0, 0},
    {"model", "lift", K_BOOL, V(aero.lift), 0, 0, 0},
    {"aero", "a_d", K_DOUBLE, V(aero.a_d), 0, 3, 1},
    {"aero", "b_d", K_DOUBLE, V(aero.b_d_mps), -10, 10, 0},
    {"aero", "k_d", K_DOUBLE, V(aero.k_d), 0, 1, 0},
    {"aero", "a_l", K_DOUBLE, V(aero.a_l), -10, 10, 0},
    {"aero", "b_l", K_DOUBLE, V(aero.b_l), -10, 10, 0},
    {"aero", "c_l", K_DOUBLE, V(aero.c_l_mps), -100, 100, 0},
    {"aero", "k_l", K_DOUBLE, V(aero.k_l), 0, 2, 0},
    {"rolling", "a_rr", K_DOUBLE, V(rolling.a_rr), 0, 1000, 0},
    {"rolling", "b_rr", K_DOUBLE, V(rolling.b_rr), -100, 100, 0},
    {"rolling", "d_rr", K_DOUBLE, V(rolling.d_rr), -10, 10, 0},
    {"rolling", "alpha", K_DOUBLE, V(rolling.alpha), -3, 3, 0},
    {"rolling", "beta", K_DOUBLE, V(rolling.beta), -3, 3, 0},
    {"drivetrain", "gear_ratios", K_GEARS, 0, 0.05, 50, 0},
    {"drivetrain", "shift_rpm", K_SHIFTS, 0, 0, 100000, 1},
    {"drivetrain", "final_drive", K_DOUBLE, V(drivetrain.final_drive), 0, 50, 1},
    {"drivetrain", "downshift_hysteresis_rpm", K_DOUBLE, V(drivetrain.downshift_hysteresis_rpm), 0, 20000, 0},
    {"drivetrain", "efficiency", K_DOUBLE, V(drivetrain.efficiency), 0, 1, 1},
    {"motor", "name", K_NAME, V(motor.name), 0, 0, 0},
    {"motor", "map", K_MOTORMAP, 0, 0, 0, 0},
    {"motor", "efficiency", K_EFF, V(motor.efficiency), 0, 1, 1},
    {"motor", "max_speed_rpm", K_DOUBLE, V(motor.max_speed_rpm), 0, 100000, 0},
    {"motor", "current_limit_a", K_DOUBLE, V(motor.current_limit_a), 0, 100000, 1},
    {"motor", "regen_ratio", K_DOUBLE, V(motor.regen_ratio), 0, 1, 0},
    {"motor", "regen_current_limit_a", K_DOUBLE, V(motor.regen_current_limit_a), 0, 100000, 1},
    {"motor", "regen_soc_max_pct", K_PCT, V(motor.regen_soc_max), 0, 110, 0},
    {"motor", "regen_through_drivetrain", K_BOOL, V(motor.regen_through_drivetrain), 0, 0, 0},
    {"battery", "name", K_NAME, V(pack.name), 0, 0, 0},
    {"battery", "chemistry", K_INFO, 0, 0, 0, 0},
    {"battery", "pack", K_PACK, 0, 0, 0, 0},
    {"battery", "series", K_INT, V(pack.series), 1, 10000, 0},
    {"battery", "parallel", K_INT, V(pack.parallel), 1, 1000, 0},
    {"battery", "cell_voltage_v", K_DOUBLE, V(pack.cell_voltage_v), 0, 1000, 1},
    {"battery", "cell_capacity_ah", K_DOUBLE, V(pack.cell_capacity_ah), 0, 100000, 1},
    {"battery", "cell_resistance_ohm", K_DOUBLE, V(pack.cell_resistance_ohm), 0, 100, 0},
    {"battery", "peukert_k", K_DOUBLE, V(pack.peukert_k), 1, 2, 0},
    {"battery", "alpha", K_DOUBLE, V(pack.alpha), 1, 2, 0},
    {"battery", "beta", K_DOUBLE, V(pack.beta), 0, 10, 0},
    {"battery", "gamma", K_DOUBLE, V(pack.gamma), 0, 10, 1},
    {"battery", "cr0_pct", K_DOUBLE, V(pack.cr0_pct), 0, 300, 1},
    {"battery", "specific_energy_wh_kg", K_DOUBLE, V(pack.specific_energy_wh_kg), 0, 1000, 1},
    {"battery", "capacity_factor", K_DOUBLE, V(pack.capacity_factor), 0.05, 2, 0},
    {"battery", "initial_soc_pct", K_DOUBLE, V(pack.initial_soc_pct), 0, 110, 1},
    {"battery", "temperature_c", K_DOUBLE, V(pack.temperature_c), -60, 80, 0},
    {"battery", "usable_kwh", K_DOUBLE, 0, 0, 100000, 1},
    {"battery", "nominal_v", K_DOUBLE, 0, 0, 5000, 1},
    {"roadload", "a_n", K_DOUBLE, V(roadload.a_n), 0, 10000, 0},
    {"roadload", "b_n_per_mps", K_DOUBLE, V(roadload.b_n_per_mps), -500, 500, 0},
    {"roadload", "c_n_per_mps2", K_DOUBLE, V(roadload.c_n_per_mps2), 0, 20, 0},
    {"roadload", "mass_kg", K_DOUBLE, V(roadload.mass_ref_kg), 0, 100000, 1},
    {"roadload", "a_lbf", K_DOUBLE, 0, 0, 2000, 0},
    {"roadload", "b_lbf_per_mph", K_DOUBLE, 0, -50, 50, 0},
    {"roadload", "c_lbf_per_mph2", K_DOUBLE, 0, 0, 2, 0},
    {"accessories", "total_w", K_DOUBLE, V(accessory_w), 0, 1e6, 0},
    {"accessories", "idle_off", K_BOOL, V(opt.idle_off), 0, 0, 0},
    {"accessories", "extra_w", K_DOUBLE, V(accessory_extra_w), 0, 1e6, 0},
    /* Components of ch. 5 Figure 9: "W" or "W, usage %" (default usage 100 %). */
    {"accessories", "power_steering", K_ACC, 0, 0, 0, 0},
    {"accessories", "coolant_pump", K_ACC, 1, 0, 0, 0},
    {"accessories", "radiator_fans", K_ACC, 2, 0, 0, 0},
    {"accessories", "brake_compressor", K_ACC, 3, 0, 0, 0},
    {"accessories", "headlights_low", K_ACC, 4, 0, 0, 0},
    {"accessories", "headlights_high", K_ACC, 5, 0, 0, 0},
    {"accessories", "side_lights", K_ACC, 6, 0, 0, 0},
    {"accessories", "parking_lights", K_ACC, 7, 0, 0, 0},
    {"accessories", "signals", K_ACC, 8, 0, 0, 0},
    {"accessories", "brake_lights", K_ACC, 9, 0, 0, 0},
    {"accessories", "constant_systems", K_ACC, 10, 0, 0, 0},
    {"accessories", "additional", K_ACC, 11, 0, 0, 0},
    {"accessories", "wipers", K_ACC, 12, 0, 0, 0},
    {"accessories", "heater", K_ACC, 13, 0, 0, 0},
    {"accessories", "air_conditioner", K_ACC, 14, 0, 0, 0},
    {"environment", "air_density_kg_m3", K_DOUBLE, V(env.air_density_kg_m3), 0.3, 2.0, 0},
    {"environment", "air_temperature_c", K_DOUBLE, 0, -60, 60, 0},
    {"environment", "pressure_kpa", K_DOUBLE, 0, 30, 120, 0},
    {"environment", "wind_mps", K_DOUBLE, V(env.wind_mps), 0, 60, 0},
    {"environment", "wind_angle_deg", K_DOUBLE, V(env.wind_angle_deg), -360, 360, 0},
    {"charger", "voltage_v", K_DOUBLE, V(charger.voltage_v), 0, 2000, 1},
    {"charger", "current_a", K_DOUBLE, V(charger.current_a), 0, 1000, 1},
    {"charger", "efficiency", K_DOUBLE, V(charger.efficiency), 0, 1, 1},
    {"route", "top_speed_limit_mph", K_MPH, V(opt.top_speed_limit_mps), 0, 1000, 1},
    {"route", "distance_recovery", K_BOOL, V(opt.distance_recovery), 0, 0, 0},
    {"route", "soc_floor_pct", K_DOUBLE, V(opt.soc_floor_pct), 0, 100, 0},
    {"torque_curve", "speed_rpm", K_LIST, 0, 0, 100000, 0},
    {"torque_curve", "torque_nm", K_LIST, 1, 0, 100000, 0},
    {"efficiency_map", "speed_rpm", K_LIST, 2, 0, 100000, 0},
    {"efficiency_map", "torque_nm", K_LIST, 3, 0, 100000, 0},
    {"efficiency_map", "efficiency", K_ROW, 4, 0, 1, 0},
    {"voltage_map", "dod", K_LIST, 5, 0, 1, 0},
    {"voltage_map", "c_rate", K_LIST, 6, 0, 1000, 0},
    {"voltage_map", "cell_v", K_ROW, 7, 0, 1000, 1},
    {"calibration", "energy_interval_pct", K_DOUBLE, V(calib.energy_interval_pct), 0, 1000, 0},
    {"calibration", "interval_level", K_DOUBLE, V(calib.interval_level), 0, 1, 1},
    {"calibration", "drives", K_INT, V(calib.drives), 0, 100000, 0},
};
#define NKEYS ((int)(sizeof(keys) / sizeof(keys[0])))
#define NACC 15
#define MAX_DEPTH 4

struct loader {
    struct ev_vehicle *v;
    char err[512];
    int layer;                 /* 1 = preset, 2.. = files, sets last */
    int given[NKEYS];          /* layer that last set each key, 0 = never */
    double acc_w[NACC], acc_use[NACC];
    int eff_rows, vmap_rows;
    int eff_axes_layer, vmap_axes_layer; /* a map's rows must follow its axes in one file */
    int n_shift;               /* values in the last shift_rpm */
    int counter;               /* last layer number handed out */
    double height_m, width_m, air_t_c, air_p_kpa, payload_pct, usable_kwh, nominal_v;
    double rl_lbf[3];          /* [roadload] a_lbf, b_lbf_per_mph, c_lbf_per_mph2 */
    /* first-pass results of the file being read */
    char preset[256], map[256], pack[256];
    int preset_line, map_line, pack_line;
    const char *file;          /* name for messages */
    const char *dir;           /* directory of the file, for relative map/pack paths */
    int depth;
};

static int key_index(const char *section, const char *name)
{
    for (int i = 0; i < NKEYS; i++)
        if (strcmp(keys[i].section, section) == 0 && strcmp(keys[i].name, name) == 0)
            return i;
    return -1;
}

static int given(const struct loader *ld, const char *section, const char *name)
{
    int i = key_index(section, name);
    return i >= 0 ? ld->given[i] : 0;
}

static int fail(struct loader *ld, int line, const char *section, const char *key,
                const char *fmt, ...) __attribute__((format(printf, 5, 6)));

static int fail(struct loader *ld, int line, const char *section, const char *key,
                const char *fmt, ...)
{
    char msg[384];
    va_list ap;

    if (ld->err[0])
        return 1; /* keep the first error */
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    if (line > 0)
        snprintf(ld->err, sizeof(ld->err), "%s:%d: [%s] %s: %s", ld->file, line, section, key, msg);
    else if (key && *key)
        snprintf(ld->err, sizeof(ld->err), "%s: [%s] %s: %s", ld->file, section, key, msg);
    else
        snprintf(ld->err, sizeof(ld->err), "%s: %s", ld->file, msg);
    return 1;
}

/* Parses one finite number that fills the whole string. */
static void syntax_fail(struct loader *ld, int line)
{
    if (!ld->err[0])
        snprintf(ld->err, sizeof(ld->err),
                 "%s:%d: syntax error: expected [section], key = value or a comment", ld->file,
                 line);
}

static int parse_num(const char *s, double *out)
{
    char *end;
    double x;

    while (*s == ' ' || *s == '\t')
        s++;
    if (!*s)
        return -1;
    errno = 0;
    x = strtod(s, &end);
    while (*end == ' ' || *end == '\t')
        end++;
    if (end == s || *end || !isfinite(x)) /* (ERANGE of an underflow: still a number) */
        return -1;
    *out = x;
    return 0;
}

static int in_range(const struct key *k, double x)
{
    if (k->open_min ? !(x > k->min) : !(x >= k->min))
        return 0;
    return x <= k->max;
}

static const char *range_text(const struct key *k, char *buf, size_t len)
{
    snprintf(buf, len, "%s %g and at most %g", k->open_min ? "above" : "at least", k->min, k->max);
    return buf;
}

/* Comma-separated numbers, each within the key's range. Returns count or -1 (error set). */
static int parse_list(struct loader *ld, int line, const struct key *k, const char *val,
                      double *out, int cap)
{
    char buf[64], rb[96];
    int n = 0;
    const char *p = val;

    for (;;) {
        const char *comma = strchr(p, ',');
        size_t len = comma ? (size_t)(comma - p) : strlen(p);
        double x;
        if (len >= sizeof(buf) || n >= cap) {
            fail(ld, line, k->section, k->name, n >= cap ? "more than %d values" : "value %d too long",
                 n >= cap ? cap : n + 1);
            return -1;
        }
        memcpy(buf, p, len);
        buf[len] = '\0';
        if (parse_num(buf, &x) != 0) {
            const char *t = buf + strspn(buf, " \t");
            fail(ld, line, k->section, k->name, "value %d '%s' is not a number", n + 1, t);
            return -1;
        }
        if (!in_range(k, x)) {
            fail(ld, line, k->section, k->name, "value %d (%g) out of range: %s", n + 1, x,
                 range_text(k, rb, sizeof(rb)));
            return -1;
        }
        out[n++] = x;
        if (!comma)
            break;
        p = comma + 1;
    }
    return n;
}

static int parse_bool(const char *s, int *out)
{
    static const char *yes[] = {"yes", "on", "true", "1"}, *no[] = {"no", "off", "false", "0"};
    for (int i = 0; i < 4; i++) {
        if (strcasecmp(s, yes[i]) == 0) {
            *out = 1;
            return 0;
        }
        if (strcasecmp(s, no[i]) == 0) {
            *out = 0;
            return 0;
        }
    }
    return -1;
}

int profile_parse_tire(const char *s, double *radius_m)
{
    unsigned width, aspect, rim;
    char r, tail;

    /* 195/65R15, optionally with a load/speed suffix after a space ("195/65R15 91H"). */
    if (sscanf(s, "%u/%u%c%u%c", &width, &aspect, &r, &rim, &tail) < 4)
        return -1;
    if ((r != 'R' && r != 'r' && r != '-') || width < 80 || width > 500 || aspect < 20 ||
        aspect > 120 || rim < 8 || rim > 30)
        return -1;
    {
        const char *sp = strchr(s, ' ');
        char rimbuf[8];
        /* reject trailing garbage glued to the rim diameter ("195/65R15x") */
        const char *after = strchr(s, r) + 1;
        size_t dl = strspn(after, "0123456789");
        if (dl >= sizeof(rimbuf) || (after[dl] && after[dl] != ' ' && after[dl] != '\t'))
            return -1;
        (void)sp;
    }
    *radius_m = ev_tire_radius_m(width, aspect, rim);
    return 0;
}

/* Table axes and rows of the motor and pack maps. */
static void list_target(struct loader *ld, int id, double **arr, int **count, int *cap)
{
    struct ev_motor *m = &ld->v->motor;
    struct ev_pack *p = &ld->v->pack;
    static int dummy;

    *count = &dummy;
    switch (id) {
    case 0: *arr = m->torque_max.x; *count = &m->torque_max.n; *cap = EV_TABLE1_MAX; break;
    case 1: *arr = m->torque_max.y; *count = &dummy; *cap = EV_TABLE1_MAX; break;
    case 2: *arr = m->eff_map.x; *count = &m->eff_map.nx; *cap = EV_TABLE2_MAX; break;
    case 3: *arr = m->eff_map.y; *count = &m->eff_map.ny; *cap = EV_TABLE2_MAX; break;
    case 5: *arr = p->vmap.x; *count = &p->vmap.nx; *cap = EV_TABLE2_MAX; break;
    default: *arr = p->vmap.y; *count = &p->vmap.ny; *cap = EV_TABLE2_MAX; break;
    }
}

static int apply_key(struct loader *ld, int line, const struct key *k, const char *val);

static int apply(void *ctx, int line, const char *section, const char *name, const char *val)
{
    struct loader *ld = ctx;
    int i = key_index(section, name);

    if (i < 0 && strcmp(section, "columns") == 0)
        return 0; /* a drive table's column map: the drive reader's (formats/drive.h) */
    if (i < 0) {
        int known_section = 0;
        for (int j = 0; j < NKEYS; j++)
            if (strcmp(keys[j].section, section) == 0)
                known_section = 1;
        if (!*section)
            return fail(ld, line, "", name, "key outside any section");
        return fail(ld, line, section, name, known_section ? "unknown key" : "unknown section");
    }
    if (keys[i].type == K_PRESET || keys[i].type == K_MOTORMAP || keys[i].type == K_PACK)
        return 0; /* done in the first pass */
    if (apply_key(ld, line, &keys[i], val) != 0)
        return 1;
    ld->given[i] = ld->layer;
    return 0;
}

static int apply_key(struct loader *ld, int line, const struct key *k, const char *val)
{
    char *base = (char *)ld->v, rb[96];
    double x;
    int b;

    switch (k->type) {
    case K_DOUBLE:
    case K_MPH:
    case K_PCT:
        if (parse_num(val, &x) != 0)
            return fail(ld, line, k->section, k->name, "'%s' is not a number", val);
        if (!in_range(k, x))
            return fail(ld, line, k->section, k->name, "%g out of range: %s", x,
                        range_text(k, rb, sizeof(rb)));
        if (strcmp(k->name, "frontal_height_m") == 0)
            ld->height_m = x;
        else if (strcmp(k->name, "frontal_width_m") == 0)
            ld->width_m = x;
        else if (strcmp(k->name, "air_temperature_c") == 0)
            ld->air_t_c = x;
        else if (strcmp(k->name, "pressure_kpa") == 0)
            ld->air_p_kpa = x;
        else if (strcmp(k->name, "payload_pct_gvwr") == 0)
            ld->payload_pct = x;
        else if (strcmp(k->name, "usable_kwh") == 0)
            ld->usable_kwh = x;
        else if (strcmp(k->name, "nominal_v") == 0)
            ld->nominal_v = x;
        else if (strcmp(k->name, "a_lbf") == 0)
            ld->rl_lbf[0] = x;
        else if (strcmp(k->name, "b_lbf_per_mph") == 0)
            ld->rl_lbf[1] = x;
        else if (strcmp(k->name, "c_lbf_per_mph2") == 0)
            ld->rl_lbf[2] = x;
        else /* base + off is a double member of the vehicle (offsetof): */
            /* cppcheck-suppress invalidPointerCast */
            *(double *)(base + k->off) = k->type == K_MPH   ? x * EV_MPH_TO_MPS
                                         : k->type == K_PCT ? x / 100.0
                                                            : x;
        return 0;
    case K_INT:
        if (parse_num(val, &x) != 0 || x != floor(x))
            return fail(ld, line, k->section, k->name, "'%s' is not a whole number", val);
        if (!in_range(k, x))
            return fail(ld, line, k->section, k->name, "%g out of range: %s", x,
                        range_text(k, rb, sizeof(rb)));
        *(int *)(base + k->off) = (int)x;
        return 0;
    case K_BOOL:
        if (parse_bool(val, &b) != 0)
            return fail(ld, line, k->section, k->name, "'%s' is not yes or no", val);
        *(int *)(base + k->off) = b;
        return 0;
    case K_AERO: /* through the enum fields themselves: an enum need not be an int */
        if (strcmp(val, "traditional") == 0)
            ld->v->aero_model = EV_AERO_TRADITIONAL;
        else if (strcmp(val, "advanced") == 0)
            ld->v->aero_model = EV_AERO_ADVANCED;
        else
            return fail(ld, line, k->section, k->name, "'%s' is not traditional or advanced", val);
        return 0;
    case K_ROLLING:
        if (strcmp(val, "traditional") == 0)
            ld->v->rolling_model = EV_ROLLING_TRADITIONAL;
        else if (strcmp(val, "advanced") == 0)
            ld->v->rolling_model = EV_ROLLING_ADVANCED;
        else
            return fail(ld, line, k->section, k->name, "'%s' is not traditional or advanced", val);
        return 0;
    case K_BATTERY:
        if (strcmp(val, "peukert") == 0)
            ld->v->battery_model = EV_BATTERY_PEUKERT;
        else if (strcmp(val, "advanced") == 0)
            ld->v->battery_model = EV_BATTERY_ADVANCED;
        else
            return fail(ld, line, k->section, k->name, "'%s' is not peukert or advanced", val);
        return 0;
    case K_PAYPROF:
        if (strcmp(val, "constant") == 0)
            ld->v->opt.payload_profile = EV_PAYLOAD_CONSTANT;
        else if (strcmp(val, "decreasing") == 0)
            ld->v->opt.payload_profile = EV_PAYLOAD_DECREASING;
        else
            return fail(ld, line, k->section, k->name, "'%s' is not constant or decreasing", val);
        return 0;
    case K_NAME:
        if (strlen(val) >= EV_NAME_MAX)
            return fail(ld, line, k->section, k->name, "longer than %d characters", EV_NAME_MAX - 1);
        strcpy(base + k->off, val);
        return 0;
    case K_INFO:
        return 0;
    case K_TIRE:
        if (profile_parse_tire(val, &x) != 0)
            return fail(ld, line, k->section, k->name, "'%s' is not a tire size like 195/65R15", val);
        ld->v->body.tire_radius_m = x;
        return 0;
    case K_GEARS: {
        double g[EV_MAX_GEARS];
        int n = parse_list(ld, line, k, val, g, EV_MAX_GEARS);
        if (n < 0)
            return 1;
        ld->v->drivetrain.n_gears = n;
        memcpy(ld->v->drivetrain.gear_ratio, g, sizeof(double) * (size_t)n);
        return 0;
    }
    case K_SHIFTS: {
        double s[EV_MAX_GEARS];
        int n = parse_list(ld, line, k, val, s, EV_MAX_GEARS);
        if (n < 0)
            return 1;
        memset(ld->v->drivetrain.shift_rpm, 0, sizeof(ld->v->drivetrain.shift_rpm));
        memcpy(ld->v->drivetrain.shift_rpm, s, sizeof(double) * (size_t)n);
        ld->n_shift = n;
        return 0;
    }
    case K_EFF:
        if (parse_num(val, &x) != 0)
            return fail(ld, line, k->section, k->name, "'%s' is not a number", val);
        if (!in_range(k, x))
            return fail(ld, line, k->section, k->name, "%g out of range: %s", x,
                        range_text(k, rb, sizeof(rb)));
        ld->v->motor.efficiency = x;
        ld->v->motor.use_map = 0;
        /* "no torque limit beyond the current limit" (the profile contract) */
        memset(&ld->v->motor.torque_max, 0, sizeof(ld->v->motor.torque_max));
        memset(&ld->v->motor.eff_map, 0, sizeof(ld->v->motor.eff_map));
        ld->v->motor.max_speed_rpm = 0.0;
        return 0;
    case K_ACC: {
        double pair[2];
        struct key kk = *k;
        int n;
        kk.min = 0;
        kk.max = 1e6;
        n = parse_list(ld, line, &kk, val, pair, 2);
        if (n < 0)
            return 1;
        if (n == 2 && pair[1] > 100.0)
            return fail(ld, line, k->section, k->name, "usage %g %% is above 100 %%", pair[1]);
        ld->acc_w[k->off] = pair[0];
        ld->acc_use[k->off] = n == 2 ? pair[1] / 100.0 : 1.0;
        return 0;
    }
    case K_LIST: {
        double *arr;
        int *count, cap, n;
        double tmp[EV_TABLE1_MAX > EV_TABLE2_MAX ? EV_TABLE1_MAX : EV_TABLE2_MAX];
        list_target(ld, (int)k->off, &arr, &count, &cap);
        n = parse_list(ld, line, k, val, tmp, cap);
        if (n < 0)
            return 1;
        memcpy(arr, tmp, sizeof(double) * (size_t)n);
        if (k->off == 1) {
            if (n != ld->v->motor.torque_max.n)
                return fail(ld, line, k->section, k->name, "%d values for %d speeds", n,
                            ld->v->motor.torque_max.n);
        } else {
            *count = n;
        }
        if (k->off == 2 || k->off == 3) {
            ld->eff_rows = 0;
            ld->eff_axes_layer = ld->layer;
            ld->v->motor.use_map = 1;
        }
        if (k->off == 5 || k->off == 6) {
            ld->vmap_rows = 0;
            ld->vmap_axes_layer = ld->layer;
        }
        return 0;
    }
    case K_ROW: {
        struct ev_table2 *m = k->off == 4 ? &ld->v->motor.eff_map : &ld->v->pack.vmap;
        int *rows = k->off == 4 ? &ld->eff_rows : &ld->vmap_rows;
        double tmp[EV_TABLE2_MAX];
        int n;
        if (m->nx <= 0 || m->ny <= 0 ||
            (k->off == 4 ? ld->eff_axes_layer : ld->vmap_axes_layer) != ld->layer)
            return fail(ld, line, k->section, k->name, "row before both axes of the map");
        if (*rows >= m->ny)
            return fail(ld, line, k->section, k->name, "more rows than the %d of the map", m->ny);
        n = parse_list(ld, line, k, val, tmp, EV_TABLE2_MAX);
        if (n < 0)
            return 1;
        if (n != m->nx)
            return fail(ld, line, k->section, k->name, "row %d has %d values for %d columns",
                        *rows + 1, n, m->nx);
        memcpy(m->z[*rows], tmp, sizeof(double) * (size_t)n);
        (*rows)++;
        return 0;
    }
    case K_PRESET:
    case K_MOTORMAP:
    case K_PACK:
        return 0;
    }
    return 0;
}

/* First pass: the keys that pull in another file must act before the file's own keys. */
static int scan(void *ctx, int line, const char *section, const char *name, const char *val)
{
    struct loader *ld = ctx;
    char *dst = NULL;
    int *dl = NULL;

    if (strcmp(section, "vehicle") == 0 && strcmp(name, "preset") == 0) {
        dst = ld->preset;
        dl = &ld->preset_line;
    } else if (strcmp(section, "motor") == 0 && strcmp(name, "map") == 0) {
        dst = ld->map;
        dl = &ld->map_line;
    } else if (strcmp(section, "battery") == 0 && strcmp(name, "pack") == 0) {
        dst = ld->pack;
        dl = &ld->pack_line;
    }
    if (!dst)
        return 0;
    if (strlen(val) >= 256 || !*val)
        return fail(ld, line, section, name, "needs a preset name or a file path");
    strcpy(dst, val);
    *dl = line;
    return 0;
}

/* Profiles and their map and pack files are small: 16 MiB is plenty. */
static int read_file(const char *path, char **text, size_t *len)
{
    *text = fileio_read(path, 16u << 20, len);
    return *text ? 0 : -1;
}

static int load_text(struct loader *ld, const char *text, size_t len, const char *name,
                     const char *dir);

/* Loads a referenced preset or file (kind selects the preset table) as part of the current
 * layer. line is the referencing line, for messages. */
static int load_ref(struct loader *ld, enum preset_kind kind, const char *ref, int line,
                    const char *section, const char *key)
{
    const struct embedded_file *e = preset_find(kind, ref);
    char path[1024], names[512];
    char *text = NULL;
    size_t len = 0;
    int rc;

    if (ld->depth >= MAX_DEPTH)
        return fail(ld, line, section, key, "presets nested too deep");
    if (kind == PRESET_MOTOR) {
        memset(&ld->v->motor.torque_max, 0, sizeof(ld->v->motor.torque_max));
        memset(&ld->v->motor.eff_map, 0, sizeof(ld->v->motor.eff_map));
        ld->v->motor.max_speed_rpm = 0.0;
        ld->v->motor.use_map = 1;
    } else if (kind == PRESET_PACK) {
        /* A new pack replaces the old one's cells and coefficients entirely; only how it is
         * used (initial SOC, temperature) carries over. */
        static const char *cell_keys[] = {"name", "chemistry", "series", "parallel",
                                          "cell_voltage_v", "cell_capacity_ah",
                                          "cell_resistance_ohm", "peukert_k", "alpha", "beta",
                                          "gamma", "cr0_pct", "specific_energy_wh_kg",
                                          "capacity_factor"};
        struct ev_pack *pk = &ld->v->pack;
        double soc0 = pk->initial_soc_pct, temp = pk->temperature_c;
        memset(pk, 0, sizeof(*pk));
        pk->series = pk->parallel = 1;
        pk->peukert_k = pk->gamma = 1.0;
        pk->cr0_pct = 100.0;
        pk->capacity_factor = 1.0;
        pk->initial_soc_pct = soc0;
        pk->temperature_c = temp;
        for (size_t i = 0; i < sizeof(cell_keys) / sizeof(cell_keys[0]); i++) {
            int idx = key_index("battery", cell_keys[i]);
            if (idx >= 0)
                ld->given[idx] = 0;
        }
    }
    if (e)
        return load_text(ld, e->data, e->len, e->name, NULL);
    /* A path: as given, else relative to the referencing file's directory. */
    snprintf(path, sizeof(path), "%s", ref);
    if (read_file(path, &text, &len) != 0 && ld->dir && ref[0] != '/') {
        snprintf(path, sizeof(path), "%s/%s", ld->dir, ref);
        if (read_file(path, &text, &len) != 0)
            text = NULL;
    }
    if (!text) {
        preset_list(kind, names, sizeof(names));
        return fail(ld, line, section, key, "'%s' is neither a preset (%s) nor a readable file",
                    ref, names);
    }
    {
        char dirbuf[1024], *slash;
        snprintf(dirbuf, sizeof(dirbuf), "%s", path);
        slash = strrchr(dirbuf, '/');
        if (slash)
            *slash = '\0';
        else
            strcpy(dirbuf, ".");
        rc = load_text(ld, text, len, path, dirbuf);
    }
    free(text);
    return rc;
}

static int load_text(struct loader *ld, const char *text, size_t len, const char *name,
                     const char *dir)
{
    const char *saved_file = ld->file, *saved_dir = ld->dir;
    char preset[256], map[256], pack[256];
    int pl, ml, kl, bad = 0, rc;

    ld->file = name;
    ld->dir = dir;
    ld->depth++;
    ld->preset[0] = ld->map[0] = ld->pack[0] = '\0';
    rc = ini_parse(text, len, scan, ld, &bad);
    if (rc == -1)
        syntax_fail(ld, bad);
    if (rc != 0)
        goto out;
    strcpy(preset, ld->preset);
    strcpy(map, ld->map);
    strcpy(pack, ld->pack);
    pl = ld->preset_line;
    ml = ld->map_line;
    kl = ld->pack_line;
    {
        /* the references, in layer order: base vehicle, then motor map, then pack */
        const struct {
            enum preset_kind kind;
            const char *ref;
            int line;
            const char *section, *key;
        } refs[] = {{PRESET_VEHICLE, preset, pl, "vehicle", "preset"},
                    {PRESET_MOTOR, map, ml, "motor", "map"},
                    {PRESET_PACK, pack, kl, "battery", "pack"}};
        for (size_t i = 0; i < sizeof(refs) / sizeof(refs[0]); i++) {
            if (refs[i].ref[0] &&
                load_ref(ld, refs[i].kind, refs[i].ref, refs[i].line, refs[i].section,
                         refs[i].key) != 0) {
                rc = 1;
                goto out;
            }
            ld->file = name; /* the nested load moved them */
            ld->dir = dir;
        }
    }
    ld->layer = ++ld->counter; /* this file's keys override everything it pulled in */
    if (map[0])
        ld->given[key_index("motor", "map")] = ld->layer;
    if (pack[0])
        ld->given[key_index("battery", "pack")] = ld->layer;
    rc = ini_parse(text, len, apply, ld, &bad);
    if (rc == -1)
        syntax_fail(ld, bad);
out:
    ld->file = saved_file;
    ld->dir = saved_dir;
    ld->depth--;
    return rc != 0 || ld->err[0] ? 1 : 0;
}

/* [roadload]: each coefficient in N units or in the EPA's lbf units, whichever came later;
 * all three are needed once any is given. */
static int road_load(struct loader *ld)
{
    static const char *si[3] = {"a_n", "b_n_per_mps", "c_n_per_mps2"};
    static const char *lbf[3] = {"a_lbf", "b_lbf_per_mph", "c_lbf_per_mph2"};
    struct ev_roadload *rl = &ld->v->roadload;
    double conv[3], *dst[3] = {&rl->a_n, &rl->b_n_per_mps, &rl->c_n_per_mps2};
    int any = 0;

    for (int i = 0; i < 3; i++)
        any |= given(ld, "roadload", si[i]) || given(ld, "roadload", lbf[i]);
    rl->enabled = any;
    if (!any)
        return 0;
    ev_roadload_from_lbf(ld->rl_lbf[0], ld->rl_lbf[1], ld->rl_lbf[2], &conv[0], &conv[1], &conv[2]);
    for (int i = 0; i < 3; i++) {
        int ls = given(ld, "roadload", si[i]), ll = given(ld, "roadload", lbf[i]);
        if (!ls && !ll)
            return fail(ld, 0, "roadload", si[i],
                        "missing (the road load F = a + b v + c v^2 needs all three; or %s)",
                        lbf[i]);
        if (ll > ls)
            *dst[i] = conv[i];
    }
    return 0;
}

/* [battery] usable_kwh with nominal_v: the pack as one string of that voltage whose capacity
 * holds the usable energy (the SOC counts against it), unless a later layer named cells. */
static int pack_by_energy(struct loader *ld)
{
    static const char *cells[] = {"pack", "series", "parallel", "cell_voltage_v", "cell_capacity_ah"};
    struct ev_pack *p = &ld->v->pack;
    int lu = given(ld, "battery", "usable_kwh"), ln = given(ld, "battery", "nominal_v"), lc = 0;

    if (!lu && !ln)
        return 0;
    if (!lu || !ln)
        return fail(ld, 0, "battery", lu ? "nominal_v" : "usable_kwh",
                    "missing (usable_kwh and nominal_v go together)");
    for (size_t i = 0; i < sizeof(cells) / sizeof(cells[0]); i++)
        if (given(ld, "battery", cells[i]) > lc)
            lc = given(ld, "battery", cells[i]);
    if (lc > lu)
        return 0; /* the cells came later */
    p->series = 1;
    p->parallel = 1;
    p->cell_voltage_v = ld->nominal_v;
    p->cell_capacity_ah = ld->usable_kwh * 1000.0 / ld->nominal_v;
    memset(&p->vmap, 0, sizeof(p->vmap)); /* nominal voltage throughout */
    if (!given(ld, "battery", "peukert_k"))
        p->peukert_k = 1.0; /* coulomb counting unless a Peukert constant is given */
    if (!given(ld, "battery", "cell_resistance_ohm"))
        p->cell_resistance_ohm = 0.0;
    return 0;
}

/* Cross-key checks and derived values, once all layers are in. */
static int finish(struct loader *ld, const char *top)
{
    struct ev_vehicle *v = ld->v;
    const char *why;
    int lt, lc = 0, n_shift;

    ld->file = top;
#define NEED(sec, key, reason)                                                                   \
    do {                                                                                         \
        if (!given(ld, sec, key))                                                                \
            return fail(ld, 0, sec, key, "missing (%s)", reason);                                \
    } while (0)

    NEED("vehicle", "mass_unloaded_kg", "required");
    if (road_load(ld) != 0)
        return 1;
    if (!v->roadload.enabled && !given(ld, "vehicle", "frontal_area_m2") &&
        !(given(ld, "vehicle", "frontal_height_m") && given(ld, "vehicle", "frontal_width_m")))
        return fail(ld, 0, "vehicle", "frontal_area_m2",
                    "missing (give frontal_area_m2, or frontal_height_m and frontal_width_m)");
    if (given(ld, "vehicle", "frontal_height_m") && given(ld, "vehicle", "frontal_width_m") &&
        given(ld, "vehicle", "frontal_area_m2") <
            (given(ld, "vehicle", "frontal_height_m") > given(ld, "vehicle", "frontal_width_m")
                 ? given(ld, "vehicle", "frontal_height_m")
                 : given(ld, "vehicle", "frontal_width_m")))
        v->body.frontal_area_m2 = ev_frontal_area_rect_m2(ld->height_m, ld->width_m);
    if (!given(ld, "vehicle", "tire_radius_m") && !given(ld, "vehicle", "tire"))
        return fail(ld, 0, "vehicle", "tire_radius_m", "missing (give tire_radius_m or tire = 195/65R15)");
    if (v->roadload.enabled) {
        /* the coastdown polynomial replaces both models: nothing of theirs is needed */
    } else if (v->aero_model == EV_AERO_TRADITIONAL) {
        NEED("vehicle", "cd", "required with aero = traditional");
    } else {
        NEED("aero", "a_d", "required with aero = advanced");
        NEED("aero", "b_d", "required with aero = advanced");
    }
    if (v->roadload.enabled) {
        /* (as above) */
    } else if (v->rolling_model == EV_ROLLING_TRADITIONAL) {
        NEED("vehicle", "crr", "required with rolling = traditional");
    } else {
        why = "required with rolling = advanced";
        NEED("rolling", "a_rr", why);
        NEED("rolling", "b_rr", why);
        NEED("rolling", "d_rr", why);
        NEED("rolling", "alpha", why);
        NEED("rolling", "beta", why);
        NEED("vehicle", "tire_pressure_kpa", why);
    }
    NEED("drivetrain", "gear_ratios", "required");
    NEED("drivetrain", "final_drive", "required");
    n_shift = ld->n_shift;
    if (v->drivetrain.n_gears > 1) {
        if (!given(ld, "drivetrain", "shift_rpm"))
            return fail(ld, 0, "drivetrain", "shift_rpm", "missing (required with %d gears)",
                        v->drivetrain.n_gears);
        if (n_shift != v->drivetrain.n_gears - 1 && n_shift != v->drivetrain.n_gears)
            return fail(ld, 0, "drivetrain", "shift_rpm",
                        "%d values for %d gears (give one upshift speed per gear but the last)",
                        n_shift, v->drivetrain.n_gears);
        for (int g = 0; g + 1 < v->drivetrain.n_gears; g++)
            if (!(v->drivetrain.shift_rpm[g] > v->drivetrain.downshift_hysteresis_rpm))
                return fail(ld, 0, "drivetrain", "shift_rpm",
                            "shift point %d (%g rpm) must exceed the %g rpm downshift hysteresis",
                            g + 1, v->drivetrain.shift_rpm[g], v->drivetrain.downshift_hysteresis_rpm);
    }
    if (!given(ld, "motor", "map") && !given(ld, "motor", "efficiency") &&
        !given(ld, "efficiency_map", "speed_rpm"))
        return fail(ld, 0, "motor", "map", "missing (give map = NAME|FILE or efficiency = 0.9)");
    if (given(ld, "torque_curve", "speed_rpm") > given(ld, "torque_curve", "torque_nm"))
        return fail(ld, 0, "torque_curve", "torque_nm",
                    "missing after a new speed_rpm (give both axes of the curve together)");
    if (v->motor.use_map) {
        if (v->motor.eff_map.nx <= 0 || v->motor.eff_map.ny <= 0 ||
            ld->eff_rows != v->motor.eff_map.ny)
            return fail(ld, 0, "efficiency_map", "efficiency", "the motor map has %d of %d rows",
                        ld->eff_rows, v->motor.eff_map.ny);
        if (!ev_table2_valid(&v->motor.eff_map))
            return fail(ld, 0, "efficiency_map", "speed_rpm", "axes must be strictly increasing");
        if (v->motor.torque_max.n > 0 && !ev_table1_valid(&v->motor.torque_max))
            return fail(ld, 0, "torque_curve", "speed_rpm", "speeds must be strictly increasing");
    }
    NEED("motor", "current_limit_a", "required");
    if (v->motor.regen_ratio > 0.0)
        NEED("motor", "regen_current_limit_a", "required with regen_ratio above 0");
    if (pack_by_energy(ld) != 0)
        return 1;
    if (!given(ld, "battery", "pack") && !given(ld, "battery", "usable_kwh")) {
        why = "required without pack = NAME (or usable_kwh and nominal_v)";
        NEED("battery", "series", why);
        NEED("battery", "parallel", why);
        NEED("battery", "cell_voltage_v", why);
        NEED("battery", "cell_capacity_ah", why);
        NEED("battery", "cell_resistance_ohm", why);
    }
    if (v->battery_model == EV_BATTERY_PEUKERT) {
        if (!given(ld, "battery", "usable_kwh")) /* a pack by energy counts coulombs (k = 1) */
            NEED("battery", "peukert_k", "required with battery = peukert");
    } else {
        why = "required with battery = advanced";
        NEED("battery", "alpha", why);
        NEED("battery", "beta", why);
        NEED("battery", "gamma", why);
        NEED("battery", "cr0_pct", why);
    }
    if (v->pack.vmap.nx > 0) {
        if (ld->vmap_rows != v->pack.vmap.ny)
            return fail(ld, 0, "voltage_map", "cell_v", "the voltage map has %d of %d rows",
                        ld->vmap_rows, v->pack.vmap.ny);
        if (!ev_table2_valid(&v->pack.vmap))
            return fail(ld, 0, "voltage_map", "dod", "axes must be strictly increasing");
    }

    /* Pack mass: the stated mass, unless a later layer changed the pack (Eq. 40 then). */
    {
        static const char *cfg[] = {"pack", "series", "parallel", "cell_voltage_v",
                                    "cell_capacity_ah", "specific_energy_wh_kg"};
        int lp = 0, lm = given(ld, "vehicle", "battery_mass_kg");
        for (int i = 0; i < 6; i++) {
            int l = given(ld, "battery", cfg[i]);
            if (l > lp)
                lp = l;
        }
        if (!lm && !(v->pack.specific_energy_wh_kg > 0.0))
            return fail(ld, 0, "vehicle", "battery_mass_kg",
                        "missing (or give [battery] specific_energy_wh_kg for Eq. 40)");
        /* A stated mass stands unless the pack changed later and Eq. 40 can say by how much. */
        if (!lm || (lm < lp && v->pack.specific_energy_wh_kg > 0.0)) {
            v->body.battery_mass_kg =
                ev_pack_mass_kg(ev_pack_energy_kwh(&v->pack), v->pack.specific_energy_wh_kg);
        }
    }
    /* Payload from the GVWR margin when that was the later choice (Eq. 34). */
    if (given(ld, "vehicle", "payload_pct_gvwr") > given(ld, "vehicle", "payload_kg")) {
        if (!(v->body.gvwr_kg > 0.0))
            return fail(ld, 0, "vehicle", "gvwr_kg", "missing (required by payload_pct_gvwr)");
        v->body.payload_kg = 0.0;
        v->body.payload_kg = ev_payload_from_gvwr_kg(v, ld->payload_pct / 100.0);
    }
    /* Air density from temperature and pressure when those came later. */
    if (given(ld, "environment", "air_temperature_c") || given(ld, "environment", "pressure_kpa")) {
        int lt2 = given(ld, "environment", "air_temperature_c"),
            lp2 = given(ld, "environment", "pressure_kpa");
        if (!lt2 || !lp2)
            return fail(ld, 0, "environment", lt2 ? "pressure_kpa" : "air_temperature_c",
                        "missing (air_temperature_c and pressure_kpa go together)");
        if ((lt2 < lp2 ? lt2 : lp2) >= given(ld, "environment", "air_density_kg_m3"))
            v->env.air_density_kg_m3 = ev_air_density_kg_m3(ld->air_t_c, ld->air_p_kpa);
    }
    /* The road-load coefficients hold for the profile's air (a drive's own density scales c)
     * and for its mass unless [roadload] mass_kg names the test mass (more mass scales a). */
    v->roadload.rho_ref_kg_m3 = v->env.air_density_kg_m3;
    if (!given(ld, "roadload", "mass_kg"))
        v->roadload.mass_ref_kg = ev_vehicle_mass_kg(v);
    /* Accessories: the total, or the components when they were given later (Eq. 43). */
    lt = given(ld, "accessories", "total_w");
    for (int i = 0; i < NKEYS; i++)
        if (keys[i].type == K_ACC && ld->given[i] > lc)
            lc = ld->given[i];
    if (lc > lt) {
        struct ev_accessory list[NACC];
        for (int i = 0; i < NACC; i++) {
            list[i].power_w = ld->acc_w[i];
            list[i].usage_frac = ld->acc_use[i];
        }
        v->accessory_w = ev_accessory_power_w(list, NACC);
    }
    v->accessory_w += v->accessory_extra_w; /* a load beyond the accessories, always drawn */
    if (!v->name[0])
        snprintf(v->name, sizeof(v->name), "%s", top);
    return 0;
#undef NEED
}

static int load_all(struct ev_vehicle *v, const char *text, size_t len, const char *name,
                    const char *dir, const char *const *sets, int n_sets, char *err, size_t errlen)
{
    struct loader *ld = calloc(1, sizeof(*ld));
    int rc;

    if (!ld) {
        snprintf(err, errlen, "%s: out of memory", name);
        return -1;
    }
    ev_vehicle_defaults(v);
    ld->v = v;
    ld->file = name;
    rc = load_text(ld, text, len, name, dir);
    for (int i = 0; rc == 0 && i < n_sets; i++) {
        const char *s = sets[i], *dot = strchr(s, '.'), *eq = strchr(s, '=');
        char section[64], key[64];
        ld->layer = ++ld->counter;
        ld->file = "--set";
        if (!dot || !eq || dot > eq || (size_t)(dot - s) >= sizeof(section) ||
            (size_t)(eq - dot - 1) >= sizeof(key)) {
            snprintf(ld->err, sizeof(ld->err), "--set '%s': expected section.key=value", s);
            rc = 1;
            break;
        }
        memcpy(section, s, (size_t)(dot - s));
        section[dot - s] = '\0';
        memcpy(key, dot + 1, (size_t)(eq - dot - 1));
        key[eq - dot - 1] = '\0';
        if ((strcmp(section, "motor") == 0 && strcmp(key, "map") == 0) ||
            (strcmp(section, "battery") == 0 && strcmp(key, "pack") == 0) ||
            (strcmp(section, "vehicle") == 0 && strcmp(key, "preset") == 0)) {
            enum preset_kind kind = key[0] == 'm' ? PRESET_MOTOR : key[0] == 'p' && key[1] == 'a'
                                                                  ? PRESET_PACK
                                                                  : PRESET_VEHICLE;
            rc = load_ref(ld, kind, eq + 1, 0, section, key);
            if (rc == 0)
                ld->given[key_index(section, key) >= 0 ? key_index(section, key) : 0] = ld->layer;
        } else {
            rc = apply(ld, 0, section, key, eq + 1);
            if (ld->err[0]) {
                /* "--set: [vehicle] cd: why" -> "--set vehicle.cd=abc: cd: why" */
                char tmp[sizeof(ld->err)];
                const char *why = strstr(ld->err, "] ");
                int w = snprintf(tmp, sizeof(tmp), "--set %.200s: %.300s", s,
                                 why ? why + 2 : ld->err);
                if (w > 0)
                    memcpy(ld->err, tmp, sizeof(tmp));
            }
        }
    }
    if (rc == 0 && !ld->err[0])
        rc = finish(ld, name);
    if (rc != 0 || ld->err[0]) {
        snprintf(err, errlen, "%s", ld->err[0] ? ld->err : "invalid profile");
        free(ld);
        return -1;
    }
    free(ld);
    return 0;
}

int profile_load_text(struct ev_vehicle *v, const char *text, const char *name,
                      const char *const *sets, int n_sets, char *err, size_t len)
{
    return load_all(v, text, strlen(text), name, NULL, sets, n_sets, err, len);
}

int profile_load(struct ev_vehicle *v, const char *spec, const char *const *sets, int n_sets,
                 char *err, size_t len)
{
    const struct embedded_file *e = preset_find(PRESET_VEHICLE, spec);
    char *text, dirbuf[1024], *slash, names[256];
    size_t n;
    int rc;

    if (e && !strchr(spec, '/'))
        return load_all(v, e->data, e->len, e->name, NULL, sets, n_sets, err, len);
    if (read_file(spec, &text, &n) != 0) {
        preset_list(PRESET_VEHICLE, names, sizeof(names));
        snprintf(err, len, "%s: %s (and no such preset: %s)", spec, strerror(errno), names);
        return -1;
    }
    snprintf(dirbuf, sizeof(dirbuf), "%s", spec);
    slash = strrchr(dirbuf, '/');
    if (slash)
        *slash = '\0';
    else
        strcpy(dirbuf, ".");
    rc = load_all(v, text, n, spec, dirbuf, sets, n_sets, err, len);
    free(text);
    return rc;
}

char *profile_sets_join(const char *const *sets, int n)
{
    size_t len = 1;
    char *out, *p;
    if (n <= 0)
        return NULL;
    for (int i = 0; i < n; i++)
        len += strlen(sets[i]) + 1;
    out = p = malloc(len);
    if (!out)
        return NULL;
    for (int i = 0; i < n; i++) {
        size_t k = strlen(sets[i]);
        memcpy(p, sets[i], k);
        p += k;
        *p++ = i + 1 < n ? '\n' : '\0';
    }
    return out;
}

int profile_sets_split(const char *text, char **buf, const char **sets, int max)
{
    int n = 0;
    *buf = NULL;
    if (!text || !*text || !(*buf = strdup(text)))
        return 0;
    for (char *line = *buf, *nl; line && n < max; line = nl) {
        nl = strchr(line, '\n');
        if (nl)
            *nl++ = '\0';
        if (*line)
            sets[n++] = line;
    }
    return n;
}
