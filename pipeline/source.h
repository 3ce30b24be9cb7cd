/* source: every input behind one ops table: evtelemd's live sources (SocketCAN, gpsd, serial;
 * their constructors in daemon/live.h) and the recordings `evtelem ingest` reads (below).
 *
 * One owner drives a source's lifecycle: daemon/sources.c for the live ones (ingest.c reads a
 * recording from open to its end itself). Each source has at most one file descriptor in the
 * loop's epoll set; the owner calls open() when the source is closed and its retry time has
 * come, ready() when that fd is readable (or in error), tick() on the loop's timer (10 Hz or
 * faster), and close() when ready() or tick() says the device is gone (-1), then retries open()
 * with a doubling backoff from 0.25 s capped at backoff_max_s. Sources push samples through the
 * sink: times are CLOCK_MONOTONIC seconds. Nothing here blocks for long: opens are
 * non-blocking or local. */
#ifndef EVTELEM_SOURCE_H
#define EVTELEM_SOURCE_H

#include <stddef.h>
#include <stdint.h>

#include "candump.h"
#include "pipeline.h"

struct sink {
    void (*push)(void *ctx, enum pipe_ch ch, double t_s, double value);
    void (*event)(void *ctx, double t_s, const char *name, const char *detail);
    /* every CAN frame as received (for --raw storage and recording); line: the log line it
     * was read from, exactly (recordings; NULL live); may be NULL */
    void (*frame)(void *ctx, double t_s, const char *iface, const cd_frame *f,
                  const cd_line *line);
    /* an NMEA line as received (kind "gps" or "wind"), for recording; may be NULL */
    void (*raw)(void *ctx, const char *kind, double t_s, const char *text);
    /* UTC (epoch seconds) trusted at monotonic time t_s, from the GPS */
    void (*utc)(void *ctx, double t_s, double utc_s);
    /* a value refused before it became a sample (pipeline_refuse's what); may be NULL */
    void (*refuse)(void *ctx, double t_s, const char *what);
    void *ctx;
};

struct source;

struct source_ops {
    const char *kind;
    /* Returns an fd to watch (the driver's: close() closes it), or -1 with a reason in err
     * (retried after the backoff). */
    int (*open)(struct source *s, char *err, size_t len);
    /* The fd is readable or in error. Returns 0, or -1 when the device is gone. */
    int (*ready)(struct source *s, uint32_t epoll_events);
    /* Every 100 ms while open (may be NULL). Returns 0, or -1 when the device is gone. */
    int (*tick)(struct source *s, double now_s);
    /* Closes what open() opened. */
    void (*close)(struct source *s);
    /* Frees the source (closed first). */
    void (*destroy)(struct source *s);
};

struct source_stats {
    int64_t frames;       /* CAN frames, gpsd reports or serial lines received */
    int64_t decoded;      /* of those, used */
    int64_t errors;       /* bad lines, checksums, unknown lengths: counted, never stored */
    int64_t drops;        /* frames the kernel dropped (SO_RXQ_OVFL) */
    int64_t reopens;
    int obd;              /* an OBD-II poller (or listener) runs on this source: */
    int64_t obd_requests, obd_replies, obd_timeouts, obd_yields;
};

struct source {
    /* the driver's: set by its constructor and its ops */
    const struct source_ops *ops;
    char name[80];              /* "can:can0", "gpsd:localhost:2947", "serial:/dev/ttyUSB0" */
    struct sink sink;
    struct source_stats st;
    char last_error[320];       /* why ready() or tick() said the device is gone */
    double backoff_max_s;       /* the longest wait between reopens this device wants */
    char first_error[320];      /* recordings: the first bad input, "file:line: why" */
    int ended;                  /* recordings: the end of the file was reached */
    void *priv;                 /* the driver's state, owned by the source */
    /* the owner's (daemon/sources.c): drivers never write these */
    struct {
        int fd;                 /* what open() returned, watched in the loop; -1 while closed */
        double retry_at_s;      /* CLOCK_MONOTONIC: open() is tried again from then */
        double backoff_s;       /* the current wait between reopens; 0 after a good open */
    } loop;
};

struct feed;

/* Recordings (pipeline/src_file.c): a candump -l log, or NMEA lines with optional "(seconds)"
 * receive-time prefixes (GPS: else timed by the sentences' UTC; wind: the prefix is needed).
 * The caller calls ready() until ended; times are the file's own. */
enum src_file_kind { SRC_FILE_CAN, SRC_FILE_GPS, SRC_FILE_WIND };
struct source *src_file_create(const char *path, enum src_file_kind kind,
                               const struct feed *feed, const struct sink *k);
/* Bytes read per ready() from the next open (default 1 MiB; at least 4 KiB). */
void src_file_set_chunk(struct source *s, size_t bytes);

/* Hands the poller's decoded values and events (not its frames to send) to the sink.
 * Returns the number of values. */
struct obdpoll_out;
int source_obd_apply(const struct sink *k, double t_s, const struct obdpoll_out *o);

/* CLOCK_MONOTONIC and CLOCK_REALTIME in seconds. */
double source_mono_s(void);
double source_real_s(void);

#endif
