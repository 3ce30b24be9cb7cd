/* exportfmt: the comparison file, GPX and the Output Results workbook (see exportfmt.h). */
#include "exportfmt.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <xlsxwriter.h>

#include "civil.h"
#include "units.h"

static double or0(double x)
{
    return isfinite(x) ? x : 0.0;
}

void exportfmt_cmp_begin(struct exportfmt_cmp *c, FILE *f, long long session, const char *source)
{
    c->f = f;
    c->dist_mi = 0.0;
    c->prev_v = 0.0;
    c->first = 1;
    fprintf(f, "# evtelem export: session %lld of %s, 1 Hz (the thesis's comparison format, "
               "ch. 5 section 3.2)\nspeed_mph\televation_m\tdistance_mi\tsoc_pct\tvoltage_v\t"
               "current_a\tpower_kw\tenergy_kwh\n",
            session, source);
}

void exportfmt_cmp_row(struct exportfmt_cmp *c, const struct export_second *s)
{
    if (!c->first)
        c->dist_mi += 0.5 * (s->speed_mps + c->prev_v) / EV_MI_TO_M;
    c->first = 0;
    c->prev_v = s->speed_mps;
    /* the thesis's Figure 5: discharge current and power negative */
    fprintf(c->f, "%.3f\t%.1f\t%.4f\t%.2f\t%.2f\t%.2f\t%.3f\t%.4f\n", s->speed_mps / EV_MPH_TO_MPS,
            or0(s->elev_m), c->dist_mi, or0(s->soc_pct), or0(s->pack_v), -or0(s->pack_a),
            -or0(s->power_kw), or0(s->energy_kwh));
}

void exportfmt_gpx_begin(FILE *f, long long session)
{
    fprintf(f, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<gpx version=\"1.1\" "
               "creator=\"evtelem\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n<trk><name>"
               "session %lld</name><trkseg>\n",
            session);
}

void exportfmt_gpx_point(FILE *f, const struct export_second *s)
{
    if (!isfinite(s->lat) || !isfinite(s->lon))
        return;
    fprintf(f, "<trkpt lat=\"%.7f\" lon=\"%.7f\">", s->lat, s->lon);
    if (isfinite(s->elev_m))
        fprintf(f, "<ele>%.1f</ele>", s->elev_m);
    if (isfinite(s->utc_s)) {
        long long t = llround(s->utc_s); /* the second's first fix, to the nearest second */
        long long rem = t % 86400;
        int64_t y;
        unsigned m, d;
        civil_from_days(t / 86400, &y, &m, &d);
        fprintf(f, "<time>%04lld-%02u-%02uT%02lld:%02lld:%02lldZ</time>", (long long)y, m, d,
                rem / 3600, rem / 60 % 60, rem % 60);
    }
    fputs("</trkpt>\n", f);
}

void exportfmt_gpx_end(FILE *f)
{
    fputs("</trkseg></trk>\n</gpx>\n", f);
}

struct exportfmt_xlsx {
    const char *path;  /* the caller's, for messages */
    lxw_workbook *wb;
    lxw_worksheet *ws; /* the time series */
    lxw_row_t row;
    double dist_mi, prev_v;
};

/* The results sheet: the session, its facts and one row per number of its summary. */
static void results_sheet(lxw_worksheet *res, lxw_format *bold, long long session,
                          const struct exportfmt_info *info)
{
    worksheet_write_string(res, 0, 0, "Session", bold);
    worksheet_write_number(res, 0, 1, (double)session, NULL);
    if (info) {
        lxw_row_t r = 5;
        worksheet_write_string(res, 1, 0, "Vehicle", bold);
        worksheet_write_string(res, 1, 1, info->vehicle, NULL);
        worksheet_write_string(res, 2, 0, "Source", bold);
        worksheet_write_string(res, 2, 1, info->source, NULL);
        worksheet_write_string(res, 3, 0, "Start [UTC epoch s]", bold);
        if (!isnan(info->start_utc_s))
            worksheet_write_number(res, 3, 1, info->start_utc_s, NULL);
        worksheet_write_string(res, 4, 0, "Duration [s]", bold);
        if (!isnan(info->duration_s))
            worksheet_write_number(res, 4, 1, info->duration_s, NULL);
        /* the summary is a flat JSON object of numbers: one row per key */
        for (const char *p = info->summary; p && (p = strchr(p, '"'));) {
            const char *e = strchr(p + 1, '"');
            char key[64];
            double x;
            if (!e || (size_t)(e - p - 1) >= sizeof(key))
                break;
            memcpy(key, p + 1, (size_t)(e - p - 1));
            key[e - p - 1] = '\0';
            if (sscanf(e + 1, " : %lf", &x) == 1) {
                worksheet_write_string(res, r, 0, key, bold);
                worksheet_write_number(res, r, 1, x, NULL);
                r++;
            }
            p = e + 1;
        }
    }
    worksheet_set_column(res, 0, 0, 24, NULL);
}

struct exportfmt_xlsx *exportfmt_xlsx_begin(const char *path, long long session,
                                            const struct exportfmt_info *info, char *err,
                                            size_t len)
{
    static const char *heads[] = {"time [s]", "speed [mph]", "elevation [m]", "distance [mi]",
                                  "SOC [%]", "voltage [V]", "current [A]", "power [kW]",
                                  "energy [kWh]", "latitude", "longitude"};
    struct exportfmt_xlsx *x = calloc(1, sizeof(*x));
    lxw_worksheet *res;
    lxw_format *bold;

    if (!x) {
        snprintf(err, len, "%s: out of memory", path);
        return NULL;
    }
    x->wb = workbook_new(path);
    if (!x->wb) {
        snprintf(err, len, "%s: cannot create the workbook", path);
        free(x);
        return NULL;
    }
    bold = workbook_add_format(x->wb);
    format_set_bold(bold);
    res = workbook_add_worksheet(x->wb, "Results");
    x->ws = workbook_add_worksheet(x->wb, "Time series");
    results_sheet(res, bold, session, info);
    for (lxw_col_t k = 0; k < sizeof(heads) / sizeof(heads[0]); k++) // NOLINT(bugprone-too-small-loop-variable): 11
        worksheet_write_string(x->ws, 0, k, heads[k], bold);
    x->row = 1;
    x->path = path;
    return x;
}

void exportfmt_xlsx_row(struct exportfmt_xlsx *x, const struct export_second *s)
{
    const double v[] = {(double)s->sec, s->speed_mps / EV_MPH_TO_MPS, s->elev_m, 0.0, s->soc_pct,
                        s->pack_v, s->pack_a, s->power_kw, s->energy_kwh, s->lat, s->lon};
    if (x->row > 1)
        x->dist_mi += 0.5 * (s->speed_mps + x->prev_v) / EV_MI_TO_M;
    x->prev_v = s->speed_mps;
    for (lxw_col_t k = 0; k < sizeof(v) / sizeof(v[0]); k++) { // NOLINT(bugprone-too-small-loop-variable): 11
        double d = k == 3 ? x->dist_mi : v[k];
        if (isfinite(d))
            worksheet_write_number(x->ws, x->row, k, d, NULL);
    }
    x->row++;
}

int exportfmt_xlsx_end(struct exportfmt_xlsx *x, char *err, size_t len)
{
    int rc = workbook_close(x->wb) == LXW_NO_ERROR ? 0 : -1;
    if (rc != 0)
        snprintf(err, len, "%s: writing the workbook failed", x->path);
    free(x);
    return rc;
}
