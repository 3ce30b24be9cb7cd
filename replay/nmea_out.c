/* nmea_out: RMC and GGA from a fix. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "civil.h"
#include "nmea.h"
#include "nmea_out.h"

static void utc_fields(double utc, char *hms, size_t hl, char *dmy, size_t dl)
{
    long long s = (long long)floor(utc);
    double frac = utc - (double)s;
    long long rem = s % 86400;
    int64_t y;
    unsigned m, d;
    civil_from_days(s / 86400, &y, &m, &d);
    snprintf(hms, hl, "%02lld%02lld%05.2f", rem / 3600, rem / 60 % 60, (double)(rem % 60) + frac);
    snprintf(dmy, dl, "%02u%02u%02lld", d, m, (long long)(y % 100));
}

static void latlon(double deg, int is_lat, char *buf, size_t len)
{
    double a = fabs(deg);
    int whole = (int)a;
    double min = (a - whole) * 60.0;
    if (is_lat)
        snprintf(buf, len, "%02d%07.4f,%c", whole, min, deg >= 0 ? 'N' : 'S');
    else
        snprintf(buf, len, "%03d%07.4f,%c", whole, min, deg >= 0 ? 'E' : 'W');
}

static void sentence(char *out, size_t len, const char *body)
{
    snprintf(out, len, "$%s*%02X", body, nmea_checksum(body, strlen(body)));
}

void nmea_out_fix(double utc, double lat, double lon, double speed_mps, double course_deg,
                  double alt_m, char *rmc, size_t rmc_len, char *gga, size_t gga_len)
{
    char hms[32], dmy[32], la[32], lo[32], crs[16], body[200];
    utc_fields(utc, hms, sizeof(hms), dmy, sizeof(dmy));
    latlon(lat, 1, la, sizeof(la));
    latlon(lon, 0, lo, sizeof(lo));
    if (isfinite(course_deg))
        snprintf(crs, sizeof(crs), "%.1f", course_deg);
    else
        crs[0] = '\0';
    snprintf(body, sizeof(body), "GPRMC,%s,A,%s,%s,%.2f,%s,%s,,,A", hms, la, lo,
             isfinite(speed_mps) ? speed_mps / 0.514444 : 0.0, crs, dmy);
    sentence(rmc, rmc_len, body);
    gga[0] = '\0';
    if (isfinite(alt_m)) {
        snprintf(body, sizeof(body), "GPGGA,%s,%s,%s,1,09,0.9,%.1f,M,-27.0,M,,", hms, la, lo, alt_m);
        sentence(gga, gga_len, body);
    }
}
