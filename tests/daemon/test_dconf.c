/* test_dconf: evtelemd.conf through dconf.c's table: the defaults docs/evtelemd.conf.md
 * states, unit scales, bounds and the "file:line: [section] key: why" messages, the rules
 * between keys, topics libmosquitto could never publish, and which changes SIGHUP names as
 * needing a restart. Includes dconf.c, so the table itself can be checked. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cmocka.h>

#include "../unit/check.h"

#include "dconf.c"

static char path[64];

static int setup(void **state)
{
    int fd;
    (void)state;
    snprintf(path, sizeof(path), "/tmp/evtelem-dconf-XXXXXX");
    fd = mkstemp(path);
    if (fd < 0)
        return -1;
    close(fd);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    return unlink(path);
}

static void write_conf(const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

static void load_ok(struct dconf *c, const char *text)
{
    char err[512];
    write_conf(text);
    if (dconf_load(c, path, err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
}

/* The file is rejected with exactly "<path>:<why>" (why starts with the line). */
static void load_fails(const char *text, const char *why)
{
    struct dconf c;
    char err[512], want[600];
    write_conf(text);
    assert_int_equal(dconf_load(&c, path, err, sizeof(err)), -1);
    snprintf(want, sizeof(want), "%s:%s", path, why);
    assert_string_equal(err, want);
}

/* An empty file: the defaults of docs/evtelemd.conf.md, each written out here. */
static void defaults(void **state)
{
    struct dconf c;
    struct obdpoll_cfg obd;
    (void)state;
    load_ok(&c, "# nothing\n");
    assert_string_equal(c.database, "/var/lib/evtelem/evtelem.db");
    assert_string_equal(c.vehicle, "vw-beetle");
    assert_string_equal(c.vehicle_id, "car");
    assert_near(c.grid_hz, 10.0, 0);
    assert_near(c.max_wait_s, 1.5, 1e-12); /* max_wait_ms 1500 */
    assert_near(c.quota_mb, 0.0, 0);
    assert_near(c.start_after_s, 3.0, 0);
    assert_near(c.stop_after_s, 300.0, 0);
    assert_near(c.active_speed_mps, 0.5, 0);
    assert_int_equal(c.src.n_can, 0);
    assert_int_equal(c.src.rcvbuf_kb, 1024);
    assert_string_equal(c.dbc, "");
    assert_string_equal(c.signal_map, "");
    assert_int_equal(c.src.obd.mode, OBDPOLL_OFF);
    assert_string_equal(c.src.obd_if, "");
    assert_int_equal(c.src.obd.n_pids, 0);
    assert_int_equal(c.src.obd.request_id, 0x7DF);
    assert_false(c.src.obd.request_extended);
    assert_near(c.src.obd.timeout_s, 0.100, 1e-12); /* timeout_ms 100 */
    assert_near(c.src.obd.backoff_max_s, 30.0, 0);
    assert_near(c.src.obd.yield_s, 5.0, 0);
    assert_int_equal(c.src.gpsd_enabled, 1);
    assert_string_equal(c.src.gpsd_host, "localhost");
    assert_string_equal(c.src.gpsd_port, "2947");
    assert_string_equal(c.src.serial_path, "");
    assert_int_equal(c.src.serial_baud, 4800);
    assert_string_equal(c.mqtt_host, "");
    assert_int_equal(c.mqtt_port, 1883);
    assert_string_equal(c.topic_root, "");
    assert_int_equal(c.mqtt_keepalive_s, 30);
    assert_near(c.snapshot_hz, 1.0, 0);
    assert_int_equal(c.outbox_max, 100000);
    assert_string_equal(c.ha_prefix, "");
    assert_string_equal(c.record_dir, "");
    assert_near(c.residual_interval_s, 300.0, 0);
    assert_near(c.residual_min_s, 600.0, 0);
    assert_int_equal(c.n_sets, 0);
    /* the table's [obd] defaults are the poller's own: the two cannot drift apart */
    obdpoll_cfg_default(&obd);
    assert_memory_equal(&c.src.obd, &obd, sizeof(obd));
    dconf_free(&c);
}

