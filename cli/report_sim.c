/* report_sim: `evtelem sim --report FILE.html`, the thesis tool's results and its 22 plots
 * (ch. 5 section 3.9) as one self-contained HTML file. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "battery.h"
#include "report.h"
#include "units.h"

#define SIM_ROWS_MAX 10000 /* rows kept: every step up to 2x this, then every 2nd, 4th, ... */

enum { S_T, S_DIST, S_SPEED, S_TARGET, S_ELEV, S_SOC, S_ENERGY, S_POWER, S_V, S_I, S_RPM,
       S_TORQUE, S_EFF, S_GEAR, S_L_TRANS, S_L_MOTOR, S_L_BATT, S_BRAKE, S_L_TOTAL, S_ACC,
       S_CMP0, S_COLS = S_CMP0 + ROUTE_COMPARISON_COLS };

struct report_sim {
    struct rcols c;
    int col[S_COLS];
    const struct ev_vehicle *v;
    const struct route_data *route;
    char path[1024];
    long step, keep_every;
    double t_prev_s, loss_kwh[4];
    int oom;
};

static const char *cmp_names[ROUTE_COMPARISON_COLS] = {
    "cmp_speed", "cmp_elevation_m", "cmp_dist", "cmp_soc_pct", "cmp_pack_v", "cmp_pack_a",
    "cmp_power_kw", "cmp_energy_kwh"};

struct report_sim *report_sim_begin(const char *path, const struct ev_vehicle *v,
                                    const struct route_data *route, char *err, size_t len)
{
    static const struct { int id; const char *name; int prec; } cols[] = {
        {S_T, "t_s", 7}, {S_DIST, "dist", 6}, {S_SPEED, "speed", 5}, {S_TARGET, "speed_target", 5},
        {S_ELEV, "elevation_m", 6}, {S_SOC, "soc_pct", 6}, {S_ENERGY, "energy_kwh", 6},
        {S_POWER, "power_kw", 6}, {S_V, "pack_v", 6}, {S_I, "pack_a", 6}, {S_RPM, "motor_rpm", 6},
        {S_TORQUE, "motor_torque_nm", 6}, {S_EFF, "motor_eff_pct", 5}, {S_GEAR, "gear", 2},
        {S_L_TRANS, "loss_transmission_kw", 5}, {S_L_MOTOR, "loss_motor_kw", 5},
        {S_L_BATT, "loss_battery_kw", 5}, {S_BRAKE, "friction_brake_kw", 5},
        {S_L_TOTAL, "total_loss_kw", 5}, {S_ACC, "accessory_kw", 5}};
    struct report_sim *r;
    struct rjson probe;

    /* fail before the simulation if no report can be written (no template, or a bad path) */
    if (rj_open(&probe, path, err, len) != 0)
        return NULL;
    rj_abort(&probe);
    r = calloc(1, sizeof(*r));
    if (!r) {
        snprintf(err, len, "out of memory");
        return NULL;
    }
    snprintf(r->path, sizeof(r->path), "%s", path);
    r->v = v;
    r->route = route;
    r->keep_every = 1;
    for (int k = 0; k < S_COLS; k++)
        r->col[k] = -1;
    for (size_t k = 0; k < sizeof(cols) / sizeof(cols[0]); k++)
        r->col[cols[k].id] = rc_add(&r->c, cols[k].name, cols[k].prec, 0);
    if (route->has_comparison)
        for (int k = 0; k < ROUTE_COMPARISON_COLS; k++)
            r->col[S_CMP0 + k] = rc_add(&r->c, cmp_names[k], 6, 0);
    return r;
}

static void set(struct report_sim *r, long row, int id, double x)
{
    if (r->col[id] >= 0)
        r->c.v[r->col[id]][row] = x;
}

