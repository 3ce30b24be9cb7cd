/* test_src_file: the recorded NMEA sources line by line, through their sink: apparent (R) wind
 * is marked by a negative speed and true (T) wind is not (the pipeline makes apparent wind
 * true with the car's speed); a GGA's altitude is used only with a fix; bad lines are counted
 * with file:line. Checksums computed with python3 (XOR of the bytes between '$' and '*'). */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "check.h"

#include "source.h"

static char dir[64];

static int setup(void **state)
{
    (void)state;
    return check_tmpdir_make(dir, sizeof(dir), "srcfile");
}

static int teardown(void **state)
{
    (void)state;
    return check_tmpdir_remove(dir);
}

struct got {
    int n;
    enum pipe_ch ch[16];
    double t[16], v[16];
};

static void push(void *ctx, enum pipe_ch ch, double t_s, double value)
{
    struct got *g = ctx;
    if (g->n < 16) {
        g->ch[g->n] = ch;
        g->t[g->n] = t_s;
        g->v[g->n] = value;
    }
    g->n++;
}

static void no_event(void *ctx, double t_s, const char *name, const char *detail)
{
    (void)ctx;
    (void)t_s;
    (void)name;
    (void)detail;
}

/* Reads text as a log of the kind; returns the source's stats and first error. */
static void read_text(const char *name, const char *text, enum src_file_kind kind, struct got *g,
                      struct source_stats *st, char *first_error, size_t len)
{
    char path[128], err[320];
    struct sink k = {.push = push, .event = no_event, .ctx = g};
    struct source *s;
    FILE *f;
    snprintf(path, sizeof(path), "%s/%s", dir, name);
    f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    assert_int_equal(fclose(f), 0);
    memset(g, 0, sizeof(*g));
    s = src_file_create(path, kind, NULL, &k);
    assert_non_null(s);
    assert_int_equal(s->ops->open(s, err, sizeof(err)), 0);
    while (!s->ended)
        assert_int_equal(s->ops->ready(s, 0), 0);
    *st = s->st;
    snprintf(first_error, len, "%s", s->first_error);
    s->ops->destroy(s);
}

static void wind_true_and_apparent(void **state)
{
    /* WIMWV,45.0,R,7.5,M,A -> 13; WIMWV,90.0,T,3.0,M,A -> 1C; WIMWV,45.0,R,,M,A -> 3F */
    static const char text[] = "(100.5) $WIMWV,45.0,R,7.5,M,A*13\n"
                               "(101.5) $WIMWV,90.0,T,3.0,M,A*1C\n"
                               "(102.5) $WIMWV,45.0,R,,M,A*3F\n";
    struct got g;
    struct source_stats st;
    char first[320], want[200];
    (void)state;
    read_text("wind.nmea", text, SRC_FILE_WIND, &g, &st, first, sizeof(first));
    assert_int_equal(g.n, 4);
    assert_int_equal(g.ch[0], PIPE_WIND_ANGLE);
    assert_near(g.t[0], 100.5, 0.0);
    assert_near(g.v[0], 45.0, 0.0);
    assert_int_equal(g.ch[1], PIPE_WIND_SPEED);
    assert_near(g.v[1], -7.5, 0.0); /* apparent */
    assert_int_equal(g.ch[3], PIPE_WIND_SPEED);
    assert_near(g.t[3], 101.5, 0.0);
    assert_near(g.v[3], 3.0, 0.0); /* true */
    assert_int_equal((int)st.decoded, 2);
    assert_int_equal((int)st.errors, 1);
    snprintf(want, sizeof(want), "%s/wind.nmea:3: a fix marked valid with empty fields", dir);
    assert_string_equal(first, want);
}

/* GGA's altitude with a fix (quality 1) at the line's receive time; none without (0). */
static void altitude_only_with_a_fix(void **state)
{
    /* GPGGA,113258,3238.9148,N,10822.4466,W,1,08,1.1,1577.4,M,-24.6,M,, -> 4E
     * GPGGA,113259,3238.9148,N,10822.4466,W,0,00,,1577.4,M,-24.6,M,,    -> 68 */
    static const char text[] = "(200.25) $GPGGA,113258,3238.9148,N,10822.4466,W,1,08,1.1,1577.4,M,-24.6,M,,*4E\n"
                               "(201.25) $GPGGA,113259,3238.9148,N,10822.4466,W,0,00,,1577.4,M,-24.6,M,,*68\n";
    struct got g;
    struct source_stats st;
    char first[320];
    (void)state;
    read_text("gps.nmea", text, SRC_FILE_GPS, &g, &st, first, sizeof(first));
    assert_string_equal(first, "");
    assert_int_equal(g.n, 1);
    assert_int_equal(g.ch[0], PIPE_ALT);
    assert_near(g.t[0], 200.25, 0.0);
    assert_near(g.v[0], 1577.4, 1e-9);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(wind_true_and_apparent),
        cmocka_unit_test(altitude_only_with_a_fix),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
