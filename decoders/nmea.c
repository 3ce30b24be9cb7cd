/* nmea: sentence checks and field decoders. No allocation; fields are read in place. */
#include "nmea.h"

#include <math.h>
#include <string.h>

#define KNOT_MPS (1852.0 / 3600.0)
#define KMH_MPS (1000.0 / 3600.0)
#define MPH_MPS (1609.344 / 3600.0)

static int hexval(unsigned char c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    return -1;
}

uint8_t nmea_checksum(const char *line, size_t len)
{
    uint8_t x = 0;
    size_t i = (len > 0 && (line[0] == '$' || line[0] == '!')) ? 1 : 0;
    for (; i < len && line[i] != '*'; i++)
        x ^= (uint8_t)line[i];
    return x;
}

nmea_status nmea_split(const char *line, size_t len, unsigned flags, nmea_sentence *out)
{
    if (!line || !out)
        return NMEA_EFRAME;
    memset(out, 0, sizeof *out);
    while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r'))
        len--;
    if (len < 6 || len > NMEA_MAX_LINE || (line[0] != '$' && line[0] != '!'))
        return NMEA_EFRAME;
    size_t end = len;
    for (size_t i = 1; i < len; i++) {
        unsigned char c = (unsigned char)line[i];
        if (c < 0x20 || c > 0x7E)
            return NMEA_EFRAME;
        if (c == '*') {
            end = i;
            break;
        }
    }
    if (end < len) {
        if (len != end + 3)
            return NMEA_EFRAME;
        int hi = hexval((unsigned char)line[end + 1]), lo = hexval((unsigned char)line[end + 2]);
        if (hi < 0 || lo < 0)
            return NMEA_EFRAME;
        if ((uint8_t)(hi << 4 | lo) != nmea_checksum(line, len))
            return NMEA_ECHECKSUM;
        out->had_checksum = true;
    } else if (!(flags & NMEA_ALLOW_NO_CHECKSUM)) {
        return NMEA_ECHECKSUM;
    }
    /* Address field up to the first comma. */
    size_t a = 1;
    while (a < end && line[a] != ',')
        a++;
    size_t alen = a - 1;
    if (line[1] == 'P') {
        if (alen < 2)
            return NMEA_EFRAME;
        out->talker[0] = 'P';
        size_t t = alen - 1 < 3 ? alen - 1 : 3;
        memcpy(out->type, line + 2, t);
    } else {
        if (alen != 5)
            return NMEA_EFRAME;
        memcpy(out->talker, line + 1, 2);
        memcpy(out->type, line + 3, 3);
    }
    size_t i = a;
    while (i < end) { /* line[i] == ',' */
        if (out->n_fields >= NMEA_MAX_FIELDS)
            return NMEA_EFRAME;
        size_t s = i + 1, e = s;
        while (e < end && line[e] != ',')
            e++;
        out->field[out->n_fields] = line + s;
        out->field_len[out->n_fields] = (uint8_t)(e - s);
        out->n_fields++;
        i = e;
    }
    return NMEA_OK;
}

/* ---- field readers: each returns false for malformed, leaves NaN/absent for empty -------- */

typedef struct {
    const nmea_sentence *s;
    bool bad;
} fields;

static size_t flen(const fields *f, size_t i)
{
    return i < f->s->n_fields ? f->s->field_len[i] : 0;
}

static const char *fptr(const fields *f, size_t i)
{
    return i < f->s->n_fields ? f->s->field[i] : "";
}

/* Decimal number [+-]digits[.digits]; NaN when empty. */
static double fnum(fields *f, size_t i)
{
    size_t n = flen(f, i);
    const char *p = fptr(f, i);
    if (n == 0)
        return ((double)NAN);
    size_t k = 0;
    bool neg = false;
    if (p[k] == '-' || p[k] == '+')
        neg = p[k++] == '-';
    double v = 0, scale = 0;
    bool digits = false;
    for (; k < n; k++) {
        char c = p[k];
        if (c >= '0' && c <= '9') {
            digits = true;
            if (scale == 0) {
                v = v * 10 + (c - '0');
            } else {
                v += (c - '0') * scale;
                scale /= 10;
            }
        } else if (c == '.' && scale == 0) {
            scale = 0.1;
        } else {
            f->bad = true;
            return ((double)NAN);
        }
    }
    if (!digits) {
        f->bad = true;
        return ((double)NAN);
    }
    return neg ? -v : v;
}

