/* drive: a measured drive as one table for `residual`, `sim --route` and `fit`, read from
 *   - the drive table: a CSV whose header names columns of the archive's export vocabulary
 *     (`evtelem export --format csv` writes one; any subset may be present),
 *   - a session of the archive (every aligned channel, read directly: no detour through the
 *     comparison format, so the loop sees the wind, air and battery temperature shadow mode
 *     saw), or
 *   - the thesis's comparison file (ch. 5 section 3.2), as `--comparison` always read it.
 * Rows may be irregular: they are averaged into seconds (angles as vectors), a missing second
 * between rows at most DRIVE_BRIDGE_S apart is interpolated, a longer silence is a gap
 * (valid = 0: the model skips it and no fit counts it).
 *
 * The vocabulary (units by name; discharge positive):
 *   time      t_s | mono_ns | utc_s (the first of these present; non-decreasing)
 *   speed     speed_mps | speed_kmh | speed_mph
 *   road      elevation_m, lat, lon, heading_deg
 *   pack      pack_v, pack_a, power_kw, energy_kwh (a counter), soc_pct, battery_temp_c
 *   air       air_temp_c, pressure_kpa, wind_u_mps + wind_v_mps (east/north components of
 *             the wind's velocity, the archive's) | wind_mps + wind_dir_deg (where the wind
 *             blows from, clockwise from north)
 *   other     motor_rpm (informational), aux_kw (the accessories, measured on their own)
 *   climate   cabin_temp_c (the cabin's temperature), climate_on (nonzero: the climate system
 *             runs; a second's mean is its share on)
 * Empty cells and "nan" are not measured; a column that never changes (a logger's zeros) is
 * not measured either. Unknown columns are listed once in `ignored`. A column map (struct
 * drive_colmap) reads a logger's own names as the vocabulary's: "aux_kw = dcdc_lv_kw".
 *
 * Ownership: struct drive owns its arrays (drive_free); m points into them. */
#ifndef EVTELEM_DRIVE_H
#define EVTELEM_DRIVE_H

#include <stddef.h>
#include <stdint.h>

#include "loop.h"

#define DRIVE_BRIDGE_S 5.0 /* rows further apart than this leave a gap */

enum drive_ch {
    DRV_SPEED, DRV_ELEV, DRV_LAT, DRV_LON, DRV_HEADING, DRV_PACK_V, DRV_PACK_A, DRV_POWER,
    DRV_ENERGY, DRV_SOC, DRV_AIR_T, DRV_PRESSURE, DRV_WIND_U, DRV_WIND_V, DRV_WIND,
    DRV_WIND_DIR, DRV_BATT_T, DRV_RPM, DRV_AUX, DRV_CABIN_T, DRV_CLIMATE,
    DRV_GRADE, /* the archive's grade (shadow mode's road), not in the CSV vocabulary */
    DRV_COUNT
};

struct drive {
    char source[600];          /* the file, or "DB session N", for messages and JSON */
    size_t n;                  /* samples */
    double dt_s;               /* their step: 1 s (an archive session: its grid, 0.1 s) */
    double t0_s;               /* the first sample's time in the source's time base */
    double *ch[DRV_COUNT];     /* resampled channels (SI: speed m/s, power W...); NULL =
                                  not in the source or not measured */
    unsigned char *valid;      /* n: 1 = measured, 0 = in a gap */
    double gap_s;              /* seconds in gaps */
    char ignored[512];         /* unknown columns, comma-separated ("" = none) */
    char notes[512];           /* columns dropped as not measured, wind without a heading */
    /* the model's inputs, derived by drive_finish */
    double *power_w, *current_a, *soc, *elev, *wind_mps, *wind_angle_rad, *rho, *aux_w;
    struct ev_meas m;
};

/* A logger's own column names for the vocabulary's: each entry reads the header's column
 * theirs as the vocabulary's ours, its values times scale (what makes them ours' unit: 0.001
 * for a column in W where ours is in kW). */
#define DRIVE_COLMAP_MAX 32
struct drive_colmap {
    int n;
    struct drive_colmap_entry {
        char ours[32], theirs[64];
        double scale;
    } e[DRIVE_COLMAP_MAX];
};

