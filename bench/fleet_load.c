/* fleet_load: a simulated fleet for bench/fleet.sh: publishes snapshot-shaped messages (the
 * keys and size of a real one, with ts, session and seq) for many vehicles at QoS 1 to a
 * broker, either paced (each vehicle at HZ for SECONDS) or as fast as the broker takes them
 * (--count N, round-robin over the vehicles). Prints what it published and what the broker
 * acknowledged. Not a test: a load generator.
 * Usage: fleet_load HOST PORT VEHICLES SESSION (HZ SECONDS | --count N)
 * A broker that wants a user (the shipped central one): FLEET_LOAD_USER and
 * FLEET_LOAD_PASSWORD_FILE (its first line) in the environment. */
#include <math.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <mosquitto.h>

static atomic_long acked; /* incremented by libmosquitto's thread */

static void on_publish(struct mosquitto *m, void *obj, int mid)
{
    (void)m;
    (void)obj;
    (void)mid;
    acked++;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static int publish_one(struct mosquitto *m, long vehicle, long session, long seq, double ts)
{
    char topic[64], js[768];
    double v = 10.0 + 5.0 * sin((double)seq / 30.0);
    int n;
    snprintf(topic, sizeof(topic), "evtelem/v%05ld/snapshot", vehicle);
    n = snprintf(js, sizeof(js),
                 "{\"ts\": %.3f, \"session\": %ld, \"seq\": %ld, \"speed_mps\": %.3f, \"lat\": "
                 "38.9717, \"lon\": -95.2353, \"elevation_m\": 290.1, \"heading_deg\": 90, "
                 "\"wind_mps\": 3.1, \"wind_dir_deg\": 270, \"pack_v\": 127.599, \"pack_a\": "
                 "41.2, \"power_kw\": 5.26, \"energy_kwh\": 0.31, \"soc_pct\": 91.2, "
                 "\"model_power_kw\": 5.1, \"model_energy_kwh\": 0.3, \"model_soc_pct\": 91.4, "
                 "\"model_range_km\": 61.2, \"residual_kw\": 0.16, \"mono_s\": %.3f, "
                 "\"clock\": {\"source\": \"gps\", \"quality\": \"gps\"}}",
                 ts, session, seq, v, (double)seq);
    return mosquitto_publish(m, NULL, topic, n, js, 1, false);
}

int main(int argc, char **argv)
{
    struct mosquitto *m;
    long vehicles, session, count = 0, sent = 0;
    double hz = 0.0, seconds = 0.0, t0, end;

    if (argc != 7) {
        fputs("usage: fleet_load HOST PORT VEHICLES SESSION (HZ SECONDS | --count N)\n", stderr);
        return 2;
    }
    vehicles = atol(argv[3]);
    session = atol(argv[4]);
    if (strcmp(argv[5], "--count") == 0)
        count = atol(argv[6]);
    else {
        hz = atof(argv[5]);
        seconds = atof(argv[6]);
    }
    if (vehicles < 1 || session < 1 || (count < 1 && !(hz > 0 && seconds > 0))) {
        fputs("fleet_load: bad arguments\n", stderr);
        return 2;
    }
    mosquitto_lib_init();
    m = mosquitto_new(NULL, true, NULL);
    mosquitto_publish_callback_set(m, on_publish);
    mosquitto_int_option(m, MOSQ_OPT_TCP_NODELAY, 1);
    mosquitto_max_inflight_messages_set(m, 1000);
    if (getenv("FLEET_LOAD_USER")) {
        char pw[256] = "";
        const char *pf = getenv("FLEET_LOAD_PASSWORD_FILE");
        FILE *f = pf ? fopen(pf, "r") : NULL;
        if (!f || !fgets(pw, sizeof(pw), f)) {
            fprintf(stderr, "fleet_load: FLEET_LOAD_PASSWORD_FILE: cannot read it\n");
            return 2;
        }
        fclose(f);
        pw[strcspn(pw, "\r\n")] = '\0';
        mosquitto_username_pw_set(m, getenv("FLEET_LOAD_USER"), pw);
    }
    if (mosquitto_connect(m, argv[1], atoi(argv[2]), 60) != MOSQ_ERR_SUCCESS ||
        mosquitto_loop_start(m) != MOSQ_ERR_SUCCESS) {
        fprintf(stderr, "fleet_load: cannot reach %s:%s\n", argv[1], argv[2]);
        return 1;
    }
    t0 = now_s();
    if (count > 0) {
        for (long i = 0; i < count; i++) {
            while (i - acked > 5000) { /* bounded memory in the client */
                struct timespec ts = {0, 1000000};
                nanosleep(&ts, NULL);
            }
            if (publish_one(m, i % vehicles, session, i / vehicles, now_s()) == MOSQ_ERR_SUCCESS)
                sent++;
        }
    } else {
        long total = (long)llround(hz * seconds) * vehicles;
        double period = 1.0 / (hz * (double)vehicles); /* messages evenly spread */
        for (long i = 0; i < total; i++) {
            double due = t0 + (double)i * period, t = now_s();
            if (due > t) {
                struct timespec ts = {(time_t)(due - t), (long)(fmod(due - t, 1.0) * 1e9)};
                nanosleep(&ts, NULL);
            }
            if (publish_one(m, i % vehicles, session, i / vehicles, now_s()) == MOSQ_ERR_SUCCESS)
                sent++;
        }
    }
    end = now_s() + 30.0;
    while (acked < sent && now_s() < end) {
        struct timespec ts = {0, 10000000};
        nanosleep(&ts, NULL);
    }
    printf("published %ld acknowledged %ld in %.2f s (%.0f msg/s)\n", sent, acked, now_s() - t0,
           (double)sent / (now_s() - t0));
    mosquitto_disconnect(m);
    mosquitto_loop_stop(m, false);
    mosquitto_destroy(m);
    mosquitto_lib_cleanup();
    return acked == sent ? 0 : 1;
}
