/* gpio.c - libgpiod output lines, see sfm_gpio.h. */
#include "sfm_gpio.h"

#include <errno.h>
#include <gpiod.h>
#include <stdio.h>
#include <string.h>

static int request(sfm_gpio_t *g, void **out, int offset, const char *what, const char *chip, int optional,
                   char *err, size_t errlen)
{
    *out = NULL;
    if (offset < 0 || !g->chip)
        return 0;
    unsigned nl = gpiod_chip_num_lines(g->chip);
    struct gpiod_line *l = (unsigned)offset < nl ? gpiod_chip_get_line(g->chip, (unsigned)offset) : NULL;
    if (!l) {
        snprintf(err, errlen, "gpio chip %s: %s line %d: no such line (the chip has %u lines, 0-%u)%s", chip, what,
                 offset, nl, nl ? nl - 1 : 0, optional ? " (optional: running without it)" : "");
        return optional ? 0 : -1;
    }
    if (gpiod_line_request_output(l, "sfm-ekf", 0) != 0) {
        int e = errno;
        /* who holds it: the first thing to check on a board (a leftover gpioset, a driver) */
        const char *owner = gpiod_line_update(l) == 0 ? gpiod_line_consumer(l) : NULL;
        snprintf(err, errlen, "gpio chip %s: %s line %d: %s%s%s%s%s", chip, what, offset, strerror(e),
                 owner ? " (used by \"" : "", owner ? owner : "", owner ? "\")" : "",
                 optional ? " (optional: running without it)" : "");
        return optional ? 0 : -1;
    }
    *out = l;
    return 0;
}

int sfm_gpio_open(sfm_gpio_t *g, const char *chip, int cycle_line, int led_line, int trigger_line, int optional,
                  char *err, size_t errlen)
{
    memset(g, 0, sizeof *g);
    if (err && errlen) err[0] = 0;
    if (!chip || !chip[0] || (cycle_line < 0 && led_line < 0 && trigger_line < 0))
        return 0;
    g->chip = gpiod_chip_open_lookup(chip);
    if (!g->chip) {
        snprintf(err, errlen, "gpio chip %s: %s%s", chip, strerror(errno),
                 optional ? " (optional: running without GPIO)" : "");
        return optional ? 0 : -1;
    }
    /* an optional failure leaves its warning in err; a later one replaces it */
    if (request(g, &g->cycle, cycle_line, "cycle", chip, optional, err, errlen) ||
        request(g, &g->led, led_line, "led", chip, optional, err, errlen) ||
        request(g, &g->trigger, trigger_line, "trigger", chip, optional, err, errlen)) {
        sfm_gpio_close(g);
        return -1;
    }
    return 0;
}

void sfm_gpio_cycle_begin(sfm_gpio_t *g, int led_state)
{
    g->cycles++;
    if (g->cycle) gpiod_line_set_value(g->cycle, 1);
    if (g->trigger) gpiod_line_set_value(g->trigger, 1);
    /* blinking at about 1 Hz at 30 cycles per second */
    if (g->led)
        gpiod_line_set_value(g->led, led_state == SFM_LED_ON ? 1 : led_state == SFM_LED_BLINK ? (int)((g->cycles / 15) & 1) : 0);
}

void sfm_gpio_cycle_end(sfm_gpio_t *g)
{
    if (g->cycle) gpiod_line_set_value(g->cycle, 0);
    if (g->trigger) gpiod_line_set_value(g->trigger, 0);
}

void sfm_gpio_close(sfm_gpio_t *g)
{
    void *lines[3] = { g->cycle, g->led, g->trigger };
    for (int i = 0; i < 3; i++)
        if (lines[i]) {
            gpiod_line_set_value(lines[i], 0);
            gpiod_line_release(lines[i]);
        }
    if (g->chip) gpiod_chip_close(g->chip);
    memset(g, 0, sizeof *g);
}
