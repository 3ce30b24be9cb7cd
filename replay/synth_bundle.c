/* synth_bundle: writes a generated drive as a recorded bundle: NetGain CAN frames at 10 Hz with
 * jitter, GPS RMC+GGA at 5 Hz and anemometer MWV at 1 Hz on a second logger's clock. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include "nmea.h"
#include "powertrain.h"
#include "nmea_out.h"
#include "synth_bundle.h"
#include "units.h"

#define T0 1700000000.0 /* 2023-11-14 22:13:20 UTC */

static double lerp(const double *a, size_t n, double t)
{
    size_t i;
    double f;
    if (t <= 0.0)
        return a[0];
    i = (size_t)t;
    if (i + 1 >= n)
        return a[n - 1];
    f = t - (double)i;
    return a[i] + f * (a[i + 1] - a[i]);
}

static uint64_t rng_next(uint64_t *s)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return *s * 2685821657736338717ULL;
}

static double rng_uniform(uint64_t *s)
{
    return (double)(rng_next(s) >> 11) * (1.0 / 9007199254740992.0);
}

static void put_le(uint8_t *d, int byte, unsigned bytes, uint64_t v)
{
    for (unsigned i = 0; i < bytes; i++)
        d[byte + (int)i] = (uint8_t)(v >> (8 * i));
}

static void put_be16(uint8_t *d, int byte, unsigned v)
{
    d[byte] = (uint8_t)(v >> 8);
    d[byte + 1] = (uint8_t)v;
}

static unsigned clamp_u(double x, double hi)
{
    return x <= 0.0 ? 0u : x >= hi ? (unsigned)hi : (unsigned)llround(x);
}

static void frame_line(FILE *f, double t, uint32_t id, const uint8_t *d)
{
    fprintf(f, "(%.6f) can0 %08X#", t, id);
    for (int i = 0; i < 8; i++)
        fprintf(f, "%02X", d[i]);
    fputc('\n', f);
}

