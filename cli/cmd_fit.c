/* cmd_fit: `evtelem fit coastdown` and `evtelem fit battery`, the thesis's calibrations. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "drive.h"
#include "battery.h"
#include "fit.h"
#include "grade.h"
#include "opts.h"
#include "output.h"
#include "profile.h"
#include "route.h"
#include "units.h"

#define MAX_FILES 64
#define MAX_COLS 8

struct coastdown_args {
    const char *vehicle, *detect;
    int json;
};

struct battery_args {
    double capacity_ah, gamma, temperature_c;
    int json;
};

static void usage(FILE *f);

#define A struct coastdown_args
static const struct opt coastdown_opts[] = {
    {"vehicle", 0, OPT_STR(A, vehicle), "PRESET|FILE",
     "the vehicle: the mass, tire pressure, air density and frontal area a run's comment lines "
     "do not give"},
    {"detect", 0, OPT_PATH(A, detect), "COMPARISON",
     "fit the coastdown segments of a normal drive (a comparison file or a drive table) "
     "instead of RUN files"},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "one JSON object: runs, rms_mps, coefficients and uncertainty by name"},
};
#undef A

#define A struct battery_args
static const struct opt battery_opts[] = {
    {"capacity-ah", 0, OPT_NUM(A, capacity_ah), "AH", "the rated capacity, for cr0_pct", .lo = 0,
     .hi = INFINITY, .flags = OPTF_ABOVE | OPTF_FINITE, .unit = "Ah"},
    {"gamma", 0, OPT_NUM(A, gamma), "G", "C_r^0 / gamma times G is C_r^0 (ch. 3 Table 3)",
     .lo = 0, .hi = INFINITY, .flags = OPTF_ABOVE | OPTF_FINITE, .def = "1"},
    {"temperature-c", 0, OPT_NUM(A, temperature_c), "T",
     "the temperature of a TEST without a temperature column", .lo = -60, .hi = 90,
     .unit = "degC", .def = "25"},
    {"json", 0, OPT_FLAG(A, json), NULL,
     "one JSON object: tests, alpha, beta, gamma, cr0_ah, cr0_pct, beta_fixed, alpha_fixed, "
     "rms_dod"},
};
#undef A

const struct opt_cmd cmd_fit_coastdown_opts = {"fit coastdown", coastdown_opts,
                                               OPT_N(coastdown_opts), NULL, NULL, usage};
const struct opt_cmd cmd_fit_battery_opts = {"fit battery", battery_opts, OPT_N(battery_opts),
                                             NULL, NULL, usage};

static void usage(FILE *f)
{
    fputs(
"NAME\n"
"    evtelem fit - calibrate the model from measurements (thesis ch. 2 and ch. 3)\n"
"\n"
"SYNOPSIS\n"
"    evtelem fit coastdown --vehicle PRESET|FILE [--json] (RUN... | --detect COMPARISON)\n"
"    evtelem fit battery [--capacity-ah AH] [--gamma G] [--temperature-c T] [--json] TEST...\n"
"\n"
"DESCRIPTION\n"
"    coastdown fits a_D, b_D, a_rr, b_rr, d_rr, alpha and beta of the advanced drag and\n"
"    rolling models (ch. 2 Eqs. 8 and 17) to coastdown runs by least squares on the velocity\n"
"    (Eq. 22), integrating Eq. 21; constant coefficients first, then all seven within\n"
"    physical bounds. Runs at several loads and tire pressures are needed to separate alpha\n"
"    and beta. A RUN file has columns time s, speed m/s, elevation m, and optionally wind m/s\n"
"    (positive assisting) and wind angle deg; comment lines '# mass_kg = 1623',\n"
"    '# tire_pressure_kpa = 207', '# air_density_kg_m3 = 1.225' override the vehicle's values.\n"
"    --detect finds the coastdown segments of a normal drive (a comparison file, or a drive\n"
"    table with pack_a as evtelem residual --drive reads it: current near zero and speed\n"
"    falling for 15 s or more) and fits those.\n"
"\n"
"    battery fits alpha, beta and C_r^0 / gamma of the extended Peukert model (ch. 3 Eq. 10)\n"
"    to discharges that end at the cut-off voltage, with alpha in [1, 1.5] and beta >= 0.\n"
"    Only C_r^0 / gamma is identifiable; --gamma (default 1, as ch. 3 Table 3) turns it into\n"
"    C_r^0, and --capacity-ah into cr0_pct. A TEST file has columns time s, current A\n"
"    (discharge positive), and optionally temperature degC; without that column\n"
"    --temperature-c applies (default 25). Tests that span less than 2 K leave beta at 0.\n"
"\n"
"OPTIONS\n"
"    fit coastdown\n",
        f);
    opts_print_options(f, &cmd_fit_coastdown_opts, 8);
    fputs("    fit battery\n", f);
    opts_print_options(f, &cmd_fit_battery_opts, 8);
    fputs(
"\n"
"EXIT STATUS\n"
"    0 fitted, 1 bad input or no fit, 2 usage error.\n",
        f);
}

struct table {
    size_t n;
    int cols;
    double *c[MAX_COLS];
    double meta_mass, meta_p, meta_rho; /* NAN when absent */
};

