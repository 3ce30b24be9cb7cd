/* test_opts: cli/opts.h's parser over a table of every kind: the bounds at their edges with the
 * refusal's words and exit status 2, --opt=value and --opt value, repeats, prefixes, a
 * missing value, an unknown option, nan, inf and int64 overflow, the arguments left over, and
 * --help's OPTIONS read from the same lines. */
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

#include "args.h"
#include "opts.h"

struct t_args {
    const char *db, *out, *ha;
    int json, ha_given, port;
    int64_t count, session, offset;
    double ratio, speed, finite, any;
    struct opt_list sets;
    char host[16];
};

static int t_mqtt(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct t_args *a = args;
    return args_host_port(c->name, o->name, v, a->host, sizeof(a->host), &a->port);
}

static int t_ha(const struct opt_cmd *c, const struct opt *o, const char *v, void *args)
{
    struct t_args *a = args;
    (void)c, (void)o;
    a->ha_given = 1;
    a->ha = v;
    return 0;
}

#define A struct t_args
static const struct opt t_opts[] = {
    {"db", 0, OPT_PATH(A, db), "FILE", "the archive"},
    {"output", 'o', OPT_STR(A, out), "FILE", "the output"},
    {"count", 0, OPT_INT(A, count), "N", "how many", .min = 1, .max = 100, .def = "10"},
    {"session", 0, OPT_INT(A, session), "N", "a session", .min = 1, .max = INT64_MAX,
     .why = "a session id (1, 2, ...)"},
    {"offset", 0, OPT_INT(A, offset), "N", "an offset", .min = -5, .max = 5},
    {"ratio", 0, OPT_NUM(A, ratio), "R", "a ratio", .lo = 0, .hi = 5, .flags = OPTF_BELOW,
     .unit = "m/s"},
    {"speed", 0, OPT_NUM(A, speed), "X", "a speed", .lo = 0, .hi = 10000, .flags = OPTF_ABOVE},
    {"finite", 0, OPT_NUM(A, finite), "X", "any finite number", .lo = -INFINITY,
     .hi = INFINITY, .flags = OPTF_FINITE},
    {"any", 0, OPT_NUM(A, any), "X", "any number, inf too", .lo = -INFINITY, .hi = INFINITY},
    {"set", 0, OPT_LIST(A, sets), "K=V", "an override", .max = 3},
    {"json", 0, OPT_FLAG(A, json), NULL, "JSON"},
    {"json-extended", 0, OPT_FLAG(A, json), NULL, "more JSON", .set = 2},
    {"mqtt", 0, OPT_FN(t_mqtt), "HOST:PORT", "the broker"},
    {"ha", 0, OPT_FN(t_ha), "PREFIX", "discovery", .flags = OPTF_OPTIONAL},
};
#undef A

static const struct opt_cmd t_cmd = {"t", t_opts, OPT_N(t_opts), "NAME\n    t - a test\n\n",
                                     "EXIT STATUS\n    0\n", NULL};

static char err[4096], out[16384];
static char pool[32][160]; /* argv's strings: writable, alive until the next parse */

static void capture(int fd, FILE *f, char *buf, size_t len)
{
    size_t n;
    fflush(fd == 1 ? stdout : stderr);
    rewind(f);
    n = fread(buf, 1, len - 1, f);
    buf[n] = '\0';
    fclose(f);
}

/* Parses the NULL-terminated words after "t" into *a (zeroed first); err and out receive what
 * was said. Returns opts_parse's status; *first and *argv_out as it left them. */
static int parse_words(struct t_args *a, const char *const *words, char ***argv_out, int *first)
{
    static char *argv[33];
    int argc = 0, rc, e_fd, o_fd;
    FILE *ef = tmpfile(), *of = tmpfile();

    assert_non_null(ef);
    assert_non_null(of);
    memset(a, 0, sizeof(*a));
    snprintf(pool[argc], sizeof(pool[0]), "t");
    argv[argc] = pool[argc];
    for (argc = 1; words[argc - 1]; argc++) {
        snprintf(pool[argc], sizeof(pool[0]), "%s", words[argc - 1]);
        argv[argc] = pool[argc];
    }
    argv[argc] = NULL;
    fflush(stdout);
    fflush(stderr);
    e_fd = dup(2);
    o_fd = dup(1);
    dup2(fileno(ef), 2);
    dup2(fileno(of), 1);
    *first = -1;
    rc = opts_parse(&t_cmd, argc, argv, a, first);
    fflush(stdout);
    fflush(stderr);
    dup2(e_fd, 2);
    dup2(o_fd, 1);
    close(e_fd);
    close(o_fd);
    capture(2, ef, err, sizeof(err));
    capture(1, of, out, sizeof(out));
    if (argv_out)
        *argv_out = argv;
    return rc;
}

