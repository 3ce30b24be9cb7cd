/* decoders: CAN (DBC), ISO-TP/OBD-II, NMEA and candump parsers. Pure: no I/O. */
#ifndef EVTELEM_DECODERS_H
#define EVTELEM_DECODERS_H
const char *dec_version(void);
#endif
