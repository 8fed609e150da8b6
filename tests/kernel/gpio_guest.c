/* gpio_guest.c - runs inside the QEMU guest (see run.sh) against the kernel's
 * gpio-sim driver (8 lines, built by gpiosim.sh, set up by
 * gpio_init_snippet.sh), through platform/gpio.c and libgpiod v1:
 *   1. open: cycle, LED and trigger lines requested as outputs (consumer
 *      "sfm-ekf"), driven low although the simulator pulls them up;
 *   2. cycles: cycle and trigger lines high after sfm_gpio_cycle_begin, low
 *      after sfm_gpio_cycle_end (read back from the simulator's value files);
 *      LED steady on / off, and blinking with a 15-cycle half period;
 *   3. missing chip: an error naming it, or a warning and no lines when
 *      optional;
 *   4. busy line (held by another consumer): an error naming the line and
 *      saying busy, nothing left requested; optional: a warning, the other
 *      lines work and the busy one stays with its owner;
 *   5. offset beyond the chip: an error naming the line;
 *   6. close releases: another consumer can request the lines, which are low.
 * Usage: gpio_guest /dev/gpiochipN SIMDIR (SIMDIR holds sim_gpioK/value, pull).
 * Last line: "kernel_gpio: N passed, N failed". */
#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE 1
#endif
#include <errno.h>
#include <gpiod.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "sfm_gpio.h"

enum { L_CYCLE = 0, L_LED = 1, L_TRIGGER = 2, L_BUSY = 3 };
#define BUSY_STR "Device or resource busy" /* strerror(EBUSY) */

static const char *chip_path, *sim_dir;

/* the simulator's view of line k: "value" (0/1, -1 on error) */
static int sim_value(int k)
{
    char p[512], b[16] = "";
    snprintf(p, sizeof p, "%s/sim_gpio%d/value", sim_dir, k);
    FILE *f = fopen(p, "r");
    if (!f) return -1;
    int ok = fgets(b, sizeof b, f) != NULL;
    fclose(f);
    return ok && (b[0] == '0' || b[0] == '1') ? b[0] - '0' : -1;
}

static int sim_pull(int k, const char *pull)
{
    char p[512];
    snprintf(p, sizeof p, "%s/sim_gpio%d/pull", sim_dir, k);
    FILE *f = fopen(p, "w");
    if (!f) return -1;
    int ok = fputs(pull, f) >= 0;
    return fclose(f) == 0 && ok ? 0 : -1;
}

/* how the kernel reports line k right now, seen through a separate handle:
 * 1 used as output by consumer `who`, 0 free, -1 anything else */
static int line_state(int k, const char *who)
{
    struct gpiod_chip *c = gpiod_chip_open(chip_path);
    if (!c) return -1;
    struct gpiod_line *l = gpiod_chip_get_line(c, (unsigned)k);
    int r = -1;
    if (l && gpiod_line_update(l) == 0) {
        if (!gpiod_line_is_used(l))
            r = 0;
        else if (gpiod_line_direction(l) == GPIOD_LINE_DIRECTION_OUTPUT && gpiod_line_consumer(l) &&
                 strcmp(gpiod_line_consumer(l), who) == 0)
            r = 1;
    }
    gpiod_chip_close(c);
    return r;
}

/* request line k as an output for consumer "other" on its own chip handle */
static struct gpiod_line *other_take(struct gpiod_chip **c, int k, int value)
{
    *c = gpiod_chip_open(chip_path);
    if (!*c) return NULL;
    struct gpiod_line *l = gpiod_chip_get_line(*c, (unsigned)k);
    if (!l || gpiod_line_request_output(l, "other", value) != 0) {
        gpiod_chip_close(*c);
        *c = NULL;
        return NULL;
    }
    return l;
}

static void other_drop(struct gpiod_chip *c, struct gpiod_line *l)
{
    if (l) gpiod_line_release(l);
    if (c) gpiod_chip_close(c);
}