static int fint(fields *f, size_t i)
{
    double v = fnum(f, i);
    if (isnan(v))
        return -1;
    if (v < 0 || v > 1e6 || v != floor(v)) {
        f->bad = true;
        return -1;
    }
    return (int)v;
}

static char fchar(fields *f, size_t i)
{
    size_t n = flen(f, i);
    if (n == 0)
        return 0;
    if (n != 1)
        f->bad = true;
    return fptr(f, i)[0];
}

/* ddmm.mmmm + hemisphere -> signed degrees. */
static double flatlon(fields *f, size_t i, size_t hemi_i, bool lat)
{
    double v = fnum(f, i);
    char h = fchar(f, hemi_i);
    if (isnan(v))
        return ((double)NAN);
    double deg = floor(v / 100.0), min = v - deg * 100.0;
    double d = deg + min / 60.0;
    /* The limit is on the whole angle: 9030.0 is 90.5 degrees, not a latitude. */
    if (v < 0 || min >= 60.0 || d > (lat ? 90.0 : 180.0)) {
        f->bad = true;
        return ((double)NAN);
    }
    if (h == (lat ? 'S' : 'W'))
        return -d;
    if (h != (lat ? 'N' : 'E'))
        f->bad = true;
    return d;
}

static int two_digits(const char *p)
{
    if (p[0] < '0' || p[0] > '9' || p[1] < '0' || p[1] > '9')
        return -1;
    return (p[0] - '0') * 10 + (p[1] - '0');
}

/* hhmmss[.sss] */
static void ftime(fields *f, size_t i, nmea_utc *u)
{
    size_t n = flen(f, i);
    const char *p = fptr(f, i);
    if (n == 0)
        return;
    int h = n >= 6 ? two_digits(p) : -1, m = n >= 6 ? two_digits(p + 2) : -1;
    if (h < 0 || m < 0 || h > 23 || m > 59) {
        f->bad = true;
        return;
    }
    nmea_sentence one = {.n_fields = 1};
    one.field[0] = p + 4;
    one.field_len[0] = (uint8_t)(n - 4);
    fields sub = {&one, false};
    double s = fnum(&sub, 0);
    if (sub.bad || isnan(s) || s < 0 || s >= 61) {
        f->bad = true;
        return;
    }
    u->has_time = true;
    u->hour = (uint8_t)h;
    u->minute = (uint8_t)m;
    u->second = s;
}

/* ddmmyy (RMC) */
static void fdate(fields *f, size_t i, nmea_utc *u)
{
    size_t n = flen(f, i);
    const char *p = fptr(f, i);
    if (n == 0)
        return;
    int d = n == 6 ? two_digits(p) : -1, m = n == 6 ? two_digits(p + 2) : -1,
        y = n == 6 ? two_digits(p + 4) : -1;
    if (d < 1 || d > 31 || m < 1 || m > 12 || y < 0) {
        f->bad = true;
        return;
    }
    u->has_date = true;
    u->day = (uint8_t)d;
    u->month = (uint8_t)m;
    u->year = (uint16_t)(y < 80 ? 2000 + y : 1900 + y);
}

static double fangle(fields *f, size_t i)
{
    double a = fnum(f, i);
    if (!isnan(a) && (a < 0 || a > 360))
        f->bad = true;
    return a;
}

static double speed_in(double v, char unit, fields *f)
{
    switch (unit) {
    case 'N': return v * KNOT_MPS;
    case 'K': return v * KMH_MPS;
    case 'M': return v;
    case 'S': return v * MPH_MPS;
    case 0: return ((double)NAN);
    default: f->bad = true; return ((double)NAN);
    }
}

