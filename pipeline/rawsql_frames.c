/* rawsql_frames.c: frames.c as the SQL extension (rawsql.c) builds it: every file of an
 * extension must make its SQLite calls through the loading process's API table, which
 * sqlite3ext.h's macros do when it comes first. */
#include <sqlite3ext.h>
SQLITE_EXTENSION_INIT3

#include "frames.c" /* NOLINT(bugprone-suspicious-include): the same code, built again */
