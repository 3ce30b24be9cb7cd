/* test_seq: the messages' seq through a restart within a session. A pipeline publishes into
 * the archive's outbox (no broker: the rows stay there), stops without closing its session
 * (a crash), and a second pipeline adopts the session and goes on. Hand count: 30 s at 10 Hz
 * is 300 rows, a snapshot a second is 30 snapshots (seq 0..29), then one event (30); the second
 * run's 20 s add 20 snapshots (31..50), one event (51) and the summary (52). */
#include <math.h>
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

#include "pipeline.h"
#include "profile.h"
#include "publish.h"
#include "store.h"

static struct ev_vehicle veh;

/* t0..t0+dur s of a car driving at 5 m/s with the controller talking, grid 10 Hz */
static void drive(struct pipeline *p, double t0, double dur)
{
    for (double t = t0; t <= t0 + dur + 1e-9; t += 0.05) {
        pipeline_push(p, PIPE_SPEED, t, 5.0);
        pipeline_push(p, PIPE_PACK_V, t, 120.0);
        pipeline_push(p, PIPE_PACK_A, t, 30.0);
    }
}

static struct pipeline *start(struct store *st, struct publisher *pub, double t0, int64_t session)
{
    struct pipeline_opts o = {0};
    char err[256];
    struct pipeline *p;
    o.veh = &veh;
    o.source = "test";
    o.grid_hz = 10.0;
    o.t_start_s = t0;
    o.st = st;
    o.pub = pub;
    o.session = session;
    p = pipeline_create(&o, err, sizeof(err));
    if (!p)
        print_error("pipeline_create: %s\n", err);
    assert_non_null(p);
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        if (ch != PIPE_SPEED && ch != PIPE_PACK_V && ch != PIPE_PACK_A)
            pipeline_end_channel(p, (enum pipe_ch)ch);
    return p;
}

static void seq_survives_a_restart(void **state)
{
    char path[] = "/tmp/evtelem-test-seq-XXXXXX", err[256], db[64];
    struct store_opts so = {0};
    struct publish_opts po = {0};
    struct store *st;
    struct publisher *pub;
    struct pipeline *p;
    int64_t session;
    sqlite3 *q;
    sqlite3_stmt *s;
    int fd = mkstemp(path), n = 0, want_last = 52;
    long seq[64];
    char kind[64];

    (void)state;
    assert_true(fd >= 0);
    close(fd);
    snprintf(db, sizeof(db), "%s", path);
    so.path = db;
    assert_int_equal(store_open(&st, &so, err, sizeof(err)), 0);
    po.host = "127.0.0.1";
    po.port = 1; /* nobody listens: every QoS 1 message stays in the outbox */
    po.vehicle_id = "t";
    assert_int_equal(publish_create(&pub, st, &po, err, sizeof(err)), 0);

    p = start(st, pub, 1000.0, 0);
    drive(p, 1000.0, 29.95);
    pipeline_run(p, 1029.95, HUGE_VAL);
    pipeline_event(p, 1029.95, NAN, "test_event", "{\"n\": 1}");
    session = pipeline_session(p);
    store_flush(st);
    pipeline_destroy(p); /* no pipeline_finish: the session stays open, as after a crash */

    p = start(st, pub, 1100.0, session);
    drive(p, 1100.0, 19.95);
    pipeline_run(p, 1119.95, HUGE_VAL);
    pipeline_event(p, 1119.95, NAN, "test_event", NULL);
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_flush(st);

    /* the outbox, in the order published: topic kinds and their seq */
    assert_int_equal(sqlite3_open(db, &q), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(q, "SELECT topic, payload FROM outbox WHERE topic NOT LIKE "
                                           "'session/current' ORDER BY id", -1, &s, NULL), SQLITE_OK);
    while (sqlite3_step(s) == SQLITE_ROW && n < 64) {
        const char *t = (const char *)sqlite3_column_text(s, 0);
        const char *js = (const char *)sqlite3_column_text(s, 1), *k = strstr(js, "\"seq\": ");
        assert_non_null(k);
        kind[n] = strstr(t, "/summary") ? 'u' : t[0];
        seq[n++] = strtol(k + 7, NULL, 10);
        if (t[0] == 'e') /* an event: its detail kept after the identity */
            assert_non_null(strstr(js, "\"session\": "));
    }
    sqlite3_finalize(s);
    sqlite3_close(q);
    assert_int_equal(n, want_last + 1);
    for (int i = 0; i < n; i++) {
        if (seq[i] != i)
            print_error("message %d (%c): seq %ld\n", i, kind[i], seq[i]);
        assert_int_equal(seq[i], i);
    }
    assert_int_equal(kind[29], 's');
    assert_int_equal(kind[30], 'e');
    assert_int_equal(kind[31], 's');
    assert_int_equal(kind[51], 'e');
    assert_int_equal(kind[52], 'u'); /* session/<id>/summary, the last */
    publish_destroy(pub, 0);
    store_close(st);
    unlink(db);
    snprintf(err, sizeof(err), "%s-wal", db);
    unlink(err);
    snprintf(err, sizeof(err), "%s-shm", db);
    unlink(err);
}

int main(void)
{
    char err[256];
    const struct CMUnitTest tests[] = {cmocka_unit_test(seq_survives_a_restart)};
    if (profile_load(&veh, "vw-beetle", NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    return cmocka_run_group_tests(tests, NULL, NULL);
}