static bool need(const fields *f, size_t n)
{
    return f->s->n_fields >= n;
}

static nmea_status dec_rmc(fields *f, nmea_rmc *r)
{
    if (!need(f, 9))
        return NMEA_ETOOFEW;
    ftime(f, 0, &r->utc);
    char st = fchar(f, 1);
    r->valid = st == 'A';
    r->lat_deg = flatlon(f, 2, 3, true);
    r->lon_deg = flatlon(f, 4, 5, false);
    r->speed_mps = fnum(f, 6) * KNOT_MPS;
    r->course_deg = fangle(f, 7);
    fdate(f, 8, &r->utc);
    r->magvar_deg = fnum(f, 9);
    if (fchar(f, 10) == 'W')
        r->magvar_deg = -r->magvar_deg;
    r->mode = fchar(f, 11);
    if (r->valid && (isnan(r->lat_deg) || isnan(r->lon_deg) || isnan(r->speed_mps)))
        return NMEA_EEMPTY;
    return NMEA_OK;
}

static nmea_status dec_gga(fields *f, nmea_gga *g)
{
    if (!need(f, 9))
        return NMEA_ETOOFEW;
    ftime(f, 0, &g->utc);
    g->lat_deg = flatlon(f, 1, 2, true);
    g->lon_deg = flatlon(f, 3, 4, false);
    g->quality = fint(f, 5);
    g->satellites = fint(f, 6);
    g->hdop = fnum(f, 7);
    g->alt_msl_m = fnum(f, 8);
    g->geoid_sep_m = fnum(f, 10);
    /* (no altitude is a 2D fix, as the Saab R4 in gpsd's captures sends: the altitude is not
     * given, the position is) */
    if (g->quality > 0 && (isnan(g->lat_deg) || isnan(g->lon_deg)))
        return NMEA_EEMPTY;
    return NMEA_OK;
}

static nmea_status dec_vtg(fields *f, nmea_vtg *v)
{
    if (!need(f, 1))
        return NMEA_ETOOFEW;
    v->course_true_deg = fangle(f, 0);
    if (f->s->n_fields >= 8) {
        v->course_mag_deg = fangle(f, 2);
        double kn = fnum(f, 4), kmh = fnum(f, 6);
        v->speed_mps = !isnan(kn) ? kn * KNOT_MPS : kmh * KMH_MPS;
        v->mode = fchar(f, 8);
    } else if (f->s->n_fields >= 4) { /* old form: course, mag course, knots, km/h */
        v->course_mag_deg = fangle(f, 1);
        double kn = fnum(f, 2), kmh = fnum(f, 3);
        v->speed_mps = !isnan(kn) ? kn * KNOT_MPS : kmh * KMH_MPS;
    } else {
        return NMEA_ETOOFEW;
    }
    return NMEA_OK;
}

static nmea_status dec_gsa(fields *f, nmea_gsa *g)
{
    if (!need(f, 17))
        return NMEA_ETOOFEW;
    g->selection = fchar(f, 0);
    g->fix = fint(f, 1);
    for (size_t i = 2; i < 14; i++) {
        int p = fint(f, i);
        if (p > 0)
            g->prn[g->n_prn++] = p;
    }
    g->pdop = fnum(f, 14);
    g->hdop = fnum(f, 15);
    g->vdop = fnum(f, 16);
    return NMEA_OK;
}

static nmea_status dec_zda(fields *f, nmea_zda *z)
{
    if (!need(f, 4))
        return NMEA_ETOOFEW;
    ftime(f, 0, &z->utc);
    int d = fint(f, 1), m = fint(f, 2), y = fint(f, 3);
    if (y >= 0 && y < 100) /* some receivers send two digits, as in RMC */
        y += y < 80 ? 2000 : 1900;
    if (d >= 0 || m >= 0 || y >= 0) {
        if (d < 1 || d > 31 || m < 1 || m > 12 || y < 1900 || y > 9999)
            f->bad = true;
        else {
            z->utc.has_date = true;
            z->utc.day = (uint8_t)d;
            z->utc.month = (uint8_t)m;
            z->utc.year = (uint16_t)y;
        }
    }
    double th = fnum(f, 4), tm = fnum(f, 5);
    z->tz_hours = isnan(th) || fabs(th) > 14 ? 0 : (int)th;
    z->tz_minutes = isnan(tm) || tm < 0 || tm > 59 ? 0 : (int)tm;
    return NMEA_OK;
}

