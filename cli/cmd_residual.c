/* cmd_residual: `evtelem residual`, the measured-data loop: residual, effects, before/after,
 * on one or several drives (drive tables, comparison files, archive sessions). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#include "commands.h"
#include "drive.h"
#include "export.h"
#include "loop.h"
#include "opts.h"
#include "output.h"
#include "pgarchive.h"
#include "plot.h"
#include "profile.h"
#include "residual.h"
#include "residual_pg.h"
#include "units.h"

#define MAX_SETS 64
#define MAX_DRIVES 256

enum { IN_DRIVE, IN_COMPARISON };

struct residual_args {
    const char *vehicle, *db, *pg, *vehicle_id, *plot, *apply, *columns;
    const char *files[MAX_DRIVES];
    int kinds[MAX_DRIVES], n_files, n_comparison;
    long long sessions[MAX_DRIVES];
    int n_sessions;
    struct opt_list sets;
    int json;
    unsigned only; /* --effects: a bit per effect, 0 for all */
};

/* --drive and --comparison: one list in the order given */
static int take_drive(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct residual_args *a = args;
    int comparison = strcmp(o->name, "comparison") == 0;
    if (a->n_files + a->n_sessions >= MAX_DRIVES) {
        fprintf(stderr, "evtelem %s: more than %d drives\n", c->name, MAX_DRIVES);
        return -1;
    }
    a->kinds[a->n_files] = comparison ? IN_COMPARISON : IN_DRIVE;
    a->n_comparison += comparison;
    a->files[a->n_files++] = v;
    return 0;
}

static int take_db(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct residual_args *a = args;
    (void)o;
    if (a->db && strcmp(a->db, v) != 0) {
        fprintf(stderr, "evtelem %s: give one --db (its sessions with --session)\n", c->name);
        return -1;
    }
    a->db = v;
    return 0;
}

static int take_session(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct residual_args *a = args;
    int64_t x;
    if (opt_int(c, o, v, &x) != 0)
        return -1;
    if (a->n_files + a->n_sessions >= MAX_DRIVES) {
        fprintf(stderr, "evtelem %s: more than %d drives\n", c->name, MAX_DRIVES);
        return -1;
    }
    a->sessions[a->n_sessions++] = x;
    return 0;
}

static int take_effects(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct residual_args *a = args;
    char list[512], *tok, *save = NULL;
    (void)o;
    snprintf(list, sizeof(list), "%s", v);
    for (tok = strtok_r(list, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        int e = ev_effect_find(tok);
        if (e < 0) {
            fprintf(stderr, "evtelem %s: --effects: '%s' is not an effect (accessory, mass, "
                            "headwind, rolling, drag_area, drivetrain, regen, capacity)\n",
                    c->name, tok);
            return -1;
        }
        a->only |= 1u << e;
    }
    return 0;
}

#define A struct residual_args
static const struct opt opts[] = {
    {"vehicle", 0, OPT_STR(A, vehicle), "PRESET|FILE",
     "the declared vehicle (profile contract: docs/profile.md); with --db or --pg it defaults "
     "to the profile the first session ran with, and the session's profile overrides apply "
     "first (then --set's)"},
    {"drive", 0, OPT_FN(take_drive), "FILE",
     "a drive table (repeatable): a CSV whose header names columns of the archive's export "
     "vocabulary (evtelem export --format csv): time t_s, mono_ns or utc_s; speed_mps, "
     "speed_kmh or speed_mph; elevation_m, lat, lon, heading_deg, pack_v, pack_a and power_kw "
     "(discharge positive), energy_kwh, soc_pct, air_temp_c, pressure_kpa, wind_u_mps and "
     "wind_v_mps (or wind_mps and wind_dir_deg, where it blows from), battery_temp_c, "
     "motor_rpm, aux_kw, cabin_temp_c, climate_on. Any subset; rows may be irregular "
     "(averaged into seconds; silences over 5 s are gaps, left out); empty cells and nan are "
     "not measured, and so is a column that never changes. Unknown columns are listed once "
     "and ignored (--columns reads a logger's own names)."},
    {"columns", 0, OPT_PATH(A, columns), "FILE",
     "a column map for the drive tables: lines 'name = logger_column [scale]' that read the "
     "logger's column as the vocabulary's name, times scale (aux_kw = dcdc_lv_kw, "
     "battery_temp_c = batt_temp_min_c, air_temp_c = ambient_c, climate_on = hvac_on, "
     "cabin_temp_c = cabin_c, aux_kw = dcdc_w 0.001); over the profile's own [columns]. An "
     "unknown name is an error with file:line"},
    {"comparison", 0, OPT_FN(take_drive), "FILE",
     "the thesis's comparison file (ch. 5 section 3.2; repeatable): 1 Hz rows of speed mph, "
     "elevation m, distance mi, SOC %, voltage V, current A, power kW, energy kWh; discharge "
     "current and power negative; whitespace, tab or comma separated; header optional."},
    {"db", 0, OPT_FN(take_db), "FILE",
     "the evtelem archive whose sessions (--session) are read, every aligned channel directly "
     "on the archive's own grid (the rows shadow mode ran on)"},
    {"session", 0, OPT_FN(take_session), "N",
     "a session of --db or --pg (repeatable)", .min = 1, .max = INT64_MAX,
     .why = "a session id"},
    {"pg", 0, OPT_STR(A, pg), "CONNINFO",
     "sessions of the fleet's central archive (PostgreSQL; a libpq CONNINFO such as "
     "'host=hq dbname=evtelem') with --vehicle-id ID and --session N: evtelem push's "
     "full-rate rows read as --db reads a car's, else the 1 Hz snapshots evtelem collect "
     "stored (docs/fleet.md); not with --db; across a network with sslmode=verify-full "
     "sslrootcert=CA_FILE and passfile=FILE (evtelem push --help)"},
    {"vehicle-id", 0, OPT_STR(A, vehicle_id), "ID", "the car in the central archive (--pg)"},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "one JSON object: identified (effect, value, unit, ambiguous_with, scope), reason, before, "
     "after, evaluation, candidates, effects (each with its scope: vehicle or drive) and drives "
     "(each with energy_interval_pct), interval (docs/residual.md)"},
    {"json-extended", 0, OPT_FLAG(A, json), NULL,
     "the same with uncertainties, BIC and the residual's statistics", .set = 2},
    {"plot", 0, OPT_PATH(A, plot), "FILE.svg|.png",
     "the first drive's residual against time and against the most correlated signal, before "
     "and after (PNG through rsvg-convert, librsvg2-bin)"},
    {"apply", 0, OPT_PATH(A, apply), "FILE.ini",
     "write a profile: the vehicle with every named property of the car (scope vehicle; a "
     "switching load as its share of the drive), never a day's condition (wind, climate), and "
     "with three drives or more the interval its predictions held ([calibration]); nothing "
     "when no property is named"},
    {"effects", 0, OPT_FN(take_effects), "NAME,...",
     "consider only these effects (on a chassis dyno, for instance, there is no wind and the "
     "road load is set: drivetrain,regen,accessory)"},
    {"set", 0, OPT_LIST(A, sets), "SECTION.KEY=VALUE", "override a profile key (repeatable)",
     .max = MAX_SETS},
};
#undef A

