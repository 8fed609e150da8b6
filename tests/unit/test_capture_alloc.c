/* test_capture_alloc.c - the capture ring's per-frame path (the producer
 * side the capture thread runs after each DQBUF, and the consumer side the
 * estimator loop runs) makes no heap allocation once opened: malloc and
 * friends are interposed and counted over 2000 frames with overruns. */
#include <stddef.h>
#include <string.h>

#include "check.h"
#include "sfm_capture.h"

#include "alloc_count.h"

static sfm_capture_t C;

int main(void)
{
    CHECK(sfm_capture_open_ring_only(&C, 320, 240) == SFM_OK, "ring open");
    armed = 1;
    void *volatile probe = malloc(8);
    free(probe);
    armed = 0;
    CHECK(heap_calls == 2, "interposition not effective (%ld)", heap_calls);
    heap_calls = 0;
    armed = 1;
    int taken = 0;
    for (int i = 0; i < 2000; i++) {
        uint8_t *slot = sfm_capture_ring_begin(&C);
        if (slot) memset(slot, i & 0xff, 320 * 240);
        sfm_capture_ring_commit(&C, i / 30.0);
        if (i % 3 == 0) {                 /* a slower consumer: overruns */
            sfm_image_t img;
            double t;
            uint64_t seq;
            taken += sfm_capture_latest(&C, &img, &t, &seq);
        }
    }
    armed = 0;
    sfm_capture_stats_t st;
    sfm_capture_get_stats(&C, &st);
    printf("test_capture_alloc: %ld heap calls over 2000 frames (%d taken, %llu dropped)\n", heap_calls, taken,
           (unsigned long long)st.dropped);
    CHECK(heap_calls == 0, "%ld heap calls in the ring path", heap_calls);
    CHECK(taken > 600 && st.dropped > 0, "the run did not exercise overruns");
    sfm_capture_stop(&C);
    return CHECK_DONE("test_capture_alloc");
}
