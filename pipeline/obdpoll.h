/* obdpoll: the OBD-II poller's logic, and the decoding of mode 01 replies into pipeline
 * channels. Pure: no I/O, no clock; times (seconds, one monotonic base) come in, frames to send
 * go out. src_can.c does the socket; `evtelem ingest` runs it passive over recorded logs.
 *
 * Polling (SAE J1979 over ISO 15765-4): one request on the bus at a time, one PID per request
 * (every ECU takes those; multi-PID requests are optional in J1979). A request is answered when
 * a positive reply for its PID arrives from any ECU; after timeout_s without one it has missed.
 * Each PID has its own period; every miss doubles that PID's interval up to backoff_max_s, so a
 * car with the ignition off sees one request per PID every backoff_max_s, and the first answer
 * restores the configured rate. A negative reply 7F 01 12/31 (not supported) stops that PID,
 * unless another ECU answers it before the timeout (a functional request reaches them all).
 * When another tester's request is seen on the bus, the poller pauses for yield_s (two testers
 * on one bus get each other's answers); OBDPOLL_PASSIVE never transmits and only decodes what
 * another tool asks for.
 *
 * Channels: PID 0C (engine speed: on a conversion, the motor) feeds PIPE_RPM, 5B (hybrid/EV
 * battery pack remaining) PIPE_SOC, and 0D (vehicle speed) PIPE_BUS_SPEED (the car's own
 * speed, which the pipeline takes before the GPS's). Per PID, values are taken from
 * the first ECU that answered it (until the PID goes silent), so two ECUs reporting one PID do
 * not alternate; a channel the CAN signal map fed within the last second (obdpoll_note_channel)
 * is left to the map (two sources in one channel would interleave).
 * Other PIDs are decoded and counted, not stored.
 *
 * Ownership: caller-owned storage (an isotp_rx inside: about 66 kB). */
#ifndef EVTELEM_OBDPOLL_H
#define EVTELEM_OBDPOLL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "candump.h"
#include "isotp.h"
#include "pipeline.h"

#define OBDPOLL_MAX_PIDS 16

enum obdpoll_mode { OBDPOLL_OFF = 0, OBDPOLL_POLL, OBDPOLL_PASSIVE };

struct obdpoll_cfg {
    enum obdpoll_mode mode;
    uint8_t pid[OBDPOLL_MAX_PIDS];
    double period_s[OBDPOLL_MAX_PIDS];
    int n_pids;
    uint32_t request_id;      /* 0x7DF (functional), 0x7E0-0x7E7, or 29-bit 0x18DB33F1 ... */
    bool request_extended;
    double timeout_s;         /* 0.1: J1979's P2CAN is 50 ms */
    double backoff_max_s;     /* 30 */
    double yield_s;           /* 5 */
};

/* Parses "0C:10 0D:5 5B:1" (hex PID ':' rate in Hz, 0.01..50) into c. Returns 0, or -1 with
 * the reason in err ("'0X:5': ..."). PIDs must be ones obd_pid_length knows, not bitmaps. */
int obdpoll_parse_pids(struct obdpoll_cfg *c, const char *text, char *err, size_t len);
/* Sets the defaults above (mode off, no PIDs, 0x7DF). */
void obdpoll_cfg_default(struct obdpoll_cfg *c);

struct obdpoll_pid {
    double due_s, interval_s;
    int misses;
    bool disabled, silent;
    bool refused;             /* a negative reply to the pending request: stop at its timeout */
    uint8_t nrc;
};

struct obdpoll_stats {
    int64_t requests, replies, timeouts, negatives, yields, flow_controls, tx_errors, foreign;
};

struct obdpoll {
    struct obdpoll_cfg cfg;
    struct obdpoll_pid p[OBDPOLL_MAX_PIDS];
    int pending;              /* index of the PID asked, -1 */
    double sent_s, yield_until_s;
    struct obdpoll_stats st;
    double map_at[PIPE_COUNT]; /* when the signal map last fed each channel */
    uint32_t ecu_of[256];     /* per PID: the response id its values come from (bit 31: 29-bit) */
    isotp_rx rx;
};

/* What the poller has to say: a frame to send, a decoded value for a channel, an event. */
struct obdpoll_out {
    int n_tx;
    cd_frame tx[2];
    int n_push;
    struct { enum pipe_ch ch; double value; } push[6];
    int n_events;
    struct { const char *name; char detail[96]; } ev[4];
};

void obdpoll_init(struct obdpoll *p, const struct obdpoll_cfg *c, double now_s);

/* A frame received at t_s (not one we sent). Fills out: its counts are reset first, and only
 * the entries they count are written. */
void obdpoll_frame(struct obdpoll *p, const cd_frame *f, double t_s, struct obdpoll_out *out);

/* Time has come to now_s: misses, and the next request if one is due. Fills out (cleared
 * first) and returns the time the poller next needs a call (HUGE_VAL: never). */
double obdpoll_due(struct obdpoll *p, double now_s, struct obdpoll_out *out);

/* The last request could not be sent (a full transmit queue: nobody acknowledges on the bus).
 * Counted as a miss at once (in tx_errors, not timeouts); out (cleared first) gets its events. */
void obdpoll_tx_failed(struct obdpoll *p, double now_s, struct obdpoll_out *out);

/* The CAN signal map fed channel ch at t_s: OBD-II values stay out of it for 1 s. */
void obdpoll_note_channel(struct obdpoll *p, enum pipe_ch ch, double t_s);

/* The ids a socket must receive: OBD responses and requests, 11- and 29-bit. */
size_t obdpoll_filters(uint32_t *ids, uint32_t *masks, int *extended, size_t max);

#endif