const struct opt_cmd cmd_residual_opts = {
    "residual", opts, OPT_N(opts),
"NAME\n"
"    evtelem residual - find what the model lacks on measured drives\n"
"\n"
"SYNOPSIS\n"
"    evtelem residual [--vehicle PRESET|FILE] (--drive FILE | --comparison FILE\n"
"                     | --db FILE --session N\n"
"                     | --pg CONNINFO --vehicle-id ID --session N)...\n"
"                     [--json|--json-extended] [--plot FILE.svg|FILE.png] [--apply FILE.ini]\n"
"                     [--effects NAME,...] [--columns FILE] [--set SECTION.KEY=VALUE]...\n"
"\n"
"DESCRIPTION\n"
"    Re-runs the vehicle model in shadow mode on each drive with everything the drive\n"
"    measured (speed, the road's grade, wind, air temperature and pressure, battery\n"
"    temperature, a separately measured accessory load) and takes the residual: measured -\n"
"    predicted battery power in 10 s means, or, on a drive that logs only its SOC, the energy\n"
"    the SOC's steps imply against the model's (chapter 3 battery model). Up to three effects\n"
"    of the vocabulary (accessory kW, mass kg, headwind m/s, rolling N, drag_area m^2,\n"
"    drivetrain and regen fractions; capacity fraction, judged on the SOC of the measured\n"
"    current; climate kW/K of the air's difference from the cabin) are selected together, and\n"
"    a load that switches on or off partway is found with its times. The car's properties\n"
"    (scope vehicle) are one value for all drives; the day's conditions (scope drive: the\n"
"    wind, the climate load) are each drive's, and pooled drives carry a wind each. With one\n"
"    or two drives the effects are fitted on the first 70 % of each drive and scored on the\n"
"    last 30 %; with three or more each drive is predicted from a fit on the others. An\n"
"    effect is named only when the data support it (BIC), it improves the held-out error,\n"
"    and its value is within its physical bound of the declared car; effects the data cannot\n"
"    tell apart are reported as ambiguous. Otherwise the answer is none, with the reason.\n"
"    Every drive's predicted energy has an 80 % interval from the held-out spread. A drive\n"
"    sampled faster than once a second (an archive session's 0.1 s rows) is analysed in\n"
"    1 s steps: the speed at each second and the mean of the second before it of the rest\n"
"    (the sample counts reported are the drive's own). See docs/residual.md.\n"
"\n",
"EXIT STATUS\n"
"    0 analysed (whether or not an effect was found), 1 bad input (also a drive with nothing\n"
"    measured to compare the model with), 2 usage error.\n"
"\n"
"EXAMPLES\n"
"    evtelem synth --vehicle gmc-jimmy --effect mass=300 --seed 4 -o drive.txt\n"
"    evtelem residual --vehicle gmc-jimmy --comparison drive.txt\n"
"    evtelem residual --vehicle tesla-model3 --drive mon.csv --drive tue.csv --drive wed.csv \\\n"
"        --apply calibrated.ini\n",
    NULL};

static const char *name_of(int e)
{
    return e >= 0 ? ev_effect_info(e)->name : "none";
}

static void json_name_or_null(FILE *f, int e)
{
    if (e >= 0)
        out_json_str(f, ev_effect_info(e)->name);
    else
        fputs("null", f);
}

static const char *scope_name(int scope)
{
    return scope == EV_SCOPE_DRIVE ? "drive" : "vehicle";
}

static const char *interval_method(int m)
{
    switch (m) {
    case EV_INTERVAL_HELDOUT_DRIVES:
        return "the other drives' held-out energy errors (split conformal)";
    case EV_INTERVAL_PROFILE:
        return "the profile's calibration ([calibration] energy_interval_pct)";
    case EV_INTERVAL_BLOCKS:
        return "the drive's own held-out part: its energy error and its blocks' spread";
    default:
        return "none";
    }
}

/* A metrics object; a drive's carries its prediction's interval (interval_pct, else NAN:
 * the pooled held-out parts' objects do not). */
static void json_metrics_iv(FILE *f, const struct ev_loop_metrics *m, int with_power,
                            int with_interval, double interval_pct)
{
    fputs("{\"energy_error_pct\": ", f);
    out_json_num(f, m->energy_error_pct);
    if (with_power) {
        fputs(", \"power_rmse_kw\": ", f);
        out_json_num(f, m->power_rmse_kw);
    }
    fputs(", \"soc_rmse_pct\": ", f);
    out_json_num(f, m->soc_rmse_pct);
    if (with_interval) {
        fputs(", \"energy_interval_pct\": ", f);
        out_json_num(f, interval_pct);
    }
    fputs("}", f);
}

