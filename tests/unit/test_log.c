/* test_log: pipeline/log.h's lines: the prefix, errno's text after log_warn, debug only when
 * verbose, a cut message keeps its line end, and the journal priority ("<4>" for a warning,
 * sd-daemon(3)) only while stderr is the stream $JOURNAL_STREAM names. */
#include <errno.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmocka.h>

#include "log.h"

static char path[64];
static int saved_stderr = -1;

/* stderr into a fresh file */
static int setup(void **state)
{
    int fd;
    (void)state;
    snprintf(path, sizeof(path), "/tmp/evtelem-log-XXXXXX");
    fd = mkstemp(path);
    if (fd < 0)
        return -1;
    fflush(stderr);
    saved_stderr = dup(2);
    dup2(fd, 2);
    close(fd);
    unsetenv("JOURNAL_STREAM");
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    fflush(stderr);
    dup2(saved_stderr, 2);
    close(saved_stderr);
    return unlink(path);
}

static const char *written(void)
{
    static char buf[4096];
    FILE *f = fopen(path, "r");
    size_t n;
    assert_non_null(f);
    n = fread(buf, 1, sizeof(buf) - 1, f);
    buf[n] = '\0';
    fclose(f);
    return buf;
}

static void lines(void **state)
{
    (void)state;
    log_init("evtelemd", 0);
    log_warnx("can0: %s (%d)", "no such interface", 3);
    errno = ENOENT;
    log_warn("opening %s", "/dev/ttyUSB0");
    log_info("running");
    log_debug("event %s", "hidden");
    log_init("evtelemd", 1);
    log_debug("event %s", "shown");
    assert_string_equal(written(), "evtelemd: can0: no such interface (3)\n"
                                   "evtelemd: opening /dev/ttyUSB0: No such file or directory\n"
                                   "evtelemd: running\n"
                                   "evtelemd: event shown\n");
}

static void no_prefix_and_cut(void **state)
{
    char big[3000];
    const char *w;
    (void)state;
    memset(big, 'x', sizeof(big) - 1);
    big[sizeof(big) - 1] = '\0';
    log_init(NULL, 0);
    log_info("mqtt: connected");
    log_warnx("%s", big);
    w = written();
    assert_int_equal(strncmp(w, "mqtt: connected\nxxx", 19), 0);
    assert_int_equal(strlen(w), 16 + 1024); /* the cut line: 1023 bytes and its '\n' */
    assert_int_equal(w[strlen(w) - 1], '\n');
}

static void journal_priority(void **state)
{
    struct stat sb;
    char js[64];
    (void)state;
    assert_int_equal(fstat(2, &sb), 0);
    snprintf(js, sizeof(js), "%llu:%llu", (unsigned long long)sb.st_dev,
             (unsigned long long)sb.st_ino);
    setenv("JOURNAL_STREAM", js, 1);
    log_init("evtelemd", 0);
    log_warnx("lost");
    log_info("running");
    setenv("JOURNAL_STREAM", "1:2", 1); /* inherited, but stderr is another stream now */
    log_init("evtelemd", 0);
    log_warnx("plain");
    assert_string_equal(written(), "<4>evtelemd: lost\n<6>evtelemd: running\nevtelemd: plain\n");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(lines, setup, teardown),
        cmocka_unit_test_setup_teardown(no_prefix_and_cut, setup, teardown),
        cmocka_unit_test_setup_teardown(journal_priority, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