#define PARSE(a, first, ...)                                                                     \
    parse_words((a), (const char *const[]){__VA_ARGS__, NULL}, NULL, (first))

static void both_forms(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--count=7", "--db", "x.db"), OPTS_GO_ON);
    assert_int_equal(a.count, 7);
    assert_string_equal(a.db, "x.db");
    assert_int_equal(first, 4); /* nothing left over: argc */
    assert_string_equal(err, "");
    assert_int_equal(PARSE(&a, &first, "--count", "8", "--db=y.db"), OPTS_GO_ON);
    assert_int_equal(a.count, 8);
    assert_string_equal(a.db, "y.db");
    assert_int_equal(PARSE(&a, &first, "-o", "f.csv"), OPTS_GO_ON);
    assert_string_equal(a.out, "f.csv");
    assert_int_equal(PARSE(&a, &first, "-og.csv"), OPTS_GO_ON);
    assert_string_equal(a.out, "g.csv");
    assert_int_equal(PARSE(&a, &first, "--output", "-"), OPTS_GO_ON); /* a value may start with - */
    assert_string_equal(a.out, "-");
    assert_int_equal(PARSE(&a, &first, "--db", "--json"), OPTS_GO_ON); /* as getopt_long takes it */
    assert_string_equal(a.db, "--json");
    assert_int_equal(a.json, 0);
}

static void int_bounds(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--count", "1"), OPTS_GO_ON);
    assert_int_equal(a.count, 1);
    assert_int_equal(PARSE(&a, &first, "--count", "100"), OPTS_GO_ON);
    assert_int_equal(a.count, 100);
    assert_int_equal(PARSE(&a, &first, "--count", "0"), 2);
    assert_string_equal(err, "evtelem t: --count '0': a whole number from 1 to 100\n");
    assert_int_equal(PARSE(&a, &first, "--count", "101"), 2);
    assert_string_equal(err, "evtelem t: --count '101': a whole number from 1 to 100\n");
    assert_int_equal(PARSE(&a, &first, "--count", "5x"), 2);
    assert_int_equal(PARSE(&a, &first, "--count", "2.5"), 2);
    assert_int_equal(PARSE(&a, &first, "--count", ""), 2);
    assert_string_equal(err, "evtelem t: --count '': a whole number from 1 to 100\n");
    /* no digits is no number, even where 0 is in bounds */
    assert_int_equal(PARSE(&a, &first, "--offset", "-5"), OPTS_GO_ON);
    assert_int_equal(a.offset, -5);
    assert_int_equal(PARSE(&a, &first, "--offset", ""), 2);
    assert_int_equal(PARSE(&a, &first, "--offset", "x"), 2);
    assert_int_equal(PARSE(&a, &first, "--offset", "-6"), 2);
}

static void int64_overflow(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--session", "9223372036854775807"), OPTS_GO_ON);
    assert_true(a.session == INT64_MAX);
    assert_int_equal(PARSE(&a, &first, "--session", "9223372036854775808"), 2);
    assert_string_equal(err,
                        "evtelem t: --session '9223372036854775808': a session id (1, 2, ...)\n");
    assert_int_equal(PARSE(&a, &first, "--session", "99999999999999999999"), 2);
    assert_int_equal(PARSE(&a, &first, "--session", "-9223372036854775809"), 2);
    assert_int_equal(PARSE(&a, &first, "--session", "0"), 2);
    assert_string_equal(err, "evtelem t: --session '0': a session id (1, 2, ...)\n");
}

