/* cmd_report: `evtelem report`, one archived session as a self-contained HTML report: the
 * session and its summary, the loop's finding, and the thesis's plots its channels allow
 * (ch. 5 section 3.9) with measured vs predicted, the residual and the track. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "archive.h"
#include "commands.h"
#include "drive.h"
#include "export.h"
#include "loop.h"
#include "opts.h"
#include "profile.h"
#include "report.h"
#include "residual.h"
#include "sim.h"
#include "units.h"

#define MAX_SETS 256
#define GAP_S 5.0 /* distance is not integrated across a longer hole in the rows */

struct report_args {
    const char *db, *out, *vehicle;
    int64_t session, max_points;
};

#define A struct report_args
static const struct opt opts[] = {
    {"db", 0, OPT_PATH(A, db), "FILE", "the archive"},
    {"session", 0, OPT_INT(A, session), "N",
     "the session, as `evtelem sessions --db FILE` lists them",
     .min = 1, .max = INT64_MAX, .why = "a session id (1, 2, ...)"},
    {"output", 'o', OPT_PATH(A, out), "FILE", "the report; written whole or not at all"},
    {"vehicle", 0, OPT_STR(A, vehicle), "SPEC", "the vehicle for the model plots and the finding",
     .def = "the profile and overrides the session ran with"},
    {"max-points", 0, OPT_INT(A, max_points), "N",
     "rows per plot at most: a longer session shows every k-th row; the summary and the loss "
     "totals use every row", .min = 100, .max = 10000000, .def = "20000"},
};
#undef A

const struct opt_cmd cmd_report_opts = {
    "report", opts, OPT_N(opts),
"NAME\n"
"    evtelem report - write an archived session as one self-contained HTML report\n"
"\n"
"SYNOPSIS\n"
"    evtelem report --db FILE --session N -o FILE.html [--vehicle PRESET|FILE]\n"
"                   [--max-points N]\n"
"\n"
"DESCRIPTION\n"
"    Reads session N of the archive FILE (samples, shadow-model outputs, events, summary) and\n"
"    writes one HTML file with every script and datum inline, so that it opens in a browser\n"
"    with the network off. It holds the session as `evtelem sessions` lists it, the session's\n"
"    summary (distance, energy measured and predicted, SOC, the GPS clock offset), the loop's\n"
"    finding (the effect `evtelem residual --db` finds, and the last live one the daemon\n"
"    published), the events, and the thesis's plots (ch. 5 section 3.9) as far as the\n"
"    session's channels allow, each an element with data-plot = its name: velocity_distance,\n"
"    soc_time, soc_distance, energy_time, energy_distance, power_time, power_distance,\n"
"    elevation_time, elevation_distance, pack_voltage_time, pack_current_time,\n"
"    motor_efficiency_time, motor_torque_time, motor_rpm_time, torque_speed, losses_time,\n"
"    total_loss_time, losses_pie, gear_time, acceleration, velocity_elevation, compare\n"
"    (measured vs predicted), residual_time and track_map (the track coloured by the\n"
"    residual, on a blank background with a scale: no tile server needed). Motor torque and\n"
"    efficiency, gear and losses come from the model run again on the measured speed, grade\n"
"    and wind with the session's vehicle; acceleration is that vehicle's performance runs.\n"
"    The charts are the dashboard's (docs/dashboard.md), built into evtelem.\n"
"\n",
"EXIT STATUS\n"
"    0 written, 1 failure (no such session, no samples, unwritable file), 2 usage.\n",
    NULL};

/* The columns of a session report (names as dashboard/report.js reads them). */
enum { C_T, C_DIST, C_SPEED, C_ELEV, C_SOC, C_MSOC, C_E, C_ME, C_P, C_MP, C_RES, C_RESM,
       C_V, C_I, C_RPM, C_LAT, C_LON, C_TORQUE, C_EFF, C_GEAR, C_LT, C_LM, C_LB, C_BRAKE,
       C_LTOT, C_N };
