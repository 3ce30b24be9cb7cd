/* candump: parse and format can-utils candump log lines and frame strings. Pure. */
#ifndef EVTELEM_CANDUMP_H
#define EVTELEM_CANDUMP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/*
 * A log line, as `candump -l` / `candump -L` write it and canplayer reads it:
 *
 *   (<seconds>.<6 or 9 digits>) <spaces><iface> <frame>[ R| T]
 *
 * where <frame> is (can-utils lib.h):
 *   123#DEADBEEF           standard id, 3 hex digits; 0..8 data bytes as hex pairs
 *   12345678#11.22.33      extended id, 8 hex digits; '.' between bytes is allowed on input
 *   123#R   123#R7         remote request, optional length digit 0..8
 *   123#1122334455667788_E classic frame with a raw DLC 9..F after '_'
 *   123##1AABBCC           CAN FD: '##', one flags hex digit (1 BRS, 2 ESI), 0..64 bytes
 *                          (lengths 0..8, 12, 16, 20, 24, 32, 48, 64)
 *   20000080#0000000000000000  error frame: 8 digits with CAN_ERR_FLAG 0x20000000 set
 * The seconds are below CD_MAX_SEC (2^32, the year 2106), so that a receive time keeps its
 * microseconds as a double (its spacing there is 2^-20 s) and its nanoseconds fit an int64;
 * a larger time stamp is refused as a syntax error (19 digits of seconds once made the
 * ingest's grid, stepping a double by 1 s, stop advancing at 2^53).
 * A trailing " R" or " T" marks a received or transmitted frame (candump -x). Lines that are
 * empty or start with '#' are comments. Hex digits are read in either case and written upper.
 *
 * Examples:
 *   "(1398128223.803317) can0 166#D0320009"  -> t 1398128223.803317, can0, id 0x166, 4 bytes
 *   "(1594172462.968006) vcan0 0C8#F000000000000000 T" -> direction 'T'
 */

typedef enum {
    CD_OK = 0,
    CD_SKIP,    /* blank or comment line: nothing to do */
    CD_ESYNTAX, /* not a candump line */
    CD_ESPACE   /* formatting: output buffer too small */
} cd_status;

#define CD_MAX_SEC UINT64_C(4294967296) /* 2^32 s: receive times are below it */
#define CD_ERR_FLAG 0x20000000u
#define CD_FD_BRS 0x01u
#define CD_FD_ESI 0x02u

typedef struct {
    uint32_t id;       /* 11 or 29 bits; for error frames the error class bits */
    bool extended;     /* written with 8 digits */
    bool rtr;
    bool fd;
    bool error;        /* CAN_ERR_FLAG was set */
    uint8_t fd_flags;  /* CD_FD_BRS | CD_FD_ESI, fd only */
    uint8_t len;       /* payload bytes (RTR: requested length) */
    uint8_t raw_dlc;   /* 9..15 when written with "_X", else 0 */
    uint8_t data[64];
} cd_frame;

typedef struct {
    uint64_t sec;
    uint32_t frac;          /* fraction of a second in frac_digits decimal digits */
    uint8_t frac_digits;    /* 6 (us) or 9 (ns) */
    uint8_t sec_digits;     /* digits written for sec (candump pads to 10) */
    uint8_t iface_spaces;   /* spaces between ')' and the interface name (>= 1) */
    char iface[17];         /* NUL-terminated, at most 16 characters */
    char direction;         /* 0, 'R' or 'T' */
    cd_frame frame;
} cd_line;

/* Parses one line (with or without its "\n" or "\r\n"). Total over any bytes.
 * Returns CD_OK with *out filled, CD_SKIP for comments and blank lines, else CD_ESYNTAX. */
cd_status cd_parse_line(const char *line, size_t len, cd_line *out);
/* With CD_LENIENT_LENGTH a classic frame may carry up to 64 bytes (cantools accepts such
 * lines, and a DBC check wants to report their size rather than reject them). */
enum { CD_LENIENT_LENGTH = 1u << 0 };
cd_status cd_parse_line_ex(const char *line, size_t len, unsigned flags, cd_line *out);
/* Parses candump's screen format (what candump prints without -l), as cantools reads it:
 *   [ (<any time stamp>) ]  <iface>  <id, 3 or 8 hex digits>   [<n>]  <n hex bytes>
 * e.g. "  vcan0  0C8   [8]  F0 00 00 00 00 00 00 00". The time stamp text is not interpreted
 * (out->sec and frac are 0, frac_digits 0). */
cd_status cd_parse_screen_line(const char *line, size_t len, cd_line *out);
/* Parses a bare frame string such as "123#DEADBEEF". */
cd_status cd_parse_frame(const char *s, size_t len, cd_frame *out);

/* Writes the line without a newline into buf[0..cap) (NUL-terminated). Returns the length, or
 * -1 if it does not fit. format(parse(l)) == l for every canonical line (upper-case hex, no '.'
 * separators). */
int cd_format_line(const cd_line *l, char *buf, size_t cap);
int cd_format_frame(const cd_frame *f, char *buf, size_t cap);

/* Time stamp in seconds, and in nanoseconds. */
double cd_time_s(const cd_line *l);
int64_t cd_time_ns(const cd_line *l);

#endif
