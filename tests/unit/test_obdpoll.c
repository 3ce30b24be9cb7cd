/* test_obdpoll: the OBD-II poller against a simulated ECU on a simulated clock. Expected
 * request counts and backoff times are worked out by hand in the comments. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "obdpoll.h"

/* --- a simulated ECU: answers every single-PID request after 10 ms while it is on --------- */
struct sim {
    struct obdpoll *p;
    double on_from_s, on_until_s;    /* the ECU answers in [on_from, on_until) */
    int requests[256];               /* requests seen, by PID */
    double req_t[64];                /* the first 64 request times */
    int n_req;
    int pushes[PIPE_COUNT];
    double last_value[PIPE_COUNT];
    int events_silent, events_answering, events_yield, events_unsupported;
    int negative_pid;                /* the ECU answers this PID with 7F 01 12; 0 = none */
};

static void collect(struct sim *s, const struct obdpoll_out *o)
{
    for (int i = 0; i < o->n_push; i++) {
        s->pushes[o->push[i].ch]++;
        s->last_value[o->push[i].ch] = o->push[i].value;
    }
    for (int i = 0; i < o->n_events; i++) {
        const char *n = o->ev[i].name;
        s->events_silent += !strcmp(n, "obd_silent");
        s->events_answering += !strcmp(n, "obd_answering");
        s->events_yield += !strcmp(n, "obd_yield");
        s->events_unsupported += !strcmp(n, "obd_unsupported");
    }
}

static cd_frame frame(uint32_t id, const uint8_t *b, size_t n)
{
    cd_frame f;
    memset(&f, 0, sizeof(f));
    f.id = id;
    f.len = 8;
    memcpy(f.data, b, n);
    return f;
}

/* The reply to one PID: 0C -> 1726 rpm (1A F8), 0D -> 50 km/h, 5B -> 40 % (0x66 = 102/255). */
static cd_frame reply(uint8_t pid)
{
    uint8_t b[8] = {0};
    b[1] = 0x41;
    b[2] = pid;
    if (pid == 0x0C) {
        b[0] = 4, b[3] = 0x1A, b[4] = 0xF8;
    } else if (pid == 0x0D) {
        b[0] = 3, b[3] = 0x32;
    } else {
        b[0] = 3, b[3] = 0x66;
    }
    return frame(0x7E8, b, 8);
}

/* Runs the poller from t0 to t1 (event-driven: the poller's next time or the ECU's answer). */
static void run(struct sim *s, double t0, double t1)
{
    double now = t0, answer_at = HUGE_VAL;
    uint8_t answer_pid = 0;
    struct obdpoll_out o;
    while (now < t1) {
        double next = obdpoll_due(s->p, now, &o);
        collect(s, &o);
        for (int i = 0; i < o.n_tx; i++) {
            const cd_frame *f = &o.tx[i];
            assert_int_equal(f->id, 0x7DF);
            assert_int_equal(f->data[0], 2); /* SF of 2 bytes: 01 pid */
            assert_int_equal(f->data[1], 0x01);
            s->requests[f->data[2]]++;
            if (s->n_req < 64)
                s->req_t[s->n_req] = now;
            s->n_req++;
            if (now >= s->on_from_s && now < s->on_until_s) {
                answer_at = now + 0.010;
                answer_pid = f->data[2];
            }
        }
        if (answer_at <= next || (answer_at < HUGE_VAL && o.n_tx)) {
            if (answer_at > now)
                now = answer_at;
            if (answer_pid == s->negative_pid) {
                uint8_t nb[8] = {3, 0x7F, 0x01, 0x12};
                cd_frame f = frame(0x7E8, nb, 8);
                obdpoll_frame(s->p, &f, now, &o);
            } else {
                cd_frame f = reply(answer_pid);
                obdpoll_frame(s->p, &f, now, &o);
            }
            collect(s, &o);
            answer_at = HUGE_VAL;
            continue;
        }
        if (next == HUGE_VAL)
            break;
        now = next > now ? next : now + 1e-6;
    }
}

static struct obdpoll *poller(const char *pids, enum obdpoll_mode mode)
{
    struct obdpoll_cfg c;
    char err[128];
    struct obdpoll *p = malloc(sizeof(*p));
    assert_non_null(p);
    obdpoll_cfg_default(&c);
    c.mode = mode;
    assert_int_equal(obdpoll_parse_pids(&c, pids, err, sizeof(err)), 0);
    obdpoll_init(p, &c, 0.0);
    return p;
}