static int has(const char *s, const char *sub) { return s && strstr(s, sub) != NULL; }

/* n cycles; counts the cycle/trigger pulses that were not 1 after begin and 0
 * after end, returns the LED value after each begin in led[] */
static int run_cycles(sfm_gpio_t *g, int n, int led_state, int led[], int check_led_line)
{
    int bad = 0;
    for (int i = 0; i < n; i++) {
        sfm_gpio_cycle_begin(g, led_state);
        if (g->cycle && sim_value(L_CYCLE) != 1) bad++;
        if (g->trigger && sim_value(L_TRIGGER) != 1) bad++;
        led[i] = check_led_line ? sim_value(L_LED) : -1;
        sfm_gpio_cycle_end(g);
        if (g->cycle && sim_value(L_CYCLE) != 0) bad++;
        if (g->trigger && sim_value(L_TRIGGER) != 0) bad++;
        if (check_led_line && sim_value(L_LED) != led[i]) bad++; /* end leaves the LED alone */
    }
    return bad;
}

static void test_open_and_cycles(void)
{
    sfm_gpio_t g;
    char err[256];
    int led[64];

    /* pulled up: a line that was not driven low as an output would read 1 */
    for (int k = L_CYCLE; k <= L_TRIGGER; k++) sim_pull(k, "pull-up");
    CHECK(sim_value(L_CYCLE) == 1 && sim_value(L_LED) == 1 && sim_value(L_TRIGGER) == 1,
          "simulator pull-up not visible in value (%d %d %d)", sim_value(L_CYCLE), sim_value(L_LED),
          sim_value(L_TRIGGER));
    int r = sfm_gpio_open(&g, chip_path, L_CYCLE, L_LED, L_TRIGGER, 0, err, sizeof err);
    printf("  open %s lines %d,%d,%d: %d '%s'\n", chip_path, L_CYCLE, L_LED, L_TRIGGER, r, err);
    CHECK(r == 0 && err[0] == 0, "open: %d '%s'", r, err);
    CHECK(g.chip && g.cycle && g.led && g.trigger, "open: not all lines requested");
    CHECK(sim_value(L_CYCLE) == 0 && sim_value(L_LED) == 0 && sim_value(L_TRIGGER) == 0,
          "open: lines not initially low (%d %d %d)", sim_value(L_CYCLE), sim_value(L_LED),
          sim_value(L_TRIGGER));
    for (int k = L_CYCLE; k <= L_TRIGGER; k++)
        CHECK(line_state(k, "sfm-ekf") == 1, "line %d not an output of consumer sfm-ekf", k);
    CHECK(line_state(L_BUSY, "") == 0, "line %d (not configured) is in use", L_BUSY);
    for (int k = L_CYCLE; k <= L_TRIGGER; k++) sim_pull(k, "pull-down");

    /* steady on: 40 cycles of pulses, LED 1 throughout */
    int bad = run_cycles(&g, 40, SFM_LED_ON, led, 1), led_bad = 0;
    for (int i = 0; i < 40; i++) led_bad += led[i] != 1;
    printf("  40 cycles LED_ON: %d bad pulses, %d cycles with LED != 1\n", bad, led_bad);
    CHECK(bad == 0, "LED_ON: %d cycle/trigger values wrong", bad);
    CHECK(led_bad == 0, "LED_ON: LED not steady 1 in %d cycles", led_bad);

    /* off: LED 0 throughout */
    bad = run_cycles(&g, 40, SFM_LED_OFF, led, 1);
    led_bad = 0;
    for (int i = 0; i < 40; i++) led_bad += led[i] != 0;
    printf("  40 cycles LED_OFF: %d bad pulses, %d cycles with LED != 0\n", bad, led_bad);
    CHECK(bad == 0, "LED_OFF: %d cycle/trigger values wrong", bad);
    CHECK(led_bad == 0, "LED_OFF: LED not steady 0 in %d cycles", led_bad);

    /* blinking: toggles every 15 cycles (gpio.c: about 1 Hz at 30 cycles/s) */
    bad = run_cycles(&g, 60, SFM_LED_BLINK, led, 1);
    int transitions = 0, run = 1, runs_ok = 0, runs_bad = 0, invalid = 0;
    char pattern[64];
    for (int i = 0; i < 60; i++) {
        invalid += led[i] != 0 && led[i] != 1;
        pattern[i] = led[i] == 1 ? '1' : led[i] == 0 ? '0' : '?';
        if (i == 0) continue;
        if (led[i] != led[i - 1]) {
            if (transitions > 0) { /* a complete run lies between two transitions */
                if (run == 15) runs_ok++;
                else runs_bad++;
            }
            transitions++;
            run = 1;
        } else {
            run++;
        }
    }
    pattern[60] = 0;
    printf("  60 cycles LED_BLINK: %d bad pulses, LED %s\n", bad, pattern);
    printf("  LED_BLINK: %d transitions, %d complete runs of 15 cycles, %d of another length\n", transitions,
           runs_ok, runs_bad);
    CHECK(bad == 0, "LED_BLINK: %d cycle/trigger values wrong", bad);
    CHECK(invalid == 0, "LED_BLINK: %d unreadable LED values", invalid);
    CHECK(transitions >= 3 && transitions <= 4, "LED_BLINK: %d transitions in 60 cycles (want 3-4)", transitions);
    CHECK(runs_ok >= 2 && runs_bad == 0, "LED_BLINK: %d runs of 15, %d of another length", runs_ok, runs_bad);

    /* close: releases the lines (driven low first, then back to the pull-down) */
    sfm_gpio_cycle_begin(&g, SFM_LED_ON);
    CHECK(sim_value(L_CYCLE) == 1 && sim_value(L_LED) == 1 && sim_value(L_TRIGGER) == 1,
          "before close: lines not high");
    sfm_gpio_close(&g);
    CHECK(!g.chip && !g.cycle && !g.led && !g.trigger, "close: handle not cleared");
    int freed = 0, low = 0, retaken = 0;
    for (int k = L_CYCLE; k <= L_TRIGGER; k++) {
        freed += line_state(k, "") == 0;
        low += sim_value(k) == 0;
        struct gpiod_chip *oc;
        struct gpiod_line *ol = other_take(&oc, k, 0);
        if (ol && line_state(k, "other") == 1 && sim_value(k) == 0) retaken++;
        other_drop(oc, ol);
    }
    printf("  close: %d of 3 lines free, %d low, %d requested again by \"other\"\n", freed, low, retaken);
    CHECK(freed == 3, "close: %d of 3 lines free", freed);
    CHECK(low == 3, "close: %d of 3 lines low", low);
    CHECK(retaken == 3, "close: %d of 3 lines could be requested again", retaken);
}