static const struct { const char *name; int prec, model; } colspec[C_N] = {
    {"t_s", 7, 0}, {"dist", 6, 0}, {"speed", 5, 0}, {"elevation_m", 5, 0}, {"soc_pct", 5, 0},
    {"model_soc_pct", 5, 1}, {"energy_kwh", 6, 0}, {"model_energy_kwh", 6, 1}, {"power_kw", 5, 0},
    {"model_power_kw", 5, 1}, {"residual_kw", 5, 0}, {"residual_mean_kw", 5, 0}, {"pack_v", 5, 0},
    {"pack_a", 5, 0}, {"motor_rpm", 5, 0}, {"lat", 9, 0}, {"lon", 9, 0},
    {"motor_torque_nm", 5, 1}, {"motor_eff_pct", 4, 1}, {"gear", 2, 1},
    {"loss_transmission_kw", 4, 1}, {"loss_motor_kw", 4, 1}, {"loss_battery_kw", 4, 1},
    {"friction_brake_kw", 4, 1}, {"total_loss_kw", 4, 1}};

/* What the samples table gives the model run (per row). */
struct model_in {
    double *grade, *wind_u, *wind_v, *heading, *speed_mps;
};

struct session_info {
    long long id;
    char name[256], vehicle[256], profile[512], source[1024];
    double start_utc_s, duration_s;
    char *summary, *sets;
    int open;
};

static char *dup_text(sqlite3_stmt *q, int col)
{
    const unsigned char *t = sqlite3_column_text(q, col);
    return t ? strdup((const char *)t) : NULL;
}

static void copy_text(char *dst, size_t cap, sqlite3_stmt *q, int col)
{
    const unsigned char *t = sqlite3_column_text(q, col);
    snprintf(dst, cap, "%s", t ? (const char *)t : "");
}

static double col_num(sqlite3_stmt *q, int col)
{
    return sqlite3_column_type(q, col) == SQLITE_NULL ? (double)NAN : sqlite3_column_double(q, col);
}

static int load_session(sqlite3 *db, const char *path, long long id, struct session_info *s,
                        char *err, size_t len)
{
    sqlite3_stmt *q;
    int rc;
    int has_sets = sqlite3_prepare_v2(db, "SELECT profile_sets FROM sessions LIMIT 0", -1, &q,
                                      NULL) == SQLITE_OK;
    sqlite3_finalize(q);
    if (sqlite3_prepare_v2(db, has_sets
            ? "SELECT id, name, vehicle, profile, source, start_utc_s, "
              "(end_mono_ns - start_mono_ns) / 1e9, summary, profile_sets FROM sessions WHERE id = ?"
            : "SELECT id, name, vehicle, profile, source, start_utc_s, "
              "(end_mono_ns - start_mono_ns) / 1e9, summary, NULL FROM sessions WHERE id = ?",
            -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "%s: not an evtelem archive (%s)", path, sqlite3_errmsg(db));
        return -1;
    }
    sqlite3_bind_int64(q, 1, id);
    rc = sqlite3_step(q);
    if (rc != SQLITE_ROW) {
        sqlite3_finalize(q);
        snprintf(err, len, "%s: no session %lld (evtelem sessions --db %s lists them)", path, id, path);
        return -1;
    }
    s->id = sqlite3_column_int64(q, 0);
    copy_text(s->name, sizeof(s->name), q, 1);
    copy_text(s->vehicle, sizeof(s->vehicle), q, 2);
    copy_text(s->profile, sizeof(s->profile), q, 3);
    copy_text(s->source, sizeof(s->source), q, 4);
    s->start_utc_s = col_num(q, 5);
    s->duration_s = col_num(q, 6);
    s->open = sqlite3_column_type(q, 6) == SQLITE_NULL;
    s->summary = dup_text(q, 7);
    s->sets = dup_text(q, 8);
    sqlite3_finalize(q);
    return 0;
}