static void parse_errors(void **state)
{
    struct obdpoll_cfg c;
    char err[128];
    (void)state;
    obdpoll_cfg_default(&c);
    assert_int_equal(obdpoll_parse_pids(&c, "0C:10, 0d:5 5B:0.2", err, sizeof(err)), 0);
    assert_int_equal(c.n_pids, 3);
    assert_int_equal(c.pid[1], 0x0D);
    assert_near(c.period_s[0], 0.1, 1e-12);
    assert_near(c.period_s[2], 5.0, 1e-12);
    static const char *bad[] = {"0C", "ZZ:1", "00:1", "20:1", "0C:0", "0C:51", "0C:x",
                                "0C:1 0C:2", "E5:1", "100:1"};
    for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
        err[0] = 0;
        assert_int_equal(obdpoll_parse_pids(&c, bad[i], err, sizeof(err)), -1);
        assert_true(err[0] != 0);
    }
}

/* An ECU that always answers in 10 ms: each PID at its own rate over 10 s.
 * 0C at 10 Hz: requests at 0, 0.1, ..., 9.9 = 100; 0D at 5 Hz: 0, 0.2, ..., 9.8 = 50. */
static void rates_kept(void **state)
{
    struct sim s = {0};
    (void)state;
    s.p = poller("0C:10 0D:5", OBDPOLL_POLL);
    s.on_until_s = HUGE_VAL;
    run(&s, 0.0, 10.0 - 1e-9);
    assert_int_equal(s.requests[0x0C], 100);
    assert_int_equal(s.requests[0x0D], 50);
    assert_int_equal(s.p->st.timeouts, 0);
    /* 0D not sent to the pipeline by default (the GPS has the speed channel) */
    assert_int_equal(s.pushes[PIPE_RPM], 100);
    assert_int_equal(s.pushes[PIPE_SPEED], 0);
    assert_near(s.last_value[PIPE_RPM], (256.0 * 0x1A + 0xF8) / 4.0, 1e-9); /* 1726 rpm */
    free(s.p);
}

static void speed_when_no_gps(void **state)
{
    struct sim s = {0};
    struct obdpoll_cfg c;
    char err[64];
    (void)state;
    s.p = malloc(sizeof(*s.p));
    obdpoll_cfg_default(&c);
    c.mode = OBDPOLL_POLL;
    assert_int_equal(obdpoll_parse_pids(&c, "0D:1 5B:1", err, sizeof(err)), 0);
    obdpoll_init(s.p, &c, 0.0);
    s.on_until_s = HUGE_VAL;
    run(&s, 0.0, 2.5);
    assert_int_equal(s.pushes[PIPE_BUS_SPEED], 3); /* 0, 1, 2: the car's own speed */
    assert_int_equal(s.pushes[PIPE_SPEED], 0);     /* never the GPS's channel */
    assert_near(s.last_value[PIPE_BUS_SPEED], 50.0 / 3.6, 1e-12);
    assert_near(s.last_value[PIPE_SOC], 102.0 * 100.0 / 255.0, 1e-9);
    free(s.p);
}

/* A silent ECU (ignition off): PID 0C at 10 Hz, timeout 0.1 s, backoff to 30 s.
 * Miss k sets the interval to 0.1 * 2^k from the request: requests at
 * 0, 0.2, 0.6, 1.4, 3.0, 6.2, 12.6, 25.4, 51.0 (25.6 later), then 81.0 (capped at 30). */
static void backoff_and_recovery(void **state)
{
    static const double want[] = {0, 0.2, 0.6, 1.4, 3.0, 6.2, 12.6, 25.4, 51.0, 81.0};
    struct sim s = {0};
    (void)state;
    s.p = poller("0C:10", OBDPOLL_POLL);
    s.on_from_s = 100.0; /* ignition on at 100 s */
    s.on_until_s = HUGE_VAL;
    run(&s, 0.0, 100.0);
    assert_int_equal(s.n_req, 10);
    for (int i = 0; i < 10; i++)
        assert_near(s.req_t[i], want[i], 1e-9);
    assert_int_equal(s.events_silent, 1); /* once, at the third miss */
    assert_int_equal(s.pushes[PIPE_RPM], 0);
    /* the request at 81 missed: next at 111, answered; the rate is back to 10 Hz:
     * 111, 111.1, ..., 111.9 in [100, 112) = 10 more */
    run(&s, 100.0, 112.0 - 1e-9);
    assert_int_equal(s.n_req, 20);
    assert_near(s.req_t[10], 111.0, 1e-9);
    assert_near(s.req_t[11], 111.1, 1e-9);
    assert_int_equal(s.events_answering, 1);
    assert_int_equal(s.pushes[PIPE_RPM], 10);
    free(s.p);
}

