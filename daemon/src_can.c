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
#include <sys/epoll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>

#include "feed.h"
#include "live.h"
#include "output.h"

#define MAX_FILTERS 64
#define RX_BATCH 64

struct can_rx { /* recvmmsg buffers */
    struct canfd_frame f[RX_BATCH];
    struct iovec iov[RX_BATCH];
    struct mmsghdr mh[RX_BATCH];
    union { /* aligned for struct cmsghdr */
        char buf[CMSG_SPACE(sizeof(struct timeval)) + CMSG_SPACE(sizeof(uint32_t))];
        struct cmsghdr align;
    } ctrl[RX_BATCH];
};

struct can_priv {
    char iface[IFNAMSIZ];
    const struct feed *feed;
    int rcvbuf, ifindex;
    uint32_t ovfl_last;        /* the kernel's cumulative drop count at the last frame */
    int have_ovfl, down;
    double next_check_s;
    /* OBD-II on this interface: the poller's timer and the socket sit in an epoll set of
     * their own (ep), whose fd is the one the loop watches (one fd per source) */
    struct obdpoll *obd;
    int sock, timer, ep;
    struct can_rx rx;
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

/* Sends the poller's frames; a full transmit queue (nobody acknowledges: the ECUs are off)
 * counts as a miss, so the poller backs off instead of filling the queue. Sent frames are
 * handed to the sink too, so a recording holds both sides of the exchange. */
static void obd_send(struct source *s, const struct obdpoll_out *o, double t)
{
    struct can_priv *c = s->priv;
    for (int i = 0; i < o->n_tx; i++) {
        struct can_frame f;
        memset(&f, 0, sizeof(f));
        f.can_id = o->tx[i].extended ? o->tx[i].id | CAN_EFF_FLAG : o->tx[i].id;
        f.len = o->tx[i].len;
        memcpy(f.data, o->tx[i].data, 8);
        if (write(c->sock, &f, CAN_MTU) != CAN_MTU) {
            struct obdpoll_out ev;
            obdpoll_tx_failed(c->obd, t, &ev);
            source_obd_apply(&s->sink, t, &ev);
            snprintf(s->last_error, sizeof(s->last_error), "%s: OBD-II request: %s", c->iface,
                     strerror(errno));
            continue;
        }
        if (s->sink.frame)
            s->sink.frame(s->sink.ctx, t, c->iface, &o->tx[i], NULL);
    }
}

static void obd_stats(struct source *s);

/* Misses and due requests at now; the timer set for the poller's next moment. */
static void obd_service(struct source *s, double now)
{
    struct can_priv *c = s->priv;
    struct obdpoll_out o;
    struct itimerspec its;
    double next = HUGE_VAL;

    /* a failed send is a miss: another PID may be due at once (bounded: each fails once) */
    for (int k = 0; k <= OBDPOLL_MAX_PIDS; k++) {
        next = obdpoll_due(c->obd, now, &o);
        source_obd_apply(&s->sink, now, &o);
        obd_send(s, &o, now);
        if (o.n_tx == 0 || c->obd->pending >= 0)
            break;
    }
    memset(&its, 0, sizeof(its));
    if (next < HUGE_VAL) {
        /* CLOCK_MONOTONIC, absolute; 0 would disarm, so at least 1 ns */
        double sec = floor(next);
        its.it_value.tv_sec = (time_t)sec;
        its.it_value.tv_nsec = (long)((next - sec) * 1e9);
        if (its.it_value.tv_sec == 0 && its.it_value.tv_nsec == 0)
            its.it_value.tv_nsec = 1;
    }
    timerfd_settime(c->timer, TFD_TIMER_ABSTIME, &its, NULL);
    obd_stats(s);
}

static int can_open(struct source *s, char *err, size_t len)
{
    struct can_priv *c = s->priv;
    struct can_filter flt[MAX_FILTERS + 8];
    uint32_t ids[MAX_FILTERS + 1], oid[8], omask[8];
    int ext[MAX_FILTERS + 1], oext[8], one = 1, fd;
    size_t n = feed_ids(c->feed, ids, ext, MAX_FILTERS + 1), no = 0;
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
    if (c->obd && n > 0) /* and the OBD-II ids: requests (another tester) and responses */
        no = obdpoll_filters(oid, omask, oext, 8);
    for (size_t i = 0; i < no; i++, n++) {
        flt[n].can_id = oext[i] ? oid[i] | CAN_EFF_FLAG : oid[i];
        flt[n].can_mask = omask[i] | CAN_EFF_FLAG | CAN_RTR_FLAG;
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
    c->sock = fd;
    if (c->obd) {
        struct epoll_event ev = {.events = EPOLLIN};
        int ep = epoll_create1(EPOLL_CLOEXEC);
        int tm = timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC);
        if (ep < 0 || tm < 0 || epoll_ctl(ep, EPOLL_CTL_ADD, fd, &ev) != 0 ||
            epoll_ctl(ep, EPOLL_CTL_ADD, tm, &ev) != 0) {
            snprintf(err, len, "%s: OBD-II timer: %s", c->iface, strerror(errno));
            if (ep >= 0)
                close(ep);
            if (tm >= 0)
                close(tm);
            close(fd);
            c->sock = -1;
            return -1;
        }
        c->timer = tm;
        c->ep = ep;
        obd_service(s, source_mono_s()); /* the first requests, and the timer armed */
        return ep;
    }
    return fd;
}

/* The signal map's values, noted for the poller (it keeps OBD-II out of a channel the
 * controller feeds). ctx is the source. */
static void map_push(void *ctx, enum pipe_ch ch, double t_s, double value)
{
    struct source *s = ctx;
    obdpoll_note_channel(((struct can_priv *)s->priv)->obd, ch, t_s);
    s->sink.push(s->sink.ctx, ch, t_s, value);
}

/* One received frame: drop counts, the sink, error events, decoding and the poller. */
static void can_frame_in(struct source *s, const struct canfd_frame *f, ssize_t n,
                         const struct timeval *tv, const uint32_t *ovfl, double now_m,
                         double now_r)
{
    struct can_priv *c = s->priv;
    double t = now_m;
    cd_frame fr;
    char why[128];

    if (n != CAN_MTU && n != CANFD_MTU) {
        s->st.errors++;
        return;
    }
    if (tv->tv_sec > 0) {
        double age = now_r - ((double)tv->tv_sec + (double)tv->tv_usec * 1e-6);
        if (age >= 0.0 && age < 1.0) /* else the clock was stepped in between */
            t = now_m - age;
    }
    if (ovfl) {
        if (c->have_ovfl && *ovfl != c->ovfl_last) {
            char d[160];
            uint32_t lost = *ovfl - c->ovfl_last;
            struct jbuf b;
            s->st.drops += lost;
            jb_init(&b, d, sizeof(d));
            jb_begin(&b, NULL);
            jb_str(&b, "iface", c->iface);
            jb_int(&b, "frames", lost);
            jb_end(&b);
            s->sink.event(s->sink.ctx, t, "drop", d);
        } else if (!c->have_ovfl && *ovfl > 0) {
            s->st.drops += *ovfl; /* lost before our first frame */
        }
        c->ovfl_last = *ovfl;
        c->have_ovfl = 1;
    }
    s->st.frames++;
    memset(&fr, 0, sizeof(fr));
    fr.error = (f->can_id & CAN_ERR_FLAG) != 0;
    fr.extended = !fr.error && (f->can_id & CAN_EFF_FLAG) != 0;
    fr.rtr = !fr.error && (f->can_id & CAN_RTR_FLAG) != 0;
    fr.id = f->can_id & (fr.error ? CAN_ERR_MASK : fr.extended ? CAN_EFF_MASK : CAN_SFF_MASK);
    fr.fd = n == CANFD_MTU;
    fr.fd_flags = fr.fd ? (uint8_t)(f->flags & 0xF) : 0;
    fr.len = f->len > (fr.fd ? 64 : 8) ? (uint8_t)(fr.fd ? 64 : 8) : f->len;
    memcpy(fr.data, f->data, fr.len);
    if (s->sink.frame)
        s->sink.frame(s->sink.ctx, t, c->iface, &fr, NULL);
    if (fr.error) {
        char d[160];
        const char *name = feed_error_event(&fr, c->iface, d, sizeof(d));
        s->sink.event(s->sink.ctx, t, name, d);
        return;
    }
    switch (c->obd ? feed_frame(c->feed, &fr, t, map_push, s, s->sink.refuse, s->sink.ctx, why,
                                sizeof(why))
                   : feed_frame(c->feed, &fr, t, s->sink.push, s->sink.ctx, s->sink.refuse,
                                s->sink.ctx, why, sizeof(why))) {
    case 1: s->st.decoded++; break;
    case -1: s->st.errors++; snprintf(s->last_error, sizeof(s->last_error), "%s", why); break;
    default:
        if (c->obd) {
            struct obdpoll_out o;
            obdpoll_frame(c->obd, &fr, t, &o);
            if (source_obd_apply(&s->sink, t, &o) > 0)
                s->st.decoded++;
            obd_send(s, &o, t);
        }
        break;
    }
}

/* Frames come RX_BATCH at a time (recvmmsg): on a busy bus the syscalls, not the decoding,
 * are the cost (bench/live_uml.sh). The clocks are read once per batch; each frame keeps its
 * own kernel time stamp. */
static int can_ready(struct source *s, uint32_t ev)
{
    struct can_priv *c = s->priv;
    struct can_rx *b = &c->rx;
    (void)ev;
    for (int budget = 0; budget < 4096 / RX_BATCH; budget++) {
        double now_m, now_r;
        int n;

        for (int i = 0; i < RX_BATCH; i++) {
            b->iov[i].iov_base = &b->f[i];
            b->iov[i].iov_len = sizeof(b->f[i]);
            memset(&b->mh[i], 0, sizeof(b->mh[i]));
            b->mh[i].msg_hdr.msg_iov = &b->iov[i];
            b->mh[i].msg_hdr.msg_iovlen = 1;
            b->mh[i].msg_hdr.msg_control = b->ctrl[i].buf;
            b->mh[i].msg_hdr.msg_controllen = sizeof(b->ctrl[i].buf);
        }
        n = recvmmsg(c->sock, b->mh, RX_BATCH, MSG_DONTWAIT, NULL);
        if (n < 0) {
            if (errno == EAGAIN || errno == EINTR)
                break;
            if (errno == ENETDOWN) { /* the same socket works after `ip link set up` */
                if (!c->down)
                    s->sink.event(s->sink.ctx, source_mono_s(), "can_down", NULL);
                c->down = 1;
                break;
            }
            snprintf(s->last_error, sizeof(s->last_error), "%s: %s", c->iface, strerror(errno));
            return -1; /* ENODEV and the rest: re-create by name */
        }
        now_m = source_mono_s();
        now_r = source_real_s();
        if (c->down && n > 0) {
            c->down = 0;
            s->sink.event(s->sink.ctx, now_m, "can_up", NULL);
        }
        for (int i = 0; i < n; i++) {
            struct msghdr *mh = &b->mh[i].msg_hdr;
            struct timeval tv = {0, 0};
            uint32_t ovfl = 0;
            int got_ovfl = 0;
            for (struct cmsghdr *cm = CMSG_FIRSTHDR(mh); cm; cm = CMSG_NXTHDR(mh, cm)) {
                if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_TIMESTAMP)
                    memcpy(&tv, CMSG_DATA(cm), sizeof(tv));
                else if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SO_RXQ_OVFL) {
                    memcpy(&ovfl, CMSG_DATA(cm), sizeof(ovfl));
                    got_ovfl = 1;
                }
            }
            can_frame_in(s, &b->f[i], (ssize_t)b->mh[i].msg_len, &tv, got_ovfl ? &ovfl : NULL,
                         now_m, now_r);
        }
        if (n < RX_BATCH)
            break;
    }
    if (c->obd) { /* the timer (or an answer) may make the next request due */
        uint64_t exp;
        if (read(c->timer, &exp, sizeof(exp)) < 0 && errno != EAGAIN)
            snprintf(s->last_error, sizeof(s->last_error), "%s: OBD-II timer: %s", c->iface,
                     strerror(errno));
        obd_service(s, source_mono_s());
    }
    return 0;
}

