/* feed: DBC + signal map -> pipeline channels. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <linux/can.h>
#include <linux/can/error.h>

#include "feed.h"
#include "fileio.h"
#include "output.h"

/* netgain.dbc and netgain.map share the base name: the map is the one in '#' comments */
static const struct embedded_file *embedded(const char *name, int want_map)
{
    for (const struct embedded_file *f = dbc_files; f->name; f++)
        if (strcmp(f->name, name) == 0 && (f->data[0] == '#') == want_map)
            return f;
    return NULL;
}

int feed_open(struct feed *f, const char *dbc_path, const char *map_path, char *err, size_t len)
{
    const struct embedded_file *ed = embedded("netgain", 0), *em = embedded("netgain", 1);
    char *text = NULL;
    size_t tl = 0;
    dbc_error derr;
    sigmap_error merr;

    memset(f, 0, sizeof(*f));
    if (dbc_path && !(text = fileio_read(dbc_path, (size_t)64 << 20, &tl))) {
        snprintf(err, len, "%s: %s", dbc_path, strerror(errno));
        return -1;
    }
    if (!text && !ed) {
        snprintf(err, len, "no DBC built in");
        return -1;
    }
    if (dbc_load(text ? text : ed->data, text ? tl : ed->len, dbc_path ? dbc_path : "netgain.dbc",
                 &f->db, &derr) != DBC_OK) {
        snprintf(err, len, "%s", derr.text);
        free(text);
        return -1;
    }
    free(text);
    text = NULL;
    if (map_path && !(text = fileio_read(map_path, (size_t)1 << 20, &tl))) {
        snprintf(err, len, "%s: %s", map_path, strerror(errno));
        goto fail;
    }
    if (!text && !em) {
        snprintf(err, len, "no signal map");
        goto fail;
    }
    if (!sigmap_parse(text ? text : em->data, text ? tl : em->len,
                      map_path ? map_path : "netgain.map", &f->map, &merr) ||
        !sigmap_bind(&f->map, f->db, map_path ? map_path : "netgain.map", &merr)) {
        snprintf(err, len, "%s", merr.text);
        goto fail;
    }
    free(text);
    obdpoll_cfg_default(&f->obd);
    f->obd.mode = OBDPOLL_PASSIVE;
    f->vals = malloc(sizeof(dbc_value) * (dbc_max_signals(f->db) + 1));
    if (!f->vals) {
        snprintf(err, len, "out of memory");
        feed_close(f);
        return -1;
    }
    return 0;
fail:
    free(text);
    feed_close(f);
    return -1;
}

void feed_close(struct feed *f)
{
    dbc_free(f->db);
    free(f->vals);
    memset(f, 0, sizeof(*f));
}

/* the pipeline channel of every input a map accepts (+1): each feeds a row (issue 19) */
static const int chan[SIGMAP_N_INPUTS] = {
    [SIGMAP_PACK_VOLTAGE_V] = PIPE_PACK_V + 1, [SIGMAP_PACK_CURRENT_A] = PIPE_PACK_A + 1,
    [SIGMAP_MOTOR_RPM] = PIPE_RPM + 1,       [SIGMAP_MOTOR_CURRENT_A] = PIPE_MOTOR_A + 1,
    [SIGMAP_MOTOR_VOLTAGE_V] = PIPE_MOTOR_V + 1, [SIGMAP_BATTERY_TEMP_C] = PIPE_BATT_T + 1,
    [SIGMAP_MOTOR_TEMP_C] = PIPE_MOTOR_T + 1, [SIGMAP_CONTROLLER_TEMP_C] = PIPE_CTRL_T + 1,
    [SIGMAP_THROTTLE_PCT] = PIPE_THROTTLE + 1, [SIGMAP_REGEN] = PIPE_REGEN + 1,
    [SIGMAP_BRAKE] = PIPE_BRAKE + 1,         [SIGMAP_REVERSE] = PIPE_REVERSE + 1,
    [SIGMAP_FAULT] = PIPE_FAULT + 1,         [SIGMAP_SPEED_KMH] = PIPE_BUS_SPEED + 1,
    [SIGMAP_SOC_PCT] = PIPE_SOC + 1,         [SIGMAP_AIR_TEMP_C] = PIPE_AIR_T + 1,
    [SIGMAP_AUX_KW] = PIPE_AUX + 1};

