/* test_live_grid: the pipeline fed as evtelemd's loop feeds it (each sample handed over when it
 * arrives, the watermark the time of the wakeup, a tick 50 ms after every grid point) gives the
 * rows an offline ingest of the same samples gives. The drive, by hand: a GPS at 5 Hz whose
 * fixes fall 0.07 s after a grid point (speed 3 + 0.25 t m/s: a constant acceleration), the
 * controller at 10 Hz 0.03 s after it (pack 120 + 0.1 t V, 40 + 0.5 t A), on a 10 Hz grid, for
 * 60 s, the GPS silent from 40 s to 45 s. Every other grid point lies between two fixes: there
 * the speed is the line itself (linear interpolation is exact on a line), not the older fix
 * held (a staircase, which made the model's acceleration alternate between 0 and double and
 * biased a live session's model energy by up to 4 %).
 * Latency by hand: a row waits for the GPS fix after it, at most 0.17 s later (fixes at .07,
 * .27, ...: the row at .1 waits for .27), plus its delivery (12 ms here): 0.182 s; while the
 * GPS is silent a row goes out at its tick, 0.05 s after its time (a fixed 1.5 s wait would
 * hold it that long). */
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

#include "check.h"

#include "pipeline.h"
#include "profile.h"
#include "store.h"

#define T0 1000.0
#define DUR 60.0
#define GPS_PHASE 0.07
#define CAN_PHASE 0.03
#define GPS_DELIVERY 0.012 /* gpsd and the loop */
#define CAN_DELIVERY 0.004
#define OUT_FROM 40.0      /* the GPS silent from T0 + 40 s */
#define OUT_TO 45.0
#define MAX_WAIT 1.5       /* evtelemd's default [daemon] max_wait_ms, in s */
#define NROWS 700

static struct ev_vehicle veh;
static char dir[] = "/tmp/evtelem-test-live-grid-XXXXXX";

static double speed(double t) { return 3.0 + 0.25 * (t - T0); }
static double pack_v(double t) { return 120.0 + 0.1 * (t - T0); }
static double pack_a(double t) { return 40.0 + 0.5 * (t - T0); }

/* The samples in time order per channel: 0 speed, 1 pack voltage, 2 pack current. */
struct sample {
    double t, arrive;
    enum pipe_ch ch;
    double v;
};
static struct sample smp[2000];
static int n_smp;

static int by_arrival(const void *a, const void *b)
{
    const struct sample *x = a, *y = b;
    return (x->arrive > y->arrive) - (x->arrive < y->arrive);
}

static void make_drive(void)
{
    n_smp = 0;
    for (int k = 0; GPS_PHASE + 0.2 * k <= DUR; k++) {
        double t = T0 + GPS_PHASE + 0.2 * k;
        if (t - T0 > OUT_FROM && t - T0 < OUT_TO)
            continue;
        smp[n_smp++] = (struct sample){t, t + GPS_DELIVERY, PIPE_SPEED, speed(t)};
    }
    for (int k = 0; CAN_PHASE + 0.1 * k <= DUR; k++) {
        double t = T0 + CAN_PHASE + 0.1 * k;
        smp[n_smp++] = (struct sample){t, t + CAN_DELIVERY, PIPE_PACK_V, pack_v(t)};
        smp[n_smp++] = (struct sample){t, t + CAN_DELIVERY, PIPE_PACK_A, pack_a(t)};
    }
    qsort(smp, (size_t)n_smp, sizeof(smp[0]), by_arrival); /* also in time order per channel */
}

static struct pipeline *start(struct store **st, const char *name, double max_wait_s)
{
    struct store_opts so = {0};
    struct pipeline_opts o = {0};
    char path[128], err[256];
    struct pipeline *p;

    snprintf(path, sizeof(path), "%s/%s.db", dir, name);
    so.path = path;
    assert_int_equal(store_open(st, &so, err, sizeof(err)), 0);
    o.veh = &veh;
    o.source = "test";
    o.grid_hz = 10.0;
    o.t_start_s = T0;
    o.st = *st;
    o.max_wait_s = max_wait_s;
    p = pipeline_create(&o, err, sizeof(err));
    if (!p)
        print_error("pipeline_create: %s\n", err);
    assert_non_null(p);
    return p;
}

/* As `evtelem ingest`: a second of samples at a time, channels ended when exhausted. */
static void run_offline(void)
{
    struct store *st;
    struct pipeline *p = start(&st, "offline", 0.0);
    int i = 0;
    for (double target = T0; target <= T0 + DUR + 20.0; target += 1.0) {
        for (; i < n_smp && smp[i].t <= target; i++)
            pipeline_push(p, smp[i].ch, smp[i].t, smp[i].v);
        for (int ch = 0; ch < PIPE_COUNT; ch++)
            if (i == n_smp || (ch != PIPE_SPEED && ch != PIPE_PACK_V && ch != PIPE_PACK_A))
                pipeline_end_channel(p, (enum pipe_ch)ch);
        pipeline_run(p, target >= T0 + DUR ? HUGE_VAL : target, T0 + DUR);
    }
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);
}

/* As evtelemd: each sample at its arrival, a tick 0.05 s after every grid point; the latency
 * of each row is the wakeup that decided it minus its time. */