/* The session's rows into the columns (measured and stored model values) and the model run's
 * inputs. Returns the row count, or -1. */
static long load_rows(sqlite3 *db, long long id, struct rcols *t, struct model_in *mi,
                      char *err, size_t len)
{
    sqlite3_stmt *q;
    size_t cap = 0;
    double t0 = NAN, t_prev = NAN, v_prev = NAN, dist_km = 0.0;
    int step;

    if (sqlite3_prepare_v2(db,
            "SELECT s.mono_ns, s.speed_mps, s.elevation_m, s.soc_pct, s.energy_kwh, s.power_kw, "
            "s.pack_v, s.pack_a, s.motor_rpm, s.lat, s.lon, s.grade, s.wind_u_mps, s.wind_v_mps, "
            "s.heading_deg, m.soc_pct, m.energy_kwh, m.power_kw, m.residual_kw, m.residual_mean_kw, "
            "m.soc_measured_current_pct FROM samples s LEFT JOIN model m "
            "ON m.session = s.session AND m.mono_ns = s.mono_ns WHERE s.session = ? "
            "ORDER BY s.mono_ns", -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, len, "reading the samples: %s", sqlite3_errmsg(db));
        return -1;
    }
    sqlite3_bind_int64(q, 1, id);
    while ((step = sqlite3_step(q)) == SQLITE_ROW) {
        long r = rc_row(t);
        double tm = (double)sqlite3_column_int64(q, 0) / 1e9, v = col_num(q, 1);
        double soc_can = col_num(q, 3);
        if (r < 0 || (size_t)r >= cap) {
            size_t nc = cap ? 2 * cap : 4096;
            double **arrs[] = {&mi->grade, &mi->wind_u, &mi->wind_v, &mi->heading, &mi->speed_mps};
            if (r < 0)
                goto oom;
            for (size_t k = 0; k < sizeof(arrs) / sizeof(arrs[0]); k++) {
                double *a = realloc(*arrs[k], nc * sizeof(double));
                if (!a)
                    goto oom;
                *arrs[k] = a;
            }
            cap = nc;
        }
        if (isnan(t0))
            t0 = tm;
        if (isfinite(v) && isfinite(v_prev) && tm - t_prev <= GAP_S)
            dist_km += 0.5 * (v + v_prev) * (tm - t_prev) / 1000.0;
        t_prev = tm;
        v_prev = v;
        t->v[C_T][r] = tm - t0;
        t->v[C_DIST][r] = dist_km;
        t->v[C_SPEED][r] = v * 3.6;
        t->v[C_ELEV][r] = col_num(q, 2);
        /* measured SOC: the CAN's when it has one, else the ch. 3 estimate from the measured
         * current (as the snapshot's soc_pct) */
        t->v[C_SOC][r] = isfinite(soc_can) ? soc_can : col_num(q, 20);
        t->v[C_E][r] = col_num(q, 4);
        t->v[C_P][r] = col_num(q, 5);
        t->v[C_V][r] = col_num(q, 6);
        t->v[C_I][r] = col_num(q, 7);
        t->v[C_RPM][r] = col_num(q, 8);
        t->v[C_LAT][r] = col_num(q, 9);
        t->v[C_LON][r] = col_num(q, 10);
        t->v[C_MSOC][r] = col_num(q, 15);
        t->v[C_ME][r] = col_num(q, 16);
        t->v[C_MP][r] = col_num(q, 17);
        t->v[C_RES][r] = col_num(q, 18);
        t->v[C_RESM][r] = col_num(q, 19);
        mi->speed_mps[r] = v;
        mi->grade[r] = col_num(q, 11);
        mi->wind_u[r] = col_num(q, 12);
        mi->wind_v[r] = col_num(q, 13);
        mi->heading[r] = col_num(q, 14);
    }
    if (step != SQLITE_DONE) { /* a damaged file must not make a short report that says ok */
        snprintf(err, len, "reading the samples: %s", sqlite3_errmsg(db));
        sqlite3_finalize(q);
        return -1;
    }
    sqlite3_finalize(q);
    return (long)t->n;
oom:
    sqlite3_finalize(q);
    snprintf(err, len, "out of memory reading the samples");
    return -1;
}

