/* decoders: CAN (DBC), ISO-TP/OBD-II, NMEA and candump parsers. Pure: no I/O, no clock, no
 * logging, no allocation per frame (only dbc_load allocates). One header per module: */
#ifndef EVTELEM_DECODERS_H
#define EVTELEM_DECODERS_H

#include "candump.h" /* cd_*: candump log lines */
#include "dbc.h"     /* dbc_*: DBC databases and signal decoding */
#include "isotp.h"   /* isotp_*: ISO 15765-2 reassembly */
#include "nmea.h"    /* nmea_*: NMEA 0183 GPS and wind */
#include "obd.h"     /* obd_*: SAE J1979 mode 01 */
#include "sigmap.h"  /* sigmap_*: decoded signal -> model input */

/* Version of the decoder library's formats ("1"). */
const char *dec_version(void);

#endif
