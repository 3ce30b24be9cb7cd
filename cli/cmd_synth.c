/* cmd_synth: `evtelem synth`, a synthetic measured drive in the thesis's comparison format. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "drivegen.h"
#include "opts.h"
#include "profile.h"
#include "residual.h"
#include "synth_bundle.h"
#include "units.h"

struct synth_args {
    struct ev_gen_opts go;
    const char *vehicle, *out, *effect, *bundle;
    struct opt_list sets;
    double gps_offset_s;
    int64_t duration_s;
};

/* strtoull's whole numbers, as before the table: "-1" is 2^64 - 1 */
static int seed(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    char *end;
    unsigned long long x;

    errno = 0;
    x = strtoull(v, &end, 10);
    if (!*v || *end || errno == ERANGE)
        return opt_refuse(c, o, v, "a whole number from 0 to 18446744073709551615");
    ((struct synth_args *)args)->go.seed = x;
    return 0;
}

#define A struct synth_args
static const struct opt opts[] = {
    {"vehicle", 0, OPT_STR(A, vehicle), "PRESET|FILE", "the vehicle driven"},
    {"effect", 0, OPT_STR(A, effect), "NAME=VALUE",
     "the hidden effect: accessory (kW), mass (kg), headwind (m/s), rolling (N), drag_area "
     "(m^2), drivetrain, regen, capacity (fractions), and its size", .def = "none"},
    {"seed", 0, OPT_FN(seed), "N", "the route's and the noise's seed", .def = "1"},
    {"duration", 0, OPT_INT(A, duration_s), "S", "the drive's length; the residual loop wants "
     "600 or more", .min = 60, .max = 86400, .unit = "s", .def = "3600"},
    {"speed-noise", 0, OPT_NUM(A, go.speed_noise_mps), "MPS", "1-sigma GPS speed noise", .lo = 0,
     .hi = 5, .flags = OPTF_BELOW, .unit = "m/s", .def = "0.05"},
    {"lowspeed-load", 0, OPT_NUM(A, go.lowspeed_load_w), "W",
     "an effect outside the vocabulary: a load running below 12 m/s", .lo = 0, .hi = 1e5,
     .flags = OPTF_BELOW, .unit = "W", .def = "0"},
    {NULL, 'o', OPT_PATH(A, out), "FILE", "the output", .def = "standard output"},
    {"bundle", 0, OPT_PATH(A, bundle), "DIR",
     "write a recorded bundle instead (evtelem ingest's input): NetGain CAN frames at 10 Hz "
     "with jitter, GPS RMC+GGA at 5 Hz and anemometer MWV at 1 Hz stamped by a second "
     "logger's clock"},
    {"gps-offset", 0, OPT_NUM(A, gps_offset_s), "S", "that logger's clock minus the CAN logger's",
     .lo = -25, .hi = 25, .unit = "s", .def = "2.5"},
    {"set", 0, OPT_LIST(A, sets), "SECTION.KEY=VALUE",
     "profile override, also written to bundle.ini (repeatable)", .max = 64},
};
#undef A

const struct opt_cmd cmd_synth_opts = {
    "synth", opts, OPT_N(opts),
"NAME\n"
"    evtelem synth - write a synthetic measured drive with a hidden effect\n"
"\n"
"SYNOPSIS\n"
"    evtelem synth --vehicle PRESET|FILE [--set SECTION.KEY=VALUE]... [--effect NAME=VALUE]\n"
"                  [--seed N] [--duration S] [--speed-noise MPS] [--lowspeed-load W]\n"
"                  (-o FILE | --bundle DIR [--gps-offset S])\n"
"\n"
"DESCRIPTION\n"
"    Builds a seeded route (stops, urban and highway driving, hills), drives the vehicle over\n"
"    it with the hidden effect added, and writes what the sensors would have logged as a\n"
"    comparison file (ch. 5 section 3.2: speed mph, elevation m, distance mi, SOC %,\n"
"    voltage V, current A, power kW, energy kWh; discharge negative): GPS speed noise,\n"
"    2 % power and current noise, elevation in whole metres, SOC in 0.1 %. Comment lines at\n"
"    the top record the truth. The same seed writes the same file.\n"
"\n",
    "", NULL};

