/* cmd_residual: `evtelem residual`, the measured-data loop: residual, effect, before/after. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#include "commands.h"
#include "export.h"
#include "output.h"
#include "plot.h"
#include "profile.h"
#include "residual.h"
#include "residual_in.h"
#include "residual_pg.h"
#include "route.h"
#include "units.h"

#define MAX_SETS 64

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelem residual - find what the model lacks on a measured drive\n"
"\n"
"SYNOPSIS\n"
"    evtelem residual (--vehicle PRESET|FILE --comparison FILE | [--vehicle ...] --db FILE\n"
"                     --session N | [--vehicle ...] --pg CONNINFO --vehicle-id ID --session N)\n"
"                     [--json|--json-extended] [--plot FILE.svg|FILE.png] [--apply FILE.ini]\n"
"                     [--set SECTION.KEY=VALUE]...\n"
"\n"
"DESCRIPTION\n"
"    Re-runs the vehicle model in shadow mode on the drive's measured speed and elevation and\n"
"    takes the residual in battery power (measured - predicted) and SOC. Then, for each effect\n"
"    of the vocabulary (accessory kW, mass kg, headwind m/s, rolling N, drag_area m^2,\n"
"    drivetrain and regen fractions, capacity fraction), adds it to the model with one\n"
"    parameter, fits it by least squares on the first 70 % of the drive and scores it on the\n"
"    last 30 %. An effect is named only when the data support it strongly (BIC) and it\n"
"    improves the held-out error; otherwise the answer is none. Two effects that explain the\n"
"    residual about equally are both reported. See docs/residual.md.\n"
"\n"
"OPTIONS\n"
"    --vehicle PRESET|FILE   the declared vehicle (profile contract: docs/profile.md); with\n"
"                            --db it defaults to the profile the session ran with, and the\n"
"                            session's profile overrides apply first (then --set's)\n"
"    --comparison FILE       the thesis's comparison file (ch. 5 section 3.2): 1 Hz rows of\n"
"                            speed mph, elevation m, distance mi, SOC %, voltage V,\n"
"                            current A, power kW, energy kWh; discharge current and power\n"
"                            negative; whitespace, tab or comma separated; header optional.\n"
"                            A constant SOC or current column counts as not measured.\n"
"    --db FILE --session N   a session of the evtelem archive (evtelem ingest, evtelemd),\n"
"                            read at 1 Hz\n"
"    --pg CONNINFO --vehicle-id ID --session N\n"
"                            a session of the fleet's central archive (PostgreSQL: evtelem\n"
"                            push's full-rate rows, else evtelem collect's snapshots), read\n"
"                            at 1 Hz as --db reads a car's (docs/fleet.md)\n"
"    --json                  one JSON object with exactly the keys identified, before,\n"
"                            after, evaluation, candidates (docs/residual.md)\n"
"    --json-extended         the same with uncertainties, SOC errors, BIC, ambiguous_with,\n"
"                            second_effect, confident and the residual's statistics\n"
"    --plot FILE.svg|.png    residual against time and against the most correlated signal,\n"
"                            before and after (PNG through rsvg-convert, librsvg2-bin)\n"
"    --apply FILE.ini        write a profile: the vehicle with the identified effect added\n"
"    --set SECTION.KEY=VALUE override a profile key (repeatable)\n"
"    -h, --help              this help\n"
"\n"
"EXIT STATUS\n"
"    0 analysed (whether or not an effect was found), 1 bad input, 2 usage error.\n"
"\n"
"EXAMPLE\n"
"    evtelem synth --vehicle gmc-jimmy --effect mass=300 --seed 4 -o drive.txt\n"
"    evtelem residual --vehicle gmc-jimmy --comparison drive.txt\n",
        f);
}

static void print_num(FILE *f, double x)
{
    out_json_num(f, x);
}

static const char *name_of(int e)
{
    return e >= 0 ? ev_effect_info(e)->name : "none";
}

static void print_json(const struct ev_residual_report *r, const char *evaluation, int ext)
{
    FILE *f = stdout;

    fputs("{\"identified\": ", f);
    if (r->chosen >= 0) {
        fputs("{\"effect\": ", f);
        out_json_str(f, ev_effect_info(r->chosen)->name);
        fputs(", \"value\": ", f);
        print_num(f, r->cand[r->chosen].value);
        fputs(", \"unit\": ", f);
        out_json_str(f, ev_effect_info(r->chosen)->unit);
        if (ext) {
            fputs(", \"uncertainty\": ", f);
            print_num(f, r->cand[r->chosen].stderr_value);
        }
        fputs("}", f);
    } else {
        fputs("null", f);
    }
    fputs(", \"before\": {\"energy_error_pct\": ", f);
    print_num(f, r->before_energy_error_pct);
    fputs(", \"power_rmse_kw\": ", f);
    print_num(f, r->before_power_rmse_kw);
    if (ext) {
        fputs(", \"soc_rmse_pct\": ", f);
        print_num(f, r->before_soc_rmse_pct);
    }
    fputs("}, \"after\": {\"energy_error_pct\": ", f);
    print_num(f, r->after_energy_error_pct);
    fputs(", \"power_rmse_kw\": ", f);
    print_num(f, r->after_power_rmse_kw);
    if (ext) {
        fputs(", \"soc_rmse_pct\": ", f);
        print_num(f, r->after_soc_rmse_pct);
    }
    fputs("}, \"evaluation\": ", f);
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
        print_num(f, c->value);
        fputs(", \"unit\": ", f);
        out_json_str(f, ev_effect_info(e)->unit);
        fputs(", \"heldout_energy_error_pct\": ", f);
        print_num(f, c->heldout_energy_error_pct);
        fputs(", \"heldout_power_rmse_kw\": ", f);
        print_num(f, c->heldout_power_rmse_kw);
        if (ext) {
            fputs(", \"uncertainty\": ", f);
            print_num(f, c->stderr_value);
            fputs(", \"heldout_soc_rmse_pct\": ", f);
            print_num(f, c->heldout_soc_rmse_pct);
            fputs(", \"delta_bic\": ", f);
            print_num(f, c->delta_bic);
            fprintf(f, ", \"significant\": %s", c->significant ? "true" : "false");
        }
        fputs("}", f);
    }
    if (!ext) {
        fputs("]}\n", f);
        return;
    }
    fputs("], \"ambiguous_with\": ", f);
    if (r->ambiguous_with >= 0)
        out_json_str(f, name_of(r->ambiguous_with));
    else
        fputs("null", f);
    fputs(", \"second_effect\": ", f);
    if (r->second_effect >= 0)
        out_json_str(f, name_of(r->second_effect));
    else
        fputs("null", f);
    fprintf(f, ", \"confident\": %s, \"samples\": %zu, \"fit_samples\": %zu, \"residual\": "
               "{\"mean_kw\": ",
            r->confident ? "true" : "false", r->n, r->n_fit);
    print_num(f, r->residual_mean_kw);
    fputs(", \"sd_kw\": ", f);
    print_num(f, r->residual_sd_kw);
    fputs(", \"correlation\": {", f);
    for (int s = 0; s < EV_SIG_COUNT; s++) {
        fprintf(f, "%s\"%s\": ", s ? ", " : "", ev_signal_name(s));
        print_num(f, r->corr[s]);
    }
    fputs("}}}\n", f);
}

static void print_text(const struct ev_residual_report *r, const char *file, const char *evaluation)
{
    FILE *f = stdout;

    fprintf(f, "Residual of %s: %zu samples; measured - predicted battery power: mean %.3f kW, "
               "sd %.3f kW\n",
            file, r->n, r->residual_mean_kw, r->residual_sd_kw);
    fputs("Pearson correlation with:", f);
    for (int s = 0; s < EV_SIG_COUNT; s++)
        fprintf(f, " %s %+.3f", ev_signal_name(s), r->corr[s]);
    fprintf(f, "\nEvaluation: %s\n\n", evaluation);
    fprintf(f, "  %-11s %12s %-9s %10s %12s %12s %10s  %s\n", "effect", "value", "unit", "+-",
            "held-out E%", "RMSE kW", "dBIC", "");
    for (int e = 0; e < EV_EFFECT_COUNT; e++) {
        const struct ev_candidate *c = &r->cand[e];
        if (!c->fitted) {
            fprintf(f, "  %-11s %12s   (no measured SOC)\n", ev_effect_info(e)->name, "-");
            continue;
        }
        fprintf(f, "  %-11s %12.4g %-9s %10.3g %12.2f %12.3f %10.1f  %s\n", ev_effect_info(e)->name,
                c->value, ev_effect_info(e)->unit, c->stderr_value, c->heldout_energy_error_pct,
                c->heldout_power_rmse_kw, c->delta_bic,
                e == r->chosen ? "<- identified" : c->significant ? "(supported)" : "");
    }
    fputs("\n", f);
    if (r->chosen >= 0) {
        fprintf(f, "Identified: %s = %.4g %s (+- %.2g)%s\n", ev_effect_info(r->chosen)->name,
                r->cand[r->chosen].value, ev_effect_info(r->chosen)->unit,
                r->cand[r->chosen].stderr_value, r->confident ? "" : "  [low confidence]");
        if (r->ambiguous_with >= 0)
            fprintf(f, "  %s explains the residual about as well: the data cannot tell them apart\n",
                    name_of(r->ambiguous_with));
        if (r->second_effect >= 0)
            fprintf(f, "  adding %s on top still helps: the residual is not one effect of the "
                       "vocabulary\n",
                    name_of(r->second_effect));
    } else {
        fputs("Identified: none (no effect improves the held-out error significantly)\n", f);
    }
    fprintf(f, "\n  %-8s %20s %16s %14s\n", "", "energy error [%]", "power RMSE [kW]",
            "SOC RMSE [%]");
    fprintf(f, "  %-8s %20.2f %16.3f %14.2f\n", "before", r->before_energy_error_pct,
            r->before_power_rmse_kw, r->before_soc_rmse_pct);
    fprintf(f, "  %-8s %20.2f %16.3f %14.2f\n", "after", r->after_energy_error_pct,
            r->after_power_rmse_kw, r->after_soc_rmse_pct);
    fputs("  (held-out part; energy error = (predicted - measured) / measured)\n", f);
}

static int ends_with(const char *s, const char *tail)
{
    size_t a = strlen(s), b = strlen(tail);
    return a > b && strcmp(s + a - b, tail) == 0;
}

/* SVG directly; PNG through rsvg-convert (Debian's librsvg2-bin) from a temporary SVG. */
static int write_plot(const char *path, const struct ev_vehicle *v, const struct ev_drive *d,
                      const struct ev_residual_opts *o, const struct ev_residual_report *r)
{
    char err[640], tmp[4096], prog[] = "rsvg-convert", opt_o[] = "-o", out[4096];
    pid_t pid;
    int status = 0;
    char *args[5];

    if (ends_with(path, ".svg")) {
        if (plot_residual_svg(path, v, d, o, r, err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem residual: %s\n", err);
            return -1;
        }
        return 0;
    }
    snprintf(tmp, sizeof(tmp), "%s.tmp.svg", path);
    if (plot_residual_svg(tmp, v, d, o, r, err, sizeof(err)) != 0) {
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

/* Writes a profile that names the original vehicle and overrides what the effect changes. */
static int write_apply(const char *path, const char *vehicle_spec, const char *const *sets,
                       int n_sets, const struct ev_vehicle *orig,
                       const struct ev_residual_report *r, const char *source)
{
    static struct ev_vehicle v;
    FILE *f;
    char abs[4096];
    int e = r->chosen;

    if (e < 0) {
        fprintf(stderr, "evtelem residual: --apply %s: no effect identified, nothing written\n", path);
        return 0;
    }
    v = *orig;
    ev_effect_apply(&v, e, r->cand[e].value);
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
    fprintf(f, "# Written by evtelem residual: %s = %.6g %s identified on %s.\n",
            ev_effect_info(e)->name, r->cand[e].value, ev_effect_info(e)->unit, source);
    fprintf(f, "[vehicle]\npreset = %s\n", abs);
    /* the --set overrides the analysis ran with, then the effect (which already includes them) */
    for (int i = 0; i < n_sets; i++) {
        const char *dot = strchr(sets[i], '.'), *eq = strchr(sets[i], '=');
        if (dot && eq && dot < eq)
            fprintf(f, "\n[%.*s]\n%.*s = %s\n", (int)(dot - sets[i]), sets[i], (int)(eq - dot - 1),
                    dot + 1, eq + 1);
    }
    switch (e) {
    case EV_EFFECT_ACCESSORY:
        fprintf(f, "\n[accessories]\ntotal_w = %.6g\n", v.accessory_w);
        break;
    case EV_EFFECT_MASS:
        fprintf(f, "\n[vehicle]\npayload_kg = %.6g\n", v.body.payload_kg > 0.0 ? v.body.payload_kg : 0.0);
        if (v.body.payload_kg < 0.0)
            fprintf(f, "mass_unloaded_kg = %.6g\n", v.body.mass_unloaded_kg + v.body.payload_kg);
        break;
    case EV_EFFECT_HEADWIND:
        fprintf(f, "\n[environment]\nwind_mps = %.6g\nwind_angle_deg = %.6g\n", v.env.wind_mps,
                v.env.wind_angle_deg);
        break;
    case EV_EFFECT_ROLLING:
        if (v.rolling_model == EV_ROLLING_ADVANCED)
            fprintf(f, "\n[rolling]\na_rr = %.6g\n", v.rolling.a_rr);
        else
            fprintf(f, "\n[vehicle]\ncrr = %.6g\n", v.body.crr);
        break;
    case EV_EFFECT_DRAG_AREA:
        if (v.aero_model == EV_AERO_ADVANCED)
            fprintf(f, "\n[aero]\na_d = %.6g\n", v.aero.a_d);
        else
            fprintf(f, "\n[vehicle]\ncd = %.6g\n", v.body.cd);
        break;
    case EV_EFFECT_DRIVETRAIN:
        if (v.motor.use_map) {
            fputs("\n[efficiency_map]\nspeed_rpm = ", f);
            for (int i = 0; i < v.motor.eff_map.nx; i++)
                fprintf(f, "%s%.6g", i ? ", " : "", v.motor.eff_map.x[i]);
            fputs("\ntorque_nm = ", f);
            for (int i = 0; i < v.motor.eff_map.ny; i++)
                fprintf(f, "%s%.6g", i ? ", " : "", v.motor.eff_map.y[i]);
            fputs("\n", f);
            for (int iy = 0; iy < v.motor.eff_map.ny; iy++) {
                fputs("efficiency = ", f);
                for (int ix = 0; ix < v.motor.eff_map.nx; ix++)
                    fprintf(f, "%s%.4f", ix ? ", " : "", v.motor.eff_map.z[iy][ix]);
                fputs("\n", f);
            }
        } else {
            fprintf(f, "\n[motor]\nefficiency = %.6g\n", v.motor.efficiency);
        }
        break;
    case EV_EFFECT_REGEN:
        fprintf(f, "\n[motor]\nregen_ratio = %.6g\n", v.motor.regen_ratio);
        if (!(v.motor.regen_current_limit_a > 0.0))
            fprintf(f, "regen_current_limit_a = %.6g\n", v.motor.current_limit_a);
        break;
    case EV_EFFECT_CAPACITY:
        fprintf(f, "\n[battery]\ncapacity_factor = %.6g\n", v.pack.capacity_factor);
        break;
    default:
        break;
    }
    if (fclose(f) != 0) {
        fprintf(stderr, "evtelem residual: %s: write failed: %s\n", path, strerror(errno));
        return -1;
    }
    return 0;
}

int cmd_residual(int argc, char **argv)
{
    static const struct option opts[] = {
        {"vehicle", required_argument, NULL, 'v'}, {"comparison", required_argument, NULL, 'c'},
        {"db", required_argument, NULL, 'd'},      {"session", required_argument, NULL, 'n'},
        {"pg", required_argument, NULL, 'g'},      {"vehicle-id", required_argument, NULL, 'i'},
        {"json", no_argument, NULL, 'j'},          {"plot", required_argument, NULL, 'p'},
        {"json-extended", no_argument, NULL, 'J'},
        {"apply", required_argument, NULL, 'a'},   {"set", required_argument, NULL, 'S'},
        {"help", no_argument, NULL, 'h'},          {NULL, 0, NULL, 0}};
    const char *vehicle = NULL, *comparison = NULL, *db = NULL, *plot = NULL, *apply = NULL;
    const char *pg = NULL, *vehicle_id = NULL; /* --pg: the central archive instead of --db */
    long long session = 0;

    const char *sets[MAX_SETS];
    int n_sets = 0, json = 0, c, rc = 1;
    static struct ev_vehicle veh;
    struct residual_in in;
    struct ev_residual_opts ro;
    struct ev_residual_report rep;
    char err[640], evaluation[160], session_profile[512];
    char *session_sets_buf = NULL;

    memset(&in, 0, sizeof(in));
    optind = 1;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
        switch (c) {
        case 'v': vehicle = optarg; break;
        case 'c': comparison = optarg; break;
        case 'd': db = optarg; break;
        case 'g': pg = optarg; break;
        case 'i': vehicle_id = optarg; break;
        case 'n': {
            char *end;
            session = strtoll(optarg, &end, 10);
            if (end == optarg || *end || session < 1) {
                fprintf(stderr, "evtelem residual: --session '%s': a session id\n", optarg);
                return 2;
            }
            break;
        }
        case 'j': json = 1; break;
        case 'J': json = 2; break;
        case 'p': plot = optarg; break;
        case 'a': apply = optarg; break;
        case 'S':
            if (n_sets == MAX_SETS) {
                fprintf(stderr, "evtelem residual: more than %d --set options\n", MAX_SETS);
                return 2;
            }
            sets[n_sets++] = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            fprintf(stderr, "evtelem residual: %s: unknown option or missing value\n"
                            "Try 'evtelem residual --help'.\n", argv[optind - 1]);
            return 2;
        }
    }
    if ((pg && (db || !vehicle_id)) || (vehicle_id && !pg)) {
        fputs("evtelem residual: --pg CONNINFO --vehicle-id ID go together, instead of --db\n",
              stderr);
        return 2;
    }
    if (pg)
        db = pg; /* the checks below apply to either archive */
    if (optind < argc || (!vehicle && !db) || (!comparison == !db)) {
        fprintf(stderr, "evtelem residual: %s\nTry 'evtelem residual --help'.\n",
                optind < argc ? "unexpected argument"
                : !comparison == !db ? "give exactly one of --comparison and --db"
                                     : "--vehicle is required with --comparison");
        return 2;
    }
    if (db && session < 1) {
        fputs("evtelem residual: --db needs --session N\n", stderr);
        return 2;
    }
    if (db) {
        /* the vehicle the session ran with: its profile and overrides (archive schema 2), unless
         * --vehicle names another; the --set options apply on top */
        char *st_text = NULL;
        int k;
        if ((pg ? residual_pg_profile(pg, vehicle_id, session, session_profile,
                                      sizeof(session_profile), &st_text, err, sizeof(err))
                : export_session_profile(db, session, session_profile, sizeof(session_profile),
                                         &st_text, err, sizeof(err))) != 0) {
            fprintf(stderr, "evtelem residual: %s\n", err);
            return 1;
        }
        if (!vehicle && !session_profile[0]) {
            free(st_text);
            fprintf(stderr, "evtelem residual: %s session %lld: no profile recorded; give "
                            "--vehicle\n", db, session);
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
    if (plot && !ends_with(plot, ".svg") && !ends_with(plot, ".png")) {
        fprintf(stderr, "evtelem residual: --plot %s: the name must end in .svg or .png\n", plot);
        rc = 2;
        goto out;
    }
    if (profile_load(&veh, vehicle, sets, n_sets, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem residual: %s\n", err);
        goto out;
    }
    if ((pg   ? residual_in_pg(&in, pg, vehicle_id, session, err, sizeof(err))
         : db ? residual_in_db(&in, db, session, err, sizeof(err))
            : residual_in_file(&in, comparison, err, sizeof(err))) != 0) {
        fprintf(stderr, "evtelem residual: %s\n", err);
        goto out;
    }
    comparison = in.source;
    ev_residual_defaults(&ro);
    if (ev_residual_analyze(&veh, &in.d, &ro, &rep) != 0) {
        fprintf(stderr, "evtelem residual: %s: the analysis failed (vehicle cannot be simulated)\n",
                comparison);
        goto out;
    }
    snprintf(evaluation, sizeof(evaluation),
             "fit on the first %zu samples (70 %%), scored on the last %zu (30 %%)", rep.n_fit,
             rep.n - rep.n_fit);
    if (json)
        print_json(&rep, evaluation, json == 2);
    else
        print_text(&rep, comparison, evaluation);
    if (plot && write_plot(plot, &veh, &in.d, &ro, &rep) != 0)
        goto out;
    if (apply && write_apply(apply, vehicle, sets, n_sets, &veh, &rep, comparison) != 0)
        goto out;
    if (fflush(stdout) != 0) {
        fprintf(stderr, "evtelem residual: writing the results: %s\n", strerror(errno));
        goto out;
    }
    rc = 0;
out:
    residual_in_free(&in);
    free(session_sets_buf);
    return rc;
}
