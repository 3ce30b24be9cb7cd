/* exportfmt: a session's seconds as files people read: the thesis's comparison file (ch. 5
 * section 3.2), a GPX track, and the thesis's "Output Results" workbook (libxlsxwriter).
 *
 * The archive's reader (pipeline/export.c) feeds these one second at a time; nothing here
 * knows the archive. One thread; the writers own no FILE (the caller opens and closes it). */
#ifndef EVTELEM_EXPORTFMT_H
#define EVTELEM_EXPORTFMT_H

#include <stddef.h>
#include <stdio.h>

/* One second of a session: means of its aligned samples. NAN = not measured that second
 * (the reader holds speed at 0 and the elevation at its last value through gaps). */
struct export_second {
    long sec;          /* seconds since the session's start */
    double speed_mps, elev_m, pack_v, pack_a, power_kw, energy_kwh, soc_pct, lat, lon, utc_s;
};

/* The comparison file: 1 Hz, speed mph, elevation m, distance mi (integrated here), SOC %,
 * voltage V, current A, power kW, energy kWh, discharge negative (the thesis's Figure 5). */
struct exportfmt_cmp {
    FILE *f;           /* not owned */
    double dist_mi, prev_v;
    int first;
};
void exportfmt_cmp_begin(struct exportfmt_cmp *c, FILE *f, long long session, const char *source);
void exportfmt_cmp_row(struct exportfmt_cmp *c, const struct export_second *s);

/* GPX 1.1: one track, one point per second with a position (ele and time when known). */
void exportfmt_gpx_begin(FILE *f, long long session);
void exportfmt_gpx_point(FILE *f, const struct export_second *s);
void exportfmt_gpx_end(FILE *f);

/* The session's own facts for the workbook's results sheet; strings not owned. */
struct exportfmt_info {
    const char *vehicle, *source;
    double start_utc_s, duration_s; /* NAN = unknown */
    const char *summary;            /* the summary's JSON (a flat object of numbers) or NULL */
};

/* The workbook: begin (info NULL when the session's facts could not be read), a row per
 * second, end (writes the file; frees x in every case). begin returns NULL with err set. */
struct exportfmt_xlsx;
struct exportfmt_xlsx *exportfmt_xlsx_begin(const char *path, long long session,
                                            const struct exportfmt_info *info, char *err,
                                            size_t len);
void exportfmt_xlsx_row(struct exportfmt_xlsx *x, const struct export_second *s);
int exportfmt_xlsx_end(struct exportfmt_xlsx *x, char *err, size_t len);

#endif
