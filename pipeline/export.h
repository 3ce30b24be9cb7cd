/* export: sessions read out of the archive: in another format (`evtelem export`; the formats
 * themselves are formats/exportfmt.c's), and as a drive for the loop (drive_read_db). */
#ifndef EVTELEM_EXPORT_H
#define EVTELEM_EXPORT_H

#include <stdint.h>
#include <stdio.h>

enum export_format {
    EXPORT_CSV,        /* every aligned sample with its model outputs, grid rate */
    EXPORT_COMPARISON, /* the thesis's comparison file (ch. 5 section 3.2), 1 Hz, discharge < 0 */
    EXPORT_GPX,        /* the track, 1 Hz */
};

/* 0 if the archive has the session, else -1 with the reason in err (checked before an output
 * file is created). */
int export_exists(const char *db_path, int64_t session, char *err, size_t len);

/* The profile spec a session ran with (profile, "" when unknown) and its overrides as
 * "section.key=value" lines (*sets_text malloc'd, NULL when none or an archive older than
 * schema 2). Returns 0, or -1 with a message in err. */
int export_session_profile(const char *db_path, int64_t session, char *profile, size_t plen,
                           char **sets_text, char *err, size_t len);

/* Writes session of the archive at db_path to f. Returns 0, or -1 with a message in err. */
int export_session(const char *db_path, int64_t session, enum export_format fmt, FILE *f,
                   char *err, size_t len);

/* The thesis's "Output Results" workbook (libxlsxwriter): a results sheet with the session and
 * its summary, a time-series sheet at 1 Hz. Returns 0, or -1 with a message in err. */
int export_xlsx(const char *db_path, int64_t session, const char *xlsx_path, char *err,
                size_t len);

/* A session's state (schema/003: open, complete, truncated, interrupted, deleting; "complete"
 * in an older archive) into state. Returns 0, or -1 if the archive or session is missing. */
int export_session_state(const char *db_path, int64_t session, char *state, size_t len);

/* The session's raw frames (blocks and rows of earlier builds; frames.h) as a candump -l log,
 * line for line as they were read: from_s and to_s in seconds since the session's start
 * (-HUGE_VAL, HUGE_VAL: all of it), keys (fb_key: id | FB_KEY_EXT | FB_KEY_ERR) or NULL for
 * every id. *written gets the lines written and *blocks the blocks decoded (either may be
 * NULL). Returns 0, or -1 with a message in err. */
int export_candump(const char *db_path, int64_t session, double from_s, double to_s,
                   const uint32_t *keys, size_t n_keys, FILE *f, long *written, long *blocks,
                   char *err, size_t len);

/* Warns on stderr ("PROG: warning: session N is interrupted: ...") unless it is complete. */
void export_warn_state(const char *prog, const char *db_path, int64_t session);

/* Reads a session of the archive as a drive (formats/drive.h) on its own grid (the rows shadow
 * mode ran on, 10 Hz by default), every aligned channel and the archive's grade. Returns 0, or
 * -1 with err set ("DB: no session N in the archive", ...). */
struct drive;
int drive_read_db(struct drive *dr, const char *db_path, int64_t session, char *err,
                  size_t len);

/* The same for the session's rows from from_mono_ns on (INT64_MIN: all): the daemon's live
 * analysis reads only its window, through the (session, mono_ns) key. own: the caller writes
 * this archive and checked it when it opened it (evtelemd), so it is opened without the
 * whole-file check archive_open_ro makes (which reads every page: 1 s for 300 MB, minutes for
 * a Pi's multi-GB archive, every 300 s in the daemon's one loop). */
int drive_read_db_from(struct drive *dr, const char *db_path, int64_t session,
                       int64_t from_mono_ns, int own, char *err, size_t len);

#endif