static void obd_stats(struct source *s)
{
    const struct obdpoll_stats *o = &((struct can_priv *)s->priv)->obd->st;
    s->st.obd_requests = o->requests;
    s->st.obd_replies = o->replies;
    s->st.obd_timeouts = o->timeouts;
    s->st.obd_yields = o->yields;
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
    struct can_priv *c = s->priv;
    if (c->sock >= 0)
        close(c->sock);
    if (c->ep >= 0)
        close(c->ep);
    if (c->timer >= 0)
        close(c->timer);
    c->sock = c->timer = c->ep = -1;
}

static void can_destroy(struct source *s)
{
    free(((struct can_priv *)s->priv)->obd);
    free(s->priv);
    free(s);
}

static const struct source_ops can_ops = {
    .kind = "can",
    .open = can_open,
    .ready = can_ready,
    .tick = can_tick,
    .close = can_close,
    .destroy = can_destroy,
};

struct source *src_can_create(const char *iface, const struct feed *feed, int rcvbuf_bytes,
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
    c->feed = feed;
    c->rcvbuf = rcvbuf_bytes;
    c->sock = c->timer = c->ep = -1;
    if (feed->obd.mode != OBDPOLL_OFF && strcmp(feed->obd_iface, iface) == 0) {
        if (!(c->obd = malloc(sizeof(*c->obd)))) {
            free(s);
            free(c);
            return NULL;
        }
        obdpoll_init(c->obd, &feed->obd, source_mono_s());
        s->st.obd = 1;
    }
    s->ops = &can_ops;
    snprintf(s->name, sizeof(s->name), "can:%s", iface);
    s->loop.fd = -1;
    s->backoff_max_s = 1.0; /* recovery within 2 s of the interface coming back */
    s->sink = *k;
    s->priv = c;
    return s;
}