static void json_metrics(FILE *f, const struct ev_loop_metrics *m, int with_power)
{
    json_metrics_iv(f, m, with_power, 0, (double)NAN);
}

static void print_json(const struct ev_loop_report *r, const struct ev_loop_drive_report *per,
                       char *const *sources, const char *evaluation, int ext)
{
    FILE *f = stdout;

    fputs("{\"identified\": ", f);
    if (r->chosen >= 0) {
        const struct ev_loop_effect *e = &r->effects[0];
        fputs("{\"effect\": ", f);
        out_json_str(f, ev_effect_info(e->effect)->name);
        fputs(", \"value\": ", f);
        out_json_num(f, e->value);
        fputs(", \"unit\": ", f);
        out_json_str(f, ev_effect_info(e->effect)->unit);
        fputs(", \"ambiguous_with\": ", f);
        json_name_or_null(f, e->ambiguous_with);
        fputs(", \"scope\": ", f);
        out_json_str(f, scope_name(e->scope));
        if (ext) {
            fputs(", \"uncertainty\": ", f);
            out_json_num(f, e->plus_minus);
        }
        fputs("}", f);
    } else {
        fputs("null", f);
    }
    fputs(", \"reason\": ", f);
    if (r->chosen >= 0)
        fputs("null", f);
    else
        out_json_str(f, r->reason);
    fputs(", \"before\": ", f);
    json_metrics(f, &r->before, 1);
    fputs(", \"after\": ", f);
    json_metrics(f, &r->after, 1);
    fputs(", \"evaluation\": ", f);
    out_json_str(f, evaluation);
    fputs(", \"candidates\": [", f);
    for (int e = 0, first = 1; e < EV_EFFECT_COUNT; e++) {
        const struct ev_candidate *c = &r->cand[e];
        if (!c->fitted)
            continue;
        fputs(first ? "{\"effect\": " : ", {\"effect\": ", f);
        first = 0;
        out_json_str(f, ev_effect_info(e)->name);
        fputs(", \"value\": ", f);
        out_json_num(f, c->value);
        fputs(", \"unit\": ", f);
        out_json_str(f, ev_effect_info(e)->unit);
        fputs(", \"heldout_energy_error_pct\": ", f);
        out_json_num(f, c->heldout_energy_error_pct);
        fputs(", \"heldout_power_rmse_kw\": ", f);
        out_json_num(f, c->heldout_power_rmse_kw);
        fputs(", \"scope\": ", f);
        out_json_str(f, scope_name(ev_loop_scope(e)));
        fputs(", \"bound\": ", f);
        if (r->bound_of[e][0])
            out_json_str(f, r->bound_of[e]);
        else
            fputs("null", f);
        if (ext) {
            fputs(", \"uncertainty\": ", f);
            out_json_num(f, c->stderr_value);
            fputs(", \"heldout_soc_rmse_pct\": ", f);
            out_json_num(f, c->heldout_soc_rmse_pct);
            fputs(", \"delta_bic\": ", f);
            out_json_num(f, c->delta_bic);
            fprintf(f, ", \"significant\": %s", c->significant ? "true" : "false");
        }
        fputs("}", f);
    }
    fputs("], \"effects\": [", f);
    for (int i = 0; i < r->n_effects; i++) {
        const struct ev_loop_effect *e = &r->effects[i];
        fputs(i ? ", {\"effect\": " : "{\"effect\": ", f);
        out_json_str(f, ev_effect_info(e->effect)->name);
        fputs(", \"value\": ", f);
        out_json_num(f, e->value);
        fputs(", \"unit\": ", f);
        out_json_str(f, ev_effect_info(e->effect)->unit);
        fputs(", \"plus_minus\": ", f);
        out_json_num(f, e->plus_minus);
        fputs(", \"ambiguous_with\": ", f);
        json_name_or_null(f, e->ambiguous_with);
        fputs(", \"scope\": ", f);
        out_json_str(f, scope_name(e->scope));
        if (e->per_drive)
            fputs(", \"per_drive\": true", f);
        if (isfinite(e->from_s) || isfinite(e->to_s)) {
            fputs(", \"from_s\": ", f);
            out_json_num(f, isfinite(e->from_s) ? e->from_s : 0.0);
            if (isfinite(e->to_s)) {
                fputs(", \"to_s\": ", f);
                out_json_num(f, e->to_s);
            }
            if (r->n_drives > 1) {
                fputs(", \"drive\": ", f);
                out_json_str(f, sources[e->drive]);
            }
        }
        if (ext) {
            fputs(", \"delta_bic\": ", f);
            out_json_num(f, -e->delta_bic);
        }
        fputs("}", f);
    }
    fputs("], \"drives\": [", f);
    for (size_t d = 0; d < r->n_drives; d++) {
        fputs(d ? ", {\"source\": " : "{\"source\": ", f);
        out_json_str(f, sources[d]);
        fprintf(f, ", \"samples\": %zu, \"heldout\": %zu, \"compared\": \"%s\", \"before\": ",
                per[d].samples, per[d].heldout, per[d].soc_only ? "soc" : "power");
        json_metrics_iv(f, &per[d].before, ext, 1, per[d].before_interval_pct);
        fputs(", \"after\": ", f);
        json_metrics_iv(f, &per[d].after, ext, 1, per[d].energy_interval_pct);
        fputs(", \"energy_interval_pct\": ", f);
        out_json_num(f, per[d].energy_interval_pct);
        fputs(", \"interval_level\": ", f);
        out_json_num(f, r->interval_level);
        if (isfinite(per[d].headwind_mps)) {
            fputs(", \"headwind_mps\": ", f);
            out_json_num(f, per[d].headwind_mps);
        }
        if (isfinite(per[d].climate_kw)) {
            fputs(", \"climate_kw\": ", f);
            out_json_num(f, per[d].climate_kw);
        }
        if (ext) {
            fputs(", \"energy_measured_kwh\": ", f);
            out_json_num(f, per[d].energy_measured_kwh);
            fputs(", \"energy_model_kwh\": ", f);
            out_json_num(f, per[d].energy_model_kwh);
        }
        fputs("}", f);
    }
    fputs("], \"interval\": {\"level\": ", f);
    out_json_num(f, r->interval_level);
    fputs(", \"method\": ", f);
    out_json_str(f, interval_method(r->interval_method));
    fputs("}, \"calibration\": ", f);
    if (isfinite(r->calib_interval_pct)) {
        fputs("{\"energy_interval_pct\": ", f);
        out_json_num(f, r->calib_interval_pct);
        fputs(", \"level\": ", f);
        out_json_num(f, r->interval_level);
        fprintf(f, ", \"drives\": %zu}", r->n_drives);
    } else {
        fputs("null", f);
    }
    if (!ext) {
        fputs("}\n", f);
        return;
    }
    fputs(", \"ambiguous_with\": ", f);
    json_name_or_null(f, r->chosen >= 0 ? r->effects[0].ambiguous_with : EV_EFFECT_NONE);
    fputs(", \"second_effect\": ", f);
    json_name_or_null(f, r->n_effects > 1 ? r->effects[1].effect : EV_EFFECT_NONE);
    fprintf(f, ", \"confident\": %s, \"samples\": %zu, \"fit_samples\": %zu, "
               "\"heldout_samples\": %zu, \"leave_one_drive_out\": %s, \"grade_clamped_steps\": "
               "%zu, \"analysis_step_s\": %g, \"residual\": {\"mean_kw\": ",
            r->n_effects == 1 && r->effects[0].ambiguous_with < 0 ? "true" : "false",
            r->n_samples, r->n_fit, r->n_heldout, r->leave_one_out ? "true" : "false",
            r->grade_clamped, r->step_s);
    out_json_num(f, r->residual_mean_kw);
    fputs(", \"sd_kw\": ", f);
    out_json_num(f, r->residual_sd_kw);
    fputs(", \"correlation\": {", f);
    for (int s = 0; s < EV_SIG_COUNT; s++) {
        fprintf(f, "%s\"%s\": ", s ? ", " : "", ev_signal_name(s));
        out_json_num(f, r->corr[s]);
    }
    fputs("}}}\n", f);
}