static void table_free(struct table *t)
{
    for (int i = 0; i < MAX_COLS; i++)
        free(t->c[i]);
    memset(t, 0, sizeof(*t));
}

/* Reads rows of numbers (whitespace, tab or comma), '#' comments, one optional header row;
 * every data row needs at least min_cols numbers. Errors name file:line. */
static int table_read(const char *path, int min_cols, struct table *t, char *err, size_t len)
{
    FILE *f = fopen(path, "r");
    char *line = NULL;
    size_t cap = 0, rows_cap = 0;
    int lineno = 0, seen = 0, rc = -1;

    memset(t, 0, sizeof(*t));
    t->meta_mass = t->meta_p = t->meta_rho = (double)NAN;
    if (!f) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    while (getline(&line, &cap, f) >= 0) {
        double v[MAX_COLS];
        int nv = 0;
        char *p = line, *end;
        lineno++;
        while (*p == ' ' || *p == '\t')
            p++;
        if (*p == '#') {
            double x;
            char key[40];
            if (sscanf(p, "# %39[a-z_0-9] = %lf", key, &x) == 2) {
                if (strcmp(key, "mass_kg") == 0)
                    t->meta_mass = x;
                else if (strcmp(key, "tire_pressure_kpa") == 0)
                    t->meta_p = x;
                else if (strcmp(key, "air_density_kg_m3") == 0)
                    t->meta_rho = x;
            }
            continue;
        }
        while (*p && *p != '\n' && *p != '\r') {
            double x;
            while (*p == ' ' || *p == '\t' || *p == ',')
                p++;
            if (!*p || *p == '\n' || *p == '\r')
                break;
            errno = 0;
            x = strtod(p, &end);
            if (end == p || !isfinite(x)) { /* (an underflow is a number) */
                if (!seen && nv == 0) {
                    nv = -1; /* header row */
                    break;
                }
                snprintf(err, len, "%s:%d: field %d is not a number", path, lineno, nv + 1);
                goto out;
            }
            if (nv < MAX_COLS)
                v[nv++] = x;
            p = end;
        }
        if (nv == -1) {
            seen = 1;
            continue;
        }
        if (nv == 0)
            continue;
        seen = 1;
        if (nv < min_cols) {
            snprintf(err, len, "%s:%d: %d fields, at least %d needed", path, lineno, nv, min_cols);
            goto out;
        }
        if (t->n == rows_cap) {
            size_t nc = rows_cap ? rows_cap * 2 : 1024;
            for (int i = 0; i < MAX_COLS; i++) {
                double *q = realloc(t->c[i], nc * sizeof(double));
                if (!q) {
                    snprintf(err, len, "%s:%d: out of memory", path, lineno);
                    goto out;
                }
                t->c[i] = q;
            }
            rows_cap = nc;
        }
        if (t->n == 0)
            t->cols = nv;
        else if (nv < t->cols)
            t->cols = nv;
        for (int i = 0; i < MAX_COLS; i++)
            t->c[i][t->n] = i < nv ? v[i] : 0.0;
        t->n++;
    }
    if (t->n < 10) {
        snprintf(err, len, "%s: %zu data rows; at least 10 needed", path, t->n);
        goto out;
    }
    for (size_t i = 1; i < t->n; i++)
        if (!(t->c[0][i] > t->c[0][i - 1])) {
            snprintf(err, len, "%s: row %zu: time %g does not increase", path, i + 1, t->c[0][i]);
            goto out;
        }
    rc = 0;
out:
    free(line);
    fclose(f);
    if (rc != 0)
        table_free(t);
    return rc;
}