static void values_and_scales(void **state)
{
    struct dconf c;
    (void)state;
    load_ok(&c, "[daemon]\nmax_wait_ms = 200\ngrid_hz = 20\n[can]\ninterfaces = can0, can1\n"
                "[obd]\nmode = poll\npids = 0C:10 0D:5\ninterface = can1\ntimeout_ms = 250\n"
                "request_id = 0x18DB33F1\n[gpsd]\nenabled = no\nport = 3000\n[serial]\n"
                "baud = 9600\n[mqtt]\noutbox_max = 500\n[set]\nbattery.series = 44\n");
    assert_near(c.max_wait_s, 0.2, 1e-12);
    assert_near(c.grid_hz, 20.0, 0);
    assert_int_equal(c.src.n_can, 2);
    assert_string_equal(c.src.can_if[1], "can1");
    assert_int_equal(c.src.obd.mode, OBDPOLL_POLL);
    assert_int_equal(c.src.obd.n_pids, 2);
    assert_string_equal(c.src.obd_if, "can1");
    assert_near(c.src.obd.timeout_s, 0.25, 1e-12);
    assert_int_equal(c.src.obd.request_id, 0x18DB33F1);
    assert_true(c.src.obd.request_extended);
    assert_int_equal(c.src.gpsd_enabled, 0);
    assert_string_equal(c.src.gpsd_port, "3000");
    assert_int_equal(c.src.serial_baud, 9600);
    assert_int_equal(c.outbox_max, 500);
    assert_int_equal(c.n_sets, 1);
    assert_string_equal(c.sets[0], "battery.series=44");
    dconf_free(&c);
    /* passive on the first interface by default */
    load_ok(&c, "[can]\ninterfaces = vcan3\n[obd]\nmode = passive\n");
    assert_string_equal(c.src.obd_if, "vcan3");
    dconf_free(&c);
}

static void errors(void **state)
{
    (void)state;
    load_fails("[daemon]\ngrid_hz = 0\n", "2: [daemon] grid_hz: '0' is not a number from 1 to 100");
    load_fails("\n[daemon]\nmax_wait_ms = 6000\n",
               "3: [daemon] max_wait_ms: '6000' is not a number from 0 to 5000");
    load_fails("[obd]\ntimeout_ms = 5\n", "2: [obd] timeout_ms: '5' is not a number from 10 to 5000");
    load_fails("[mqtt]\nport = http\n", "2: [mqtt] port: 'http' is not a number from 1 to 65535");
    load_fails("[mqtt]\noutbox_max = 50\n",
               "2: [mqtt] outbox_max: '50' is not a number from 100 to 1e+08");
    load_fails("[gpsd]\nenabled = maybe\n", "2: [gpsd] enabled: yes or no");
    /* no source at all (issue 15: it passed, then spun in the pipeline): named with the line
     * that turned the default gpsd off; an empty [can] interfaces or [serial] path is none */
    load_fails("[daemon]\nvehicle = vw-beetle\n[gpsd]\nenabled = no\n",
               "4: no source: [gpsd] enabled = no, and neither [can] interfaces nor [serial] "
               "path is set (evtelemd would record nothing)");
    load_fails("[can]\ninterfaces =\n[serial]\npath =\n[gpsd]\nenabled = false\n",
               "6: no source: [gpsd] enabled = no, and neither [can] interfaces nor [serial] "
               "path is set (evtelemd would record nothing)");
    load_fails("[serial]\nbaud = 1200\n", "2: [serial] baud: 4800, 9600, 19200, 38400, 57600 or 115200");
    load_fails("[daemon]\nvehicle_id = my car\n",
               "2: [daemon] vehicle_id: a name without # + / \" \\ or spaces");
    load_fails("[mqtt]\ntopic_root = a/#\n", "2: [mqtt] topic_root: a topic without # + \" \\");
    load_fails("[daemon]\ngrid = 10\n", "2: [daemon] grid: unknown key");
    load_fails("[deamon]\ngrid_hz = 10\n", "2: [deamon] grid_hz: unknown section");
    load_fails("[can]\ninterfaces = a b c d e f g h i\n",
               "2: [can] interfaces: at most 8 interface names of 15 characters");
    load_fails("[obd]\nrequest_id = 7DG\n",
               "2: [obd] request_id: a hex CAN id: 7DF, 7E0..7E7, or 29-bit 18DB33F1");
    /* the rules between keys name the line of the key they are about */
    load_fails("[daemon]\ngrid_hz = 5\n[mqtt]\n\nsnapshot_hz = 10\n",
               "5: [mqtt] snapshot_hz: 10 is more than [daemon] grid_hz 5");
    load_fails("[can]\ninterfaces = can0\n[obd]\nmode = poll\n",
               "4: [obd] mode = poll needs pids (e.g. pids = 0C:10 0D:5)");
}

