/* check_sql: one value from an archive, read through a connection of the test's own (read-only),
 * for the unit tests that check what the store wrote. Include after <cmocka.h>. */
#ifndef EVTELEM_TEST_CHECK_SQL_H
#define EVTELEM_TEST_CHECK_SQL_H

#include <stdint.h>
#include <stdio.h>

#include <sqlite3.h>

/* The first column of the first row of sql on the file at path, or -1 without a row (or when
 * sql does not prepare). Fails the test when the file cannot be opened. */
static inline int64_t check_sql_int(const char *path, const char *sql)
{
    sqlite3 *db;
    sqlite3_stmt *s;
    int64_t v = -1;
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    if (sqlite3_prepare_v2(db, sql, -1, &s, NULL) == SQLITE_OK) {
        if (sqlite3_step(s) == SQLITE_ROW)
            v = sqlite3_column_int64(s, 0);
        sqlite3_finalize(s);
    }
    sqlite3_close(db);
    return v;
}

/* The first column of the first row of sql as text into out ("(null)" for NULL, "" without a
 * row). Fails the test when the file cannot be opened. */
static inline void check_sql_text(const char *path, const char *sql, char *out, size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *s;
    out[0] = '\0';
    assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    if (sqlite3_prepare_v2(db, sql, -1, &s, NULL) == SQLITE_OK) {
        if (sqlite3_step(s) == SQLITE_ROW)
            snprintf(out, len, "%s", sqlite3_column_type(s, 0) == SQLITE_NULL
                                         ? "(null)"
                                         : (const char *)sqlite3_column_text(s, 0));
        sqlite3_finalize(s);
    }
    sqlite3_close(db);
}

#endif
