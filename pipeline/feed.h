/* feed: CAN frames into the pipeline's channels through a DBC and its signal map, shared by
 * the offline ingest (candump logs) and evtelemd (SocketCAN), so both decode alike.
 *
 * Ownership: a feed owns its DBC database, map and decode buffer (feed_close frees them). */
#ifndef EVTELEM_FEED_H
#define EVTELEM_FEED_H

#include <stddef.h>
#include <stdint.h>

#include "candump.h"
#include "dbc.h"
#include "embedded.h"
#include "obdpoll.h"
#include "pipeline.h"
#include "sigmap.h"

/* The decoders/dbc/ files, .dbc and .map (pipeline/CMakeLists.txt): the NetGain controller's
 * default. */
extern const struct embedded_file dbc_files[];

struct feed {
    dbc_db *db;
    sigmap map;
    dbc_value *vals;
    /* OBD-II: how replies are decoded (and, live, polled) on the interface named obd_iface
     * (dconf fills in the first CAN interface). feed_open sets OBDPOLL_PASSIVE: recordings
     * decode what they hold. */
    struct obdpoll_cfg obd;
    char obd_iface[16];
};

/* Loads a DBC and a signal map from files, or the NetGain pair compiled in for a NULL path.
 * Returns 0, or -1 with "file:line: why" in err. */
int feed_open(struct feed *f, const char *dbc_path, const char *map_path, char *err, size_t len);
void feed_close(struct feed *f);

typedef void (*feed_push_fn)(void *ctx, enum pipe_ch ch, double t_s, double value);
/* A mapped signal's value outside the DBC's declared range: what = "MESSAGE.SIGNAL". */
typedef void (*feed_refuse_fn)(void *ctx, double t_s, const char *what);

/* Decodes one frame received at t_s and pushes the channels it feeds through push(ctx, ...);
 * a mapped value outside its signal's declared range is not pushed but reported through
 * refuse(rctx, ...) (refuse may be NULL). Returns 1 decoded, 0 not a frame of the DBC (or
 * RTR, or an error frame), -1 when its length disagrees with the DBC (why gets "frame
 * 18FF10EF (NAME): 2 bytes, the DBC says 8"). Does not allocate. */
int feed_frame(const struct feed *f, const cd_frame *fr, double t_s, feed_push_fn push,
               void *ctx, feed_refuse_fn refuse, void *rctx, char *why, size_t len);

/* An error frame (fr->error) as an event: returns its name ("bus_off", "bus_restarted",
 * "controller_problem", "bus_error") and writes the JSON detail {"iface", "class", "data"}. */
const char *feed_error_event(const cd_frame *fr, const char *iface, char *detail, size_t len);

/* Sets have[ch] for the pipeline channels the map feeds. */
void feed_channels(const struct feed *f, int have[PIPE_COUNT]);

/* The distinct CAN ids the map reads (for kernel filters): up to max, returns the count. */
size_t feed_ids(const struct feed *f, uint32_t *ids, int *extended, size_t max);

#endif
