/* archive: is a file one of our SQLite archives? Checked before anything writes to it.
 *
 * Every command that opens an archive (ingest and evtelemd through store_open; sessions,
 * export, residual and report read-only) asks here first, so that another application's
 * database, a newer schema, a file that is not SQLite at all or a corrupt archive is refused
 * with a message naming the file, and the refused file is left byte for byte as it was (no
 * journal_mode, no migration, no -wal/-shm for a file in rollback mode).
 *
 * One thread; no state. err receives "PATH: what is wrong". */
#ifndef EVTELEM_ARCHIVE_H
#define EVTELEM_ARCHIVE_H

#include <stddef.h>

#include "embedded.h"

typedef struct sqlite3 sqlite3;

/* The schema/ files (*.sql) in order (pipeline/CMakeLists.txt): version N is the table's N-th
 * file. */
extern const struct embedded_file schema_files[];

/* The newest schema version this build knows (the number of schema files): the archive owns
 * the version; the store asks here before it migrates. */
int archive_schema_latest(void);

/* Before opening: path must be absent (a new archive; only when may_create), empty, or a
 * regular file with the SQLite header and a user_version this build knows. Reads the first
 * 100 bytes only. Returns 0, or -1 with err set. */
int archive_check_file(const char *path, int may_create, char *err, size_t len);

/* On an open handle, before any statement that writes: the tables are evtelem's (an empty
 * database is a new archive), the schema version is not newer than this build's, and
 * PRAGMA integrity_check passes over the scope:
 *   ARCHIVE_CHECK_ALL       the whole file (an ingest: what it writes into must be sound);
 *   ARCHIVE_CHECK_SESSIONS  the sessions table and its indexes (the daemon's start: a whole
 *                           check reads every page, 1.6 s for 265 MB here, minutes for a Pi's
 *                           multi-GB archive on an SD card, past systemd's start timeout);
 *   ARCHIVE_CHECK_READ      every table but the raw frames' (frame_blocks, frames): a reader's
 *                           (sessions, export, residual, report), whose cost then follows the
 *                           drives' rows, not a season of raw bus; each block of frames is
 *                           checked as it is read (its zstd checksum, its columns, its row's
 *                           count and times, the blocks' order: pipeline/frames.c).
 * Damage outside the scope shows as SQLITE_CORRUPT when a run reaches it. Returns 0, or -1
 * with err set. */
enum { ARCHIVE_CHECK_ALL = 0, ARCHIVE_CHECK_SESSIONS = 1, ARCHIVE_CHECK_READ = 2 };
int archive_check_db(sqlite3 *db, const char *path, int scope, char *err, size_t len);

/* "PATH: WHAT: SQLite's message", with " (the archive is damaged; restore it from a copy)"
 * when rc says so: a reader's error, said as the open checks say theirs. Returns -1. */
int archive_db_error(sqlite3 *db, const char *path, const char *what, int rc, char *err,
                     size_t len);

/* Opens an existing archive read-only after both checks. Returns 0 with *db set (the caller
 * closes it), or -1 with err set and *db NULL. */
int archive_open_ro(const char *path, sqlite3 **db, char *err, size_t len);

/* 1 when an SQLite result code (primary or extended) says the file is damaged
 * (SQLITE_CORRUPT, SQLITE_NOTADB). */
int archive_rc_corrupt(int rc);

#endif