static void test_missing_chip(void)
{
    sfm_gpio_t g;
    char err[256];
    const char *missing[] = { "/dev/gpiochip99", "nosuchchip" };
    CHECK(access("/dev/gpiochip99", F_OK) != 0, "/dev/gpiochip99 exists");
    for (int i = 0; i < 2; i++) {
        int r = sfm_gpio_open(&g, missing[i], L_CYCLE, L_LED, L_TRIGGER, 0, err, sizeof err);
        printf("  missing chip %s: %d '%s'\n", missing[i], r, err);
        CHECK(r == -1, "missing chip %s: returned %d", missing[i], r);
        CHECK(has(err, missing[i]), "missing chip %s: message '%s' does not name it", missing[i], err);
        CHECK(!g.chip && !g.cycle && !g.led && !g.trigger, "missing chip %s: handle not empty", missing[i]);

        r = sfm_gpio_open(&g, missing[i], L_CYCLE, L_LED, L_TRIGGER, 1, err, sizeof err);
        printf("  missing chip %s, optional: %d '%s'\n", missing[i], r, err);
        CHECK(r == 0, "optional missing chip %s: returned %d", missing[i], r);
        CHECK(has(err, missing[i]) && has(err, "optional"), "optional missing chip %s: warning '%s'",
              missing[i], err);
        CHECK(!g.chip && !g.cycle && !g.led && !g.trigger, "optional missing chip %s: lines", missing[i]);
        sfm_gpio_cycle_begin(&g, SFM_LED_BLINK); /* harmless without lines */
        sfm_gpio_cycle_end(&g);
        sfm_gpio_close(&g);
    }
    /* the real chip's lines were not touched */
    CHECK(line_state(L_CYCLE, "") == 0 && line_state(L_LED, "") == 0, "missing chip: real lines in use");
}

