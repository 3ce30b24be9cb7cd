/* test_outbox: the archive's MQTT outbox as the publisher uses it: the row count the store
 * keeps without a query agrees with count(*) through adds, acknowledgements, trims and a
 * reopen; a trim drops QoS 0 rows first, then the oldest; fetch resumes after an id; and a
 * failure (another connection holding the write lock) is returned with its message, never
 * hidden as "nothing to do". */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>
#include <sqlite3.h>

#include "store.h"

static char dir[64], path[128];

static int setup(void **state)
{
    (void)state;
    snprintf(dir, sizeof(dir), "/tmp/evtelem-outbox-XXXXXX");
    if (!mkdtemp(dir))
        return -1;
    snprintf(path, sizeof(path), "%s/a.db", dir);
    return 0;
}

static int teardown(void **state)
{
    char cmd[128];
    (void)state;
    snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
    return system(cmd) == 0 ? 0 : -1;
}

static struct store *open_store(void)
{
    struct store *st;
    struct store_opts o = {path, 0, 0, 0};
    char err[512];
    if (store_open(&st, &o, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    return st;
}

/* count(*) through SQLite itself, on the store's own handle */
static int64_t rows(struct store *st, const char *where)
{
    sqlite3_stmt *s;
    char sql[160];
    int64_t n = -1;
    snprintf(sql, sizeof(sql), "SELECT count(*) FROM outbox %s", where);
    assert_int_equal(sqlite3_prepare_v2(store_db(st), sql, -1, &s, NULL), SQLITE_OK);
    if (sqlite3_step(s) == SQLITE_ROW)
        n = sqlite3_column_int64(s, 0);
    sqlite3_finalize(s);
    return n;
}

struct seen {
    int64_t id[64];
    char topic[64][32];
    int n;
};

static void collect(void *ctx, const struct store_outbox_row *r)
{
    struct seen *s = ctx;
    s->id[s->n] = r->id;
    snprintf(s->topic[s->n], sizeof(s->topic[0]), "%s", r->topic);
    s->n++;
}

static void add(struct store *st, const char *topic, int qos)
{
    assert_int_equal(store_outbox_add(st, topic, "{}", qos, 0), 0);
}

static void count_fetch_trim(void **state)
{
    struct store *st = open_store();
    struct seen s = {0};
    int64_t ack[3];
    (void)state;

    assert_int_equal(store_outbox_count(st), 0);
    assert_int_equal(store_outbox_last_id(st), 0);
    for (int i = 0; i < 10; i++) /* rows 1..10: QoS 1, except 3, 6 and 9 */
        add(st, "t", i % 3 == 2 ? 0 : 1);
    assert_int_equal(store_outbox_count(st), 0); /* queued, not committed yet */
    assert_int_equal(store_flush(st), 0);
    assert_int_equal(store_outbox_count(st), 10);
    assert_int_equal(store_outbox_last_id(st), 10);
    assert_int_equal(rows(st, ""), 10);

    assert_int_equal(store_outbox_fetch(st, 4, 3, collect, &s), 3);
    assert_int_equal(s.id[0], 5);
    assert_int_equal(s.id[2], 7);

    ack[0] = 1, ack[1] = 2, ack[2] = 99; /* 99 is not there: nothing to delete, no error */
    assert_int_equal(store_outbox_delete(st, ack, 3), 0);
    assert_int_equal(store_outbox_count(st), 8);
    assert_int_equal(rows(st, ""), 8);

    /* 8 rows (3..10), keep 5: the three QoS 0 rows (3, 6, 9) go first */
    assert_int_equal(store_outbox_trim(st, 5), 3);
    assert_int_equal(rows(st, "WHERE qos = 0"), 0);
    assert_int_equal(store_outbox_count(st), 5);
    /* keep 3: then the oldest, 4 and 5 */
    assert_int_equal(store_outbox_trim(st, 3), 2);
    assert_int_equal(rows(st, "WHERE id IN (7, 8, 10)"), 3);
    assert_int_equal(store_outbox_trim(st, 3), 0);
    store_close(st);

    /* reopened: counted again, and ids go on (AUTOINCREMENT: the publisher resumes after one) */
    st = open_store();
    assert_int_equal(store_outbox_count(st), 3);
    assert_int_equal(store_outbox_last_id(st), 10);
    add(st, "u", 1);
    assert_int_equal(store_flush(st), 0);
    assert_int_equal(store_outbox_last_id(st), 11);
    assert_int_equal(store_outbox_count(st), 4);
    store_close(st);
}

/* Another connection holds the write lock (a tool with a transaction open): delete and trim
 * fail after the busy timeout, say why, and change nothing. */
static void errors_are_returned(void **state)
{
    struct store *st = open_store();
    sqlite3 *other;
    int64_t ack[1] = {1};
    (void)state;

    for (int i = 0; i < 4; i++)
        add(st, "t", 1);
    assert_int_equal(store_flush(st), 0);
    assert_int_equal(sqlite3_open(path, &other), SQLITE_OK);
    assert_int_equal(sqlite3_exec(other, "BEGIN IMMEDIATE", NULL, NULL, NULL), SQLITE_OK);

    assert_int_equal(store_outbox_delete(st, ack, 1), -1);
    assert_non_null(strstr(store_error(st), "locked"));
    assert_int_equal(store_outbox_count(st), 4);
    assert_int_equal(store_outbox_trim(st, 2), -1); /* was: 0, "nothing dropped" */
    assert_non_null(strstr(store_error(st), "trimming the outbox"));
    assert_int_equal(store_outbox_count(st), 4);

    assert_int_equal(sqlite3_exec(other, "ROLLBACK", NULL, NULL, NULL), SQLITE_OK);
    sqlite3_close(other);
    assert_int_equal(store_outbox_delete(st, ack, 1), 0);
    assert_int_equal(store_outbox_trim(st, 2), 1);
    assert_int_equal(rows(st, ""), 2);
    store_close(st);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(count_fetch_trim, setup, teardown),
        cmocka_unit_test_setup_teardown(errors_are_returned, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