/* --detect's input: a comparison file, or a drive table with the pack current (and its
 * voltage, or the pack's nominal one), made into the comparison columns the detector reads. */
static int detect_input(const char *path, const struct ev_vehicle *v, struct route_data *r,
                        char *err, size_t len)
{
    struct drive dr;
    size_t n;
    FILE *f = fopen(path, "r");
    char head[4096];
    int table;

    memset(r, 0, sizeof(*r));
    if (!f) {
        snprintf(err, len, "%s: %s", path, strerror(errno));
        return -1;
    }
    n = fread(head, 1, sizeof(head) - 1, f);
    fclose(f);
    table = drive_is_table(head, n);
    if (!table)
        return route_load_file(path, r, err, len);
    if (drive_read_file(&dr, path, NULL, err, len) != 0)
        return -1;
    if (drive_finish(&dr, 60.0, err, len) != 0 || drive_to_route(&dr, r, err, len) != 0) {
        drive_free(&dr);
        return -1;
    }
    if (!dr.current_a) {
        snprintf(err, len, "%s: --detect needs the pack current (pack_a)", path);
        drive_free(&dr);
        route_free(r);
        return -1;
    }
    r->cmp[ROUTE_C_VOLT] = malloc(r->n * sizeof(double));
    r->cmp[ROUTE_C_CURR] = malloc(r->n * sizeof(double));
    if (!r->cmp[ROUTE_C_VOLT] || !r->cmp[ROUTE_C_CURR]) {
        snprintf(err, len, "%s: out of memory", path);
        drive_free(&dr);
        route_free(r);
        return -1;
    }
    for (size_t i = 0; i < r->n; i++) {
        double volts = dr.ch[DRV_PACK_V] && isfinite(dr.ch[DRV_PACK_V][i])
                           ? dr.ch[DRV_PACK_V][i] : ev_pack_voltage_v(&v->pack);
        r->cmp[ROUTE_C_VOLT][i] = volts;
        r->cmp[ROUTE_C_CURR][i] = isfinite(dr.current_a[i]) ? -dr.current_a[i] : 0.0;
    }
    r->has_comparison = 1;
    drive_free(&dr);
    return 0;
}

/* A run's elevation through the one grade conditioning of every command (model/grade.h),
 * in place; the distance is the trapezoid of the speeds over the run's own times. */
static int condition_run(struct table *t)
{
    double *x = malloc(t->n * sizeof(double)), *out = malloc(t->n * sizeof(double)),
           *scratch = malloc(t->n * sizeof(double));
    int rc = -1;
    if (x && out && scratch) {
        x[0] = 0.0;
        for (size_t i = 1; i < t->n; i++)
            x[i] = x[i - 1] + 0.5 * (fmax(t->c[1][i - 1], 0.0) + fmax(t->c[1][i], 0.0)) *
                                  (t->c[0][i] - t->c[0][i - 1]);
        ev_grade_condition_x(x, t->c[2], t->n, out, scratch);
        memcpy(t->c[2], out, t->n * sizeof(double));
        rc = 0;
    }
    free(x);
    free(out);
    free(scratch);
    return rc;
}