void report_sim_step(void *ctx, int cycle, const struct ev_state *s, const struct ev_step_out *o)
{
    struct report_sim *r = ctx;
    size_t idx = (size_t)(r->step % (long)(r->route->n - 1)) + 1; /* as --timeseries */
    double dt_s = s->t_s - r->t_prev_s;
    long row;

    (void)cycle;
    r->t_prev_s = s->t_s;
    /* the loss totals count every step, the columns only the rows kept */
    r->loss_kwh[0] += o->loss_transmission_w * dt_s / 3.6e6;
    r->loss_kwh[1] += o->loss_motor_w * dt_s / 3.6e6;
    r->loss_kwh[2] += o->loss_battery_w * dt_s / 3.6e6;
    r->loss_kwh[3] += o->p_friction_brake_w * dt_s / 3.6e6;
    if (r->step++ % r->keep_every != 0 || r->oom)
        return;
    if (r->c.n >= 2 * (size_t)SIM_ROWS_MAX) {
        rc_halve(&r->c);
        r->keep_every *= 2;
        if ((r->step - 1) % r->keep_every != 0)
            return;
    }
    if ((row = rc_row(&r->c)) < 0) {
        r->oom = 1;
        return;
    }
    set(r, row, S_T, s->t_s);
    set(r, row, S_DIST, s->dist_m / EV_MI_TO_M);
    set(r, row, S_SPEED, o->v_mps / EV_MPH_TO_MPS);
    set(r, row, S_TARGET, o->v_target_mps / EV_MPH_TO_MPS);
    set(r, row, S_ELEV, r->route->elevation_m[idx]);
    set(r, row, S_SOC, o->soc * 100.0);
    set(r, row, S_ENERGY, s->energy_kwh);
    set(r, row, S_POWER, o->p_batt_w / 1000.0);
    set(r, row, S_V, o->v_batt_v);
    set(r, row, S_I, o->i_batt_a);
    set(r, row, S_RPM, o->motor_speed_rpm);
    set(r, row, S_TORQUE, o->motor_torque_nm);
    set(r, row, S_EFF, o->motor_efficiency * 100.0);
    set(r, row, S_GEAR, o->gear + 1);
    set(r, row, S_L_TRANS, o->loss_transmission_w / 1000.0);
    set(r, row, S_L_MOTOR, o->loss_motor_w / 1000.0);
    set(r, row, S_L_BATT, o->loss_battery_w / 1000.0);
    set(r, row, S_BRAKE, o->p_friction_brake_w / 1000.0);
    set(r, row, S_L_TOTAL, (o->loss_transmission_w + o->loss_motor_w + o->loss_battery_w +
                            o->p_friction_brake_w) / 1000.0);
    set(r, row, S_ACC, o->p_accessory_w / 1000.0);
    for (int k = 0; k < ROUTE_COMPARISON_COLS && r->route->has_comparison; k++)
        set(r, row, S_CMP0 + k, r->route->cmp[k][idx]);
}

static void tables(struct rjson *j, const struct ev_vehicle *v, const struct ev_sim_result *res,
                   const struct ev_perf_result *p)
{
    static const char *aero[] = {"traditional", "advanced"}, *batt[] = {"peukert", "advanced"};
    char pack[160];

    rj_begin_arr(j, "tables");
    /* the rows, labels and decimals of the text report (cmd_sim.c, the thesis's Figure 14) */
    rj_begin_obj(j, NULL);
    rj_str(j, "title", "Route Simulation Results");
    rj_str(j, "key", "route");
    rj_begin_arr(j, "rows");
    rj_row(j, "Range [miles]", res->range_mi, "route.range_mi", 1);
    rj_row(j, "Cycles Complete", res->cycles_complete, "route.cycles_complete", 2);
    rj_row(j, "Ending SOC [%]", res->ending_soc_pct, "route.ending_soc_pct", 1);
    rj_row(j, "Total Energy Usage [kWh]", res->energy_kwh, "route.energy_kwh", 2);
    rj_row(j, "Total Accessory Usage [kWh]", res->accessory_kwh, "route.accessory_kwh", 2);
    rj_row(j, "Charge Time [hours]", res->charge_time_h, "route.charge_time_h", 1);
    rj_row(j, "Distance Energy Density [Watt.Hrs / Mi]", res->wh_per_mi, "route.wh_per_mi", 0);
    rj_end_arr(j);
    rj_end_obj(j);
    rj_begin_obj(j, NULL);
    rj_str(j, "title", "Vehicle Performance Results");
    rj_str(j, "key", "performance");
    rj_begin_arr(j, "rows");
    rj_row(j, "Top Speed [mph]", p->top_speed_mph, "performance.top_speed_mph", 1);
    rj_row(j, "0 - 30 mph [secs]", p->t_0_30_s, "performance.t_0_30_s", 1);
    rj_row(j, "0 - 50 mph [secs]", p->t_0_50_s, "performance.t_0_50_s", 1);
    rj_row(j, "30 - 40 mph [secs]", p->t_30_40_s, "performance.t_30_40_s", 1);
    rj_row(j, "0 - 70 mph [secs]", p->t_0_70_s, "performance.t_0_70_s", 1);
    rj_row(j, "Maximum Grade [%]", p->max_grade_pct, "performance.max_grade_pct", 1);
    rj_row(j, "4% Grade (0-30 mph) [secs]", p->t_0_30_grade4_s, "performance.t_0_30_grade4_s", 1);
    rj_row(j, "6% Grade (0-30 mph) [secs]", p->t_0_30_grade6_s, "performance.t_0_30_grade6_s", 1);
    rj_end_arr(j);
    rj_end_obj(j);
    rj_begin_obj(j, NULL);
    rj_str(j, "title", "Vehicle");
    rj_str(j, "key", "vehicle");
    rj_begin_arr(j, "rows");
    rj_row_text(j, "Vehicle", v->name, "vehicle.name");
    rj_row(j, "Mass [kg]", ev_vehicle_mass_kg(v), "vehicle.mass_kg", 0);
    snprintf(pack, sizeof(pack), "%dS%dP, %.1f V, %.1f kWh", v->pack.series, v->pack.parallel,
             ev_pack_voltage_v(&v->pack), ev_pack_energy_kwh(&v->pack));
    rj_row_text(j, "Pack", pack, "vehicle.pack");
    snprintf(pack, sizeof(pack), "aero %s, rolling %s, battery %s", aero[v->aero_model],
             aero[v->rolling_model], batt[v->battery_model]);
    rj_row_text(j, "Models", pack, "vehicle.models");
    rj_row(j, "Duration [s]", res->duration_s, "route.duration_s", 0);
    rj_row(j, "Regenerated energy [kWh]", res->regen_kwh, "route.regen_kwh", 3);
    rj_row(j, "Limited steps", (double)res->limited_steps, "route.limited_steps", 0);
    rj_end_arr(j);
    rj_end_obj(j);
    rj_end_arr(j);
}