/* A topic root libmosquitto refuses made every publish fail without a word (the outbox only
 * grew): now the file is refused. Bytes FF and C3 28 are not UTF-8. */
static void unpublishable_topics(void **state)
{
    struct dconf c;
    char err[512];
    (void)state;
    write_conf("[mqtt]\ntopic_root = car/\xff\n");
    assert_int_equal(dconf_load(&c, path, err, sizeof(err)), -1);
    assert_non_null(strstr(err, ":2: [mqtt] topic_root: "));
    assert_non_null(strstr(err, "UTF-8"));
    write_conf("[daemon]\nvehicle_id = \xc3\x28\n");
    assert_int_equal(dconf_load(&c, path, err, sizeof(err)), -1);
    assert_non_null(strstr(err, ":2: [daemon] vehicle_id: "));
    write_conf("[mqtt]\nha_discovery = ha\xff\n");
    assert_int_equal(dconf_load(&c, path, err, sizeof(err)), -1);
    assert_non_null(strstr(err, ":2: [mqtt] ha_discovery: "));
    load_ok(&c, "[mqtt]\ntopic_root = fleet/käfer\n"); /* UTF-8 is fine */
    dconf_free(&c);
}

/* SIGHUP: the sources are applied, every other change is named (the old hand-written list
 * missed most keys: a changed [mqtt] port or [session] key was ignored without a word). */
static void restart_keys(void **state)
{
    struct dconf a, b;
    char out[256];
    (void)state;
    load_ok(&a, "[can]\ninterfaces = can0\n[mqtt]\nport = 1883\n");
    load_ok(&b, "[can]\ninterfaces = can0 can1\n[gpsd]\nenabled = no\n");
    assert_int_equal(dconf_restart_keys(&a, &b, out, sizeof(out)), 0);
    assert_string_equal(out, "");
    dconf_free(&b);
    load_ok(&b, "[session]\nstop_after_s = 60\n[can]\ninterfaces = can1\n[mqtt]\nport = 1884\n"
                "[set]\nbattery.series = 44\n");
    assert_int_equal(dconf_restart_keys(&a, &b, out, sizeof(out)), 3);
    assert_string_equal(out, "[session] stop_after_s, [mqtt] port, [set]");
    dconf_free(&a);
    dconf_free(&b);
}

/* reload() copies struct dconf_sources: the keys marked SIGHUP must be exactly those in it. */
static void sighup_keys_are_the_sources(void **state)
{
    size_t lo = offsetof(struct dconf, src), hi = lo + sizeof(struct dconf_sources);
    (void)state;
    for (size_t i = 0; i < N_KEYS; i++) {
        int inside = keys[i].off >= lo && keys[i].off + keys[i].size <= hi;
        if (inside != (keys[i].apply == SIGHUP)) {
            print_error("[%s] %s\n", keys[i].sec, keys[i].key);
            fail();
        }
        assert_ptr_equal(find(keys[i].sec, keys[i].key), &keys[i]); /* no key twice */
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(defaults, setup, teardown),
        cmocka_unit_test_setup_teardown(values_and_scales, setup, teardown),
        cmocka_unit_test_setup_teardown(errors, setup, teardown),
        cmocka_unit_test_setup_teardown(unpublishable_topics, setup, teardown),
        cmocka_unit_test_setup_teardown(restart_keys, setup, teardown),
        cmocka_unit_test(sighup_keys_are_the_sources),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