static void num_bounds(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--ratio", "0"), OPTS_GO_ON); /* lo closed */
    assert_true(a.ratio == 0.0);
    assert_int_equal(PARSE(&a, &first, "--ratio", "4.999"), OPTS_GO_ON);
    assert_true(a.ratio == 4.999);
    assert_int_equal(PARSE(&a, &first, "--ratio", "5"), 2); /* hi open */
    assert_string_equal(err, "evtelem t: --ratio '5': a number from 0 to below 5 m/s\n");
    assert_int_equal(PARSE(&a, &first, "--ratio", "-0.001"), 2);
    assert_int_equal(PARSE(&a, &first, "--ratio", ""), 2);
    assert_int_equal(PARSE(&a, &first, "--ratio", "x"), 2);
    assert_int_equal(PARSE(&a, &first, "--speed", "0"), 2); /* lo open */
    assert_string_equal(err, "evtelem t: --speed '0': a number above 0, at most 10000\n");
    assert_int_equal(PARSE(&a, &first, "--speed", "1e-9"), OPTS_GO_ON);
    assert_int_equal(PARSE(&a, &first, "--speed", "10000"), OPTS_GO_ON); /* hi closed */
    assert_true(a.speed == 10000.0);
    assert_int_equal(PARSE(&a, &first, "--speed", "10000.001"), 2);
    assert_int_equal(PARSE(&a, &first, "--speed", "fast"), 2);
    assert_int_equal(PARSE(&a, &first, "--speed", "3 "), 2);
}

static void nan_and_inf(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--finite", "-1e300"), OPTS_GO_ON);
    assert_true(a.finite == -1e300);
    assert_int_equal(PARSE(&a, &first, "--finite", "inf"), 2);
    assert_string_equal(err, "evtelem t: --finite 'inf': a number\n");
    assert_int_equal(PARSE(&a, &first, "--finite", "-inf"), 2);
    assert_int_equal(PARSE(&a, &first, "--finite", "1e999"), 2); /* strtod's HUGE_VAL */
    assert_int_equal(PARSE(&a, &first, "--finite", "nan"), 2);
    /* without OPTF_FINITE an infinite bound lets inf in, but never nan */
    assert_int_equal(PARSE(&a, &first, "--any", "inf"), OPTS_GO_ON);
    assert_true(isinf(a.any) && a.any > 0);
    assert_int_equal(PARSE(&a, &first, "--any", "nan"), 2);
    assert_int_equal(PARSE(&a, &first, "--ratio", "nan"), 2);
    assert_int_equal(PARSE(&a, &first, "--speed", "inf"), 2);
}

static void repeated(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--set", "a.b=1", "--set=c.d=2", "--set", "e.f=3"),
                     OPTS_GO_ON);
    assert_int_equal(a.sets.n, 3);
    assert_string_equal(a.sets.v[0], "a.b=1");
    assert_string_equal(a.sets.v[1], "c.d=2");
    assert_string_equal(a.sets.v[2], "e.f=3");
    assert_int_equal(PARSE(&a, &first, "--set", "1", "--set", "2", "--set", "3", "--set", "4"), 2);
    assert_string_equal(err, "evtelem t: more than 3 --set options\n");
    /* a value given twice: the last one, as getopt_long's callers had it */
    assert_int_equal(PARSE(&a, &first, "--count", "3", "--count", "4"), OPTS_GO_ON);
    assert_int_equal(a.count, 4);
}

static void flag_twice(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--json", "--json"), OPTS_GO_ON);
    assert_int_equal(a.json, 1);
    assert_int_equal(PARSE(&a, &first, "--json-extended", "--json-extended"), OPTS_GO_ON);
    assert_int_equal(a.json, 2);
    assert_int_equal(PARSE(&a, &first, "--json-extended", "--json"), OPTS_GO_ON);
    assert_int_equal(a.json, 1);
    assert_int_equal(PARSE(&a, &first, "--json=yes"), 2);
    assert_string_equal(err, "evtelem t: --json=yes: --json takes no value\n"
                             "Try 'evtelem t --help'.\n");
}