int synth_write_bundle(const char *dir, const struct ev_vehicle *v, const char *vehicle_spec,
                       const char *const *sets, int n_sets, const struct ev_gen_drive *g,
                       double gps_offset_s, uint64_t seed, char *err, size_t len)
{
    char path[1100];
    FILE *can = NULL, *gps = NULL, *wind = NULL, *ini = NULL;
    uint64_t r = seed * 0x9E3779B97F4A7C15ULL + 1;
    double g_ratio = ev_overall_ratio(&v->drivetrain, 0), dur = (double)(g->n - 1);
    double lat = 38.9717, lon = -95.2353; /* Lawrence, Kansas */
    int rc = -1, counter = 0;

    if (mkdir(dir, 0755) != 0 && errno != EEXIST) {
        snprintf(err, len, "%s: %s", dir, strerror(errno));
        return -1;
    }
#define OPEN(fp, name)                                                                           \
    do {                                                                                         \
        snprintf(path, sizeof(path), "%s/%s", dir, name);                                        \
        if (!((fp) = fopen(path, "w"))) {                                                        \
            snprintf(err, len, "%s: %s", path, strerror(errno));                                 \
            goto out;                                                                            \
        }                                                                                        \
    } while (0)
    OPEN(can, "can.log");
    OPEN(gps, "gps.nmea");
    OPEN(wind, "wind.nmea");
    OPEN(ini, "bundle.ini");
    fprintf(ini, "# A drive written by evtelem synth (seed %llu): NetGain frames at 10 Hz, GPS\n"
                 "# at 5 Hz and the anemometer at 1 Hz on a second logger whose clock runs %+.2f s\n"
                 "# from the CAN logger's (left out here, so ingest estimates it).\n"
                 "[bundle]\nvehicle = %s\n",
            (unsigned long long)seed, gps_offset_s, vehicle_spec);
    {
        double e = 0.0, x = 0.0;
        for (size_t i = 1; i < g->n; i++) {
            e += g->true_power_w[i] / 3.6e6;
            x += 0.5 * (g->true_speed_mps[i] + g->true_speed_mps[i - 1]);
        }
        fprintf(ini, "# truth: energy_kwh = %.4f, distance_km = %.4f, gps_offset_s = %.3f\n", e,
                x / 1000.0, gps_offset_s);
    }
    if (n_sets > 0)
        fputs("\n[set]\n", ini);
    for (int i = 0; i < n_sets; i++) {
        const char *eq = strchr(sets[i], '=');
        if (eq)
            fprintf(ini, "%.*s = %s\n", (int)(eq - sets[i]), sets[i], eq + 1);
    }
    /* CAN: both NetGain messages every 100 ms, each with up to +-3 ms of jitter */
    for (long k = 0; (double)k * 0.1 <= dur; k++) {
        double t = (double)k * 0.1, ts = T0 + t + (rng_uniform(&r) - 0.5) * 0.006;
        double volt = lerp(g->voltage_v, g->n, t), cur = lerp(g->current_a, g->n, t);
        double vt = lerp(g->true_speed_mps, g->n, t);
        double rpm = vt * g_ratio / v->body.tire_radius_m * EV_RADPS_TO_RPM;
        double acc = lerp(g->true_speed_mps, g->n, t + 0.5) - lerp(g->true_speed_mps, g->n, t - 0.5);
        uint8_t d[8] = {0};
        long cur_raw = lround(cur * 10.0);
        put_le(d, 0, 2, clamp_u(volt * 10.0, 65535));
        if (cur_raw > 32767)
            cur_raw = 32767;
        if (cur_raw < -32768)
            cur_raw = -32768;
        put_le(d, 2, 2, (uint16_t)(int16_t)cur_raw);
        put_le(d, 4, 2, clamp_u(rpm, 65535));
        d[6] = (uint8_t)(35 + 40); /* controller 35 degC */
        d[7] = (uint8_t)((cur < 0.0 ? 1u << 1 : 0u) | (acc < -0.8 ? 1u << 2 : 0u));
        frame_line(can, ts, 0x18FF10EF, d);
        memset(d, 0, sizeof(d));
        put_be16(d, 0, clamp_u(fabs(cur) * 10.0, 65535)); /* Motorola, start bit 7 */
        put_be16(d, 2, clamp_u(volt * 10.0, 65535));      /* Motorola, start bit 23 */
        d[4] = (uint8_t)clamp_u(cur > 0.0 ? fmin(100.0, cur / 4.0) * 2.0 : 0.0, 200);
        d[5] = (uint8_t)(60 + 40);
        d[6] = (uint8_t)(v->pack.temperature_c + 40.0);
        d[7] = (uint8_t)(counter++ & 0x0F);
        frame_line(can, ts + 0.0004, 0x18FF11EF, d);
    }
    /* GPS: RMC + GGA every 200 ms, stamped by the second logger's clock */
    for (long k = 0; (double)k * 0.2 <= dur; k++) {
        double t = (double)k * 0.2, utc = T0 + t, stamp = utc + gps_offset_s + 0.03;
        double vm = lerp(g->speed_mps, g->n, t), vt = lerp(g->true_speed_mps, g->n, t);
        double course = fmod(90.0 + 40.0 * sin(2.0 * EV_PI * t / 900.0) + 360.0, 360.0);
        double alt = floor(lerp(g->true_elev_m, g->n, t) * 10.0 + 0.5) / 10.0;
        char rmc[200], gga[200];
        lat += vt * 0.2 * cos(course * EV_PI / 180.0) / 111320.0;
        lon += vt * 0.2 * sin(course * EV_PI / 180.0) / (111320.0 * cos(lat * EV_PI / 180.0));
        nmea_out_fix(utc, lat, lon, vm, course, alt, rmc, sizeof(rmc), gga, sizeof(gga));
        fprintf(gps, "(%.6f) %s\n(%.6f) %s\n", stamp, rmc, stamp + 0.002, gga);
    }
    /* Anemometer: the wind the drive was generated with (the profile's, along the travel),
     * as MWV true: the angle the wind comes from, clockwise from the bow */
    for (long k = 0; (double)k <= dur; k++) {
        double from = fmod(v->env.wind_angle_deg + 180.0 + 720.0, 360.0);
        double w = fmax(0.0, v->env.wind_mps + 0.1 * (rng_uniform(&r) - 0.5));
        char body[96];
        snprintf(body, sizeof(body), "WIMWV,%.1f,T,%.2f,M,A", from, w);
        fprintf(wind, "(%.6f) $%s*%02X\n", T0 + (double)k + gps_offset_s + 0.05, body,
                nmea_checksum(body, strlen(body)));
    }
    rc = 0;
out:
    if (can && fclose(can) != 0)
        rc = -1;
    if (gps && fclose(gps) != 0)
        rc = -1;
    if (wind && fclose(wind) != 0)
        rc = -1;
    if (ini && fclose(ini) != 0)
        rc = -1;
    if (rc != 0 && !err[0])
        snprintf(err, len, "%s: write failed: %s", dir, strerror(errno));
    return rc;
#undef OPEN
}
