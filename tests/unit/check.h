/* check.h - the tiny test harness shared by tests/unit: CHECK counts, the
 * last line of every test is "<name>: N passed, N failed". */
#ifndef SFM_CHECK_H
#define SFM_CHECK_H
#include <stdio.h>

static int check_pass, check_fail;
#define CHECK(cond, ...) do { \
    if (cond) check_pass++; \
    else { check_fail++; fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
           fprintf(stderr, __VA_ARGS__); fprintf(stderr, "\n"); } } while (0)
#define CHECK_DONE(name) (printf("%s: %d passed, %d failed\n", name, check_pass, check_fail), check_fail != 0)
#endif