/* The model again on the measured speed, grade and wind (as shadow mode runs it, limits off)
 * for what the archive does not keep: motor torque, efficiency, gear and the losses. Fills
 * those columns and the loss totals [kWh]. */
static void model_rerun(const struct ev_vehicle *veh, struct rcols *t, const struct model_in *mi,
                        double loss_kwh[4])
{
    struct ev_derived d;
    struct ev_state s;
    struct ev_step_in in;

    if (ev_derive(veh, &d) != 0)
        return;
    ev_state_init(veh, &d, &s);
    memset(&in, 0, sizeof(in));
    in.mass_kg = d.mass_kg;
    in.accessory_w = veh->accessory_w;
    in.air_density_kg_m3 = veh->env.air_density_kg_m3;
    for (size_t i = 0; i < t->n; i++) {
        struct ev_step_out o;
        double dt = i > 0 ? t->v[C_T][i] - t->v[C_T][i - 1] : 0.1;
        if (!isfinite(mi->speed_mps[i]) || !(dt > 0.0) || dt > GAP_S)
            continue;
        in.dt_s = dt;
        in.v_target_mps = mi->speed_mps[i];
        in.theta_rad = isfinite(mi->grade[i]) ? atan(mi->grade[i]) : 0.0;
        in.wind_mps = veh->env.wind_mps;
        in.wind_angle_rad = veh->env.wind_angle_deg * EV_PI / 180.0;
        if (isfinite(mi->wind_u[i]) && isfinite(mi->wind_v[i]) && isfinite(mi->heading[i])) {
            /* the archive's wind vector is where it blows toward; the model takes the angle
             * of that direction from the heading (0 = a tailwind) */
            in.wind_mps = hypot(mi->wind_u[i], mi->wind_v[i]);
            in.wind_angle_rad = atan2(mi->wind_u[i], mi->wind_v[i]) - mi->heading[i] * EV_PI / 180.0;
        }
        ev_step(veh, &d, &s, &in, &o);
        t->v[C_TORQUE][i] = o.motor_torque_nm;
        t->v[C_EFF][i] = o.motor_efficiency * 100.0;
        t->v[C_GEAR][i] = o.gear + 1;
        t->v[C_LT][i] = o.loss_transmission_w / 1000.0;
        t->v[C_LM][i] = o.loss_motor_w / 1000.0;
        t->v[C_LB][i] = o.loss_battery_w / 1000.0;
        t->v[C_BRAKE][i] = o.p_friction_brake_w / 1000.0;
        t->v[C_LTOT][i] = (o.loss_transmission_w + o.loss_motor_w + o.loss_battery_w +
                           o.p_friction_brake_w) / 1000.0;
        loss_kwh[0] += o.loss_transmission_w * dt / 3.6e6;
        loss_kwh[1] += o.loss_motor_w * dt / 3.6e6;
        loss_kwh[2] += o.loss_battery_w * dt / 3.6e6;
        loss_kwh[3] += o.p_friction_brake_w * dt / 3.6e6;
    }
}

