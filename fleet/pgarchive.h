/* pgarchive: the fleet's central archive in PostgreSQL, through libpq (schema/pg/, applied in
 * order under the table evtelem_schema_version, each file in its own transaction, compiled into
 * the binary like the SQLite schema).
 *
 * Every row has an identity (vehicle_id, session, seq) and every insert is idempotent (ON
 * CONFLICT DO NOTHING), so a message delivered twice, or a session pushed twice, is stored
 * once. Batches go through COPY into a temporary table and one INSERT ... SELECT per target
 * table, in one transaction: a batch is stored whole or not at all. The month partitions a
 * batch needs are made before its transaction (docs/fleet.md).
 *
 * One thread. Ownership: the archive owns its connection; strings passed in are borrowed for
 * the call. */
#ifndef EVTELEM_PGARCHIVE_H
#define EVTELEM_PGARCHIVE_H

#include <stddef.h>
#include <stdint.h>

#include "embedded.h"

/* The schema/pg/ files (*.sql) in order (fleet/CMakeLists.txt): version N is the table's
 * N-th file. */
extern const struct embedded_file schema_pg_files[];

struct pga;

/* Connects (conninfo: libpq's "host=... port=... dbname=..." or a postgresql:// URI) and
 * brings the schema up to date. Returns 0; -1 when the server cannot be reached (try again
 * later); -2 when it was reached but the archive cannot be used (a newer schema, a failed
 * migration, no permission). *out is NULL on failure, with a message in err. */
int pga_open(struct pga **out, const char *conninfo, char *err, size_t len);
/* For reading only (evtelem residual --pg): the session is read-only
 * (default_transaction_read_only), nothing is created or migrated, so a role with SELECT alone
 * may read. An archive of another schema version than this build's is refused. Returns as
 * pga_open. */
int pga_open_ro(struct pga **out, const char *conninfo, char *err, size_t len);
void pga_close(struct pga *a);

/* What makes conninfo unsafe across a network, said in warn (a sentence, or sentences): a
 * password in it (a command line is in the process list, for every user of the computer to
 * read: libpq's passfile=FILE or ~/.pgpass, mode 0600, keeps it out), and a server on another
 * computer reached without sslmode verify-full or verify-ca (libpq's default, prefer, falls back
 * to plain text and checks no certificate: a password or the data could be read or changed on
 * the way). Reads conninfo as libpq does, with PGHOST and PGSSLMODE for what it does not say.
 * Returns 1 with a warning, 0 when there is nothing to say, -1 when libpq cannot parse it
 * (its reason in warn). Example: "host=central.example dbname=fleet" gives 1 and "the server
 * central.example is reached with sslmode prefer: ...". */
int pga_conninfo_check(const char *conninfo, char *warn, size_t len);

/* 1 while the connection is up; after a failure pga_reconnect() tries again (0 on success). */
int pga_connected(const struct pga *a);
int pga_reconnect(struct pga *a, char *err, size_t len);

int pga_schema_version(const struct pga *a);
int pga_schema_latest(void);

/* The collector's messages. */
enum pga_kind { PGA_SNAPSHOT, PGA_EVENT, PGA_SUMMARY, PGA_REJECT };

struct pga_msg {
    enum pga_kind kind;
    const char *vehicle_id;    /* not for PGA_REJECT */
    int64_t session, seq;      /* seq unused for summaries */
    double ts_s;               /* UTC epoch seconds (or the car's monotonic seconds) */
    const char *name;          /* the event's name (event/<name>) */
    const char *payload;       /* JSON already checked (jsonscan) except for PGA_REJECT */
    size_t len;
    const char *topic;         /* the message's topic (a PGA_REJECT's must be set) */
    const char *reason;        /* PGA_REJECT: why it could not be stored */
};

struct pga_batch_result {
    long stored;               /* new rows (snapshots, events, summaries) */
    long duplicates;           /* messages whose identity was already stored */
    long rejected;             /* rows written to evtelem_rejected (incl. a batch's bad rows) */
};

/* Writes n messages in one transaction. Returns 0 when committed; -1 when the connection is
 * down (nothing stored: the caller keeps the messages unacknowledged) with the reason in err.
 * A message the server refuses (it should not happen after jsonscan) does not block the rest:
 * the batch is then written one message per transaction and the refused one goes to
 * evtelem_rejected with the server's message. */
int pga_write_batch(struct pga *a, const struct pga_msg *m, size_t n,
                    struct pga_batch_result *r, char *err, size_t len);

/* For evtelem push and the analyses: the raw handle (PGconn *), owned by the archive. */
void *pga_conn(struct pga *a);

/* Makes sure the month partition of table (evtelem_snapshots, evtelem_events,
 * evtelem_samples) that holds ts_s exists (cached). Returns 0, or -1 with a message in err. */
int pga_partition(struct pga *a, const char *table, double ts_s, char *err, size_t len);

/* Runs sql (no parameters, no rows wanted); 0, or -1 with the server's message in err. */
int pga_exec(struct pga *a, const char *sql, char *err, size_t len);

/* COPY text format: appends s[0..n) escaped (backslash, tab, newline, CR) to the growing
 * buffer *buf (length *used, capacity *cap). Returns 0, or -1 when out of memory. */
int pga_copy_text(char **buf, size_t *used, size_t *cap, const char *s, size_t n);

#endif