static nmea_status dec_gll(fields *f, nmea_gll *g)
{
    if (!need(f, 4))
        return NMEA_ETOOFEW;
    g->lat_deg = flatlon(f, 0, 1, true);
    g->lon_deg = flatlon(f, 2, 3, false);
    ftime(f, 4, &g->utc);
    g->valid = fchar(f, 5) == 'A';
    g->mode = fchar(f, 6);
    return NMEA_OK;
}

static nmea_status dec_mwv(fields *f, nmea_mwv *w)
{
    if (!need(f, 4))
        return NMEA_ETOOFEW;
    w->angle_deg = fangle(f, 0);
    char ref = fchar(f, 1);
    if (ref != 'R' && ref != 'T' && ref != 0)
        f->bad = true;
    w->relative = ref == 'R';
    w->unit = fchar(f, 3);
    w->speed_mps = speed_in(fnum(f, 2), w->unit, f);
    w->has_status = f->s->n_fields >= 5;
    w->valid = w->has_status ? fchar(f, 4) == 'A' : true;
    if (ref == 0 || isnan(w->angle_deg))
        w->valid = false;
    if (w->angle_deg == 360)
        w->angle_deg = 0;
    if (w->valid && isnan(w->speed_mps))
        return NMEA_EEMPTY;
    return NMEA_OK;
}

static nmea_status dec_mwd(fields *f, nmea_mwd *w)
{
    if (!need(f, 8))
        return NMEA_ETOOFEW;
    w->dir_true_deg = fangle(f, 0);
    w->dir_mag_deg = fangle(f, 2);
    double kn = fnum(f, 4), ms = fnum(f, 6);
    w->speed_mps = !isnan(ms) ? ms : kn * KNOT_MPS;
    return NMEA_OK;
}

static nmea_status dec_xdr(fields *f, nmea_xdr *x)
{
    if (!need(f, 4))
        return NMEA_ETOOFEW;
    for (size_t i = 0; i + 1 < f->s->n_fields && x->n < NMEA_XDR_MAX; i += 4) {
        nmea_xdr_item *it = &x->item[x->n];
        /* A malformed quadruple (seen in real feeds) gives NaN, not a rejected sentence. */
        fields one = {f->s, false};
        it->type = fchar(&one, i);
        it->value = fnum(&one, i + 1);
        it->unit = fchar(&one, i + 2);
        if (one.bad)
            it->value = ((double)NAN);
        size_t nl = flen(f, i + 3);
        if (nl >= sizeof it->name)
            nl = sizeof it->name - 1;
        memcpy(it->name, fptr(f, i + 3), nl);
        it->name[nl] = '\0';
        it->value_si = it->value;
        if (it->type == 'P' && it->unit == 'B')
            it->value_si = it->value * 1e5;
        if (it->type == 'C' && it->unit == 'K')
            it->value_si = it->value - 273.15;
        if (it->type == 'C' && it->unit == 'F')
            it->value_si = (it->value - 32) * 5.0 / 9.0;
        x->n++;
    }
    return NMEA_OK;
}

static nmea_status dec_mda(fields *f, nmea_mda *m)
{
    if (!need(f, 20))
        return NMEA_ETOOFEW;
    double inhg = fnum(f, 0), bar = fnum(f, 2);
    m->pressure_pa = !isnan(bar) ? bar * 1e5 : inhg * 3386.389;
    m->air_temp_c = fnum(f, 4);
    m->water_temp_c = fnum(f, 6);
    m->humidity_pct = fnum(f, 8);
    m->dew_point_c = fnum(f, 10);
    m->wind_dir_true_deg = fangle(f, 12);
    m->wind_dir_mag_deg = fangle(f, 14);
    double kn = fnum(f, 16), ms = fnum(f, 18);
    m->wind_speed_mps = !isnan(ms) ? ms : kn * KNOT_MPS;
    return NMEA_OK;
}