/* The events of the session; the last live finding ("effect") into *effect (malloc'd). */
static void write_events(struct rjson *j, sqlite3 *db, long long id, char **effect)
{
    sqlite3_stmt *q;
    *effect = NULL;
    rj_begin_arr(j, "events");
    if (sqlite3_prepare_v2(db,
            "SELECT (e.mono_ns - s.start_mono_ns) / 1e9, e.name, e.detail FROM events e "
            "JOIN sessions s ON s.id = e.session WHERE e.session = ? ORDER BY e.mono_ns LIMIT 1000",
            -1, &q, NULL) == SQLITE_OK) {
        int step;
        sqlite3_bind_int64(q, 1, id);
        while ((step = sqlite3_step(q)) == SQLITE_ROW) {
            const char *name = (const char *)sqlite3_column_text(q, 1);
            const char *detail = (const char *)sqlite3_column_text(q, 2);
            rj_begin_obj(j, NULL);
            rj_num(j, "t_s", sqlite3_column_double(q, 0), 7);
            rj_str(j, "name", name);
            rj_str(j, "detail", detail);
            rj_end_obj(j);
            if (name && detail && strcmp(name, "effect") == 0) {
                free(*effect);
                *effect = strdup(detail);
            }
        }
        if (step != SQLITE_DONE) /* said: the report then lists only the events before it */
            fprintf(stderr, "evtelem report: reading the events: %s (the events list is cut "
                    "short)\n", sqlite3_errmsg(db));
        sqlite3_finalize(q);
    }
    rj_end_arr(j);
}

static void write_session_table(struct rjson *j, const struct session_info *s)
{
    rj_begin_obj(j, NULL);
    rj_str(j, "title", "Session");
    rj_str(j, "key", "session");
    rj_begin_arr(j, "rows");
    rj_row(j, "Session", (double)s->id, "session.id", 0);
    rj_row_text(j, "Name", s->name, "session.name");
    rj_row_text(j, "Vehicle", s->vehicle, "session.vehicle");
    rj_row_text(j, "Profile", s->profile, "session.profile");
    rj_row_text(j, "Source", s->source, "session.source");
    rj_row(j, "Start [UTC epoch s]", s->start_utc_s, "session.start_utc_s", 0);
    rj_row(j, "Duration [s]", s->duration_s, "session.duration_s", 0);
    rj_end_arr(j);
    rj_end_obj(j);
}

/* The residual loop on this session (as `evtelem residual --db`): the effects it names. */
static void write_finding(struct rjson *j, const char *db_path, long long id,
                          const struct ev_vehicle *veh, const char *live_effect, char *note,
                          size_t nlen)
{
    struct drive dr;
    struct ev_loop_opts lo;
    static struct ev_loop_report rep;
    struct ev_loop_drive_report per;
    char err[700];

    rj_begin_obj(j, NULL);
    rj_str(j, "title", "The loop's finding");
    rj_str(j, "key", "finding");
    rj_begin_arr(j, "rows");
    if (drive_read_db(&dr, db_path, id, err, sizeof(err)) != 0 ||
        drive_finish(&dr, 120.0, err, sizeof(err)) != 0) {
        rj_row_text(j, "Finding", "none: the session is too short or has nothing measured to "
                                  "compare", "finding.effect");
        snprintf(note, nlen, "residual analysis: %s", err);
    } else {
        ev_loop_defaults(&lo);
        if (ev_loop_analyze(veh, &dr.m, 1, &lo, &rep, &per) != 0) {
            rj_row_text(j, "Finding", "none: the analysis failed", "finding.effect");
        } else {
            const struct ev_loop_effect *top = rep.chosen >= 0 ? &rep.effects[0] : NULL;
            const struct ev_effect_info *e = top ? ev_effect_info(top->effect) : NULL;
            rj_row_text(j, "Effect the model lacks", e ? e->name : "none found", "finding.effect");
            if (e) {
                rj_row(j, "Its size", top->value, "finding.value", 3);
                rj_row_text(j, "Unit", e->unit, "finding.unit");
            } else {
                rj_row_text(j, "Why none", rep.reason[0] ? rep.reason : "-", "finding.reason");
            }
            rj_row_text(j, "Ambiguous with",
                        top && top->ambiguous_with >= 0
                            ? ev_effect_info(top->ambiguous_with)->name : "-",
                        "finding.ambiguous_with");
            rj_row_text(j, "Scope",
                        !top ? "-" : top->scope == EV_SCOPE_DRIVE ? "drive (the day's condition)"
                                                                  : "vehicle (the car's property)",
                        "finding.scope");
            for (int k = 1; k < rep.n_effects; k++) {
                char label[64], key[64];
                snprintf(label, sizeof(label), "Also: %s [%s]",
                         ev_effect_info(rep.effects[k].effect)->name,
                         ev_effect_info(rep.effects[k].effect)->unit);
                snprintf(key, sizeof(key), "finding.effects.%d", k);
                rj_row(j, label, rep.effects[k].value, key, 3);
            }
            rj_row(j, "Energy error before [%]", rep.before.energy_error_pct,
                   "finding.before_energy_error_pct", 2);
            rj_row(j, "Energy error after [%]", rep.after.energy_error_pct,
                   "finding.after_energy_error_pct", 2);
            rj_row(j, "Power RMSE before [kW]", rep.before.power_rmse_kw,
                   "finding.before_power_rmse_kw", 3);
            rj_row(j, "Power RMSE after [kW]", rep.after.power_rmse_kw,
                   "finding.after_power_rmse_kw", 3);
            rj_row(j, "Whole session as predicted: energy error [%]", per.after.energy_error_pct,
                   "finding.session_energy_error_pct", 2);
            rj_row(j, "... within +- [%], 80 % interval", per.energy_interval_pct,
                   "finding.energy_interval_pct", 1);
            rj_row_text(j, "Evaluation", "fit on the first 70 %, scored on the last 30 %",
                        "finding.evaluation");
        }
    }
    drive_free(&dr);
    rj_row_text(j, "Last live finding (model/effect)", live_effect ? live_effect : "-",
                "finding.live");
    rj_end_arr(j);
    rj_end_obj(j);
}