/* Another tester's request at 5 s: nothing sent for yield_s = 5 s, then polling resumes. */
static void yields_to_another_tester(void **state)
{
    struct sim s = {0};
    struct obdpoll_out o;
    uint8_t b[8] = {2, 0x01, 0x0D};
    cd_frame f = frame(0x7DF, b, 8);
    (void)state;
    s.p = poller("0C:10", OBDPOLL_POLL);
    s.on_until_s = HUGE_VAL;
    run(&s, 0.0, 5.0 - 1e-9); /* 0 .. 4.9: 50 */
    assert_int_equal(s.requests[0x0C], 50);
    obdpoll_frame(s.p, &f, 5.0, &o);
    collect(&s, &o);
    assert_int_equal(s.events_yield, 1);
    run(&s, 5.0, 10.0 - 1e-9);
    assert_int_equal(s.requests[0x0C], 50); /* quiet while the other tester works */
    run(&s, 10.0, 11.0 - 1e-9);
    assert_int_equal(s.requests[0x0C], 60); /* 10.0 .. 10.9 */
    assert_int_equal(s.p->st.yields, 1);
    free(s.p);
}

/* Passive: never transmits, decodes another tool's exchange. */
static void passive_only_listens(void **state)
{
    struct sim s = {0};
    struct obdpoll_out o;
    uint8_t rq[8] = {2, 0x01, 0x0C};
    cd_frame req = frame(0x7DF, rq, 8), rep = reply(0x0C);
    (void)state;
    s.p = poller("", OBDPOLL_PASSIVE);
    assert_true(obdpoll_due(s.p, 0.0, &o) == HUGE_VAL);
    assert_int_equal(o.n_tx, 0);
    obdpoll_frame(s.p, &req, 1.0, &o);
    assert_int_equal(o.n_tx + o.n_events + o.n_push, 0);
    obdpoll_frame(s.p, &rep, 1.01, &o);
    assert_int_equal(o.n_push, 1);
    assert_int_equal(o.push[0].ch, PIPE_RPM);
    assert_near(o.push[0].value, 1726.0, 1e-9);
    /* the same PID from a second ECU is not mixed in */
    rep.id = 0x7E9;
    obdpoll_frame(s.p, &rep, 1.02, &o);
    assert_int_equal(o.n_push, 0);
    free(s.p);
}

static void unsupported_pid_stops(void **state)
{
    struct sim s = {0};
    (void)state;
    s.p = poller("0C:10 5B:10", OBDPOLL_POLL);
    s.on_until_s = HUGE_VAL;
    s.negative_pid = 0x5B;
    run(&s, 0.0, 2.0 - 1e-9);
    assert_int_equal(s.requests[0x5B], 1);
    assert_int_equal(s.requests[0x0C], 20);
    assert_int_equal(s.events_unsupported, 1);
    free(s.p);
}

/* A functional request: a gateway (7E9) says "not supported" before the engine ECU (7E8)
 * answers. The PID stays polled; a refusal nobody contradicts stops it at the timeout. */
static void refusal_then_answer(void **state)
{
    struct obdpoll *p;
    struct obdpoll_out o;
    uint8_t nb[8] = {3, 0x7F, 0x01, 0x12};
    cd_frame neg = frame(0x7E9, nb, 8), rep = reply(0x0C);
    (void)state;
    p = poller("0C:10", OBDPOLL_POLL);
    obdpoll_due(p, 0.0, &o);
    obdpoll_frame(p, &neg, 0.005, &o);
    obdpoll_frame(p, &rep, 0.008, &o);
    assert_int_equal(o.n_push, 1);
    obdpoll_due(p, 0.1, &o);
    assert_int_equal(o.n_tx, 1); /* still asked */
    obdpoll_frame(p, &neg, 0.105, &o);
    assert_near(obdpoll_due(p, 0.15, &o), 0.2, 1e-12); /* the timeout, then: */
    assert_true(obdpoll_due(p, 0.2, &o) == HUGE_VAL); /* stopped, nothing else to ask */
    assert_int_equal(o.n_events, 1);
    assert_string_equal(o.ev[0].name, "obd_unsupported");
    free(p);
}