static void test_busy_line(void)
{
    sfm_gpio_t g;
    char err[256];
    struct gpiod_chip *oc;
    char busy_name[16];
    snprintf(busy_name, sizeof busy_name, "line %d", L_BUSY);
    struct gpiod_line *ol = other_take(&oc, L_BUSY, 1);
    CHECK(ol != NULL, "plain libgpiod could not take line %d: %s", L_BUSY, strerror(errno));
    if (!ol) return;
    CHECK(line_state(L_BUSY, "other") == 1 && sim_value(L_BUSY) == 1, "line %d not held high by other", L_BUSY);

    /* the LED on the busy line */
    int r = sfm_gpio_open(&g, chip_path, L_CYCLE, L_BUSY, L_TRIGGER, 0, err, sizeof err);
    printf("  busy LED line %d: %d '%s'\n", L_BUSY, r, err);
    CHECK(r == -1, "busy line: returned %d", r);
    CHECK(has(err, "led") && has(err, busy_name), "busy line: message '%s' does not name the line", err);
    CHECK(has(err, BUSY_STR), "busy line: message '%s' does not say busy", err);
    CHECK(has(err, "\"other\""), "busy line: message '%s' does not name the consumer holding it", err);
    CHECK(!g.chip && !g.cycle && !g.led && !g.trigger, "busy line: handle not empty");
    /* the cycle line, requested before the failure, must have been released */
    CHECK(line_state(L_CYCLE, "") == 0 && line_state(L_TRIGGER, "") == 0, "busy line: lines left requested");
    CHECK(line_state(L_BUSY, "other") == 1 && sim_value(L_BUSY) == 1, "busy line: owner lost it");

    /* the cycle line busy: first request fails */
    r = sfm_gpio_open(&g, chip_path, L_BUSY, L_LED, L_TRIGGER, 0, err, sizeof err);
    printf("  busy cycle line %d: %d '%s'\n", L_BUSY, r, err);
    CHECK(r == -1 && has(err, "cycle") && has(err, busy_name) && has(err, BUSY_STR), "busy cycle line: %d '%s'",
          r, err);
    CHECK(line_state(L_LED, "") == 0 && line_state(L_TRIGGER, "") == 0, "busy cycle line: lines requested");

    /* optional: a warning, the other lines work, the busy one stays with its owner */
    r = sfm_gpio_open(&g, chip_path, L_CYCLE, L_BUSY, L_TRIGGER, 1, err, sizeof err);
    printf("  busy LED line %d, optional: %d '%s'\n", L_BUSY, r, err);
    CHECK(r == 0, "optional busy line: returned %d", r);
    CHECK(has(err, busy_name) && has(err, BUSY_STR) && has(err, "optional"), "optional busy line: warning '%s'",
          err);
    CHECK(g.chip && g.cycle && !g.led && g.trigger, "optional busy line: wrong lines requested");
    int led[20];
    int bad = run_cycles(&g, 20, SFM_LED_OFF, led, 0);
    printf("  optional busy: 20 cycles, %d bad pulses, busy line still %d (owner \"other\" drives 1)\n", bad,
           sim_value(L_BUSY));
    CHECK(bad == 0, "optional busy line: %d cycle/trigger values wrong", bad);
    CHECK(line_state(L_BUSY, "other") == 1 && sim_value(L_BUSY) == 1, "optional busy line: owner's line changed");
    sfm_gpio_close(&g);
    CHECK(line_state(L_CYCLE, "") == 0 && line_state(L_TRIGGER, "") == 0, "optional busy: close left lines");
    CHECK(line_state(L_BUSY, "other") == 1, "optional busy: close released the other consumer's line");
    other_drop(oc, ol);
    CHECK(line_state(L_BUSY, "") == 0, "line %d not free after the other consumer released it", L_BUSY);

    /* sfm-ekf itself holding the lines: a second open is busy too */
    sfm_gpio_t g2;
    r = sfm_gpio_open(&g, chip_path, L_CYCLE, -1, -1, 0, err, sizeof err);
    CHECK(r == 0 && g.cycle && !g.led && !g.trigger, "open with only the cycle line: %d '%s'", r, err);
    r = sfm_gpio_open(&g2, chip_path, L_CYCLE, -1, -1, 0, err, sizeof err);
    printf("  second open of line %d: %d '%s'\n", L_CYCLE, r, err);
    CHECK(r == -1 && has(err, BUSY_STR), "second open of a held line: %d '%s'", r, err);
    sfm_gpio_close(&g);
}

