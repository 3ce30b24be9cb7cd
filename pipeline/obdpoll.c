/* obdpoll: the OBD-II poller (see obdpoll.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "obd.h"
#include "obdpoll.h"

/* misses before a PID is reported silent (one lost frame is not news) */
#define SILENT_AFTER 3

void obdpoll_cfg_default(struct obdpoll_cfg *c)
{
    memset(c, 0, sizeof(*c));
    c->mode = OBDPOLL_OFF;
    c->request_id = 0x7DF;
    c->timeout_s = 0.1;
    c->backoff_max_s = 30.0;
    c->yield_s = 5.0;
}

int obdpoll_parse_pids(struct obdpoll_cfg *c, const char *text, char *err, size_t len)
{
    const char *s = text;
    c->n_pids = 0;
    for (;;) {
        char tok[32], *colon, *end;
        size_t n;
        unsigned long pid;
        double hz;

        s += strspn(s, " \t,");
        if (!*s)
            break;
        n = strcspn(s, " \t,");
        if (n >= sizeof(tok)) {
            snprintf(err, len, "'%.20s...': a PID is written 0C:10 (hex PID : rate in Hz)", s);
            return -1;
        }
        memcpy(tok, s, n);
        tok[n] = 0;
        s += n;
        colon = strchr(tok, ':');
        if (!colon) {
            snprintf(err, len, "'%s': no rate (written 0C:10, PID 0C ten times a second)", tok);
            return -1;
        }
        *colon = 0;
        pid = strtoul(tok, &end, 16);
        if (end == tok || *end || pid > 0xFF) {
            snprintf(err, len, "'%s': not a hex PID 00..FF", tok);
            return -1;
        }
        if (obd_pid_length((uint8_t)pid) == 0 || pid % 0x20 == 0) {
            snprintf(err, len, "PID %02lX: not one evtelem decodes (docs/decoders.md lists them)",
                     pid);
            return -1;
        }
        hz = strtod(colon + 1, &end);
        if (end == colon + 1 || *end || !(hz >= 0.01 && hz <= 50.0)) {
            snprintf(err, len, "PID %02lX: rate '%s' is not a number of Hz from 0.01 to 50", pid,
                     colon + 1);
            return -1;
        }
        for (int i = 0; i < c->n_pids; i++)
            if (c->pid[i] == pid) {
                snprintf(err, len, "PID %02lX listed twice", pid);
                return -1;
            }
        if (c->n_pids == OBDPOLL_MAX_PIDS) {
            snprintf(err, len, "more than %d PIDs", OBDPOLL_MAX_PIDS);
            return -1;
        }
        c->pid[c->n_pids] = (uint8_t)pid;
        c->period_s[c->n_pids++] = 1.0 / hz;
    }
    return 0;
}

void obdpoll_init(struct obdpoll *p, const struct obdpoll_cfg *c, double now_s)
{
    memset(p, 0, sizeof(*p));
    p->cfg = *c;
    p->pending = -1;
    p->yield_until_s = -HUGE_VAL;
    for (int k = 0; k < PIPE_COUNT; k++)
        p->map_at[k] = -HUGE_VAL;
    for (int i = 0; i < c->n_pids; i++) {
        p->p[i].due_s = now_s;
        p->p[i].interval_s = c->period_s[i];
    }
    isotp_rx_init(&p->rx, 0);
}

__attribute__((format(printf, 3, 4)))
static void event(struct obdpoll_out *o, const char *name, const char *fmt, ...)
{
    va_list ap;
    if (o->n_events == (int)(sizeof(o->ev) / sizeof(o->ev[0])))
        return;
    o->ev[o->n_events].name = name;
    va_start(ap, fmt);
    vsnprintf(o->ev[o->n_events].detail, sizeof(o->ev[0].detail), fmt, ap);
    va_end(ap);
    o->n_events++;
}

static int pid_index(const struct obdpoll *p, uint8_t pid)
{
    for (int i = 0; i < p->cfg.n_pids; i++)
        if (p->cfg.pid[i] == pid)
            return i;
    return -1;
}

/* After the answer to the request sent at sent_s: the next on an absolute schedule at the
 * configured rate; one that fell behind (a yield, a slow loop) restarts from that request. */
static void schedule_next(struct obdpoll *p, int i)
{
    struct obdpoll_pid *q = &p->p[i];
    q->due_s += q->interval_s;
    if (q->due_s <= p->sent_s)
        q->due_s = p->sent_s + q->interval_s;
}

