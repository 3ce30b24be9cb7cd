/* nmea: NMEA 0183 line framing, checksums and decoders for GPS and wind sentences. Pure. */
#ifndef EVTELEM_NMEA_H
#define EVTELEM_NMEA_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/*
 * Grammar (IEC 61162-1 / NMEA 0183):
 *
 *   $<talker><type>,<field>,<field>...*<HH><CR><LF>
 *
 * <talker> is two characters (GP, GN, GL, GA, WI, II, SD or digits such as "02"); <type> is three
 * letters; HH is the XOR of every byte between '$' and '*', as two hex digits in either case.
 * A sentence without "*HH" is accepted only with NMEA_ALLOW_NO_CHECKSUM (a configured device
 * known to omit it). Lines start with '$' ('!' AIS sentences and '$P' proprietary ones are
 * framed and checked but decoded as NMEA_UNKNOWN). Empty fields are "not given": doubles are
 * then NaN, and the has_* flags false.
 *
 * A fix marked valid must carry what makes it one: RMC with status A needs latitude, longitude
 * and speed (the course may be empty: receivers leave it out when stationary); GGA with a
 * quality above 0 needs latitude and longitude (no altitude is a 2D fix); MWV valid (status A,
 * or no status field) with a reference needs the wind speed. Otherwise NMEA_EEMPTY.
 *
 * Units out: degrees (latitude north +, longitude east +), metres, m/s, degrees 0-360 for
 * courses and wind angles (MWV from the bow, clockwise; MWD from true or magnetic north),
 * degC, Pa, percent. Times are UTC fields as sent (no clock is read).
 *
 * Examples:
 *   $GPRMC,113258,A,3238.9148,N,10822.4466,W,005.3,247.1,181022,009.3,E*6B
 *       -> RMC valid, lat 32.648580, lon -108.374110, 2.7265 m/s, course 247.1, 2022-10-18
 *   $WIMWV,57.5,R,13.0,N,A*26  -> MWV relative, 57.5 deg, 6.688 m/s, valid
 *   $02MWV,327.6,R,1.89,N*62   -> MWV without the status field (taken as valid)
 *   $WIMWD,328.2,T,326.8,M,11.2,N,5.8,M*61 -> MWD true 328.2, magnetic 326.8, 5.8 m/s
 */

#define NMEA_MAX_LINE 256   /* longer lines are rejected (the standard says 82) */
#define NMEA_MAX_FIELDS 48

typedef enum {
    NMEA_OK = 0,
    NMEA_EFRAME,     /* no leading '$'/'!', bad characters or too long */
    NMEA_ECHECKSUM,  /* checksum mismatch, or missing where required */
    NMEA_EFIELD,     /* a field of a known sentence is malformed */
    NMEA_ETOOFEW,    /* a known sentence has too few fields */
    NMEA_EEMPTY      /* a fix marked valid with an empty field it needs: RMC status A, GGA
                        quality > 0 or MWV status A without the position, speed or wind speed
                        (a receiver's glitch; decoded, it would put NaN in a series) */
} nmea_status;

const char *nmea_strerror(nmea_status st);

enum { NMEA_ALLOW_NO_CHECKSUM = 1u << 0 };

/* A checked sentence: fields point into the caller's line (valid while it is). */
typedef struct {
    char talker[3];   /* "GP", "02", ... ("P" for proprietary) */
    char type[4];     /* "RMC", ... */
    bool had_checksum;
    size_t n_fields;  /* fields after the address field */
    const char *field[NMEA_MAX_FIELDS];
    uint8_t field_len[NMEA_MAX_FIELDS];
} nmea_sentence;

/* Frames and checks one line (trailing CR/LF allowed). */
nmea_status nmea_split(const char *line, size_t len, unsigned flags, nmea_sentence *out);
/* XOR of the bytes between '$' and '*' (or the end). */
uint8_t nmea_checksum(const char *line, size_t len);

typedef enum {
    NMEA_UNKNOWN = 0, NMEA_RMC, NMEA_GGA, NMEA_VTG, NMEA_GSA, NMEA_ZDA, NMEA_GLL,
    NMEA_MWV, NMEA_MWD, NMEA_XDR, NMEA_MDA
} nmea_kind;

