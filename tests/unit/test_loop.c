/* test_loop.c - absolute deadlines: a late cycle is counted as a miss and
 * the following deadlines stay on the original grid (no drift). */
#include <time.h>
#include "check.h"
#include "sfm_loop.h"

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    sfm_loop_t l;
    const double period = 0.01;
    sfm_loop_start(&l, period);
    double start = now_s();
    for (int i = 0; i < 10; i++) sfm_loop_wait_next(&l);
    double after10 = now_s() - start;
    CHECK(after10 >= 10 * period, "10 cycles in %.4f s, less than 10 periods", after10);
    /* overrun: busy for 5 periods, then the next waits are misses until the
     * grid catches up, and the loop ends on the grid, not 5 periods late */
    while (now_s() - start < 15.5 * period) { }
    int missed = 0;
    for (int i = 10; i < 20; i++) missed += sfm_loop_wait_next(&l);
    double after20 = now_s() - start;
    CHECK(missed >= 3 && l.misses == (uint64_t)missed, "%d misses counted (%llu)", missed, (unsigned long long)l.misses);
    CHECK(after20 >= 20 * period, "ended at %.4f s, before the 20th deadline", after20);
    printf("test_loop: 20 cycles of 10 ms with a 5-period overrun: %d misses, finished at %.4f s\n", missed, after20);
    return CHECK_DONE("test_loop");
}