static void missed(struct obdpoll *p, double now_s, struct obdpoll_out *o)
{
    int i = p->pending;
    struct obdpoll_pid *q = &p->p[i];
    p->pending = -1;
    if (q->refused) { /* "not supported", and no ECU said otherwise before the timeout */
        q->refused = false;
        q->disabled = true;
        event(o, "obd_unsupported", "{\"pid\": \"%02X\", \"nrc\": \"%02X\"}", p->cfg.pid[i],
              q->nrc);
        return;
    }
    q->misses++;
    q->interval_s = fmin(p->cfg.backoff_max_s,
                         p->cfg.period_s[i] * ldexp(1.0, q->misses > 30 ? 30 : q->misses));
    if (q->interval_s < p->cfg.period_s[i])
        q->interval_s = p->cfg.period_s[i];
    q->due_s = p->sent_s + q->interval_s;
    if (q->due_s < now_s)
        q->due_s = now_s;
    if (q->misses == SILENT_AFTER && !q->silent) {
        q->silent = true;
        p->ecu_of[p->cfg.pid[i]] = 0; /* whichever ECU answers next is the one */
        event(o, "obd_silent", "{\"pid\": \"%02X\", \"misses\": %u}", p->cfg.pid[i],
              (unsigned)q->misses);
    }
}

static void answered(struct obdpoll *p, int i, double t_s, struct obdpoll_out *o)
{
    struct obdpoll_pid *q = &p->p[i];
    if (q->silent)
        event(o, "obd_answering", "{\"pid\": \"%02X\", \"misses\": %u}", p->cfg.pid[i],
              (unsigned)q->misses);
    q->silent = false;
    q->refused = false;
    q->disabled = false;
    q->misses = 0;
    if (q->interval_s != p->cfg.period_s[i]) { /* back from a backoff: the configured rate */
        q->interval_s = p->cfg.period_s[i];
        q->due_s = p->pending == i ? p->sent_s : t_s;
    }
    if (p->pending == i) {
        p->pending = -1;
        schedule_next(p, i);
    }
}

/* The request id an ECU listens on for a flow control (ISO 15765-4: response id - 8 for 11-bit,
 * source and target swapped for 29-bit). */
static uint32_t physical_request_id(uint32_t resp, bool ext)
{
    return ext ? (0x18DA00F1u | ((resp & 0xFF) << 8)) : resp - 8;
}

static void take_value(struct obdpoll *p, const isotp_msg *m, const obd_value *v, double t_s,
                       struct obdpoll_out *o)
{
    uint32_t ecu = m->id | (m->extended ? 0x80000000u : 0);
    enum pipe_ch ch;
    double x = v->value;

    if (p->ecu_of[v->pid] == 0)
        p->ecu_of[v->pid] = ecu;
    else if (p->ecu_of[v->pid] != ecu)
        return;
    switch (v->pid) {
    case 0x0C: ch = PIPE_RPM; break;
    case 0x5B: ch = PIPE_SOC; break;
    case 0x0D: /* the car's own speed: before the GPS's (pipeline.h) */
        ch = PIPE_BUS_SPEED;
        x /= 3.6;
        break;
    default: return;
    }
    if (t_s - p->map_at[ch] < 1.0)
        return;
    if (o->n_push < (int)(sizeof(o->push) / sizeof(o->push[0]))) {
        o->push[o->n_push].ch = ch;
        o->push[o->n_push].value = x;
        o->n_push++;
    }
}

