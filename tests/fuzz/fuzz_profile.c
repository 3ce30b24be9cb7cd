/* fuzz_profile: profile_load_text on arbitrary INI text, with the embedded presets.
 *
 * Input: the profile text up to the first NUL byte; after it, up to MAX_SETS "--set" strings
 * (section.key=value) separated by NUL or newline. A loaded vehicle satisfies what finish()
 * promises; a failed load says why in a NUL-terminated one-line message.
 *
 * Hermetic: a profile may name a file for [vehicle] preset, [motor] map or [battery] pack
 * (and --set *.preset/map/pack). Inputs whose such value contains a '/' are skipped, so the
 * fuzzer never opens /dev/stdin, /dev/zero, /proc/... (a hang or a 16 MB read, not a bug).
 * Bare names that are no preset are still looked up in the current directory. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "ini.h"
#include "profile.h"
#include "vehicle.h"

#define MAX_SETS 8

static int is_ref(const char *section, const char *key)
{
    return (strcmp(section, "vehicle") == 0 && strcmp(key, "preset") == 0) ||
           (strcmp(section, "motor") == 0 && strcmp(key, "map") == 0) ||
           (strcmp(section, "battery") == 0 && strcmp(key, "pack") == 0);
}

/* Same parse as profile.c's first pass: stop (nonzero) at a file reference with a '/'. */
static int find_path_ref(void *ctx, int line, const char *section, const char *key,
                         const char *value)
{
    (void)ctx;
    (void)line;
    return is_ref(section, key) && strchr(value, '/') ? 1 : 0;
}

/* As load_all() splits a --set: the key between the first '.' and the first '='. */
static int set_names_path(const char *s)
{
    const char *dot = strchr(s, '.'), *eq = strchr(s, '=');
    size_t kl;

    if (!dot || !eq || dot > eq)
        return 0;
    kl = (size_t)(eq - dot - 1);
    if (!((kl == 3 && memcmp(dot + 1, "map", 3) == 0) ||
          (kl == 4 && memcmp(dot + 1, "pack", 4) == 0) ||
          (kl == 6 && memcmp(dot + 1, "preset", 6) == 0)))
        return 0;
    return strchr(eq + 1, '/') != NULL;
}

static int name_ok(const char *s)
{
    return strnlen(s, EV_NAME_MAX) < EV_NAME_MAX;
}

static void check_vehicle(const struct ev_vehicle *v)
{
    const struct ev_drivetrain *d = &v->drivetrain;

    if (!name_ok(v->name) || !v->name[0] || !name_ok(v->motor.name) || !name_ok(v->pack.name))
        abort();
    if (d->n_gears < 1 || d->n_gears > EV_MAX_GEARS || !(d->final_drive > 0.0))
        abort();
    if (!(v->body.mass_unloaded_kg > 0.0) || !(v->body.tire_radius_m > 0.0) ||
        !isfinite(v->body.tire_radius_m) || !(v->body.frontal_area_m2 > 0.0) ||
        !isfinite(v->body.frontal_area_m2) || !(v->motor.current_limit_a > 0.0))
        abort();
    if (!isfinite(v->body.battery_mass_kg) || !isfinite(v->body.payload_kg) ||
        !isfinite(v->env.air_density_kg_m3) || !isfinite(v->accessory_w) ||
        !isfinite(ev_vehicle_mass_kg(v)))
        abort();
    if (v->motor.use_map && (v->motor.eff_map.nx < 1 || v->motor.eff_map.nx > EV_TABLE2_MAX ||
                             v->motor.eff_map.ny < 1 || v->motor.eff_map.ny > EV_TABLE2_MAX))
        abort();
    if (v->motor.torque_max.n < 0 || v->motor.torque_max.n > EV_TABLE1_MAX ||
        v->pack.vmap.nx < 0 || v->pack.vmap.nx > EV_TABLE2_MAX || v->pack.vmap.ny < 0 ||
        v->pack.vmap.ny > EV_TABLE2_MAX)
        abort();
    if (v->pack.series < 1 || v->pack.parallel < 1)
        abort();
}

static struct ev_vehicle veh;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *buf = malloc(size + 1), *sets[MAX_SETS], err[512];
    const char *csets[MAX_SETS];
    size_t tlen;
    int n_sets = 0, bad = 0, rc;

    if (!buf)
        return 0;
    memcpy(buf, data, size);
    buf[size] = '\0';
    tlen = strlen(buf);
    /* The --set strings: NUL- or newline-separated, after the text's terminating NUL. */
    for (size_t p = tlen + 1; p < size && n_sets < MAX_SETS;) {
        size_t e = p;
        while (e < size && buf[e] != '\0' && buf[e] != '\n')
            e++;
        buf[e] = '\0';
        if (e > p)
            sets[n_sets++] = buf + p;
        p = e + 1;
    }
    for (int i = 0; i < n_sets; i++) {
        if (set_names_path(sets[i]))
            goto out;
        csets[i] = sets[i];
    }
    if (ini_parse(buf, tlen, find_path_ref, NULL, &bad) == 1)
        goto out;

    err[0] = '\0';
    rc = profile_load_text(&veh, buf, "fuzz.ini", csets, n_sets, err, sizeof err);
    if (rc == 0) {
        check_vehicle(&veh);
    } else {
        size_t el = strnlen(err, sizeof err);
        if (rc != -1 || el == 0 || el >= sizeof err || memchr(err, '\n', el))
            abort();
    }
    /* A short message buffer changes nothing but the message. */
    {
        char tiny[8] = "";
        if (profile_load_text(&veh, buf, "fuzz.ini", csets, n_sets, tiny, sizeof tiny) != rc ||
            strnlen(tiny, sizeof tiny) >= sizeof tiny)
            abort();
    }
out:
    free(buf);
    return 0;
}
