/* record: evtelemd writes its raw inputs as a bundle (ingest.h's format), so a live run can be
 * ingested again offline or replayed through vcan: can.log (candump -l lines), gps.nmea (each
 * gpsd fix as $GPRMC and $GPGGA), wind.nmea (the anemometer's lines as received), all with
 * "(seconds)" prefixes on the one CLOCK_MONOTONIC timeline, and a bundle.ini naming the
 * vehicle, its overrides and zero clock offsets. One bundle per daemon run (its sessions come
 * back with `evtelem ingest --split`). Buffered; flushed every second; a write error stops the
 * recording (said once), never the daemon. Compressed ([record] compress), the three logs are
 * zstd streams (can.log.zst, ...: a busy bus's text shrinks about 7 times), each flush ending
 * a zstd block, so that a recording cut by a power loss reads back to its last second; ingest,
 * replay and decode read them as they are. */
#ifndef EVTELEM_RECORD_H
#define EVTELEM_RECORD_H

#include "candump.h"

struct recorder;

/* Creates dir/<name>/ and its files. Returns NULL with a message in err. */
struct recorder *record_open(const char *dir, const char *name, const char *vehicle_spec,
                             const char *sets_text, int compress, char *err, size_t len);
void record_frame(struct recorder *r, double t_s, const char *iface, const cd_frame *f);
/* kind "gps" or "wind"; line without its line end */
void record_line(struct recorder *r, const char *kind, double t_s, const char *line);
void record_flush(struct recorder *r);
/* The bundle's folder (for messages). */
const char *record_path(const struct recorder *r);
/* Closes the files (writing what is buffered) and frees r. Returns 0, or -1 when anything of
 * the recording was not written (each failing file logged with its errno). NULL is ignored. */
int record_close(struct recorder *r);

#endif