void obdpoll_frame(struct obdpoll *p, const cd_frame *f, double t_s, struct obdpoll_out *o)
{
    isotp_msg m;
    isotp_status st;
    obd_value v[6];
    size_t n = 0;
    obd_status os;

    /* the counts only: every frame of a busy bus passes here, the ~700 bytes need not */
    o->n_tx = o->n_push = o->n_events = 0;
    if (p->cfg.mode == OBDPOLL_OFF || f->error || f->rtr)
        return;
    st = isotp_rx_frame(&p->rx, f->id, f->extended, f->data, f->len,
                        (int64_t)llround(t_s * 1e9), &m);
    if ((st == ISOTP_NONE || st == ISOTP_EABORTED) && p->cfg.mode == OBDPOLL_POLL &&
        p->pending >= 0 && f->len > 0 && (f->data[0] >> 4) == 1 &&
        isotp_classify(f->id, f->extended, NULL) == ISOTP_ID_RESPONSE) {
        /* a first frame answering us: the ECU waits for our flow control (send all, no gap) */
        cd_frame *fc = &o->tx[o->n_tx++];
        memset(fc, 0, sizeof(*fc));
        fc->id = physical_request_id(f->id, f->extended);
        fc->extended = f->extended;
        fc->len = (uint8_t)isotp_encode_fc(0, 0, 0, 0x00, fc->data);
        p->st.flow_controls++;
        return;
    }
    if (st != ISOTP_DONE) /* in progress, flow control, or not OBD-II */
        return;
    if (m.kind == ISOTP_ID_REQUEST) {
        p->st.foreign++;
        if (p->cfg.mode == OBDPOLL_POLL) {
            if (t_s >= p->yield_until_s) { /* a new yield, not one extended */
                p->st.yields++;
                event(o, "obd_yield", "{\"request_id\": \"%X\", \"seconds\": %u}", m.id,
                      (unsigned)llround(p->cfg.yield_s));
            }
            p->yield_until_s = t_s + p->cfg.yield_s;
            p->pending = -1; /* whatever answers now may be the other tester's */
        }
        return;
    }
    os = obd_decode_reply(m.data, m.len, v, 6, &n);
    if (os == OBD_ENEGATIVE) {
        p->st.negatives++;
        /* 7F 01 NRC: which PID is not said; it is the pending one if we asked. On a
         * functional request another ECU may still answer it, so the PID stops only if none
         * has by the timeout (missed) */
        if (p->cfg.mode == OBDPOLL_POLL && p->pending >= 0 && m.len >= 3 && m.data[1] == 0x01 &&
            (m.data[2] == 0x12 || m.data[2] == 0x31)) {
            p->p[p->pending].refused = true;
            p->p[p->pending].nrc = m.data[2];
        }
        return;
    }
    if (n == 0)
        return;
    p->st.replies++;
    for (size_t k = 0; k < n; k++) {
        int i = pid_index(p, v[k].pid);
        take_value(p, &m, &v[k], t_s, o);
        if (i >= 0 && p->cfg.mode == OBDPOLL_POLL)
            answered(p, i, t_s, o);
    }
}

double obdpoll_due(struct obdpoll *p, double now_s, struct obdpoll_out *o)
{
    double next = HUGE_VAL;
    int best = -1;

    memset(o, 0, sizeof(*o));
    isotp_rx_expire(&p->rx, (int64_t)llround(now_s * 1e9));
    if (p->cfg.mode != OBDPOLL_POLL)
        return HUGE_VAL;
    if (now_s < p->yield_until_s)
        return p->yield_until_s;
    if (p->pending >= 0) {
        if (now_s < p->sent_s + p->cfg.timeout_s)
            return p->sent_s + p->cfg.timeout_s;
        p->st.timeouts++;
        missed(p, now_s, o);
    }
    for (int i = 0; i < p->cfg.n_pids; i++)
        if (!p->p[i].disabled && (best < 0 || p->p[i].due_s < p->p[best].due_s))
            best = i;
    if (best < 0)
        return HUGE_VAL;
    if (p->p[best].due_s > now_s)
        return p->p[best].due_s;
    {
        cd_frame *f = &o->tx[o->n_tx++];
        memset(f, 0, sizeof(*f));
        f->id = p->cfg.request_id;
        f->extended = p->cfg.request_extended;
        f->len = (uint8_t)obd_encode_request(&p->cfg.pid[best], 1, 0x00, f->data);
        p->pending = best;
        p->sent_s = now_s;
        p->st.requests++;
        next = now_s + p->cfg.timeout_s;
    }
    return next;
}

void obdpoll_tx_failed(struct obdpoll *p, double now_s, struct obdpoll_out *out)
{
    memset(out, 0, sizeof(*out));
    p->st.tx_errors++;
    if (p->pending >= 0)
        missed(p, now_s, out);
}

void obdpoll_note_channel(struct obdpoll *p, enum pipe_ch ch, double t_s)
{
    if ((int)ch >= 0 && ch < PIPE_COUNT)
        p->map_at[ch] = t_s;
}

size_t obdpoll_filters(uint32_t *ids, uint32_t *masks, int *extended, size_t max)
{
    static const struct { uint32_t id, mask; int ext; } f[] = {
        {0x7E8, 0x7F8, 0},           /* responses 7E8-7EF */
        {0x7E0, 0x7F8, 0},           /* physical requests 7E0-7E7 (another tester) */
        {0x7DF, 0x7FF, 0},           /* functional requests */
        {0x18DAF100, 0x1FFFFF00, 1}, /* 29-bit responses to tester F1 */
        {0x18DA00F1, 0x1FFF00FF, 1}, /* 29-bit physical requests from F1 */
        {0x18DB33F1, 0x1FFFFFFF, 1}, /* 29-bit functional requests */
    };
    size_t n = sizeof(f) / sizeof(f[0]);
    if (n > max)
        n = max;
    for (size_t i = 0; i < n; i++) {
        ids[i] = f[i].id;
        masks[i] = f[i].mask;
        extended[i] = f[i].ext;
    }
    return n;
}
