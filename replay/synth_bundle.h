/* synth_bundle: a generated drive (model/drivegen.h) written as a recorded bundle (ingest.h's
 * format) for tests, benchmarks and the README's sample drive. */
#ifndef EVTELEM_SYNTH_BUNDLE_H
#define EVTELEM_SYNTH_BUNDLE_H

#include <stddef.h>
#include <stdint.h>

#include "drivegen.h"
#include "vehicle.h"

/* Writes dir/can.log, gps.nmea, wind.nmea and bundle.ini (naming vehicle_spec and the sets).
 * The GPS and wind lines carry receive times of a second logger whose clock is gps_offset_s
 * ahead of the CAN logger's. Returns 0, or -1 with a message in err. */
int synth_write_bundle(const char *dir, const struct ev_vehicle *v, const char *vehicle_spec,
                       const char *const *sets, int n_sets, const struct ev_gen_drive *g,
                       double gps_offset_s, uint64_t seed, char *err, size_t len);

#endif