/* The vehicle the session ran with (its profile and overrides), or the one --vehicle names. */
static int session_vehicle(struct ev_vehicle *veh, const char *override, const struct session_info *s,
                           char *err, size_t len)
{
    const char *sets[MAX_SETS];
    char *buf = NULL;
    int n = 0, rc;
    const char *spec = override ? override : s->profile[0] ? s->profile : s->vehicle;
    if (!override)
        n = profile_sets_split(s->sets, &buf, sets, MAX_SETS);
    rc = profile_load(veh, spec, sets, n, err, len);
    free(buf);
    return rc;
}

static int write_report(const char *path, const char *db_path, sqlite3 *db,
                        const struct session_info *s, const struct ev_vehicle *veh, int have_veh,
                        const char *veh_err, const struct rcols *t, const double loss_kwh[4],
                        size_t max_points, char *err, size_t len)
{
    static const char *loss_labels[] = {"transmission", "motor", "battery", "friction brakes"};
    struct rjson j;
    char title[600], note[800] = "", *effect = NULL;
    size_t stride = (t->n + max_points - 1) / max_points;

    if (rj_open(&j, path, err, len) != 0)
        return -1;
    snprintf(title, sizeof(title), "Session %lld%s%s: %s", s->id, s->name[0] ? " " : "", s->name,
             s->vehicle);
    rj_str(&j, "kind", "session");
    rj_str(&j, "title", title);
    rj_str(&j, "subtitle", s->source);
    rj_str(&j, "vehicle", s->vehicle);
    rj_begin_obj(&j, "units");
    rj_str(&j, "speed", "km/h");
    rj_str(&j, "distance", "km");
    rj_end_obj(&j);
    rj_raw(&j, "summary", s->summary);
    write_events(&j, db, s->id, &effect);
    rj_begin_arr(&j, "tables");
    write_session_table(&j, s);
    if (have_veh)
        write_finding(&j, db_path, s->id, veh, effect, note, sizeof(note));
    rj_end_arr(&j);
    free(effect);
    rc_write(&j, t, stride);
    rj_begin_arr(&j, "pie"); /* the model run's losses over every row */
    for (int k = 0; k < 4 && have_veh; k++) {
        rj_begin_obj(&j, NULL);
        rj_str(&j, "label", loss_labels[k]);
        rj_num(&j, "kwh", loss_kwh[k], 6);
        rj_end_obj(&j);
    }
    rj_end_arr(&j);
    rj_num(&j, "pie_model", have_veh, 1);
    if (have_veh)
        report_accel(&j, veh, 1);
    rj_begin_arr(&j, "notes");
    if (!have_veh) {
        char m[900];
        snprintf(m, sizeof(m), "no model plots: %s", veh_err);
        rj_str(&j, NULL, m);
    }
    if (note[0])
        rj_str(&j, NULL, note);
    if (stride > 1) {
        char m[160];
        snprintf(m, sizeof(m), "%zu rows; the plots show every %zu%s", t->n, stride,
                 stride == 2 ? "nd" : stride == 3 ? "rd" : "th");
        rj_str(&j, NULL, m);
    }
    if (s->open)
        rj_str(&j, NULL, "the session is still open (no summary yet)");
    rj_end_arr(&j);
    return rj_close(&j, err, len);
}

