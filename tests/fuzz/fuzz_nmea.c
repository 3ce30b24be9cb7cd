/* fuzz_nmea: the line framer over a byte stream; each line through the sentence decoders. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz.h"
#include "nmea.h"

static nmea_framer fr;

/* A decoded position is on the globe or NaN (not sent). */
static int bad_position(double lat_deg, double lon_deg)
{
    return (!isnan(lat_deg) && fabs(lat_deg) > 90) || (!isnan(lon_deg) && fabs(lon_deg) > 180);
}

static void check(const nmea_msg *m)
{
    if (m->kind == NMEA_MWV && !isnan(m->u.mwv.angle_deg) &&
        (m->u.mwv.angle_deg < 0 || m->u.mwv.angle_deg >= 360))
        abort();
    if (m->kind == NMEA_RMC && bad_position(m->u.rmc.lat_deg, m->u.rmc.lon_deg))
        abort();
    if (m->kind == NMEA_GGA && bad_position(m->u.gga.lat_deg, m->u.gga.lon_deg))
        abort();
    if (m->kind == NMEA_GLL && bad_position(m->u.gll.lat_deg, m->u.gll.lon_deg))
        abort();
    if (m->kind == NMEA_XDR && (m->u.xdr.n < 0 || m->u.xdr.n > NMEA_XDR_MAX))
        abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    nmea_framer_init(&fr);
    nmea_msg m;
    for (size_t i = 0; i < size; i++) {
        const char *line;
        size_t len;
        if (nmea_framer_push(&fr, (char)data[i], &line, &len)) {
            if (nmea_decode(line, len, 0, &m) == NMEA_OK)
                check(&m);
            if (nmea_decode(line, len, NMEA_ALLOW_NO_CHECKSUM, &m) == NMEA_OK)
                check(&m);
        }
    }
    /* The whole input as one line, unterminated. */
    if (nmea_decode((const char *)data, size, NMEA_ALLOW_NO_CHECKSUM, &m) == NMEA_OK)
        check(&m);
    nmea_checksum((const char *)data, size);
    return 0;
}
