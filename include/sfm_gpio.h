/* sfm_gpio.h - optional GPIO lines through libgpiod (v1 API, Debian
 * libgpiod-dev): a pulse at the start of every estimator cycle (to measure
 * the loop with a scope or logic analyzer), a status LED (steady: tracking,
 * blinking: initializing, off: lost) and a camera trigger output at the
 * frame rate. Platform (Linux). */
#ifndef SFM_GPIO_H
#define SFM_GPIO_H

#include <stddef.h>

typedef struct {
    void *chip;                 /* struct gpiod_chip * */
    void *cycle, *led, *trigger; /* struct gpiod_line *, NULL when unused */
    unsigned long cycles;
} sfm_gpio_t;

enum { SFM_LED_OFF = 0, SFM_LED_BLINK, SFM_LED_ON };

/* Open the chip (name, path or number, as gpiod_chip_open_lookup) and
 * request the lines with offset >= 0 as outputs, initially low. A missing
 * chip or a busy line is an error (-1, message in err) unless optional, in
 * which case the line is skipped with a warning in err and 0 is returned
 * (when several optional lines fail, err keeps the last warning). Messages
 * name the chip, the line's role and offset, and for a busy line its
 * current consumer. */
int sfm_gpio_open(sfm_gpio_t *g, const char *chip, int cycle_line, int led_line, int trigger_line, int optional,
                  char *err, size_t errlen);
/* Start of a cycle: cycle pulse and trigger high, LED per state. */
void sfm_gpio_cycle_begin(sfm_gpio_t *g, int led_state);
/* End of the cycle's work: cycle pulse and trigger low. */
void sfm_gpio_cycle_end(sfm_gpio_t *g);
void sfm_gpio_close(sfm_gpio_t *g);

#endif