typedef struct {
    bool has_time;
    uint8_t hour, minute;
    double second;        /* with fraction */
    bool has_date;
    uint16_t year;        /* 4 digits (RMC: 1980-2079) */
    uint8_t month, day;
} nmea_utc;

typedef struct {
    nmea_utc utc;
    bool valid;           /* status A */
    double lat_deg, lon_deg, speed_mps, course_deg, magvar_deg;
    char mode;            /* A D E N R F, 0 when absent */
} nmea_rmc;

typedef struct {
    nmea_utc utc;
    double lat_deg, lon_deg;
    int quality;          /* 0 invalid, 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, ... -1 absent */
    int satellites;       /* -1 absent */
    double hdop, alt_msl_m, geoid_sep_m;
} nmea_gga;

typedef struct {
    double course_true_deg, course_mag_deg, speed_mps; /* speed from knots, else km/h */
    char mode;
} nmea_vtg;

typedef struct {
    char selection;       /* A automatic, M manual */
    int fix;              /* 1 none, 2 2D, 3 3D, -1 absent */
    int n_prn;
    int prn[12];
    double pdop, hdop, vdop;
} nmea_gsa;

typedef struct {
    nmea_utc utc;
    int tz_hours, tz_minutes; /* local zone, 0 when absent */
} nmea_zda;

typedef struct {
    nmea_utc utc;
    double lat_deg, lon_deg;
    bool valid;
    char mode;
} nmea_gll;

typedef struct {
    double angle_deg;     /* 0-360 from the bow, clockwise */
    bool relative;        /* R: apparent/relative; false for T (theoretical/true) */
    double speed_mps;
    char unit;            /* K km/h, M m/s, N knots, S statute mph, as sent */
    bool valid;           /* status A, or no status field */
    bool has_status;
} nmea_mwv;

typedef struct {
    double dir_true_deg, dir_mag_deg; /* direction the wind blows from */
    double speed_mps;     /* the m/s field, else the knots field */
} nmea_mwd;

#define NMEA_XDR_MAX 8
typedef struct {
    char type;            /* C temperature, P pressure, H humidity, A angle, ... */
    char unit;            /* as sent: C, B, P, H, D, ... */
    double value;         /* as sent */
    double value_si;      /* C: degC; P: Pa (from B bar or P Pa); H: percent; else value */
    char name[24];
} nmea_xdr_item;

typedef struct {
    int n;
    nmea_xdr_item item[NMEA_XDR_MAX];
} nmea_xdr;

typedef struct {
    double pressure_pa, air_temp_c, water_temp_c, humidity_pct, dew_point_c;
    double wind_dir_true_deg, wind_dir_mag_deg, wind_speed_mps;
} nmea_mda;

typedef struct {
    nmea_kind kind;
    char talker[3];
    char type[4];
    union {
        nmea_rmc rmc;
        nmea_gga gga;
        nmea_vtg vtg;
        nmea_gsa gsa;
        nmea_zda zda;
        nmea_gll gll;
        nmea_mwv mwv;
        nmea_mwd mwd;
        nmea_xdr xdr;
        nmea_mda mda;
    } u;
} nmea_msg;

/* Checks and decodes one line. Unknown but well-framed sentences give NMEA_OK with kind
 * NMEA_UNKNOWN. Total over any bytes. */
nmea_status nmea_decode(const char *line, size_t len, unsigned flags, nmea_msg *out);

/* Line framer for a byte stream (serial port): collects bytes up to LF. */
typedef struct {
    char buf[NMEA_MAX_LINE + 1];
    size_t n;
    bool overflow;        /* current line is too long; dropped at its LF */
    size_t dropped;       /* lines dropped for length */
} nmea_framer;

void nmea_framer_init(nmea_framer *f);
/* Feeds one byte. Returns true when a line is complete: *line (NUL-terminated, without CR/LF,
 * owned by the framer, valid until the next call) and *len are set. */
bool nmea_framer_push(nmea_framer *f, char c, const char **line, size_t *len);

#endif
