/* check: helpers shared by the unit tests. cmocka 1.1's assert_float_equal compares as
 * float (7 digits), too coarse for these checks, so doubles use assert_near. */
#ifndef EVTELEM_TEST_CHECK_H
#define EVTELEM_TEST_CHECK_H

#include <math.h>
#include <stdio.h>

#define assert_near(a, b, tol)                                                                   \
    do {                                                                                         \
        double a_ = (a), b_ = (b), t_ = (tol);                                                   \
        if (!(fabs(a_ - b_) <= t_)) {                                                            \
            print_error("%s = %.12g, expected %.12g within %.3g\n", #a, a_, b_, t_);             \
            fail();                                                                              \
        }                                                                                        \
    } while (0)

#endif