static void run_live(double max_wait_s, double *latency)
{
    struct store *st;
    struct pipeline *p = start(&st, "live", max_wait_s);
    double tick = T0 + 0.05;
    int i = 0;
    long done = 0;
    for (int ch = 0; ch < PIPE_COUNT; ch++)
        if (ch != PIPE_SPEED && ch != PIPE_PACK_V && ch != PIPE_PACK_A)
            pipeline_channel_absent(p, (enum pipe_ch)ch, 1); /* no source for it */
    while (tick < T0 + DUR) {
        double now;
        if (i < n_smp && smp[i].arrive < tick) {
            now = smp[i].arrive;
            pipeline_push(p, smp[i].ch, smp[i].t, smp[i].v);
            i++;
        } else {
            now = tick;
            tick += 0.1;
        }
        pipeline_run(p, now, HUGE_VAL);
        for (; done < pipeline_steps(p); done++)
            if (done < NROWS)
                latency[done] = now - (T0 + 0.1 * (double)done);
    }
    assert_int_equal(pipeline_finish(p), 0);
    pipeline_destroy(p);
    store_close(st);
}

struct rowv {
    double speed, power, model_power;
    int have;
};

static void read_rows(const char *name, struct rowv *r)
{
    char path[128];
    sqlite3 *q;
    sqlite3_stmt *s;
    snprintf(path, sizeof(path), "%s/%s.db", dir, name);
    memset(r, 0, sizeof(*r) * NROWS);
    assert_int_equal(sqlite3_open(path, &q), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(q, "SELECT s.mono_ns, s.speed_mps, s.power_kw, m.power_kw "
                                           "FROM samples s JOIN model m USING (session, mono_ns)",
                                        -1, &s, NULL), SQLITE_OK);
    while (sqlite3_step(s) == SQLITE_ROW) {
        long k = lround(((double)sqlite3_column_int64(s, 0) / 1e9 - T0) * 10.0);
        if (k < 0 || k >= NROWS)
            continue;
        for (int c = 1; c <= 3; c++) {
            double v = sqlite3_column_type(s, c) == SQLITE_NULL ? (double)NAN
                                                                : sqlite3_column_double(s, c);
            *(c == 1 ? &r[k].speed : c == 2 ? &r[k].power : &r[k].model_power) = v;
        }
        r[k].have = 1;
    }
    sqlite3_finalize(s);
    sqlite3_close(q);
}

static void drop_dbs(void)
{
    const char *names[] = {"live.db", "live.db-wal", "live.db-shm", "offline.db",
                           "offline.db-wal", "offline.db-shm"};
    char path[128];
    for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++) {
        snprintf(path, sizeof(path), "%s/%s", dir, names[i]);
        unlink(path);
    }
}

static void live_rows_are_offline_rows(void **state)
{
    static struct rowv live[NROWS], off[NROWS];
    static double latency[NROWS];
    double lat_max = 0.0, lat_out_max = 0.0;
    int compared = 0;
    (void)state;

    make_drive();
    run_offline();
    for (int k = 0; k < NROWS; k++)
        latency[k] = NAN;
    run_live(MAX_WAIT, latency);
    read_rows("offline", off);
    read_rows("live", live);
    drop_dbs();

    /* rows by number k (time T0 + k / 10): fixes at .07 .27 ...; the last before the silence
     * at 39.87 s, the first after at 45.07 s; the first rows wait for a fix only once the GPS's
     * interval is known (its second fix, at 0.27 s) */
    for (int k = 1; k < 599; k++) {
        double t = T0 + 0.1 * k;
        int hand = (k >= 3 && k <= 398) || k >= 451; /* a fix on either side within 0.2 s */
        assert_true(live[k].have && off[k].have);
        /* the measurement by hand: the lines */
        assert_near(live[k].power, pack_v(t) * pack_a(t) / 1000.0, 1e-9);
        if (hand) {
            if (fabs(live[k].speed - speed(t)) > 1e-9)
                print_error("row %.1f s: live speed %.4f, the line %.4f (offline %.4f)\n",
                            t - T0, live[k].speed, speed(t), off[k].speed);
            assert_near(live[k].speed, speed(t), 1e-9);
            assert_near(off[k].speed, speed(t), 1e-9);
            lat_max = fmax(lat_max, latency[k]);
        }
        if (k >= 402 && k <= 449) /* the GPS silent */
            lat_out_max = fmax(lat_out_max, latency[k]);
        /* live and offline row by row until the silence: the same model power (the model runs
         * on the aligned speed; a held fix made it alternate 1 / 13 kW around 6 kW), from the
         * row after the first interpolated one (rows 1 and 2 hold the first fix: the GPS's
         * interval is not known yet, so the loop does not wait for its second) */
        if (k >= 4 && k <= 398) {
            if (fabs(live[k].model_power - off[k].model_power) > 1e-9)
                print_error("row %.1f s: live model power %.4f kW, offline %.4f\n", t - T0,
                            live[k].model_power, off[k].model_power);
            assert_near(live[k].model_power, off[k].model_power, 1e-9);
            compared++;
        }
        /* the one difference live cannot avoid: offline sees the fix after a gap 2 s ahead
         * (its staleness limit), live has no sample there yet */
        if (k >= 431 && k <= 450) {
            assert_true(isnan(live[k].speed));
            assert_near(off[k].speed, speed(T0 + OUT_TO + GPS_PHASE), 1e-9);
        }
    }
    print_message("compared %d rows; latency max %.3f s with the GPS, %.3f s while it is "
                  "silent\n", compared, lat_max, lat_out_max);
    assert_int_equal(compared, 395);
    /* by hand: 0.17 s to the next fix + 0.012 s delivery; 0.05 s (the tick) while silent */
    assert_near(lat_max, 0.17 + GPS_DELIVERY, 1e-6);
    assert_near(lat_out_max, 0.05, 1e-6);
}

int main(void)
{
    char err[256];
    const struct CMUnitTest tests[] = {cmocka_unit_test(live_rows_are_offline_rows)};
    int rc;
    if (profile_load(&veh, "vw-beetle", NULL, 0, err, sizeof(err)) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        return 1;
    }
    rc = cmocka_run_group_tests(tests, NULL, NULL);
    rmdir(dir);
    return rc;
}
