/* sources: open, watch, lose and retry the live sources (see sources.h). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <sys/epoll.h>

#include "log.h"
#include "output.h"
#include "sources.h"

#define BACKOFF_FIRST_S 0.25

void sources_init(struct source_set *ss, int ep, uint32_t tag0)
{
    memset(ss, 0, sizeof(*ss));
    ss->ep = ep;
    ss->tag0 = tag0;
}

int sources_add(struct source_set *ss, struct source *s)
{
    if (!s)
        return -1;
    if (ss->n == SOURCES_MAX) {
        s->ops->destroy(s);
        return -1;
    }
    s->loop.fd = -1;
    s->loop.retry_at_s = 0.0; /* at the first tick */
    s->loop.backoff_s = 0.0;
    ss->src[ss->n++] = s;
    return 0;
}

int sources_is_open(const struct source *s)
{
    return s->loop.fd >= 0;
}

/* The one backoff: 0.25 s, doubling, capped at what the driver wants. */
static void schedule_retry(struct source *s, double now)
{
    s->loop.backoff_s =
        s->loop.backoff_s > 0.0 ? fmin(2.0 * s->loop.backoff_s, s->backoff_max_s) : BACKOFF_FIRST_S;
    s->loop.retry_at_s = now + s->loop.backoff_s;
}

static void event(struct source *s, double now, const char *name, const char *why)
{
    char det[1200], n[480], w[640];
    out_json_escape(n, sizeof(n), s->name);
    if (why)
        snprintf(det, sizeof(det), "{\"source\": \"%s\", \"error\": \"%s\"}", n,
                 out_json_escape(w, sizeof(w), why));
    else
        snprintf(det, sizeof(det), "{\"source\": \"%s\"}", n);
    s->sink.event(s->sink.ctx, now, name, det);
}

static void try_open(struct source_set *ss, int i, double now)
{
    struct source *s = ss->src[i];
    struct epoll_event ev = {.events = EPOLLIN, .data.u32 = ss->tag0 + (uint32_t)i};
    char err[200];
    int fd = s->ops->open(s, err, sizeof(err));

    if (fd >= 0 && epoll_ctl(ss->ep, EPOLL_CTL_ADD, fd, &ev) != 0) {
        /* open but not watchable: it would never be read, so it is not open */
        snprintf(err, sizeof(err), "cannot be watched (epoll_ctl: %s)", strerror(errno));
        s->ops->close(s);
        fd = -1;
    }
    if (fd < 0) {
        if (strcmp(err, s->last_error) != 0) { /* say it once, not at every retry */
            log_warnx("%s: %s (retrying)", s->name, err);
            snprintf(s->last_error, sizeof(s->last_error), "%s", err);
        }
        schedule_retry(s, now);
        return;
    }
    s->st.reopens++;
    s->loop.fd = fd;
    s->loop.backoff_s = 0.0;
    s->last_error[0] = '\0';
    event(s, now, "source_open", NULL);
}

static void lost(struct source_set *ss, int i, double now)
{
    struct source *s = ss->src[i];
    /* closing the fd takes it out of the epoll set too, unless the driver keeps a duplicate */
    if (epoll_ctl(ss->ep, EPOLL_CTL_DEL, s->loop.fd, NULL) != 0 && errno != ENOENT &&
        errno != EBADF)
        log_warn("%s: epoll_ctl DEL", s->name);
    s->ops->close(s);
    s->loop.fd = -1;
    schedule_retry(s, now);
    event(s, now, "source_lost", s->last_error);
    log_warnx("%s lost: %s; retrying", s->name, s->last_error);
}

void sources_tick(struct source_set *ss, double now)
{
    for (int i = 0; i < ss->n; i++) {
        struct source *s = ss->src[i];
        if (!sources_is_open(s)) {
            if (now >= s->loop.retry_at_s)
                try_open(ss, i, now);
        } else if (s->ops->tick && s->ops->tick(s, now) != 0) {
            lost(ss, i, now);
        }
    }
}

int sources_ready(struct source_set *ss, uint32_t tag, uint32_t events, double now)
{
    int i;
    if (tag < ss->tag0 || tag >= ss->tag0 + (uint32_t)ss->n)
        return 0;
    i = (int)(tag - ss->tag0);
    /* an event of this wakeup may predate a close earlier in it: only an open source reads */
    if (sources_is_open(ss->src[i]) && ss->src[i]->ops->ready(ss->src[i], events) != 0)
        lost(ss, i, now);
    return 1;
}

void sources_clear(struct source_set *ss)
{
    for (int i = 0; i < ss->n; i++) {
        struct source *s = ss->src[i];
        if (sources_is_open(s)) {
            epoll_ctl(ss->ep, EPOLL_CTL_DEL, s->loop.fd, NULL); /* closed next in any case */
            s->ops->close(s);
        }
        s->ops->destroy(s);
        ss->src[i] = NULL;
    }
    ss->n = 0;
}
