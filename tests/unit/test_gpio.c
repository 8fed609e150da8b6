/* test_gpio.c - GPIO set-up errors: a missing chip is an error naming it,
 * or a warning when the lines are optional; no lines configured is a no-op.
 * (Driving real lines needs gpio-sim; this machine's kernel has none.) */
#include <string.h>
#include "check.h"
#include "sfm_gpio.h"

int main(void)
{
    sfm_gpio_t g;
    char err[256];
    CHECK(sfm_gpio_open(&g, "", -1, -1, -1, 0, err, sizeof err) == 0 && !g.chip, "no GPIO configured");
    CHECK(sfm_gpio_open(&g, "gpiochip_missing_sfm", 17, -1, -1, 0, err, sizeof err) == -1 &&
          strstr(err, "gpiochip_missing_sfm"), "missing chip: '%s'", err);
    CHECK(sfm_gpio_open(&g, "gpiochip_missing_sfm", 17, 27, -1, 1, err, sizeof err) == 0 &&
          strstr(err, "optional"), "optional missing chip: '%s'", err);
    sfm_gpio_cycle_begin(&g, SFM_LED_BLINK);   /* harmless without lines */
    sfm_gpio_cycle_end(&g);
    sfm_gpio_close(&g);
    return CHECK_DONE("test_gpio");
}