int cmd_report(int argc, char **argv)
{
    struct report_args a = {.max_points = 20000};
    const char *db_path, *out, *vehicle;
    long long session;
    struct session_info si;
    struct rcols t;
    struct model_in mi;
    static struct ev_vehicle veh;
    char err[1024], veh_err[700] = "";
    sqlite3 *db = NULL;
    int rc, first, have_veh;
    double loss_kwh[4] = {0};

    if ((rc = opts_parse(&cmd_report_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    db_path = a.db;
    out = a.out;
    vehicle = a.vehicle;
    session = a.session;
    if (first < argc || !db_path || !session || !out) {
        fprintf(stderr, "evtelem report: %s\nTry 'evtelem report --help'.\n",
                first < argc ? "unexpected argument" : !db_path ? "--db is required"
                : !session ? "--session is required" : "-o FILE.html is required");
        return 2;
    }
    rc = 1;
    memset(&si, 0, sizeof(si));
    memset(&t, 0, sizeof(t));
    memset(&mi, 0, sizeof(mi));
    if (archive_open_ro(db_path, &db, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem report: %s\n", err);
        goto done;
    }
    if (load_session(db, db_path, session, &si, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem report: %s\n", err);
        goto done;
    }
    for (int k = 0; k < C_N; k++)
        rc_add(&t, colspec[k].name, colspec[k].prec, colspec[k].model);
    if (load_rows(db, session, &t, &mi, err, sizeof(err)) < 0) {
        fprintf(stderr, "evtelem report: %s\n", err);
        goto done;
    }
    if (t.n == 0) {
        fprintf(stderr, "evtelem report: %s: session %lld has no samples\n", db_path, session);
        goto done;
    }
    have_veh = session_vehicle(&veh, vehicle, &si, veh_err, sizeof(veh_err)) == 0;
    if (!have_veh && vehicle) {
        fprintf(stderr, "evtelem report: %s\n", veh_err);
        goto done;
    }
    if (have_veh)
        model_rerun(&veh, &t, &mi, loss_kwh);
    if (write_report(out, db_path, db, &si, &veh, have_veh, veh_err, &t, loss_kwh,
                     (size_t)a.max_points, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem report: %s\n", err);
        goto done;
    }
    printf("report: %s (session %lld, %zu rows)\n", out, session, t.n);
    rc = 0;
done:
    sqlite3_close(db);
    free(si.summary);
    free(si.sets);
    free(mi.grade);
    free(mi.wind_u);
    free(mi.wind_v);
    free(mi.heading);
    free(mi.speed_mps);
    rc_free(&t);
    return rc;
}