nmea_status nmea_decode(const char *line, size_t len, unsigned flags, nmea_msg *out)
{
    if (!out)
        return NMEA_EFRAME;
    memset(out, 0, sizeof *out);
    nmea_sentence s;
    nmea_status st = nmea_split(line, len, flags, &s);
    if (st != NMEA_OK)
        return st;
    memcpy(out->talker, s.talker, sizeof out->talker);
    memcpy(out->type, s.type, sizeof out->type);
    if (line[0] != '$' || s.talker[0] == 'P')
        return NMEA_OK;
    fields f = {&s, false};
    static const struct {
        const char *type;
        nmea_kind kind;
    } kinds[] = {{"RMC", NMEA_RMC}, {"GGA", NMEA_GGA}, {"VTG", NMEA_VTG}, {"GSA", NMEA_GSA},
                 {"ZDA", NMEA_ZDA}, {"GLL", NMEA_GLL}, {"MWV", NMEA_MWV}, {"MWD", NMEA_MWD},
                 {"XDR", NMEA_XDR}, {"MDA", NMEA_MDA}};
    nmea_kind kind = NMEA_UNKNOWN;
    for (size_t i = 0; i < sizeof kinds / sizeof *kinds; i++)
        if (strcmp(s.type, kinds[i].type) == 0)
            kind = kinds[i].kind;
    switch (kind) {
    case NMEA_RMC: st = dec_rmc(&f, &out->u.rmc); break;
    case NMEA_GGA: st = dec_gga(&f, &out->u.gga); break;
    case NMEA_VTG: st = dec_vtg(&f, &out->u.vtg); break;
    case NMEA_GSA: st = dec_gsa(&f, &out->u.gsa); break;
    case NMEA_ZDA: st = dec_zda(&f, &out->u.zda); break;
    case NMEA_GLL: st = dec_gll(&f, &out->u.gll); break;
    case NMEA_MWV: st = dec_mwv(&f, &out->u.mwv); break;
    case NMEA_MWD: st = dec_mwd(&f, &out->u.mwd); break;
    case NMEA_XDR: st = dec_xdr(&f, &out->u.xdr); break;
    case NMEA_MDA: st = dec_mda(&f, &out->u.mda); break;
    case NMEA_UNKNOWN: return NMEA_OK;
    }
    if (f.bad && (st == NMEA_OK || st == NMEA_EEMPTY)) /* a malformed field says more */
        st = NMEA_EFIELD;
    if (st != NMEA_OK) {
        memset(&out->u, 0, sizeof out->u);
        return st;
    }
    out->kind = kind;
    return NMEA_OK;
}

const char *nmea_strerror(nmea_status st)
{
    switch (st) {
    case NMEA_OK: return "ok";
    case NMEA_EFRAME: return "not an NMEA sentence";
    case NMEA_ECHECKSUM: return "checksum mismatch or missing";
    case NMEA_EFIELD: return "malformed field";
    case NMEA_ETOOFEW: return "too few fields";
    case NMEA_EEMPTY: return "a fix marked valid with empty fields";
    }
    return "unknown status";
}

void nmea_framer_init(nmea_framer *f)
{
    memset(f, 0, sizeof *f);
}

bool nmea_framer_push(nmea_framer *f, char c, const char **line, size_t *len)
{
    if (c == '\n') {
        bool was_over = f->overflow;
        size_t n = f->n;
        f->n = 0;
        f->overflow = false;
        if (was_over) {
            f->dropped++;
            return false;
        }
        if (n > 0 && f->buf[n - 1] == '\r')
            n--;
        f->buf[n] = '\0';
        *line = f->buf;
        *len = n;
        return true;
    }
    if (f->overflow)
        return false;
    if (f->n >= NMEA_MAX_LINE) {
        f->overflow = true;
        return false;
    }
    f->buf[f->n++] = c;
    return false;
}
