/* src_serial: the anemometer's NMEA 0183 on a serial port (MWV wind; others counted).
 *
 * Opened by a stable path (/dev/serial/by-id/...), raw mode at the configured baud. A USB
 * adapter pulled out shows as read() 0, EIO, ENXIO or ENODEV, or POLLHUP (field notes: a pty
 * whose master closed gives POLLIN|POLLERR|POLLHUP and read 0): all mean "unplugged"; the loop
 * reopens with backoff. Garbage and bad checksums are counted, never stored. */
#define _GNU_SOURCE /* Linux interfaces: epoll, signalfd, timerfd, SocketCAN, cfmakeraw */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/epoll.h>
#include <termios.h>
#include <unistd.h>

#include "nmea.h"
#include "live.h"

struct serial_priv {
    char path[256];
    int baud;
    int fd;
    nmea_framer fr;
};

static speed_t baud_const(int b)
{
    switch (b) {
    case 4800: return B4800;
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    default: return 0;
    }
}

static int serial_open(struct source *s, char *err, size_t len)
{
    struct serial_priv *c = s->priv;
    struct termios tio;
    int fd = open(c->path, O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);

    if (fd < 0) {
        snprintf(err, len, "%s: %s", c->path, strerror(errno));
        return -1;
    }
    if (tcgetattr(fd, &tio) == 0) { /* not a tty (a FIFO in a test): read it as it is */
        cfmakeraw(&tio);
        tio.c_cflag |= CLOCAL | CREAD;
        cfsetispeed(&tio, baud_const(c->baud));
        cfsetospeed(&tio, baud_const(c->baud));
        if (tcsetattr(fd, TCSANOW, &tio) != 0) {
            snprintf(err, len, "%s: tcsetattr: %s", c->path, strerror(errno));
            close(fd);
            return -1;
        }
    }
    nmea_framer_init(&c->fr);
    c->fd = fd;
    return fd;
}

static void line_in(struct source *s, const char *line, size_t n, double t)
{
    nmea_msg m;
    nmea_status st;

    s->st.frames++;
    st = nmea_decode(line, n, 0, &m);
    if (st != NMEA_OK) {
        s->st.errors++;
        snprintf(s->last_error, sizeof(s->last_error), "byte %lld: %s",
                 (long long)s->st.frames, nmea_strerror(st));
        return;
    }
    if (s->sink.raw)
        s->sink.raw(s->sink.ctx, "wind", t, line);
    if (m.kind == NMEA_MWV && m.u.mwv.valid) {
        /* apparent (R) wind is marked by a negative speed, made true by the pipeline */
        s->sink.push(s->sink.ctx, PIPE_WIND_ANGLE, t, m.u.mwv.angle_deg);
        s->sink.push(s->sink.ctx, PIPE_WIND_SPEED, t,
                     m.u.mwv.relative ? -m.u.mwv.speed_mps : m.u.mwv.speed_mps);
        s->st.decoded++;
    }
}

static int serial_ready(struct source *s, uint32_t ev)
{
    struct serial_priv *c = s->priv;
    char buf[512];
    for (;;) {
        ssize_t n = read(c->fd, buf, sizeof(buf));
        int err = errno; /* before anything else can change it */
        double t = source_mono_s();
        if (n > 0) {
            for (ssize_t i = 0; i < n; i++) {
                const char *line;
                size_t ll;
                if (nmea_framer_push(&c->fr, buf[i], &line, &ll))
                    line_in(s, line, ll, t);
            }
            continue;
        }
        if (n < 0 && (err == EAGAIN || err == EINTR))
            return (ev & EPOLLHUP) ? -1 : 0;
        snprintf(s->last_error, sizeof(s->last_error), "%.200s: %s", c->path,
                 n == 0 ? "closed (unplugged)" : strerror(err));
        return -1; /* 0, EIO, ENXIO, ENODEV: unplugged */
    }
}

static void serial_close(struct source *s)
{
    struct serial_priv *c = s->priv;
    if (c->fd >= 0)
        close(c->fd);
    c->fd = -1;
}

static void serial_destroy(struct source *s)
{
    free(s->priv);
    free(s);
}

static const struct source_ops serial_ops = {
    .kind = "serial",
    .open = serial_open,
    .ready = serial_ready,
    .close = serial_close,
    .destroy = serial_destroy,
};

struct source *src_serial_create(const char *path, int baud, const struct sink *k)
{
    struct source *s = calloc(1, sizeof(*s));
    struct serial_priv *c = calloc(1, sizeof(*c));
    if (!s || !c || strlen(path) >= sizeof(c->path) || baud_const(baud) == 0) {
        free(s);
        free(c);
        return NULL;
    }
    snprintf(c->path, sizeof(c->path), "%s", path);
    c->baud = baud;
    c->fd = -1;
    s->ops = &serial_ops;
    snprintf(s->name, sizeof(s->name), "serial:%.70s", path);
    s->loop.fd = -1;
    s->backoff_max_s = 2.0;
    s->sink = *k;
    s->priv = c;
    return s;
}
