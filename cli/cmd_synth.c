/* cmd_synth: `evtelem synth`, a synthetic measured drive in the thesis's comparison format. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "commands.h"
#include "drivegen.h"
#include "profile.h"
#include "residual.h"
#include "synth_bundle.h"
#include "units.h"

static void usage(FILE *f)
{
    fputs(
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
"\n"
"OPTIONS\n"
"    --vehicle PRESET|FILE   the vehicle driven\n"
"    --effect NAME=VALUE     accessory (kW), mass (kg), headwind (m/s), rolling (N),\n"
"                            drag_area (m^2), drivetrain, regen, capacity (fractions);\n"
"                            default none\n"
"    --seed N                default 1\n"
"    --duration S            seconds, 60 to 86400, default 3600 (the residual loop wants 600 or more)\n"
"    --speed-noise MPS       1-sigma GPS speed noise, default 0.05\n"
"    --lowspeed-load W       an effect outside the vocabulary: a load running below 12 m/s\n"
"    -o FILE                 output (default standard output)\n"
"    --bundle DIR            write a recorded bundle instead (evtelem ingest's input):\n"
"                            NetGain CAN frames at 10 Hz with jitter, GPS RMC+GGA at 5 Hz\n"
"                            and anemometer MWV at 1 Hz stamped by a second logger's clock\n"
"    --gps-offset S          that logger's clock minus the CAN logger's (default 2.5)\n"
"    --set SECTION.KEY=VALUE profile override, also written to bundle.ini (repeatable)\n",
        f);
}

int cmd_synth(int argc, char **argv)
{
    static const struct option opts[] = {
        {"vehicle", required_argument, NULL, 'v'}, {"effect", required_argument, NULL, 'e'},
        {"seed", required_argument, NULL, 's'},    {"duration", required_argument, NULL, 'd'},
        {"speed-noise", required_argument, NULL, 'n'},
        {"lowspeed-load", required_argument, NULL, 'l'},
        {"bundle", required_argument, NULL, 'b'},  {"gps-offset", required_argument, NULL, 'g'},
        {"set", required_argument, NULL, 'S'},
        {"help", no_argument, NULL, 'h'},          {NULL, 0, NULL, 0}};
    static struct ev_vehicle veh;
    const char *vehicle = NULL, *out = NULL, *effect = NULL, *bundle = NULL;
    const char *sets[64];
    int n_sets = 0;
    double gps_offset = 2.5;
    struct ev_gen_opts go;
    struct ev_gen_drive g;
    double *a = NULL, dist_mi = 0.0, energy_kwh = 0.0;
    long duration = 3600;
    char err[640];
    FILE *f = stdout;
    int c, rc = 1;

    ev_gen_defaults(&go);
    optind = 1;
    opterr = 0;
    while ((c = getopt_long(argc, argv, "ho:", opts, NULL)) != -1) {
        char *end = NULL;
        switch (c) {
        case 'v': vehicle = optarg; break;
        case 'o': out = optarg; break;
        case 'e': effect = optarg; break;
        case 's':
            go.seed = strtoull(optarg, &end, 10);
            if (!*optarg || *end) {
                fprintf(stderr, "evtelem synth: --seed '%s': not a whole number\n", optarg);
                return 2;
            }
            break;
        case 'd':
            duration = strtol(optarg, &end, 10);
            if (!*optarg || *end || duration < 60 || duration > 86400) {
                fprintf(stderr, "evtelem synth: --duration '%s': 60 to 86400 s\n", optarg);
                return 2;
            }
            break;
        case 'n':
            go.speed_noise_mps = strtod(optarg, &end);
            if (!*optarg || *end || !(go.speed_noise_mps >= 0.0 && go.speed_noise_mps < 5.0)) {
                fprintf(stderr, "evtelem synth: --speed-noise '%s': 0 to 5 m/s\n", optarg);
                return 2;
            }
            break;
        case 'l':
            go.lowspeed_load_w = strtod(optarg, &end);
            if (!*optarg || *end || !(go.lowspeed_load_w >= 0.0 && go.lowspeed_load_w < 1e5)) {
                fprintf(stderr, "evtelem synth: --lowspeed-load '%s': 0 to 100000 W\n", optarg);
                return 2;
            }
            break;
        case 'b': bundle = optarg; break;
        case 'g':
            gps_offset = strtod(optarg, &end);
            if (!*optarg || *end || !(fabs(gps_offset) <= 25.0)) {
                fprintf(stderr, "evtelem synth: --gps-offset '%s': -25 to 25 s\n", optarg);
                return 2;
            }
            break;
        case 'S':
            if (n_sets == 64) {
                fputs("evtelem synth: more than 64 --set options\n", stderr);
                return 2;
            }
            sets[n_sets++] = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            fprintf(stderr, "evtelem synth: %s: unknown option or missing value\n"
                            "Try 'evtelem synth --help'.\n", argv[optind - 1]);
            return 2;
        }
    }
    if (!vehicle || optind < argc) {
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