/* Parses a column map's lines "ours = theirs [scale]" ("#" comments and blank lines
 * skipped), appending to map: ours a name of the vocabulary (the time columns too), theirs
 * a header name, scale a finite nonzero number (default 1). E.g.
 *     aux_kw = dcdc_lv_kw
 *     aux_kw = dcdc_lv_w 0.001
 *     battery_temp_c = batt_temp_min_c
 * Errors "name:line: why" (line counted from first_line): an unknown or repeated ours, a
 * theirs given twice, a bad scale, a syntax error. Returns 0 or -1. */
int drive_colmap_parse(struct drive_colmap *map, const char *text, size_t len, const char *name,
                       int first_line, char *err, size_t errlen);
/* The map of a file (--columns FILE). */
int drive_vocabulary_has(const char *name); /* a column name of the vocabulary */
int drive_colmap_read(struct drive_colmap *map, const char *path, char *err, size_t len);
/* The [columns] section of a profile file, when it has one (a preset name has none):
 * returns 0 (map->n entries, maybe none) or -1 with "file:line: why". */
int drive_colmap_profile(struct drive_colmap *map, const char *path, char *err, size_t len);

/* Reads a drive-table CSV, its header through map (NULL: the vocabulary's names only).
 * Returns 0, or -1 with "file:line: why" in err. */
int drive_read_file(struct drive *dr, const char *path, const struct drive_colmap *map,
                    char *err, size_t len);
int drive_parse(struct drive *dr, const char *text, size_t len, const char *name,
                const struct drive_colmap *map, char *err, size_t errlen);

/* The archive's sample columns and the channels they fill (value x scale is SI), as
 * drive_read_db (pipeline/export.h) reads them; the central archive (fleet/residual_pg.c)
 * has the same columns. */
struct drive_column {
    const char *col;
    int ch;                    /* enum drive_ch */
    double scale;
};
#define DRIVE_ARCHIVE_NCOLUMNS 17
extern const struct drive_column drive_archive_columns[DRIVE_ARCHIVE_NCOLUMNS];

/* Rows from a reader of the archive (pipeline/export.c's drive_read_db, a car's archive;
 * fleet/residual_pg.c, the central one): begin (present[c] != 0 for the channels the source has; bin_s the
 * step the rows are averaged into: the source's grid, or 1 s), push each row's time [s] and
 * values (SI, NAN = not measured in that row; times non-decreasing), end. drive_rows_end
 * frees w; with ok = 0 (the reader failed) or on its own failure it also frees dr and
 * returns -1 (err says why when the failure was the rows'). */
struct drive_rows;
struct drive_rows *drive_rows_begin(struct drive *dr, const char *source, double bin_s,
                                    const int present[DRV_COUNT]);
int drive_rows_push(struct drive_rows *w, double t_s, const double v[DRV_COUNT]);
int drive_rows_end(struct drive_rows *w, int ok, char *err, size_t len);

/* Reads the thesis's comparison file (8 columns, 1 Hz, discharge negative), exactly as
 * `residual --comparison` always has: constant SOC or current columns are not measured. */
int drive_read_comparison(struct drive *dr, const char *path, char *err, size_t len);

/* 1 if text (the start of a file) has a header naming a drive-table time and speed column:
 * how `sim --route` tells a drive table from a route file. */
int drive_is_table(const char *text, size_t len);

/* Derives the model's inputs (power from power_kw, else pack_v x pack_a, else the energy
 * counter's slope; current; SOC fraction; wind relative to the heading, the heading from the
 * track if not given; density from temperature and pressure) and fills m. Refuses (-1, err
 * says what is missing) a drive with no speed, under min_s seconds, or with nothing measured
 * to compare the model with (no power, current, energy or moving SOC). */
int drive_finish(struct drive *dr, double min_s, char *err, size_t len);

/* The drive's speed and elevation as a route for `sim --route` (1 Hz; the car stands in
 * gaps, the elevation held through them). Returns 0 or -1 (err). */
struct route_data;
int drive_to_route(const struct drive *dr, struct route_data *r, char *err, size_t len);

/* Reads path as a drive table when its header says so (drive_is_table), else as a route
 * file (route.h): what `sim --route` accepts. */
int drive_load_route(const char *path, struct route_data *r, char *err, size_t len);

void drive_free(struct drive *dr);

#endif
