/* test_timing.c - histogram quantiles and the stage table. */
#include <math.h>
#include <string.h>
#include "check.h"
#include "sfm_timing.h"

int main(void)
{
    sfm_histo_t h;
    memset(&h, 0, sizeof h);
    for (int i = 1; i <= 1000; i++) sfm_histo_add(&h, 0.001 * i);   /* 1 us .. 1 ms */
    CHECK(h.n == 1000, "count");
    double med = sfm_histo_quantile(&h, 0.5), p99 = sfm_histo_quantile(&h, 0.99);
    /* bin upper edges: within one bin (x 1.334) above the true quantile */
    CHECK(med >= 0.5 && med <= 0.5 * 1.34, "median %g", med);
    CHECK(p99 >= 0.99 && p99 <= 1.0, "p99 %g (clamped at the max)", p99);
    CHECK(fabs(sfm_histo_quantile(&h, 1.0) - 1.0) < 1e-12, "max");
    sfm_histo_add(&h, -1.0);
    sfm_histo_add(&h, NAN);
    CHECK(h.n == 1000, "negative or NaN times are ignored");
    sfm_histo_add(&h, 1e9);
    CHECK(h.count[SFM_HISTO_BINS - 1] == 1 && h.max_ms == 1e9, "overflow bin");
    for (int s = 0; s < SFM_STAGE_COUNT; s++)
        CHECK(sfm_stage_budget_ms((sfm_stage_t)s) > 0.0 && strcmp(sfm_stage_name((sfm_stage_t)s), "?") != 0,
              "stage %d", s);
    return CHECK_DONE("test_timing");
}
