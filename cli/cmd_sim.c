/* cmd_sim: `evtelem sim`, the thesis's route simulation and performance runs (ch. 4, ch. 5). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "battery.h"
#include "commands.h"
#include "drive.h"
#include "grade.h"
#include "opts.h"
#include "output.h"
#include "perf.h"
#include "presets.h"
#include "profile.h"
#include "report.h"
#include "route.h"
#include "sim.h"
#include "units.h"

#define MAX_SETS 256

struct sim_args {
    const char *vehicle, *cycle, *route, *timeseries, *report;
    int64_t cycles;       /* 0: not given */
    double soc_limit_pct; /* below 0: not given */
    struct opt_list sets;
    int json;
};

static void vehicles(char *buf, size_t len)
{
    if (len > 1) {
        preset_list(PRESET_VEHICLE, buf, len - 1);
        strcat(buf, ".");
    }
}

static void cycles(char *buf, size_t len)
{
    if (len > 1) {
        preset_list(PRESET_CYCLE, buf, len - 1);
        strcat(buf, ".");
    }
}

#define A struct sim_args
static const struct opt opts[] = {
    {"vehicle", 0, OPT_STR(A, vehicle), "PRESET|FILE",
     "A vehicle preset or a profile INI file; see docs/profile.md for every key. Presets:",
     .more = vehicles},
    {"cycle", 0, OPT_STR(A, cycle), "NAME", "A standard cycle:", .more = cycles},
    {"route", 0, OPT_PATH(A, route), "FILE",
     "A route file: speed [mph] in column 1, elevation [m] in column 2, 1 Hz; commas, tabs or "
     "spaces; an optional header row. Further columns are ignored. Or a drive table (a CSV "
     "whose header names t_s and speed_mps, speed_kmh or speed_mph, and elevation_m: see "
     "evtelem residual --help), resampled to 1 Hz. The elevation becomes a grade as in every "
     "command (the least-squares slope over 150 m of travel); a warning counts the steps that "
     "still hit the 35 % grade clamp."},
    {"cycles", 0, OPT_INT(A, cycles), "N", "Run the route N times, stopping early at 10 % SOC.",
     .min = 1, .max = 100000, .def = "1"},
    {"soc-limit", 0, OPT_NUM(A, soc_limit_pct), "PCT",
     "Repeat the route until the SOC falls to PCT: the vehicle's range.", .lo = 0, .hi = 100,
     .flags = OPTF_BELOW, .unit = "%"},
    {"set", 0, OPT_LIST(A, sets), "SECTION.KEY=VALUE",
     "Override one profile key after the profile is read, e.g. --set vehicle.passengers=1 or "
     "--set battery.temperature_c=0. May be repeated.", .max = MAX_SETS},
    {"timeseries", 0, OPT_PATH(A, timeseries), "FILE.csv",
     "Write every step's variables (speed, forces, motor, battery, losses) to FILE."},
    {"report", 0, OPT_PATH(A, report), "FILE.html",
     "Write one self-contained HTML report (every script and datum inline; it opens offline): "
     "the Route Simulation and Vehicle Performance Results and the thesis's 22 plots (ch. 5 "
     "section 3.9), each an element with data-plot = its name: velocity_distance, soc_time, "
     "soc_distance, energy_time, energy_distance, power_time, power_distance, elevation_time, "
     "elevation_distance, pack_voltage_time, pack_current_time, motor_efficiency_time, "
     "motor_torque_time, motor_rpm_time, torque_speed, losses_time, total_loss_time, "
     "losses_pie, gear_time, acceleration, velocity_elevation and compare (the route file's "
     "comparison columns against the simulation when it has them, else the route's speed "
     "against the one achieved)."},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "Print one JSON object: {\"route\": {range_mi, cycles_complete, ending_soc_pct, "
     "energy_kwh, accessory_kwh, charge_time_h, wh_per_mi, ...}, \"performance\": "
     "{top_speed_mph, t_0_30_s, t_0_50_s, t_30_40_s, t_0_70_s, max_grade_pct, "
     "t_0_30_grade4_s, t_0_30_grade6_s}}; null where a speed is never reached."},
};
#undef A

