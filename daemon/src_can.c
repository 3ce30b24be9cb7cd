/* src_can: a SocketCAN CAN_RAW socket on one named interface.
 *
 * Field notes (measured on vcan in UML): the default receive buffer holds ~278 frames, so it
 * is raised (SO_RCVBUFFORCE when allowed, else SO_RCVBUF); the SO_RXQ_OVFL count is exact but
 * arrives with the next frame; after `ip link set down` a read returns ENETDOWN once and the
 * same socket works after `up`; after the interface is deleted and re-added (a USB adapter
 * replugged) the old socket is silent for good, so it is re-created by name (checked every
 * 500 ms, and on ENODEV). Receive times are the kernel's (SO_TIMESTAMP, CLOCK_REALTIME) moved
 * onto CLOCK_MONOTONIC by their age at the read, so a clock step moves nothing. */
#define _GNU_SOURCE /* Linux interfaces: epoll, signalfd, timerfd, SocketCAN, cfmakeraw */
#include <errno.h>
#include <math.h>
#include <net/if.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "feed.h"
#include "source.h"

#define MAX_FILTERS 64

struct can_priv {
    char iface[IFNAMSIZ];
    const struct feed *fd;
    int rcvbuf, ifindex;
    uint32_t ovfl_last;        /* the kernel's cumulative drop count at the last frame */
    int have_ovfl, down;
    double next_check_s;
};

double source_mono_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

double source_real_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int can_open(struct source *s, char *err, size_t len)
{
    struct can_priv *c = s->priv;
    struct can_filter flt[MAX_FILTERS];
    uint32_t ids[MAX_FILTERS + 1];
    int ext[MAX_FILTERS + 1], one = 1, fd;
    size_t n = feed_ids(c->fd, ids, ext, MAX_FILTERS + 1);
    can_err_mask_t emask = CAN_ERR_MASK;
    struct sockaddr_can addr;

    c->ifindex = (int)if_nametoindex(c->iface);
    if (c->ifindex == 0) {
        snprintf(err, len, "%s: no such interface", c->iface);
        return -1;
    }
    fd = socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0) {
        snprintf(err, len, "%s: socket: %s", c->iface, strerror(errno));
        return -1;
    }
    /* kernel filters: only the map's messages wake us (plus error frames); a map of more
     * messages than MAX_FILTERS takes every frame (decoding drops the others) */
    if (n > MAX_FILTERS)
        n = 0;
    for (size_t i = 0; i < n; i++) {
        flt[i].can_id = ext[i] ? ids[i] | CAN_EFF_FLAG : ids[i];
        flt[i].can_mask = ext[i] ? (CAN_EFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG)
                                 : (CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG);
    }
    if ((n > 0 && setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, flt, (socklen_t)(n * sizeof(flt[0]))) != 0) ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &emask, sizeof(emask)) != 0 ||
        setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &one, sizeof(one)) != 0 ||
        setsockopt(fd, SOL_SOCKET, SO_TIMESTAMP, &one, sizeof(one)) != 0 ||
        setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one)) != 0) {
        snprintf(err, len, "%s: setsockopt: %s", c->iface, strerror(errno));
        close(fd);
        return -1;
    }
    if (c->rcvbuf > 0 && setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &c->rcvbuf, sizeof(c->rcvbuf)) != 0)
        setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &c->rcvbuf, sizeof(c->rcvbuf)); /* capped by rmem_max */
    memset(&addr, 0, sizeof(addr));
    addr.can_family = AF_CAN;
    addr.can_ifindex = c->ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof(addr)) != 0) {
        snprintf(err, len, "%s: bind: %s", c->iface, strerror(errno));
        close(fd);
        return -1;
    }
    c->have_ovfl = 0;
    c->down = 0;
    c->next_check_s = source_mono_s() + 0.5;
    s->fd = fd;
    return fd;
}