/* the map's units into the pipeline's: km/h to m/s; the rest as they are */
static double to_channel(int input, double x)
{
    return input == SIGMAP_SPEED_KMH ? x / 3.6 : x;
}

void feed_channels(const struct feed *f, int have[PIPE_COUNT])
{
    for (size_t i = 0; i < f->map.n; i++)
        if (f->map.e[i].msg && chan[f->map.e[i].input])
            have[chan[f->map.e[i].input] - 1] = 1;
}

int feed_frame(const struct feed *f, const cd_frame *fr, double t_s, feed_push_fn push,
               void *ctx, feed_refuse_fn refuse, void *rctx, char *why, size_t len)
{
    double inputs[SIGMAP_N_INPUTS];
    bool have[SIGMAP_N_INPUTS] = {0}, out[SIGMAP_N_INPUTS] = {0};
    const dbc_message *m;
    size_t n;

    if (fr->error || fr->rtr)
        return 0;
    m = dbc_find(f->db, fr->id, fr->extended);
    if (!m)
        return 0;
    if (dbc_decode(m, fr->data, fr->len, 0, f->vals) != DBC_OK) {
        snprintf(why, len, "frame %X (%s): %u bytes, the DBC says %u", fr->id, m->name, fr->len,
                 m->length);
        return -1;
    }
    n = sigmap_apply(&f->map, m, f->vals, inputs, have, out);
    for (size_t i = 0; i < f->map.n && refuse; i++) {
        const sigmap_entry *e = &f->map.e[i];
        char what[160];
        if (e->msg != m || !out[e->input])
            continue;
        snprintf(what, sizeof(what), "%s.%s", e->message, e->signal);
        refuse(rctx, t_s, what);
    }
    if (n == 0)
        return 1;
    for (int k = 0; k < SIGMAP_N_INPUTS; k++)
        if (have[k] && chan[k])
            push(ctx, (enum pipe_ch)(chan[k] - 1), t_s, to_channel(k, inputs[k]));
    return 1;
}

size_t feed_ids(const struct feed *f, uint32_t *ids, int *extended, size_t max)
{
    size_t n = 0;
    for (size_t i = 0; i < f->map.n; i++) {
        const dbc_message *m = f->map.e[i].msg;
        size_t k = 0;
        if (!m)
            continue;
        while (k < n && !(ids[k] == m->id && extended[k] == (int)m->extended))
            k++;
        if (k == n && n < max) {
            ids[n] = m->id;
            extended[n] = m->extended;
            n++;
        }
    }
    return n;
}

const char *feed_error_event(const cd_frame *fr, const char *iface, char *detail, size_t len)
{
    uint32_t cls = fr->id & CAN_ERR_MASK;
    char name[3 * 17 * 6];
    /* a log may name its interface anything printable: escaped for the JSON */
    snprintf(detail, len, "{\"iface\": \"%s\", \"class\": \"0x%X\", \"data\": [%u, %u]}",
             out_json_escape(name, sizeof(name), iface),
             (unsigned)cls, fr->len > 1 ? (unsigned)fr->data[1] : 0u,
             fr->len > 2 ? (unsigned)fr->data[2] : 0u);
    return (cls & CAN_ERR_BUSOFF)      ? "bus_off"
           : (cls & CAN_ERR_RESTARTED) ? "bus_restarted"
           : (cls & CAN_ERR_CRTL)      ? "controller_problem"
                                       : "bus_error";
}