static void print_text(const struct ev_loop_report *r, const struct ev_loop_drive_report *per,
                       char *const *sources, const char *evaluation)
{
    FILE *f = stdout;

    if (r->n_drives == 1)
        fprintf(f, "Residual of %s: %zu samples", sources[0], r->n_samples);
    else
        fprintf(f, "Residual of %zu drives: %zu samples", r->n_drives, r->n_samples);
    if (isfinite(r->residual_mean_kw))
        fprintf(f, "; measured - predicted battery power: mean %.3f kW, sd %.3f kW\n",
                r->residual_mean_kw, r->residual_sd_kw);
    else
        fputs("; compared through the SOC (no measured power)\n", f);
    if (isfinite(r->corr[0])) {
        fputs("Pearson correlation with:", f);
        for (int s = 0; s < EV_SIG_COUNT; s++)
            fprintf(f, " %s %+.3f", ev_signal_name(s), r->corr[s]);
        fputs("\n", f);
    }
    fprintf(f, "Evaluation: %s\n\n", evaluation);
    fprintf(f, "  %-11s %12s %-9s %10s %12s %12s %10s  %s\n", "effect", "value", "unit", "+-",
            "held-out E%", "RMSE kW", "dBIC", "");
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        const struct ev_candidate *c = &r->cand[e];
        int named = 0;
        for (int i = 0; i < r->n_effects; i++)
            named |= r->effects[i].effect == e && !r->effects[i].per_drive;
        if (!c->fitted) {
            fprintf(f, "  %-11s %12s   (%s)\n", ev_effect_info(e)->name, "-",
                    e == EV_EFFECT_CAPACITY  ? "needs measured SOC and current"
                    : e == EV_EFFECT_CLIMATE ? "needs air_temp_c, and drives at several "
                                               "temperatures to tell it from an accessory"
                                             : "no signature");
            continue;
        }
        fprintf(f, "  %-11s %12.4g %-9s %10.3g %12.2f %12.3f %10.1f  %s\n", ev_effect_info(e)->name,
                c->value, ev_effect_info(e)->unit, c->stderr_value, c->heldout_energy_error_pct,
                c->heldout_power_rmse_kw, c->delta_bic,
                named ? "<- named" : r->bound_of[e][0] ? "(outside its bound)"
                      : c->significant ? "(supported alone)" : "");
    }
    fputs("\n", f);
    if (r->n_effects == 0)
        fprintf(f, "Identified: none (%s)\n", r->reason);
    for (int i = 0; i < r->n_effects; i++) {
        const struct ev_loop_effect *e = &r->effects[i];
        if (e->per_drive) {
            fprintf(f, "%s the drives' own winds along the travel: %.3g m/s RMS (each drive's "
                       "below; a condition of the day, never applied)\n", i ? "  and" : "Identified:",
                    e->value);
            continue;
        }
        fprintf(f, "%s %s = %.4g %s (+- %.2g)%s", i ? "  and" : "Identified:",
                ev_effect_info(e->effect)->name, e->value, ev_effect_info(e->effect)->unit,
                e->plus_minus, e->scope == EV_SCOPE_DRIVE ? " [a condition of the drive]" : "");
        if (isfinite(e->from_s) || isfinite(e->to_s)) {
            fprintf(f, ", on from %.0f s", isfinite(e->from_s) ? e->from_s : 0.0);
            if (isfinite(e->to_s))
                fprintf(f, " to %.0f s", e->to_s);
            if (r->n_drives > 1)
                fprintf(f, " of %s", sources[e->drive]);
        }
        fputs("\n", f);
        if (e->ambiguous_with >= 0)
            fprintf(f, "  %s explains it about as well: the data cannot tell them apart\n",
                    name_of(e->ambiguous_with));
    }
    fprintf(f, "\n  %-8s %20s %16s %14s\n", "", "energy error [%]", "power RMSE [kW]",
            "SOC RMSE [%]");
    fprintf(f, "  %-8s %20.2f %16.3f %14.2f\n", "before", r->before.energy_error_pct,
            r->before.power_rmse_kw, r->before.soc_rmse_pct);
    fprintf(f, "  %-8s %20.2f %16.3f %14.2f\n", "after", r->after.energy_error_pct,
            r->after.power_rmse_kw, r->after.soc_rmse_pct);
    fputs("  (held-out part; energy error = (predicted - measured) / measured)\n", f);
    if (r->n_drives > 1) {
        fprintf(f, "\n  %-40s %8s %11s %11s %10s %9s %9s\n", "drive (whole)", "samples",
                "E% before", "E% after", "+- E%", "wind m/s", "clim. kW");
        for (size_t d = 0; d < r->n_drives; d++) {
            size_t k = strlen(sources[d]);
            char wind[16] = "-", clim[16] = "-";
            if (isfinite(per[d].headwind_mps))
                snprintf(wind, sizeof(wind), "%.2f", per[d].headwind_mps);
            if (isfinite(per[d].climate_kw))
                snprintf(clim, sizeof(clim), "%.2f", per[d].climate_kw);
            fprintf(f, "  %-40s %8zu %11.2f %11.2f %10.1f %9s %9s\n",
                    sources[d] + (k > 40 ? k - 40 : 0), per[d].samples,
                    per[d].before.energy_error_pct, per[d].after.energy_error_pct,
                    per[d].energy_interval_pct, wind, clim);
        }
    } else {
        fprintf(f, "\n  the drive as predicted: energy error %.2f %% (whole drive)",
                per[0].after.energy_error_pct);
        if (isfinite(per[0].energy_interval_pct))
            fprintf(f, ", within +- %.1f %% at %.0f %%", per[0].energy_interval_pct,
                    100.0 * r->interval_level);
        if (isfinite(per[0].climate_kw))
            fprintf(f, "; climate load %.2f kW", per[0].climate_kw);
        fputs("\n", f);
    }
    if (r->interval_method != EV_INTERVAL_NONE)
        fprintf(f, "  (+- E%%: the %.0f %% interval of each prediction, from %s)\n",
                100.0 * r->interval_level, interval_method(r->interval_method));
    if (isfinite(r->calib_interval_pct))
        fprintf(f, "  a profile calibrated on these drives predicts a new one within +- %.1f %% "
                   "(at %.0f %%)\n", r->calib_interval_pct, 100.0 * r->interval_level);
}