int cmd_synth(int argc, char **argv)
{
    struct synth_args args;
    static struct ev_vehicle veh;
    const char *vehicle, *out, *effect, *bundle;
    const char **sets;
    int n_sets;
    double gps_offset;
    struct ev_gen_opts go;
    struct ev_gen_drive g;
    double *a = NULL, dist_mi = 0.0, energy_kwh = 0.0;
    long duration;
    char err[640];
    FILE *f = stdout;
    int rc, first;

    memset(&args, 0, sizeof(args));
    ev_gen_defaults(&args.go);
    args.gps_offset_s = 2.5;
    args.duration_s = 3600;
    if ((rc = opts_parse(&cmd_synth_opts, argc, argv, &args, &first)) != OPTS_GO_ON)
        return rc;
    rc = 1;
    go = args.go;
    vehicle = args.vehicle;
    out = args.out;
    effect = args.effect;
    bundle = args.bundle;
    sets = args.sets.v;
    n_sets = args.sets.n;
    gps_offset = args.gps_offset_s;
    duration = (long)args.duration_s;
    if (!vehicle || first < argc) {
        fprintf(stderr, "evtelem synth: %s\nTry 'evtelem synth --help'.\n",
                vehicle ? "unexpected argument" : "--vehicle is required");
        return 2;
    }
    if (effect) {
        const char *eq = strchr(effect, '=');
        char name[32], *end;
        const struct ev_effect_info *ei;
        if (!eq || (size_t)(eq - effect) >= sizeof(name)) {
            fprintf(stderr, "evtelem synth: --effect '%s': expected NAME=VALUE\n", effect);
            return 2;
        }
        memcpy(name, effect, (size_t)(eq - effect));
        name[eq - effect] = '\0';
        go.effect = ev_effect_find(name);
        go.value = strtod(eq + 1, &end);
        ei = ev_effect_info(go.effect);
        if (go.effect == EV_EFFECT_CLIMATE) { /* it needs temperatures the file has not */
            fprintf(stderr, "evtelem synth: --effect '%s': the climate load is not simulated "
                            "here (the comparison file has no temperatures)\n", effect);
            return 2;
        }
        if (!ei || !eq[1] || *end || !(go.value >= ei->lo && go.value <= ei->hi)) {
            fprintf(stderr, "evtelem synth: --effect '%s': %s\n", effect,
                    ei ? "value out of range" : "unknown effect (accessory, mass, headwind, "
                                                "rolling, drag_area, drivetrain, regen, capacity)");
            return 2;
        }
    }
    if (bundle && out) {
        fputs("evtelem synth: give -o or --bundle, not both\n", stderr);
        return 2;
    }
    if (profile_load(&veh, vehicle, sets, n_sets, err, sizeof(err)) != 0) {
        fprintf(stderr, "evtelem synth: %s\n", err);
        return 1;
    }
    g.n = (size_t)duration + 1;
    a = calloc(g.n * 10, sizeof(double));
    if (!a) {
        fputs("evtelem synth: out of memory\n", stderr);
        return 1;
    }
    g.true_speed_mps = a;
    g.true_elev_m = a + g.n;
    g.speed_mps = a + 2 * g.n;
    g.elev_m = a + 3 * g.n;
    g.power_w = a + 4 * g.n;
    g.soc = a + 5 * g.n;
    g.voltage_v = a + 6 * g.n;
    g.current_a = a + 7 * g.n;
    g.true_power_w = a + 8 * g.n;
    g.true_soc = a + 9 * g.n;
    if (ev_gen_drive(&veh, &go, &g) != 0) {
        fprintf(stderr, "evtelem synth: %s: the vehicle cannot be simulated\n", vehicle);
        goto done;
    }
    if (bundle) {
        err[0] = '\0';
        if (synth_write_bundle(bundle, &veh, vehicle, sets, n_sets, &g, gps_offset, go.seed, err,
                               sizeof(err)) != 0) {
            fprintf(stderr, "evtelem synth: %s\n", err);
            goto done;
        }
        f = NULL;
        rc = 0;
        goto done;
    }
    if (out && !(f = fopen(out, "w"))) {
        fprintf(stderr, "evtelem synth: %s: %s\n", out, strerror(errno));
        goto done;
    }
    fprintf(f, "# Synthetic drive by evtelem synth: vehicle %s, seed %llu, %ld s\n", vehicle,
            (unsigned long long)go.seed, duration);
    fprintf(f, "# Hidden effect (the truth): %s", go.effect >= 0 ? ev_effect_info(go.effect)->name : "none");
    if (go.effect >= 0)
        fprintf(f, " = %g %s", go.value, ev_effect_info(go.effect)->unit);
    if (go.lowspeed_load_w > 0.0)
        fprintf(f, "; plus a %g W load below 12 m/s (outside the vocabulary)", go.lowspeed_load_w);
    fprintf(f, "\n# Noise: speed %g m/s, power %g %% + %g kW, elevation %g m steps, SOC %g %% steps\n",
            go.speed_noise_mps, go.power_noise_frac * 100.0, go.power_noise_kw, go.elev_quantum_m,
            go.soc_quantum_pct);
    fputs("speed_mph\televation_m\tdistance_mi\tsoc_pct\tvoltage_v\tcurrent_a\tpower_kw\tenergy_kwh\n", f);
    for (size_t i = 0; i < g.n; i++) {
        if (i > 0) {
            dist_mi += 0.5 * (g.speed_mps[i] + g.speed_mps[i - 1]) / EV_MI_TO_M;
            energy_kwh += g.power_w[i] / 3.6e6;
        }
        fprintf(f, "%.3f\t%.1f\t%.4f\t%.1f\t%.2f\t%.2f\t%.3f\t%.4f\n", g.speed_mps[i] / EV_MPH_TO_MPS,
                g.elev_m[i], dist_mi, g.soc[i] * 100.0, g.voltage_v[i], -g.current_a[i],
                -g.power_w[i] / 1000.0, energy_kwh);
    }
    if (ferror(f) || (out && fclose(f) != 0)) {
        fprintf(stderr, "evtelem synth: %s: write failed: %s\n", out ? out : "stdout", strerror(errno));
        f = NULL;
        goto done;
    }
    f = NULL;
    rc = 0;
done:
    if (f && out)
        fclose(f);
    free(a);
    return rc;
}
