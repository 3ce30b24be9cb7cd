/* nmea_out: a GPS fix written as NMEA 0183 ($GPRMC and $GPGGA with checksums), for generated
 * bundles (synth_bundle.c) and for the daemon's recordings of gpsd fixes (record.c). */
#ifndef EVTELEM_NMEA_OUT_H
#define EVTELEM_NMEA_OUT_H

#include <stddef.h>

/* The two sentences (each "$...*CS", no line end) of a fix at utc (epoch seconds): position in
 * degrees, speed m/s, course degrees from north (NAN: empty), altitude MSL m (NAN: no GGA,
 * *gga = ""). */
void nmea_out_fix(double utc, double lat, double lon, double speed_mps, double course_deg,
                  double alt_m, char *rmc, size_t rmc_len, char *gga, size_t gga_len);

#endif
