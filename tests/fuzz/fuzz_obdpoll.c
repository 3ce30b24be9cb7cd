/* fuzz_obdpoll: the OBD-II poller fed an arbitrary bus, polling and passive.
 * Input: [mode][records of [selector][length][bytes...]]; the selector picks an id, a time
 * step and whether the poller's clock runs (obdpoll_due) before the frame. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "obdpoll.h"

static const uint32_t ids[16] = {0x7DF, 0x7E0, 0x7E8, 0x7E9, 0x7EA, 0x7EF, 0x18DAF110,
                                 0x18DAF1EF, 0x18DB33F1, 0x18DA10F1, 0x123, 0x7E8, 0x7E8,
                                 0x18DAF110, 0x7EB, 0x7E3};
static struct obdpoll p;

static void check(const struct obdpoll_out *o)
{
    if (o->n_tx < 0 || o->n_tx > 2 || o->n_push < 0 || o->n_push > 6 || o->n_events < 0 ||
        o->n_events > 4)
        abort();
    for (int i = 0; i < o->n_push; i++)
        if (!isfinite(o->push[i].value) || o->push[i].ch < 0 || o->push[i].ch >= PIPE_COUNT)
            abort();
    for (int i = 0; i < o->n_tx; i++)
        if (o->tx[i].len != 8)
            abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct obdpoll_cfg c;
    struct obdpoll_out o;
    char err[128];
    double t = 0.0;
    size_t i = 1;

    if (size < 1)
        return 0;
    obdpoll_cfg_default(&c);
    c.mode = (enum obdpoll_mode)(data[0] % 3);
    if (obdpoll_parse_pids(&c, "0C:10 0D:5 5B:1 05:50", err, sizeof(err)) != 0)
        abort();
    obdpoll_init(&p, &c, 0.0);
    while (i + 2 <= size) {
        uint8_t sel = data[i], len = (uint8_t)(data[i + 1] % 9);
        cd_frame f;
        i += 2;
        if (len > size - i)
            len = (uint8_t)(size - i);
        memset(&f, 0, sizeof(f));
        f.id = ids[sel & 15];
        f.extended = f.id > 0x7FF;
        f.len = len;
        memcpy(f.data, data + i, len);
        i += len;
        t += (double)(sel >> 5) * 0.03; /* 0 .. 0.21 s: timeouts and backoff happen */
        if (sel & 0x10) {
            double next = obdpoll_due(&p, t, &o);
            check(&o);
            if (!(next >= t) && next != HUGE_VAL)
                abort(); /* the next moment is never in the past */
        }
        obdpoll_frame(&p, &f, t, &o);
        check(&o);
        if (sel == 0xFF) {
            obdpoll_tx_failed(&p, t, &o);
            check(&o);
        }
    }
    /* a PID list from the input's bytes: errors, never a crash */
    {
        char text[64];
        size_t n = size < sizeof(text) - 1 ? size : sizeof(text) - 1;
        memcpy(text, data, n);
        text[n] = 0;
        obdpoll_parse_pids(&c, text, err, sizeof(err));
    }
    return 0;
}
