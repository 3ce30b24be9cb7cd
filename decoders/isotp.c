/* isotp: per-id reassembly state machines driven by the caller's time stamps. */
#include "isotp.h"

#include <string.h>

isotp_id_kind isotp_classify(uint32_t id, bool extended, uint8_t *ecu)
{
    uint8_t e = 0xFF;
    isotp_id_kind k = ISOTP_ID_OTHER;
    if (!extended) {
        if (id >= 0x7E8 && id <= 0x7EF) {
            k = ISOTP_ID_RESPONSE;
            e = (uint8_t)(id - 0x7E8);
        } else if (id >= 0x7E0 && id <= 0x7E7) {
            k = ISOTP_ID_REQUEST;
            e = (uint8_t)(id - 0x7E0);
        } else if (id == 0x7DF) {
            k = ISOTP_ID_REQUEST;
        }
    } else {
        if ((id & 0x1FFFFF00u) == 0x18DAF100u) {
            k = ISOTP_ID_RESPONSE;
            e = (uint8_t)id;
        } else if ((id & 0x1FFF00FFu) == 0x18DA00F1u) {
            k = ISOTP_ID_REQUEST;
            e = (uint8_t)(id >> 8);
        } else if (id == 0x18DB33F1u) {
            k = ISOTP_ID_REQUEST;
        }
    }
    if (ecu)
        *ecu = e;
    return k;
}

void isotp_rx_init(isotp_rx *rx, int64_t timeout_ns)
{
    memset(rx, 0, sizeof *rx);
    rx->timeout_ns = timeout_ns > 0 ? timeout_ns : 1000000000;
}

static isotp_channel *channel(isotp_rx *rx, uint32_t id, bool ext, bool create)
{
    isotp_channel *free_slot = NULL, *oldest = NULL;
    for (size_t i = 0; i < ISOTP_CHANNELS; i++) {
        isotp_channel *c = &rx->ch[i];
        if (c->active && c->id == id && c->extended == ext)
            return c;
        if (!c->active && !free_slot)
            free_slot = c;
        if (c->active && (!oldest || c->last_ns < oldest->last_ns))
            oldest = c;
    }
    if (!create)
        return NULL;
    return free_slot ? free_slot : oldest; /* all busy: the stalest reassembly gives way */
}

isotp_status isotp_rx_frame(isotp_rx *rx, uint32_t id, bool extended, const uint8_t *data,
                            size_t len, int64_t t_ns, isotp_msg *out)
{
    if (!rx || !out || (!data && len))
        return ISOTP_EFRAME;
    memset(out, 0, sizeof *out);
    out->id = id;
    out->extended = extended;
    out->kind = isotp_classify(id, extended, &out->ecu);
    if (out->kind == ISOTP_ID_OTHER)
        return ISOTP_EIGNORED;
    if (len < 1 || len > 64)
        return ISOTP_EFRAME;
    unsigned pci = data[0] >> 4;
    isotp_channel *c = channel(rx, id, extended, false);
    bool timed_out = c && t_ns - c->last_ns > rx->timeout_ns;
    if (timed_out) {
        c->active = false;
        c = NULL;
    }
    switch (pci) {
    case 0: { /* single frame */
        size_t n = data[0] & 0x0F, off = 1;
        if (n == 0 && len > 8) { /* CAN FD escape */
            n = data[1];
            off = 2;
            if (n < 8)
                return ISOTP_EFRAME;
        } else if (n == 0 || n > 7) {
            return ISOTP_EFRAME;
        }
        if (n > len - off)
            return ISOTP_EFRAME;
        memcpy(rx->sf, data + off, n);
        out->data = rx->sf;
        out->len = n;
        if (c)
            c->active = false; /* a new request/answer replaces the unfinished one */
        return ISOTP_DONE;
    }
    case 1: { /* first frame */
        if (len < 8)
            return ISOTP_EFRAME;
        size_t n = (size_t)(data[0] & 0x0F) << 8 | data[1];
        if (n < 8) /* would have fitted a single frame; 0 is the 32-bit escape */
            return ISOTP_EFRAME;
        bool aborted = c != NULL;
        if (!c)
            c = channel(rx, id, extended, true);
        c->active = true;
        c->id = id;
        c->extended = extended;
        c->expected = (uint16_t)n;
        c->got = (uint16_t)(len - 2 < n ? len - 2 : n);
        memcpy(c->buf, data + 2, c->got);
        c->next_sn = 1;
        c->last_ns = t_ns;
        return aborted ? ISOTP_EABORTED : ISOTP_NONE;
    }
    case 2: { /* consecutive frame */
        if (timed_out)
            return ISOTP_ETIMEOUT;
        if (!c)
            return ISOTP_EUNEXPECTED;
        if ((data[0] & 0x0F) != c->next_sn) {
            c->active = false;
            return ISOTP_ESEQ;
        }
        size_t room = (size_t)(c->expected - c->got), n = len - 1;
        if (n > room)
            n = room; /* the rest is padding */
        memcpy(c->buf + c->got, data + 1, n);
        c->got = (uint16_t)(c->got + n);
        c->next_sn = (uint8_t)((c->next_sn + 1) & 0x0F);
        c->last_ns = t_ns;
        if (c->got < c->expected)
            return ISOTP_NONE;
        c->active = false;
        out->data = c->buf;
        out->len = c->expected;
        return ISOTP_DONE;
    }
    case 3: /* flow control */
        if (len < 3 || (data[0] & 0x0F) > 2)
            return ISOTP_EFRAME;
        out->fc_status = data[0] & 0x0F;
        out->fc_block_size = data[1];
        out->fc_stmin = data[2];
        return ISOTP_FLOW;
    default:
        return ISOTP_EFRAME;
    }
}

size_t isotp_rx_expire(isotp_rx *rx, int64_t t_ns)
{
    size_t n = 0;
    for (size_t i = 0; i < ISOTP_CHANNELS; i++)
        if (rx->ch[i].active && t_ns - rx->ch[i].last_ns > rx->timeout_ns) {
            rx->ch[i].active = false;
            n++;
        }
    return n;
}

size_t isotp_encode_sf(const uint8_t *payload, size_t len, uint8_t pad, uint8_t frame[8])
{
    if (!payload || len == 0 || len > 7)
        return 0;
    memset(frame, pad, 8);
    frame[0] = (uint8_t)len;
    memcpy(frame + 1, payload, len);
    return 8;
}

size_t isotp_encode_fc(uint8_t status, uint8_t block_size, uint8_t stmin, uint8_t pad,
                       uint8_t frame[8])
{
    memset(frame, pad, 8);
    frame[0] = (uint8_t)(0x30 | (status & 0x0F));
    frame[1] = block_size;
    frame[2] = stmin;
    return 8;
}

const char *isotp_strerror(isotp_status st)
{
    switch (st) {
    case ISOTP_NONE: return "in progress";
    case ISOTP_DONE: return "complete";
    case ISOTP_FLOW: return "flow control";
    case ISOTP_EIGNORED: return "not a diagnostic id";
    case ISOTP_EFRAME: return "malformed ISO-TP frame";
    case ISOTP_ESEQ: return "consecutive frame out of sequence";
    case ISOTP_EUNEXPECTED: return "consecutive frame without first frame";
    case ISOTP_ETIMEOUT: return "reassembly timed out";
    case ISOTP_EABORTED: return "unfinished reassembly replaced";
    }
    return "unknown status";
}