const struct opt_cmd cmd_sim_opts = {
    "sim", opts, OPT_N(opts),
"NAME\n"
"    evtelem sim - simulate an electric vehicle over a drive cycle or a route\n"
"\n"
"SYNOPSIS\n"
"    evtelem sim --vehicle PRESET|FILE (--cycle NAME | --route FILE)\n"
"                [--cycles N | --soc-limit PCT] [--set SECTION.KEY=VALUE]...\n"
"                [--timeseries FILE.csv] [--report FILE.html] [--json]\n"
"\n"
"DESCRIPTION\n"
"    Runs the drive-cycle model of \"Advances in Electric Drive Vehicle Modeling\" (ch. 4):\n"
"    Newton's second law at 1 s steps with road-load forces, gearbox, motor map, battery\n"
"    current and SOC (Peukert or the temperature-extended model of ch. 3), current and\n"
"    torque limits, regenerative braking and accessories; then the acceleration, top speed\n"
"    and grade performance runs at 90 % SOC. Prints the route results and vehicle\n"
"    performance as the thesis's tool does (ch. 5 Figure 14).\n"
"\n",
"EXIT STATUS\n"
"    0 on success, 1 when the vehicle or route cannot be loaded or simulated,\n"
"    2 for a usage error.\n"
"\n"
"EXAMPLES\n"
"    evtelem sim --vehicle vw-beetle --cycle udds\n"
"    evtelem sim --vehicle gmc-jimmy --cycle nycc --soc-limit 20 --json\n"
"    evtelem sim --vehicle my-car.ini --route drive.csv --timeseries steps.csv\n",
    NULL};

struct ts_ctx {
    FILE *f;
    const struct route_data *route;
    long step;
    int failed;
};

static void ts_header(FILE *f)
{
    fputs("t_s,cycle,speed_target_mph,speed_mph,distance_mi,elevation_m,grade_pct,gear,"
          "f_grade_n,f_aero_n,f_rolling_n,f_accel_n,f_total_n,p_wheel_kw,motor_rpm,"
          "motor_torque_nm,motor_efficiency,p_motor_out_kw,p_motor_in_kw,p_accessory_kw,"
          "p_batt_kw,v_batt_v,i_batt_a,soc_pct,energy_kwh,accessory_kwh,loss_transmission_kw,"
          "loss_motor_kw,loss_battery_kw,friction_brake_kw,limited\n",
          f);
}

static void ts_step(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct ts_ctx *c = ctx;
    size_t idx = (size_t)(c->step % (long)(c->route->n - 1)) + 1;

    c->step++;
    if (fprintf(c->f,
                "%.0f,%d,%.3f,%.3f,%.5f,%.2f,%.3f,%d,%.2f,%.2f,%.2f,%.2f,%.2f,%.4f,%.1f,%.3f,"
                "%.4f,%.4f,%.4f,%.4f,%.4f,%.2f,%.3f,%.4f,%.6f,%.6f,%.4f,%.4f,%.4f,%.4f,%d\n",
                s->t_s, cycle + 1, o->v_target_mps / EV_MPH_TO_MPS, o->v_mps / EV_MPH_TO_MPS,
                s->dist_m / EV_MI_TO_M, c->route->elevation_m[idx], 100.0 * tan(o->theta_rad),
                o->gear + 1, o->f_grade_n, o->f_aero_n, o->f_rolling_n, o->f_accel_n,
                o->f_total_n, o->p_wheel_w / 1000.0, o->motor_speed_rpm, o->motor_torque_nm,
                o->motor_efficiency, o->p_motor_out_w / 1000.0, o->p_motor_in_w / 1000.0,
                o->p_accessory_w / 1000.0, o->p_batt_w / 1000.0, o->v_batt_v, o->i_batt_a,
                o->soc * 100.0, s->energy_kwh, s->accessory_kwh, o->loss_transmission_w / 1000.0,
                o->loss_motor_w / 1000.0, o->loss_battery_w / 1000.0,
                o->p_friction_brake_w / 1000.0, o->limited) < 0)
        c->failed = 1;
}

/* --report beside --timeseries: every step goes to each that is on. */
struct step_fan {
    struct ts_ctx *ts;
    struct report_sim *rs;
};

static void fan_step(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct step_fan *f = ctx;
    if (f->ts->f)
        ts_step(f->ts, cycle, s, o);
    if (f->rs)
        report_sim_step(f->rs, cycle, s, o);
}

