/* fuzz_isotp: ISO-TP reassembly and OBD-II decoding over a stream of frames.
 * Input: records of [selector][length][bytes...]; the selector picks an id and a time step. */
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "isotp.h"
#include "obd.h"

static const uint32_t ids[16] = {0x7DF, 0x7E0, 0x7E8, 0x7E9, 0x7EA, 0x7EF, 0x18DAF110,
                                 0x18DAF1EF, 0x18DB33F1, 0x18DA10F1, 0x123, 0x7E8, 0x7E8,
                                 0x18DAF110, 0x7EB, 0x7E3};
static isotp_rx rx;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    isotp_rx_init(&rx, 1000000000);
    int64_t t = 0;
    size_t i = 0;
    while (i + 2 <= size) {
        uint8_t sel = data[i], len = (uint8_t)(data[i + 1] % 65);
        i += 2;
        if (len > size - i)
            len = (uint8_t)(size - i);
        uint32_t id = ids[sel & 15];
        t += (int64_t)(sel >> 4) * 100000000; /* 0..1.5 s steps: timeouts happen */
        isotp_msg m;
        isotp_status st = isotp_rx_frame(&rx, id, id > 0x7FF, data + i, len, t, &m);
        if (st == ISOTP_DONE) {
            if (!m.data || m.len == 0 || m.len > ISOTP_MAX_LEN)
                abort();
            obd_value v[8];
            size_t n;
            obd_decode_reply(m.data, m.len, v, 8, &n);
            if (n > 8)
                abort();
        }
        i += len;
        if ((sel & 0x0F) == 0x0F)
            isotp_rx_expire(&rx, t);
    }
    obd_value v;
    for (unsigned pid = 0; pid < 256; pid++)
        obd_decode_pid((uint8_t)pid, data, size, &v);
    uint8_t f[8];
    obd_encode_request(data, size % 8, 0xCC, f);
    isotp_encode_sf(data, size % 9, 0, f);
    return 0;
}