int report_sim_finish(struct report_sim *r, const char *route_name, const struct ev_sim_result *res,
                      const struct ev_perf_result *perf, char *err, size_t len)
{
    static const char *loss_labels[] = {"transmission", "motor", "battery", "friction brakes"};
    struct rjson j;
    char title[512];
    int rc;

    if (r->oom) {
        snprintf(err, len, "out of memory collecting the report's columns");
        report_sim_free(r);
        return -1;
    }
    if (rj_open(&j, r->path, err, len) != 0) {
        report_sim_free(r);
        return -1;
    }
    snprintf(title, sizeof(title), "%s on %s", r->v->name, route_name);
    rj_str(&j, "kind", "sim");
    rj_str(&j, "title", title);
    rj_str(&j, "subtitle", "evtelem sim: the thesis's route simulation and performance runs (ch. 4, ch. 5)");
    rj_str(&j, "vehicle", r->v->name);
    rj_begin_obj(&j, "units");
    rj_str(&j, "speed", "mph");
    rj_str(&j, "distance", "mi");
    rj_end_obj(&j);
    tables(&j, r->v, res, perf);
    rc_write(&j, &r->c, 1);
    rj_begin_arr(&j, "pie");
    for (int k = 0; k < 4; k++) {
        rj_begin_obj(&j, NULL);
        rj_str(&j, "label", loss_labels[k]);
        rj_num(&j, "kwh", r->loss_kwh[k], 6);
        rj_end_obj(&j);
    }
    rj_end_arr(&j);
    report_accel(&j, r->v, 0);
    rj_begin_arr(&j, "notes");
    if (r->keep_every > 1) {
        char note[160];
        snprintf(note, sizeof(note), "%ld steps simulated; the plots show every %ld%s step",
                 r->step, r->keep_every, r->keep_every == 2 ? "nd" : "th");
        rj_str(&j, NULL, note);
    }
    if (res->limited_steps > 0) {
        char note[200];
        snprintf(note, sizeof(note), "%ld of %ld steps could not follow the route's speed "
                 "(current, torque or power limit)", res->limited_steps, res->steps);
        rj_str(&j, NULL, note);
    }
    rj_end_arr(&j);
    rc = rj_close(&j, err, len);
    report_sim_free(r);
    return rc;
}

void report_sim_free(struct report_sim *r)
{
    if (!r)
        return;
    rc_free(&r->c);
    free(r);
}