/* Writes the --report file after the run; 0 or -1 (the message printed). */
static int sim_report(struct report_sim *rs, const char *path, const char *route_name,
                      const struct ev_sim_result *res, const struct ev_perf_result *perf)
{
    char err[1200];
    if (report_sim_finish(rs, route_name, res, perf, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem sim: --report %s: %s\n", path, err);
        return -1;
    }
    return 0;
}

static const char *stop_text(enum ev_stop_reason r)
{
    switch (r) {
    case EV_STOPPED_CYCLES_DONE:
        return "cycles_done";
    case EV_STOPPED_SOC_FLOOR:
        return "soc_floor";
    case EV_STOPPED_SOC_LIMIT:
        return "soc_limit";
    case EV_STOPPED_NO_DISCHARGE:
        return "no_discharge";
    case EV_STOPPED_MAX_CYCLES:
        return "max_cycles";
    }
    return "?";
}

static void print_json(const struct ev_vehicle *v, const char *route_name,
                       const struct ev_sim_result *r, const struct ev_perf_result *p)
{
    FILE *f = stdout;

    fputs("{\"route\": {\"range_mi\": ", f);
    out_json_num(f, r->range_mi);
    fputs(", \"cycles_complete\": ", f);
    out_json_num(f, r->cycles_complete);
    fputs(", \"ending_soc_pct\": ", f);
    out_json_num(f, r->ending_soc_pct);
    fputs(", \"energy_kwh\": ", f);
    out_json_num(f, r->energy_kwh);
    fputs(", \"accessory_kwh\": ", f);
    out_json_num(f, r->accessory_kwh);
    fputs(", \"charge_time_h\": ", f);
    out_json_num(f, r->charge_time_h);
    fputs(", \"wh_per_mi\": ", f);
    out_json_num(f, r->wh_per_mi);
    fputs(", \"regen_kwh\": ", f);
    out_json_num(f, r->regen_kwh);
    fputs(", \"duration_s\": ", f);
    out_json_num(f, r->duration_s);
    fputs(", \"route_distance_mi\": ", f);
    out_json_num(f, r->route_distance_mi);
    fputs(", \"final_voltage_v\": ", f);
    out_json_num(f, r->final_voltage_v);
    fputs(", \"mean_current_a\": ", f);
    out_json_num(f, r->mean_current_a);
    fprintf(f, ", \"limited_steps\": %ld, \"stop_reason\": \"%s\", \"name\": ", r->limited_steps,
            stop_text(r->reason));
    out_json_str(f, route_name);
    fputs("}, \"performance\": {\"top_speed_mph\": ", f);
    out_json_num(f, p->top_speed_mph);
    fputs(", \"t_0_30_s\": ", f);
    out_json_num(f, p->t_0_30_s);
    fputs(", \"t_0_50_s\": ", f);
    out_json_num(f, p->t_0_50_s);
    fputs(", \"t_30_40_s\": ", f);
    out_json_num(f, p->t_30_40_s);
    fputs(", \"t_0_70_s\": ", f);
    out_json_num(f, p->t_0_70_s);
    fputs(", \"max_grade_pct\": ", f);
    out_json_num(f, p->max_grade_pct);
    fputs(", \"t_0_30_grade4_s\": ", f);
    out_json_num(f, p->t_0_30_grade4_s);
    fputs(", \"t_0_30_grade6_s\": ", f);
    out_json_num(f, p->t_0_30_grade6_s);
    fputs("}, \"vehicle\": {\"name\": ", f);
    out_json_str(f, v->name);
    fputs(", \"mass_kg\": ", f);
    out_json_num(f, ev_vehicle_mass_kg(v));
    fputs(", \"pack_energy_kwh\": ", f);
    out_json_num(f, ev_pack_energy_kwh(&v->pack));
    fputs("}}\n", f);
}

static void print_text(const struct ev_vehicle *v, const char *route_name,
                       const struct ev_sim_result *r, const struct ev_perf_result *p)
{
    FILE *f = stdout;
    static const char *aero[] = {"traditional", "advanced"}, *batt[] = {"peukert", "advanced"};

    fprintf(f, "%s on %s\n", v->name, route_name);
    fprintf(f, "  mass %.0f kg, pack %dS%dP %.1f V %.1f kWh, models: ", ev_vehicle_mass_kg(v),
            v->pack.series, v->pack.parallel, ev_pack_voltage_v(&v->pack),
            ev_pack_energy_kwh(&v->pack));
    if (v->roadload.enabled)
        fprintf(f, "road load %.4g + %.4g v + %.4g v^2 N", v->roadload.a_n,
                v->roadload.b_n_per_mps, v->roadload.c_n_per_mps2);
    else
        fprintf(f, "aero %s, rolling %s", aero[v->aero_model], aero[v->rolling_model]);
    fprintf(f, ", battery %s\n\n", batt[v->battery_model]);
    fputs("Route Simulation Results\n", f);
    out_text_row(f, "Range [miles]", r->range_mi, 1);
    out_text_row(f, "Cycles Complete", r->cycles_complete, 2);
    out_text_row(f, "Ending SOC [%]", r->ending_soc_pct, 1);
    out_text_row(f, "Total Energy Usage [kWh]", r->energy_kwh, 2);
    out_text_row(f, "Total Accessory Usage [kWh]", r->accessory_kwh, 2);
    out_text_row(f, "Charge Time [hours]", r->charge_time_h, 1);
    out_text_row(f, "Distance Energy Density [Watt.Hrs / Mi]", r->wh_per_mi, 0);
    fputs("\nVehicle Performance Results\n", f);
    out_text_row(f, "Top Speed [mph]", p->top_speed_mph, 1);
    out_text_row(f, "0 - 30 mph [secs]", p->t_0_30_s, 1);
    out_text_row(f, "0 - 50 mph [secs]", p->t_0_50_s, 1);
    out_text_row(f, "30 - 40 mph [secs]", p->t_30_40_s, 1);
    out_text_row(f, "0 - 70 mph [secs]", p->t_0_70_s, 1);
    out_text_row(f, "Maximum Grade [%]", p->max_grade_pct, 1);
    out_text_row(f, "4% Grade (0-30 mph) [secs]", p->t_0_30_grade4_s, 1);
    out_text_row(f, "6% Grade (0-30 mph) [secs]", p->t_0_30_grade6_s, 1);
    if (r->limited_steps > 0)
        fprintf(f, "\nnote: %ld of %ld steps could not follow the route's speed (current, torque "
                   "or power limit); the route asked for %.2f mi\n",
                r->limited_steps, r->steps, r->route_distance_mi);
    if (r->reason == EV_STOPPED_NO_DISCHARGE)
        fputs("note: the SOC did not fall over a whole cycle: the range is unbounded\n", f);
    else if (r->reason == EV_STOPPED_MAX_CYCLES)
        fputs("note: stopped at the 10000-cycle safety bound\n", f);
}

/* The road every command drives (model/grade.h), with a warning when its grade still hits
 * the model's clamp. */
static int condition_grade(struct route_data *r)
{
    size_t raw;
    long k = route_condition_grade(r, &raw);
    if (k < 0) {
        fputs("evtelem sim: out of memory\n", stderr);
        return -1;
    }
    if (k > 0)
        fprintf(stderr, "evtelem sim: warning: %s: %ld of %zu steps hit the 35 %% grade clamp "
                        "after the elevation was smoothed over %.0f m of travel (%zu before): "
                        "the elevation does not fit the distance\n",
                r->name, k, r->n - 1, EV_GRADE_WINDOW_M, raw);
    return 0;
}

int cmd_sim(int argc, char **argv)
{
    struct sim_args a = {.soc_limit_pct = -1.0};
    const char *vehicle, *cycle, *route_file, *ts_file, *report_file;
    struct report_sim *rs = NULL;
    struct step_fan fan;
    const char **sets = a.sets.v;
    int n_sets, json, rc, first, have_cycles, have_soc;
    struct ev_sim_opts so = {EV_STOP_CYCLES, 1, 0.0, 10000};
    struct ev_vehicle *veh = NULL;
    struct route_data route;
    struct ev_route er;
    struct ev_sim_result res;
    struct ev_perf_result perf;
    struct ts_ctx ts = {0};
    char err[640];

    memset(&route, 0, sizeof(route));
    if ((rc = opts_parse(&cmd_sim_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    rc = 1;
    vehicle = a.vehicle;
    cycle = a.cycle;
    route_file = a.route;
    ts_file = a.timeseries;
    report_file = a.report;
    n_sets = a.sets.n;
    json = a.json;
    have_cycles = a.cycles > 0;
    have_soc = a.soc_limit_pct >= 0.0;
    if (have_cycles) {
        so.rule = EV_STOP_CYCLES;
        so.cycles = (int)a.cycles;
    }
    if (have_soc) {
        so.rule = EV_STOP_SOC;
        so.soc_limit_pct = a.soc_limit_pct;
    }
    if (first < argc) {
        fprintf(stderr, "evtelem sim: unexpected argument '%s'\nTry 'evtelem sim --help'.\n",
                argv[first]);
        return 2;
    }
    if (!vehicle || (!cycle == !route_file) || (have_cycles && have_soc)) {
        fprintf(stderr, "evtelem sim: %s\nTry 'evtelem sim --help'.\n",
                !vehicle ? "--vehicle is required"
                : (have_cycles && have_soc) ? "give --cycles or --soc-limit, not both"
                                            : "give exactly one of --cycle and --route");
        return 2;
    }

    veh = malloc(sizeof(*veh));
    if (!veh) {
        fputs("evtelem sim: out of memory\n", stderr);
        return 1;
    }
    if (profile_load(veh, vehicle, sets, n_sets, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem sim: %s\n", err);
        goto out;
    }
    if (so.rule == EV_STOP_SOC && so.soc_limit_pct >= veh->pack.initial_soc_pct) {
        fprintf(stderr, "evtelem sim: --soc-limit %g is not below the initial SOC (%g %%)\n",
                so.soc_limit_pct, veh->pack.initial_soc_pct);
        goto out;
    }
    if ((cycle ? route_load_cycle(cycle, &route, err, sizeof(err))
               : drive_load_route(route_file, &route, err, sizeof(err))) != 0) {
        fprintf(stderr, "evtelem sim: %s\n", err);
        goto out;
    }
    if (condition_grade(&route) != 0)
        goto out;
    er.speed_mps = route.speed_mps;
    er.elevation_m = route.elevation_m;
    er.n = route.n;
    er.dt_s = 1.0;
    if (ts_file) {
        ts.f = fopen(ts_file, "w");
        if (!ts.f) {
            fprintf(stderr, "evtelem sim: %s: %s\n", ts_file, strerror(errno));
            goto out;
        }
        ts.route = &route;
        ts_header(ts.f);
    }
    if (report_file && !(rs = report_sim_begin(report_file, veh, &route, err, sizeof(err)))) {
        fprintf(stderr, "evtelem sim: --report %s: %s\n", report_file, err);
        goto out;
    }
    fan.ts = &ts;
    fan.rs = rs;
    if (ev_sim_route(veh, &er, &so, ts.f || rs ? fan_step : NULL, &fan, &res) != 0 ||
        ev_performance(veh, &perf) != 0) {
        fprintf(stderr, "evtelem sim: %s: the vehicle cannot be simulated (mass, pack or tire "
                        "not positive)\n", vehicle);
        goto out;
    }
    if (ts.f) {
        int bad = ts.failed || ferror(ts.f);
        if (fclose(ts.f) != 0 || bad) {
            ts.f = NULL;
            fprintf(stderr, "evtelem sim: %s: write failed: %s\n", ts_file, strerror(errno));
            goto out;
        }
        ts.f = NULL;
    }
    if (rs) {
        struct report_sim *r = rs;
        rs = NULL; /* finished (and freed) either way */
        if (sim_report(r, report_file, cycle ? cycle : route_file, &res, &perf) != 0)
            goto out;
    }
    if (json)
        print_json(veh, cycle ? cycle : route_file, &res, &perf);
    else
        print_text(veh, cycle ? cycle : route_file, &res, &perf);
    if (fflush(stdout) != 0) {
        fprintf(stderr, "evtelem sim: writing the results: %s\n", strerror(errno));
        goto out;
    }
    rc = 0;
out:
    report_sim_free(rs);
    if (ts.f)
        fclose(ts.f);
    route_free(&route);
    free(veh);
    return rc;
}