/* A channel the CAN map fed within the last second is left to it. */
static void map_channel_wins(void **state)
{
    struct obdpoll *p;
    struct obdpoll_out o;
    cd_frame rep = reply(0x0C);
    (void)state;
    p = poller("", OBDPOLL_PASSIVE);
    obdpoll_note_channel(p, PIPE_RPM, 1.0);
    obdpoll_frame(p, &rep, 1.5, &o);
    assert_int_equal(o.n_push, 0); /* the controller's rpm is live */
    obdpoll_frame(p, &rep, 2.1, &o);
    assert_int_equal(o.n_push, 1); /* silent for over 1 s: OBD-II's */
    free(p);
}

/* A first frame answering our request gets a flow control on the ECU's physical id:
 * 7E8 -> 7E0; 29-bit 18DAF110 -> 18DA10F1. */
static void flow_control(void **state)
{
    struct obdpoll *p;
    struct obdpoll_out o;
    /* 8 bytes: 41 0C 1A F8 | 0D 32 | 5B 66: three PIDs in one reply */
    uint8_t ff[8] = {0x10, 0x08, 0x41, 0x0C, 0x1A, 0xF8, 0x0D, 0x32};
    uint8_t cf[8] = {0x21, 0x5B, 0x66};
    cd_frame f = frame(0x7E8, ff, 8);
    (void)state;
    p = poller("0C:1", OBDPOLL_POLL);
    obdpoll_due(p, 0.0, &o);
    assert_int_equal(o.n_tx, 1);
    obdpoll_frame(p, &f, 0.01, &o);
    assert_int_equal(o.n_tx, 1);
    assert_int_equal(o.tx[0].id, 0x7E0);
    assert_int_equal(o.tx[0].data[0], 0x30);
    assert_int_equal(o.tx[0].data[1], 0);
    assert_int_equal(o.tx[0].data[2], 0);
    f = frame(0x7E8, cf, 8); /* the rest: rpm, the car's speed and SOC reach the pipeline */
    obdpoll_frame(p, &f, 0.02, &o);
    assert_int_equal(o.n_push, 3);
    assert_int_equal(o.push[0].ch, PIPE_RPM);
    assert_near(o.push[0].value, 1726.0, 1e-9);
    assert_int_equal(o.push[1].ch, PIPE_BUS_SPEED);
    assert_near(o.push[1].value, 50.0 / 3.6, 1e-12); /* 0x32 = 50 km/h */
    assert_int_equal(o.push[2].ch, PIPE_SOC);
    assert_near(o.push[2].value, 102.0 * 100.0 / 255.0, 1e-9);
    obdpoll_due(p, 1.0, &o); /* the next request (1 Hz), answered on a 29-bit id */
    assert_int_equal(o.n_tx, 1);
    f = frame(0x18DAF110, ff, 8);
    f.extended = true;
    obdpoll_frame(p, &f, 1.01, &o);
    assert_int_equal(o.n_tx, 1);
    assert_true(o.tx[0].extended);
    assert_int_equal(o.tx[0].id, 0x18DA10F1);
    free(p);
}

static void tx_failure_is_a_miss(void **state)
{
    struct obdpoll *p;
    struct obdpoll_out o;
    (void)state;
    p = poller("0C:10", OBDPOLL_POLL);
    obdpoll_due(p, 0.0, &o);
    assert_int_equal(o.n_tx, 1);
    obdpoll_tx_failed(p, 0.0, &o);
    assert_int_equal(p->st.timeouts, 0); /* a send error, counted as one */
    assert_int_equal(p->st.tx_errors, 1);
    /* the next try after 0.2 s, not at once (a bus nobody acknowledges fills the queue) */
    assert_near(obdpoll_due(p, 0.0, &o), 0.2, 1e-12);
    assert_int_equal(o.n_tx, 0);
    free(p);
}

static void off_does_nothing(void **state)
{
    struct obdpoll *p;
    struct obdpoll_out o;
    cd_frame r = reply(0x0C);
    (void)state;
    p = poller("0C:10", OBDPOLL_OFF);
    assert_true(obdpoll_due(p, 0.0, &o) == HUGE_VAL);
    obdpoll_frame(p, &r, 0.0, &o);
    assert_int_equal(o.n_tx + o.n_push + o.n_events, 0);
    free(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(parse_errors),          cmocka_unit_test(rates_kept),
        cmocka_unit_test(speed_when_no_gps),     cmocka_unit_test(backoff_and_recovery),
        cmocka_unit_test(yields_to_another_tester), cmocka_unit_test(passive_only_listens),
        cmocka_unit_test(unsupported_pid_stops), cmocka_unit_test(flow_control),
        cmocka_unit_test(tx_failure_is_a_miss),  cmocka_unit_test(off_does_nothing),
        cmocka_unit_test(refusal_then_answer),   cmocka_unit_test(map_channel_wins),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
