/* sources: the one owner of the live sources' lifecycle (chrony's refclock.c habit): opens a
 * source when its retry time has come and watches what open() returned in the loop's epoll
 * set, hands readiness and the timer to its driver, closes it when the driver says the device
 * is gone, and retries with a doubling backoff (0.25 s, capped at the driver's backoff_max_s).
 * Each step is an event through the source's sink (source_open, source_lost {"source",
 * "error"}) and a log line (a failure to open is said once until its reason changes). A source
 * whose fd the loop cannot watch (epoll_ctl fails: a regular file as [serial] path) counts as
 * not opened: closed, said, retried. Ownership: the set owns its sources (destroyed by
 * sources_clear); the epoll fd is borrowed. One thread. */
#ifndef EVTELEM_SOURCES_H
#define EVTELEM_SOURCES_H

#include <stdint.h>

#include "source.h"

#define SOURCES_MAX 10

struct source_set {
    int ep;                    /* the loop's epoll fd */
    uint32_t tag0;             /* source i is watched with epoll data.u32 = tag0 + i */
    struct source *src[SOURCES_MAX];
    int n;
};

void sources_init(struct source_set *ss, int ep, uint32_t tag0);

/* Takes s (closed, from a constructor of live.h); NULL or a full set: -1 (s destroyed). */
int sources_add(struct source_set *ss, struct source *s);

/* The timer: opens the closed sources whose retry time has come, ticks the open ones. */
void sources_tick(struct source_set *ss, double now_s);

/* An epoll event with data.u32 == tag. Returns 1 if the tag is a source's (handled), else 0. */
int sources_ready(struct source_set *ss, uint32_t tag, uint32_t events, double now_s);

/* 1 while s is open (its fd watched). */
int sources_is_open(const struct source *s);

/* Closes and destroys every source. */
void sources_clear(struct source_set *ss);

#endif