static int ends_with(const char *s, const char *tail)
{
    size_t a = strlen(s), b = strlen(tail);
    return a > b && strcmp(s + a - b, tail) == 0;
}

/* SVG directly; PNG through rsvg-convert (Debian's librsvg2-bin) from a temporary SVG. */
static int write_plot(const char *path, const struct ev_vehicle *v, const struct ev_meas *m,
                      const struct ev_loop_report *r, size_t n_fit)
{
    char err[640], tmp[4096], prog[] = "rsvg-convert", opt_o[] = "-o", out[4096];
    pid_t pid;
    int status = 0;
    char *args[5];

    if (ends_with(path, ".svg")) {
        if (plot_loop_svg(path, v, m, r, n_fit, err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem residual: %s\n", err);
            return -1;
        }
        return 0;
    }
    snprintf(tmp, sizeof(tmp), "%s.tmp.svg", path);
    if (plot_loop_svg(tmp, v, m, r, n_fit, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem residual: %s\n", err);
        return -1;
    }
    snprintf(out, sizeof(out), "%s", path);
    args[0] = prog;
    args[1] = opt_o;
    args[2] = out;
    args[3] = tmp;
    args[4] = NULL;
    if (posix_spawnp(&pid, "rsvg-convert", NULL, NULL, args, environ) != 0 ||
        waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        fprintf(stderr, "evtelem residual: --plot %s: PNG needs rsvg-convert (Debian package "
                        "librsvg2-bin); the SVG is at %s\n", path, tmp);
        return -1;
    }
    unlink(tmp);
    return 0;
}

/* The keys one effect changes, from the vehicle with the effects applied. */
static void write_effect_keys(FILE *f, const struct ev_vehicle *v, const struct ev_vehicle *orig,
                              int e, int aux_measured)
{
    switch (e) {
    case EV_EFFECT_ACCESSORY:
        /* where the drives measured the accessories, the load they did not see is extra */
        if (aux_measured)
            fprintf(f, "\n[accessories]\nextra_w = %.6g\n",
                    orig->accessory_extra_w + v->accessory_w - orig->accessory_w);
        else
            fprintf(f, "\n[accessories]\ntotal_w = %.6g\n",
                    v->accessory_w - v->accessory_extra_w);
        break;
    case EV_EFFECT_MASS:
        fprintf(f, "\n[vehicle]\npayload_kg = %.6g\n", v->body.payload_kg > 0.0 ? v->body.payload_kg : 0.0);
        if (v->body.payload_kg < 0.0)
            fprintf(f, "mass_unloaded_kg = %.6g\n", v->body.mass_unloaded_kg + v->body.payload_kg);
        if (v->roadload.enabled) /* the coefficients still hold for the mass they were for */
            fprintf(f, "\n[roadload]\nmass_kg = %.6g\n", orig->roadload.mass_ref_kg);
        break;
    case EV_EFFECT_HEADWIND:
        fprintf(f, "\n[environment]\nwind_mps = %.6g\nwind_angle_deg = %.6g\n", v->env.wind_mps,
                v->env.wind_angle_deg);
        break;
    case EV_EFFECT_ROLLING:
    case EV_EFFECT_DRAG_AREA:
        if (v->roadload.enabled)
            fprintf(f, "\n[roadload]\na_n = %.6g\nb_n_per_mps = %.6g\nc_n_per_mps2 = %.6g\n",
                    v->roadload.a_n, v->roadload.b_n_per_mps, v->roadload.c_n_per_mps2);
        else if (e == EV_EFFECT_ROLLING && v->rolling_model == EV_ROLLING_ADVANCED)
            fprintf(f, "\n[rolling]\na_rr = %.6g\n", v->rolling.a_rr);
        else if (e == EV_EFFECT_ROLLING)
            fprintf(f, "\n[vehicle]\ncrr = %.6g\n", v->body.crr);
        else if (v->aero_model == EV_AERO_ADVANCED)
            fprintf(f, "\n[aero]\na_d = %.6g\n", v->aero.a_d);
        else
            fprintf(f, "\n[vehicle]\ncd = %.6g\n", v->body.cd);
        break;
    case EV_EFFECT_DRIVETRAIN:
        if (v->motor.use_map) {
            fputs("\n[efficiency_map]\nspeed_rpm = ", f);
            for (int i = 0; i < v->motor.eff_map.nx; i++)
                fprintf(f, "%s%.6g", i ? ", " : "", v->motor.eff_map.x[i]);
            fputs("\ntorque_nm = ", f);
            for (int i = 0; i < v->motor.eff_map.ny; i++)
                fprintf(f, "%s%.6g", i ? ", " : "", v->motor.eff_map.y[i]);
            fputs("\n", f);
            for (int iy = 0; iy < v->motor.eff_map.ny; iy++) {
                fputs("efficiency = ", f);
                for (int ix = 0; ix < v->motor.eff_map.nx; ix++)
                    fprintf(f, "%s%.4f", ix ? ", " : "", v->motor.eff_map.z[iy][ix]);
                fputs("\n", f);
            }
        } else {
            /* [motor] efficiency clears a speed limit: give it back */
            fprintf(f, "\n[motor]\nefficiency = %.6g\n", v->motor.efficiency);
            if (orig->motor.max_speed_rpm > 0.0)
                fprintf(f, "max_speed_rpm = %.6g\n", orig->motor.max_speed_rpm);
        }
        break;
    case EV_EFFECT_REGEN:
        fprintf(f, "\n[motor]\nregen_ratio = %.6g\n", v->motor.regen_ratio);
        if (!(v->motor.regen_current_limit_a > 0.0))
            fprintf(f, "regen_current_limit_a = %.6g\n", v->motor.current_limit_a);
        break;
    case EV_EFFECT_CAPACITY:
        fprintf(f, "\n[battery]\ncapacity_factor = %.6g\n", v->pack.capacity_factor);
        break;
    default:
        break;
    }
}

/* Writes a profile that names the original vehicle and overrides what the effects change. */
static int write_apply(const char *path, const char *vehicle_spec, const char *const *sets,
                       int n_sets, const struct ev_vehicle *orig, const struct ev_loop_report *r,
                       const struct ev_meas *ms, size_t nd, const char *source)
{
    static struct ev_vehicle v;
    FILE *f;
    char abs[4096];
    int done[EV_EFFECT_COUNT] = {0}, aux_measured = 0, n_car = 0, k = 0;

    for (size_t i = 0; i < nd; i++)
        aux_measured |= ms[i].accessory_w != NULL;
    for (int i = 0; i < r->n_effects; i++)
        n_car += r->effects[i].scope == EV_SCOPE_VEHICLE;

    if (n_car == 0) {
        fprintf(stderr, "evtelem residual: --apply %s: no property of the car identified%s, "
                        "nothing written\n", path,
                r->n_effects ? " (only the days' conditions, which a profile never carries)" : "");
        return 0;
    }
    v = *orig;
    ev_loop_apply(&v, r, ms, nd);
    if (vehicle_spec[0] != '/' && (strchr(vehicle_spec, '/') || strstr(vehicle_spec, ".ini"))) {
        char cwd[2048];
        /* a file: name it by absolute path so the written profile works from anywhere */
        if (getcwd(cwd, sizeof(cwd)))
            snprintf(abs, sizeof(abs), "%s/%s", cwd, vehicle_spec);
        else
            snprintf(abs, sizeof(abs), "%s", vehicle_spec);
    } else {
        snprintf(abs, sizeof(abs), "%s", vehicle_spec);
    }
    f = fopen(path, "w");
    if (!f) {
        fprintf(stderr, "evtelem residual: %s: %s\n", path, strerror(errno));
        return -1;
    }
    fputs("# Written by evtelem residual:", f);
    for (int i = 0; i < r->n_effects; i++) {
        const struct ev_loop_effect *e = &r->effects[i];
        if (e->scope != EV_SCOPE_VEHICLE)
            continue;
        fprintf(f, "%s %s = %.6g %s", k++ ? "," : "", ev_effect_info(e->effect)->name, e->value,
                ev_effect_info(e->effect)->unit);
        if (isfinite(e->from_s) || isfinite(e->to_s))
            fprintf(f, " (switching: written as its share of the drive)");
    }
    fprintf(f, ", identified on %s.\n[vehicle]\npreset = %s\n", source, abs);
    /* the --set overrides the analysis ran with, then the effects (which include them) */
    for (int i = 0; i < n_sets; i++) {
        const char *dot = strchr(sets[i], '.'), *eq = strchr(sets[i], '=');
        if (dot && eq && dot < eq)
            fprintf(f, "\n[%.*s]\n%.*s = %s\n", (int)(dot - sets[i]), sets[i], (int)(eq - dot - 1),
                    dot + 1, eq + 1);
    }
    for (int i = 0; i < r->n_effects; i++) {
        int e = r->effects[i].effect;
        /* rolling and drag_area share [roadload]: write it once */
        int key = (v.roadload.enabled && e == EV_EFFECT_DRAG_AREA) ? EV_EFFECT_ROLLING : e;
        if (done[key] || r->effects[i].scope != EV_SCOPE_VEHICLE)
            continue;
        done[key] = 1;
        write_effect_keys(f, &v, orig, e, aux_measured);
    }
    if (isfinite(r->calib_interval_pct)) /* how far to trust what the profile predicts */
        fprintf(f, "\n[calibration]\nenergy_interval_pct = %.4g\ninterval_level = %.4g\n"
                   "drives = %zu\n", r->calib_interval_pct, r->interval_level, r->n_drives);
    if (fclose(f) != 0) {
        fprintf(stderr, "evtelem residual: %s: write failed: %s\n", path, strerror(errno));
        return -1;
    }
    return 0;
}

int cmd_residual(int argc, char **argv)
{
    static struct residual_args a;
    const char *vehicle, *db, *plot, *apply;
    const char *pg, *vehicle_id; /* --pg: the central archive instead of --db */
    const char *const *files = a.files;
    const int *kinds = a.kinds;
    const long long *sessions = a.sessions;
    const char **sets = a.sets.v;
    int n_files, n_comparison, n_sessions, n_sets, json, rc, first;
    size_t nd = 0;
    static struct ev_vehicle veh;
    struct drive *drv = NULL;
    struct ev_meas *ms = NULL;
    struct ev_loop_drive_report *per = NULL;
    char **sources = NULL;
    struct ev_loop_opts lo;
    struct ev_loop_report rep;
    char err[1024], evaluation[256], session_profile[512], what[700];
    char *session_sets_buf = NULL;
    unsigned only;
    static struct drive_colmap cmap, cmap_cli;

    memset(&a, 0, sizeof(a));
    if ((rc = opts_parse(&cmd_residual_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    rc = 1;
    vehicle = a.vehicle;
    db = a.db;
    plot = a.plot;
    apply = a.apply;
    pg = a.pg;
    vehicle_id = a.vehicle_id;
    n_files = a.n_files;
    n_comparison = a.n_comparison;
    n_sessions = a.n_sessions;
    n_sets = a.sets.n;
    json = a.json;
    only = a.only;
    if ((pg && (db || !vehicle_id)) || (vehicle_id && !pg)) {
        fputs("evtelem residual: --pg CONNINFO and --vehicle-id ID go together, instead of --db\n",
              stderr);
        return 2;
    }
    if (pg) {
        char w[640];
        int wrc = pga_conninfo_check(pg, w, sizeof(w));
        if (wrc != 0)
            fprintf(stderr, "evtelem residual: --pg: %s%s\n", wrc > 0 ? "warning: " : "", w);
        if (wrc < 0)
            return 2;
        db = pg; /* the checks and the profile below apply to either archive */
    }
    if (first < argc || (n_files == 0 && !db) || (!vehicle && !db)) {
        fprintf(stderr, "evtelem residual: %s\nTry 'evtelem residual --help'.\n",
                first < argc ? "unexpected argument"
                : n_files == 0 && !db
                    ? "give exactly one of --comparison and --db, or --drive FILE (repeatable)"
                    : n_comparison ? "--vehicle is required with --comparison"
                                   : "--vehicle is required with --drive");
        return 2;
    }
    if (db && n_sessions == 0) {
        fputs("evtelem residual: --db needs --session N\n", stderr);
        return 2;
    }
    if (!db && n_sessions > 0) {
        fputs("evtelem residual: --session needs --db FILE\n", stderr);
        return 2;
    }
    if (plot && !ends_with(plot, ".svg") && !ends_with(plot, ".png")) {
        fprintf(stderr, "evtelem residual: --plot %s: the name must end in .svg or .png\n", plot);
        return 2;
    }
    if (db) {
        /* the vehicle the (first) session ran with: its profile and overrides (archive schema
         * 2), unless --vehicle names another; the --set options apply on top */
        char *st_text = NULL;
        int k;
        if ((pg ? residual_pg_profile(pg, vehicle_id, sessions[0], session_profile,
                                      sizeof(session_profile), &st_text, err, sizeof(err))
                : export_session_profile(db, sessions[0], session_profile,
                                         sizeof(session_profile), &st_text, err,
                                         sizeof(err))) != 0) {
            fprintf(stderr, "evtelem residual: %s\n", err);
            return 1;
        }
        if (!vehicle && !session_profile[0]) {
            free(st_text);
            fprintf(stderr, "evtelem residual: %s session %lld: no profile recorded; give "
                            "--vehicle\n", db, sessions[0]);
            return 2;
        }
        if (!vehicle || strcmp(vehicle, session_profile) == 0) {
            const char *tmp[MAX_SETS];
            k = profile_sets_split(st_text, &session_sets_buf, tmp, MAX_SETS);
            if (k + n_sets > MAX_SETS) {
                free(st_text);
                fprintf(stderr, "evtelem residual: more than %d overrides\n", MAX_SETS);
                return 2;
            }
            memmove(sets + k, sets, (size_t)n_sets * sizeof(sets[0]));
            memcpy(sets, tmp, (size_t)k * sizeof(sets[0]));
            n_sets += k;
            if (!vehicle)
                vehicle = session_profile;
        }
        free(st_text);
    }
    if (profile_load(&veh, vehicle, sets, n_sets, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem residual: %s\n", err);
        goto out;
    }
    /* the drive tables' column map: the profile's [columns], then --columns over it */
    memset(&cmap, 0, sizeof(cmap));
    memset(&cmap_cli, 0, sizeof(cmap_cli));
    if (drive_colmap_profile(&cmap, vehicle, err, sizeof(err)) != 0 ||
        (a.columns && drive_colmap_read(&cmap_cli, a.columns, err, sizeof(err)) != 0)) {
        fprintf(stderr, "evtelem residual: %s\n", err);
        goto out;
    }
    for (int i = 0; i < cmap_cli.n; i++) {
        int k = 0;
        while (k < cmap.n && strcmp(cmap.e[k].ours, cmap_cli.e[i].ours) != 0)
            k++;
        if (k == cmap.n && cmap.n >= DRIVE_COLMAP_MAX) {
            fprintf(stderr, "evtelem residual: %s: more than %d columns mapped with the "
                            "profile's\n", a.columns, DRIVE_COLMAP_MAX);
            goto out;
        }
        cmap.e[k] = cmap_cli.e[i];
        cmap.n += k == cmap.n;
    }
    nd = (size_t)n_files + (size_t)n_sessions;
    drv = calloc(nd, sizeof(*drv));
    ms = calloc(nd, sizeof(*ms));
    per = calloc(nd, sizeof(*per));
    sources = calloc(nd, sizeof(*sources));
    if (!drv || !ms || !per || !sources) {
        fputs("evtelem residual: out of memory\n", stderr);
        goto out;
    }
    for (size_t i = 0; i < nd; i++) {
        int r;
        if (i >= (size_t)n_files && !pg) /* a session cut short is said to be so */
            export_warn_state("evtelem residual", db, sessions[i - (size_t)n_files]);
        if (i < (size_t)n_files)
            r = kinds[i] == IN_COMPARISON ? drive_read_comparison(&drv[i], files[i], err, sizeof(err))
                                          : drive_read_file(&drv[i], files[i], &cmap, err,
                                                            sizeof(err));
        else
            r = pg ? drive_read_pg(&drv[i], pg, vehicle_id, sessions[i - (size_t)n_files], err,
                                   sizeof(err))
                   : drive_read_db(&drv[i], db, sessions[i - (size_t)n_files], err, sizeof(err));
        if (r != 0 || drive_finish(&drv[i], 120.0, err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem residual: %s\n", err);
            goto out;
        }
        if (drv[i].ignored[0])
            fprintf(stderr, "evtelem residual: %s: ignored columns: %s\n", drv[i].source,
                    drv[i].ignored);
        if (drv[i].notes[0])
            fprintf(stderr, "evtelem residual: %s: %s\n", drv[i].source, drv[i].notes);
        if (drv[i].gap_s > 0.0)
            fprintf(stderr, "evtelem residual: %s: %.0f s in gaps, left out\n", drv[i].source,
                    drv[i].gap_s);
        ms[i] = drv[i].m;
        sources[i] = drv[i].source;
    }
    ev_loop_defaults(&lo);
    lo.effects = only;
    if (veh.calib.interval_level == lo.interval_level && veh.calib.drives >= 3)
        lo.prior_interval_pct = veh.calib.energy_interval_pct; /* what its calibration held */
    if (ev_loop_analyze(&veh, ms, nd, &lo, &rep, per) != 0) {
        fprintf(stderr, "evtelem residual: %s: the analysis failed (too few measured samples to "
                        "fit, or the vehicle cannot be simulated)\n", sources[0]);
        goto out;
    }
    if (rep.grade_clamped > 0)
        fprintf(stderr, "evtelem residual: warning: %zu steps hit the 35 %% grade clamp after "
                        "the elevation was smoothed over 150 m of travel\n", rep.grade_clamped);
    if (rep.leave_one_out)
        snprintf(evaluation, sizeof(evaluation),
                 "leave one drive out: each of the %zu drives predicted from a fit on the other "
                 "%zu (%zu samples)", nd, nd - 1, rep.n_samples);
    else if (nd == 1)
        snprintf(evaluation, sizeof(evaluation),
                 "fit on the first %zu samples (70 %%), scored on the last %zu (30 %%)", rep.n_fit,
                 rep.n_heldout);
    else
        snprintf(evaluation, sizeof(evaluation),
                 "fit on the first 70 %% of each drive (%zu samples), scored on the last 30 %% "
                 "(%zu)", rep.n_fit, rep.n_heldout);
    for (size_t d = 0; d < nd; d++)
        if (ms[d].d.dt_s < rep.step_s) { /* (loop.h: the drive averaged to the loop's step) */
            size_t len = strlen(evaluation);
            snprintf(evaluation + len, sizeof(evaluation) - len,
                     "; analysed in %g s steps (samples of %g s averaged)", rep.step_s,
                     ms[d].d.dt_s);
            break;
        }
    if (json)
        print_json(&rep, per, sources, evaluation, json == 2);
    else
        print_text(&rep, per, sources, evaluation);
    if (plot && write_plot(plot, &veh, &ms[0], &rep,
                           rep.leave_one_out ? 0 : (size_t)((double)ms[0].d.n * 0.7)) != 0)
        goto out;
    if (nd == 1)
        snprintf(what, sizeof(what), "%s", sources[0]);
    else
        snprintf(what, sizeof(what), "%zu drives (%.500s, ...)", nd, sources[0]);
    if (apply && write_apply(apply, vehicle, sets, n_sets, &veh, &rep, ms, nd, what) != 0)
        goto out;
    if (fflush(stdout) != 0) {
        fprintf(stderr, "evtelem residual: writing the results: %s\n", strerror(errno));
        goto out;
    }
    rc = 0;
out:
    for (size_t i = 0; drv && i < nd; i++)
        drive_free(&drv[i]);
    free(drv);
    free(ms);
    free(per);
    free(sources);
    free(session_sets_buf);
    return rc;
}