static void missing_and_unknown(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--json", "--db"), 2);
    assert_string_equal(err, "evtelem t: --db FILE: the value is missing\n"
                             "Try 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "-o"), 2);
    assert_string_equal(err, "evtelem t: --output FILE: the value is missing\n"
                             "Try 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "--bogus"), 2);
    assert_string_equal(err, "evtelem t: --bogus: unknown option\nTry 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "-x"), 2);
    assert_string_equal(err, "evtelem t: -x: unknown option\nTry 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "--db", ""), 2); /* a path is never empty */
    assert_string_equal(err, "evtelem t: --db '': an empty name\n");
    assert_int_equal(PARSE(&a, &first, "--output", ""), OPTS_GO_ON); /* a string may be */
    assert_string_equal(a.out, "");
}

static void prefixes(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--cou", "9"), OPTS_GO_ON);
    assert_int_equal(a.count, 9);
    assert_int_equal(PARSE(&a, &first, "--json"), OPTS_GO_ON); /* exact beats json-extended */
    assert_int_equal(a.json, 1);
    assert_int_equal(PARSE(&a, &first, "--json-e"), OPTS_GO_ON);
    assert_int_equal(a.json, 2);
    assert_int_equal(PARSE(&a, &first, "--s=1"), 2);
    assert_string_equal(err, "evtelem t: --s: ambiguous: --session, --speed, --set\n"
                             "Try 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "--js"), 2); /* two names begin so */
    assert_string_equal(err, "evtelem t: --js: ambiguous: --json, --json-extended\n"
                             "Try 'evtelem t --help'.\n");
    assert_int_equal(PARSE(&a, &first, "--he"), 0); /* --help's prefix */
}

static void left_over(void **state)
{
    struct t_args a;
    char **argv;
    int first;
    (void)state;
    assert_int_equal(parse_words(&a, (const char *const[]){"in", "--db", "x", "-", "--",
                                                           "--json", NULL},
                                 &argv, &first),
                     OPTS_GO_ON);
    assert_int_equal(first, 4);
    assert_string_equal(argv[4], "in");
    assert_string_equal(argv[5], "-");
    assert_string_equal(argv[6], "--json"); /* after "--": an argument */
    assert_int_equal(a.json, 0);
    assert_string_equal(a.db, "x");
}

static void callbacks(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--mqtt", "broker:1884"), OPTS_GO_ON);
    assert_string_equal(a.host, "broker");
    assert_int_equal(a.port, 1884);
    assert_int_equal(PARSE(&a, &first, "--mqtt", "broker:65536"), 2);
    assert_string_equal(err, "evtelem t: --mqtt 'broker:65536': the port must be 1 to 65535 "
                             "(HOST:PORT)\n");
    assert_int_equal(PARSE(&a, &first, "--ha"), OPTS_GO_ON);
    assert_true(a.ha_given && a.ha == NULL);
    assert_int_equal(PARSE(&a, &first, "--ha=home"), OPTS_GO_ON);
    assert_string_equal(a.ha, "home");
    assert_int_equal(PARSE(&a, &first, "--ha", "home"), OPTS_GO_ON); /* only --ha=VALUE */
    assert_true(a.ha == NULL);
    assert_int_equal(first, 2);
}

static void help_from_table(void **state)
{
    struct t_args a;
    int first;
    (void)state;
    assert_int_equal(PARSE(&a, &first, "--db", "x", "--help", "--bogus"), 0);
    assert_string_equal(err, "");
    assert_non_null(strstr(out, "NAME\n    t - a test\n\nOPTIONS\n    --db FILE "));
    assert_non_null(strstr(out, "how many (1 to 100; default 10)\n"));
    assert_non_null(strstr(out, "a ratio (0 to below 5 m/s)\n"));
    assert_non_null(strstr(out, "a speed (above 0, at most 10000)\n"));
    assert_non_null(strstr(out, "    -o, --output FILE "));
    assert_non_null(strstr(out, "    --ha[=PREFIX] "));
    assert_non_null(strstr(out, "    --json "));
    assert_null(strstr(out, "--json NULL"));
    assert_non_null(strstr(out, "    -h, --help "));
    assert_non_null(strstr(out, "\n\nEXIT STATUS\n    0\n"));
    assert_int_equal(PARSE(&a, &first, "-h"), 0);
    assert_non_null(strstr(out, "OPTIONS\n"));
}

static void listed(void **state)
{
    char buf[2048] = "";
    FILE *f = fmemopen(buf, sizeof(buf), "w");
    (void)state;
    assert_non_null(f);
    opts_list(f, &t_cmd);
    fclose(f);
    assert_non_null(strstr(buf, "t --db\nt --output\nt --count\n"));
    assert_non_null(strstr(buf, "t --ha\n"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(both_forms),      cmocka_unit_test(int_bounds),
        cmocka_unit_test(int64_overflow),  cmocka_unit_test(num_bounds),
        cmocka_unit_test(nan_and_inf),     cmocka_unit_test(repeated),
        cmocka_unit_test(flag_twice),      cmocka_unit_test(missing_and_unknown),
        cmocka_unit_test(prefixes),        cmocka_unit_test(left_over),
        cmocka_unit_test(callbacks),       cmocka_unit_test(help_from_table),
        cmocka_unit_test(listed),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
