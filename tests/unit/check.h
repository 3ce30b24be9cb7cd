/* check: helpers shared by the unit tests. cmocka 1.1's assert_float_equal compares as
 * float (7 digits), too coarse for these checks, so doubles use assert_near. */
#ifndef EVTELEM_TEST_CHECK_H
#define EVTELEM_TEST_CHECK_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define assert_near(a, b, tol)                                                                   \
    do {                                                                                         \
        double a_ = (a), b_ = (b), t_ = (tol);                                                   \
        if (!(fabs(a_ - b_) <= t_)) {                                                            \
            print_error("%s = %.12g, expected %.12g within %.3g\n", #a, a_, b_, t_);             \
            fail();                                                                              \
        }                                                                                        \
    } while (0)

/* A private folder per test group (several copies of the suite may run at once): the group's
 * setup makes dir (at least 64 bytes) as /tmp/evtelem-<name>-XXXXXX, its teardown removes it. */
static inline int check_tmpdir_make(char *dir, size_t len, const char *name)
{
    snprintf(dir, len, "/tmp/evtelem-%s-XXXXXX", name);
    return mkdtemp(dir) ? 0 : -1;
}

static inline int check_tmpdir_remove(const char *dir)
{
    char cmd[128];
    snprintf(cmd, sizeof(cmd), "rm -rf '%s'", dir);
    return system(cmd) == 0 ? 0 : -1;
}

#endif