static int can_ready(struct source *s, uint32_t ev)
{
    struct can_priv *c = s->priv;
    (void)ev;
    for (int budget = 0; budget < 4096; budget++) {
        struct canfd_frame f;
        union { /* aligned for struct cmsghdr */
            char buf[CMSG_SPACE(sizeof(struct timeval)) + CMSG_SPACE(sizeof(uint32_t))];
            struct cmsghdr align;
        } ctrl;
        struct iovec iov = {&f, sizeof(f)};
        struct msghdr mh;
        struct cmsghdr *cm;
        struct timeval tv = {0, 0};
        uint32_t ovfl = 0;
        int got_ovfl = 0;
        double now_m, now_r, t;
        ssize_t n;
        cd_frame fr;
        char why[128];

        memset(&mh, 0, sizeof(mh));
        mh.msg_iov = &iov;
        mh.msg_iovlen = 1;
        mh.msg_control = ctrl.buf;
        mh.msg_controllen = sizeof(ctrl.buf);
        n = recvmsg(s->fd, &mh, 0);
        if (n < 0) {
            if (errno == EAGAIN || errno == EINTR)
                return 0;
            if (errno == ENETDOWN) { /* the same socket works after `ip link set up` */
                if (!c->down)
                    s->sink.event(s->sink.ctx, source_mono_s(), "can_down", NULL);
                c->down = 1;
                return 0;
            }
            snprintf(s->last_error, sizeof(s->last_error), "%s: %s", c->iface, strerror(errno));
            return -1; /* ENODEV and the rest: re-create by name */
        }
        if (c->down) {
            c->down = 0;
            s->sink.event(s->sink.ctx, source_mono_s(), "can_up", NULL);
        }
        if (n != CAN_MTU && n != CANFD_MTU) {
            s->st.errors++;
            continue;
        }
        for (cm = CMSG_FIRSTHDR(&mh); cm; cm = CMSG_NXTHDR(&mh, cm)) {
            if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMP)
                memcpy(&tv, CMSG_DATA(cm), sizeof(tv));
            else if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SO_RXQ_OVFL) {
                memcpy(&ovfl, CMSG_DATA(cm), sizeof(ovfl));
                got_ovfl = 1;
            }
        }
        now_m = source_mono_s();
        now_r = source_real_s();
        t = now_m;
        if (tv.tv_sec > 0) {
            double age = now_r - ((double)tv.tv_sec + (double)tv.tv_usec * 1e-6);
            if (age >= 0.0 && age < 1.0) /* else the clock was stepped in between */
                t = now_m - age;
        }
        if (got_ovfl) {
            if (c->have_ovfl && ovfl != c->ovfl_last) {
                char d[96];
                uint32_t lost = ovfl - c->ovfl_last;
                s->st.drops += lost;
                snprintf(d, sizeof(d), "{\"iface\": \"%s\", \"frames\": %u}", c->iface, lost);
                s->sink.event(s->sink.ctx, t, "drop", d);
            } else if (!c->have_ovfl && ovfl > 0) {
                s->st.drops += ovfl; /* lost before our first frame */
            }
            c->ovfl_last = ovfl;
            c->have_ovfl = 1;
        }
        s->st.frames++;
        memset(&fr, 0, sizeof(fr));
        fr.error = (f.can_id & CAN_ERR_FLAG) != 0;
        fr.extended = !fr.error && (f.can_id & CAN_EFF_FLAG) != 0;
        fr.rtr = !fr.error && (f.can_id & CAN_RTR_FLAG) != 0;
        fr.id = f.can_id & (fr.error ? CAN_ERR_MASK : fr.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
        fr.fd = n == CANFD_MTU;
        fr.fd_flags = fr.fd ? (uint8_t)(f.flags & 0xF) : 0;
        fr.len = f.len > (fr.fd ? 64 : 8) ? (uint8_t)(fr.fd ? 64 : 8) : f.len;
        memcpy(fr.data, f.data, fr.len);
        if (s->sink.frame)
            s->sink.frame(s->sink.ctx, t, c->iface, &fr);
        if (fr.error) {
            char d[160];
            const char *name = feed_error_event(&fr, c->iface, d, sizeof(d));
            s->sink.event(s->sink.ctx, t, name, d);
            continue;
        }
        switch (feed_frame(c->fd, &fr, t, s->sink.push, s->sink.ctx, why, sizeof(why))) {
        case 1: s->st.decoded++; break;
        case -1: s->st.errors++; snprintf(s->last_error, sizeof(s->last_error), "%s", why); break;
        default: break;
        }
    }
    return 0;
}

/* An interface deleted and re-added has a new index: the old socket would stay silent. */
static int can_tick(struct source *s, double now)
{
    struct can_priv *c = s->priv;
    if (now < c->next_check_s)
        return 0;
    c->next_check_s = now + 0.5;
    if ((int)if_nametoindex(c->iface) != c->ifindex) {
        snprintf(s->last_error, sizeof(s->last_error), "%s: interface removed", c->iface);
        return -1;
    }
    return 0;
}

static void can_close(struct source *s)
{
    if (s->fd >= 0)
        close(s->fd);
    s->fd = -1;
}

static void can_destroy(struct source *s)
{
    free(s->priv);
    free(s);
}

static const struct source_ops can_ops = {"can", can_open, can_ready, can_tick, can_close,
                                          can_destroy};

struct source *src_can_create(const char *iface, const struct feed *fd, int rcvbuf_bytes,
                              const struct sink *k)
{
    struct source *s = calloc(1, sizeof(*s));
    struct can_priv *c = calloc(1, sizeof(*c));
    if (!s || !c || strlen(iface) >= IFNAMSIZ) {
        free(s);
        free(c);
        return NULL;
    }
    snprintf(c->iface, sizeof(c->iface), "%s", iface);
    c->fd = fd;
    c->rcvbuf = rcvbuf_bytes;
    s->ops = &can_ops;
    snprintf(s->name, sizeof(s->name), "can:%s", iface);
    s->fd = -1;
    s->backoff_max_s = 1.0; /* recovery within 2 s of the interface coming back */
    s->sink = *k;
    s->priv = c;
    return s;
}
