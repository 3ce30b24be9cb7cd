/* live: the constructors of evtelemd's live sources (the ops table is pipeline/source.h).
 * They only allocate; the loop opens. NULL on no memory. The feed and the sink are borrowed
 * and must outlive the source. */
#ifndef EVTELEM_LIVE_H
#define EVTELEM_LIVE_H

#include "source.h"

struct source *src_can_create(const char *iface, const struct feed *feed, int rcvbuf_bytes,
                              const struct sink *k);
struct source *src_gpsd_create(const char *host, const char *port, const struct sink *k);
struct source *src_serial_create(const char *path, int baud, const struct sink *k);

#endif