static int fit_coastdown(int argc, char **argv)
{
    static struct ev_vehicle veh;
    static struct table tables[MAX_FILES];
    struct coastdown_args args = {0};
    struct ev_coast_run runs[MAX_FILES];
    struct ev_coast_coeffs k, se;
    const char *vehicle, *detect;
    struct route_data route;
    double *wind_rad[MAX_FILES] = {0}, *tt = NULL, *cur, rms;
    int n_runs = 0, json, rc, first;
    char err[640];

    memset(&route, 0, sizeof(route));
    if ((rc = opts_parse(&cmd_fit_coastdown_opts, argc, argv, &args, &first)) != OPTS_GO_ON)
        return rc;
    rc = 1;
    vehicle = args.vehicle;
    detect = args.detect;
    json = args.json;
    if (!vehicle || (detect ? first < argc : first >= argc) || argc - first > MAX_FILES) {
        fprintf(stderr, "evtelem fit coastdown: %s\nTry 'evtelem fit --help'.\n",
                !vehicle ? "--vehicle is required"
                         : "give run files or --detect COMPARISON (not both; at most 64 runs)");
        return 2;
    }
    if (profile_load(&veh, vehicle, NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem fit coastdown: %s\n", err);
        return 1;
    }
    if (detect) {
        size_t seg[MAX_FILES][2];
        int found;
        if (detect_input(detect, &veh, &route, err, sizeof(err)) != 0 || !route.has_comparison) {
            fprintf(stderr, "evtelem fit coastdown: %s\n",
                    route.n ? "--detect needs a comparison file (8 columns) or a drive table"
                            : err);
            goto out;
        }
        {
            size_t raw;
            if (route_condition_grade(&route, &raw) < 0) {
                fprintf(stderr, "evtelem fit coastdown: %s: out of memory\n", detect);
                goto out;
            }
        }
        /* the file's current is the pack's (discharge negative): take off the accessories,
         * which keep drawing while the motor coasts */
        cur = malloc(route.n * sizeof(double));
        if (!cur)
            goto out;
        for (size_t i = 0; i < route.n; i++)
            cur[i] = -route.cmp[5][i] - veh.accessory_w / route.cmp[4][i];
        found = ev_coast_detect(route.speed_mps, cur, route.n, 2.0, 15.0, 1.0, seg, MAX_FILES);
        free(cur);
        if (found == 0) {
            fprintf(stderr, "evtelem fit coastdown: %s: no coastdown segment (motor current under "
                            "2 A, accessories aside, and speed falling for 15 s)\n", detect);
            goto out;
        }
        tt = malloc(route.n * sizeof(double));
        if (!tt)
            goto out;
        for (size_t i = 0; i < route.n; i++)
            tt[i] = (double)i;
        for (int s = 0; s < found; s++) {
            size_t a = seg[s][0];
            runs[n_runs++] = (struct ev_coast_run){seg[s][1] - a, tt + a, route.speed_mps + a,
                                                   route.elevation_m + a, NULL, NULL,
                                                   ev_vehicle_mass_kg(&veh),
                                                   veh.body.tire_pressure_kpa,
                                                   veh.env.air_density_kg_m3,
                                                   veh.body.frontal_area_m2};
        }
        if (!json)
            printf("%s: %d coastdown segments found\n", detect, found);
    } else {
        for (int i = first; i < argc; i++, n_runs++) {
            struct table *t = &tables[n_runs];
            if (table_read(argv[i], 3, t, err, sizeof(err)) != 0) {
                fprintf(stderr, "evtelem fit coastdown: %s\n", err);
                goto out;
            }
            if (condition_run(t) != 0) {
                fprintf(stderr, "evtelem fit coastdown: %s: out of memory\n", argv[i]);
                goto out;
            }
            if (t->cols >= 5) {
                wind_rad[n_runs] = malloc(t->n * sizeof(double));
                if (!wind_rad[n_runs])
                    goto out;
                for (size_t r = 0; r < t->n; r++)
                    wind_rad[n_runs][r] = t->c[4][r] * EV_PI / 180.0;
            }
            runs[n_runs] = (struct ev_coast_run){
                t->n, t->c[0], t->c[1], t->c[2], t->cols >= 4 ? t->c[3] : NULL, wind_rad[n_runs],
                isnan(t->meta_mass) ? ev_vehicle_mass_kg(&veh) : t->meta_mass,
                isnan(t->meta_p) ? veh.body.tire_pressure_kpa : t->meta_p,
                isnan(t->meta_rho) ? veh.env.air_density_kg_m3 : t->meta_rho,
                veh.body.frontal_area_m2};
            if (!(runs[n_runs].tire_pressure_kpa > 0.0)) {
                fprintf(stderr, "evtelem fit coastdown: %s: no tire pressure (give "
                                "'# tire_pressure_kpa = ...' or tire_pressure_kpa in the profile)\n",
                        argv[i]);
                goto out;
            }
        }
    }
    if (ev_coast_fit(runs, n_runs, &k, &se, &rms) != 0) {
        fputs("evtelem fit coastdown: the fit failed (too few samples?)\n", stderr);
        goto out;
    }
    if (json) {
        /* by name: the struct's members are not an array (indexing one was undefined) */
        const double x[7] = {k.a_d, k.b_d, k.a_rr, k.b_rr, k.d_rr, k.alpha, k.beta};
        const double s[7] = {se.a_d, se.b_d, se.a_rr, se.b_rr, se.d_rr, se.alpha, se.beta};
        static const char *names[] = {"a_d", "b_d", "a_rr", "b_rr", "d_rr", "alpha", "beta"};
        printf("{\"runs\": %d, \"rms_mps\": ", n_runs);
        out_json_num(stdout, rms);
        fputs(", \"coefficients\": {", stdout);
        for (int i = 0; i < 7; i++) {
            printf("%s\"%s\": ", i ? ", " : "", names[i]);
            out_json_num(stdout, x[i]);
        }
        fputs("}, \"uncertainty\": {", stdout);
        for (int i = 0; i < 7; i++) {
            printf("%s\"%s\": ", i ? ", " : "", names[i]);
            out_json_num(stdout, s[i]);
        }
        fputs("}}\n", stdout);
    } else {
        printf("Coastdown fit over %d runs: velocity residual %.4f m/s RMS\n\n"
               "[model]\naero = advanced\nrolling = advanced\n\n"
               "[aero]\na_d = %.5g      ; +- %.2g\nb_d = %.5g      ; +- %.2g\n\n"
               "[rolling]\na_rr = %.5g     ; +- %.2g\nb_rr = %.5g     ; +- %.2g\n"
               "d_rr = %.5g     ; +- %.2g\nalpha = %.4g    ; +- %.2g\nbeta = %.4g     ; +- %.2g\n",
               n_runs, rms, k.a_d, se.a_d, k.b_d, se.b_d, k.a_rr, se.a_rr, k.b_rr, se.b_rr, k.d_rr,
               se.d_rr, k.alpha, se.alpha, k.beta, se.beta);
        if (n_runs < 4)
            puts("\nnote: alpha and beta need runs at several tire pressures and loads; with "
                 "few runs they are poorly determined");
    }
    rc = 0;
out:
    for (int i = 0; i < MAX_FILES; i++) {
        table_free(&tables[i]);
        free(wind_rad[i]);
    }
    free(tt);
    route_free(&route);
    return rc;
}

static int fit_battery(int argc, char **argv)
{
    static struct table tables[MAX_FILES];
    struct battery_args a = {.gamma = 1.0, .temperature_c = 25.0};
    struct ev_discharge_test tests[MAX_FILES];
    struct ev_battery_fit f;
    double cap, gamma, temp;
    int n = 0, json, rc, first;
    char err[640];

    if ((rc = opts_parse(&cmd_fit_battery_opts, argc, argv, &a, &first)) != OPTS_GO_ON)
        return rc;
    rc = 1;
    cap = a.capacity_ah;
    gamma = a.gamma;
    temp = a.temperature_c;
    json = a.json;
    if (first >= argc || argc - first > MAX_FILES) {
        fputs("evtelem fit battery: give 1 to 64 discharge test files\nTry 'evtelem fit --help'.\n",
              stderr);
        return 2;
    }
    for (int i = first; i < argc; i++, n++) {
        struct table *t = &tables[n];
        if (table_read(argv[i], 2, t, err, sizeof(err)) != 0) {
            fprintf(stderr, "evtelem fit battery: %s\n", err);
            goto out;
        }
        tests[n] = (struct ev_discharge_test){t->n, t->c[0], t->c[1], t->cols >= 3 ? t->c[2] : NULL,
                                              temp};
    }
    if (ev_battery_fit_tests(tests, n, &f) != 0) {
        fputs("evtelem fit battery: the fit failed (a test without discharge current?)\n", stderr);
        goto out;
    }
    if (json) {
        printf("{\"tests\": %d, \"alpha\": ", n);
        out_json_num(stdout, f.alpha);
        fputs(", \"beta\": ", stdout);
        out_json_num(stdout, f.beta);
        fputs(", \"gamma\": ", stdout);
        out_json_num(stdout, gamma);
        fputs(", \"cr0_ah\": ", stdout);
        out_json_num(stdout, f.cr0_over_gamma_ah * gamma);
        fputs(", \"cr0_pct\": ", stdout);
        out_json_num(stdout, cap > 0.0 ? f.cr0_over_gamma_ah * gamma / cap * 100.0 : (double)NAN);
        printf(", \"beta_fixed\": %s, \"alpha_fixed\": %s, \"rms_dod\": ",
               f.beta_fixed ? "true" : "false", f.alpha_fixed ? "true" : "false");
        out_json_num(stdout, f.rms_dod);
        fputs("}\n", stdout);
    } else {
        printf("Battery fit over %d tests: depth-of-discharge residual %.4f RMS\n\n", n, f.rms_dod);
        if (f.alpha_fixed)
            puts("[battery]\nalpha = 1        ; not fitted: every test ran at about one current");
        else
            printf("[battery]\nalpha = %.5g   ; +- %.2g\n", f.alpha, f.se_alpha);
        if (f.beta_fixed)
            puts("beta = 0        ; not fitted: the tests span under 2 K");
        else
            printf("beta = %.5g    ; +- %.2g\n", f.beta, f.se_beta);
        printf("gamma = %.5g   ; fixed (--gamma): only C_r^0 / gamma = %.4g Ah is identifiable\n",
               gamma, f.cr0_over_gamma_ah);
        if (cap > 0.0)
            printf("cr0_pct = %.5g  ; of %.4g Ah\n", f.cr0_over_gamma_ah * gamma / cap * 100.0, cap);
        else
            printf("; C_r^0 = %.4g Ah (give --capacity-ah for cr0_pct)\n", f.cr0_over_gamma_ah * gamma);
    }
    rc = 0;
out:
    for (int i = 0; i < MAX_FILES; i++)
        table_free(&tables[i]);
    return rc;
}

int cmd_fit(int argc, char **argv)
{
    if (argc >= 2 && strcmp(argv[1], "coastdown") == 0)
        return fit_coastdown(argc - 1, argv + 1);
    if (argc >= 2 && strcmp(argv[1], "battery") == 0)
        return fit_battery(argc - 1, argv + 1);
    if (argc >= 2 && (strcmp(argv[1], "--help") == 0 || strcmp(argv[1], "-h") == 0)) {
        usage(stdout);
        return 0;
    }
    usage(stderr);
    return 2;
}
