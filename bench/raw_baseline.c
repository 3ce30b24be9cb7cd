/* raw_baseline: the storage floor for `evtelem ingest --raw`: the same can.log parsed with the
 * same parser (decoders/candump.c) and inserted into the same frames table (the archive's own
 * schema/ files, so the same index) with one prepared statement in transactions of 1000 rows,
 * WAL and synchronous=NORMAL as the archive runs. Nothing else: no decoding, no alignment.
 * Usage: raw_baseline CAN_LOG DB SCHEMA_SQL... (the schema files in order). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <sqlite3.h>

#include "candump.h"

static int run(sqlite3 *db, const char *sql)
{
    char *msg = NULL;
    if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) {
        fprintf(stderr, "raw_baseline: %s\n", msg ? msg : "?");
        sqlite3_free(msg);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static char line[4096];
    sqlite3_stmt *ins;
    FILE *f;
    sqlite3 *db = NULL;
    long n = 0, bad = 0;
    int rc;

    if (argc < 4) {
        fputs("usage: raw_baseline CAN_LOG DB SCHEMA_SQL...\n", stderr);
        return 2;
    }
    if (!(f = fopen(argv[1], "r")))
        return 1;
    if (sqlite3_open(argv[2], &db) != SQLITE_OK)
        goto fail;
    if (run(db, "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL") != 0)
        goto fail;
    for (int i = 3; i < argc; i++) {
        FILE *s = fopen(argv[i], "r");
        char *sql;
        long len;
        if (!s || fseek(s, 0, SEEK_END) != 0 || (len = ftell(s)) < 0 || fseek(s, 0, SEEK_SET) != 0 ||
            !(sql = calloc(1, (size_t)len + 1)) || fread(sql, 1, (size_t)len, s) != (size_t)len) {
            fprintf(stderr, "raw_baseline: %s: cannot read\n", argv[i]);
            if (s)
                fclose(s);
            goto fail;
        }
        fclose(s);
        rc = run(db, sql);
        free(sql);
        if (rc != 0)
            goto fail;
    }
    if (run(db, "INSERT INTO sessions (id, vehicle, source, start_mono_ns) VALUES (1, 'b', 'b', 0)") != 0 ||
        sqlite3_prepare_v2(db, "INSERT INTO frames VALUES (?,?,?,?,?,?)", -1, &ins, NULL) != SQLITE_OK)
        goto fail;
    run(db, "BEGIN");
    while (fgets(line, sizeof(line), f)) {
        cd_line l;
        const cd_frame *fr = &l.frame;
        if (cd_parse_line(line, strlen(line), &l) != CD_OK) {
            bad++;
            continue;
        }
        sqlite3_bind_int64(ins, 1, 1);
        sqlite3_bind_int64(ins, 2, cd_time_ns(&l));
        sqlite3_bind_text(ins, 3, l.iface, -1, SQLITE_STATIC);
        sqlite3_bind_int64(ins, 4, fr->id | (fr->extended ? 0x80000000u : 0));
        sqlite3_bind_int64(ins, 5, (fr->rtr ? 1 : 0) | (fr->fd ? 2 : 0) | (fr->error ? 4 : 0) |
                                       (fr->fd_flags << 4));
        sqlite3_bind_blob(ins, 6, fr->data, fr->len, SQLITE_STATIC);
        if (sqlite3_step(ins) != SQLITE_DONE) {
            fprintf(stderr, "raw_baseline: %s\n", sqlite3_errmsg(db));
            sqlite3_finalize(ins);
            goto fail;
        }
        sqlite3_reset(ins);
        if (++n % 1000 == 0 && (run(db, "COMMIT") != 0 || run(db, "BEGIN") != 0)) {
            sqlite3_finalize(ins);
            goto fail;
        }
    }
    run(db, "COMMIT");
    sqlite3_finalize(ins);
    sqlite3_close(db);
    fclose(f);
    printf("%ld frames stored, %ld lines skipped\n", n, bad);
    return 0;
fail: /* (sqlite3_close takes a NULL or a handle sqlite3_open failed on) */
    sqlite3_close(db);
    fclose(f);
    return 1;
}