static void test_bad_offset(void)
{
    sfm_gpio_t g;
    char err[256];
    struct gpiod_chip *c = gpiod_chip_open(chip_path);
    unsigned n = c ? gpiod_chip_num_lines(c) : 0;
    if (c) gpiod_chip_close(c);
    CHECK(n == 8, "chip has %u lines, want 8", n);
    int offs[2] = { (int)n, 1000 };
    for (int i = 0; i < 2; i++) {
        char want[32];
        snprintf(want, sizeof want, "line %d", offs[i]);
        int r = sfm_gpio_open(&g, chip_path, L_CYCLE, L_LED, offs[i], 0, err, sizeof err);
        printf("  trigger line %d of %u: %d '%s'\n", offs[i], n, r, err);
        CHECK(r == -1, "offset %d: returned %d", offs[i], r);
        CHECK(has(err, "trigger") && has(err, want), "offset %d: message '%s' does not name the line", offs[i], err);
        CHECK(has(err, "no such line") || has(err, "range") || has(err, "Invalid argument"),
              "offset %d: message '%s' does not say why", offs[i], err);
        CHECK(!g.chip && line_state(L_CYCLE, "") == 0 && line_state(L_LED, "") == 0,
              "offset %d: lines left requested", offs[i]);
    }
    int r = sfm_gpio_open(&g, chip_path, L_CYCLE, (int)n, L_TRIGGER, 1, err, sizeof err);
    printf("  LED line %u of %u, optional: %d '%s'\n", n, n, r, err);
    CHECK(r == 0 && g.cycle && !g.led && g.trigger && has(err, "optional"), "optional offset %u: %d '%s'", n, r,
          err);
    sfm_gpio_close(&g);
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc != 3) {
        fprintf(stderr, "usage: %s /dev/gpiochipN SIMDIR\n", argv[0]);
        return 2;
    }
    chip_path = argv[1];
    sim_dir = argv[2];
    printf("  libgpiod %s, chip %s, simulator %s\n", gpiod_version_string(), chip_path, sim_dir);
    test_open_and_cycles();
    test_missing_chip();
    test_busy_line();
    test_bad_offset();
    /* nothing left behind */
    int used = 0;
    for (int k = 0; k < 8; k++) used += line_state(k, "") != 0;
    CHECK(used == 0, "%d lines still in use at the end", used);
    return CHECK_DONE("kernel_gpio");
}
