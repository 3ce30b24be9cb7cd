/* dconf: evtelemd's configuration file (INI; every key in docs/evtelemd.conf.md and
 * evtelemd.conf(5)), read through one table (dconf.c: a line per key with its type, bounds,
 * default, unit scale, whether SIGHUP applies it, and its field). Errors read
 * "file:line: [section] key: why". */
#ifndef EVTELEM_DCONF_H
#define EVTELEM_DCONF_H

#include <stddef.h>

#include "obdpoll.h"

#define DCONF_MAX_CAN 8
#define DCONF_MAX_SETS 64

/* What SIGHUP applies: the sources ([can] interfaces and rcvbuf_kb, [obd], [gpsd], [serial]).
 * Every other key needs a restart. */
struct dconf_sources {
    char can_if[DCONF_MAX_CAN][16];
    int n_can, rcvbuf_kb;
    /* [obd] the OBD-II poller (mode off, poll or passive) on obd_if ("" = the first [can]) */
    struct obdpoll_cfg obd;
    char obd_if[16];
    int gpsd_enabled;
    char gpsd_host[128], gpsd_port[16];
    char serial_path[256];     /* the anemometer; "" = none */
    int serial_baud;
};

struct dconf {
    /* [daemon] */
    char database[512], vehicle[512], vehicle_id[128];
    double grid_hz, max_wait_s, quota_mb;
    /* [session] */
    double start_after_s, stop_after_s, active_speed_mps;
    /* [can] the decoding (the interfaces are in src) */
    char dbc[512], signal_map[512];
    struct dconf_sources src;
    /* [mqtt] */
    char mqtt_host[256], topic_root[256], mqtt_user[128], mqtt_password[128], mqtt_cafile[512];
    char ha_prefix[128];
    int mqtt_port, mqtt_keepalive_s;
    double snapshot_hz;
    long outbox_max;
    /* [record] the raw inputs as a bundle; "" = off */
    char record_dir[512];
    int record_compress;       /* the bundle's logs as zstd streams (can.log.zst, ...) */
    int record_frames;         /* every CAN frame into the archive's session, in blocks */
    /* [residual] the live effect (model/effect) */
    double residual_interval_s, residual_min_s;
    double residual_window_s;  /* the last this many seconds of the session (0: all of it) */
    /* [set] profile overrides, "section.key=value": malloc'd, freed by dconf_free */
    char *sets[DCONF_MAX_SETS];
    int n_sets;
};

/* Defaults, then the file. Returns 0, or -1 with the message in err (c is then empty). */
int dconf_load(struct dconf *c, const char *path, char *err, size_t len);
void dconf_free(struct dconf *c);

/* SIGHUP: the keys of next that need a restart and differ from cur, as "[mqtt] port,
 * [set]" in out ("" when none); returns how many. */
int dconf_restart_keys(const struct dconf *cur, const struct dconf *next, char *out, size_t len);

#endif
