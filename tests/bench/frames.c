/* frames.c - build/bench_frames: the per-frame path (sfm_pipeline_step, as
 * `sfm replay` and `sfm run` call it) over many frames of a periodic
 * rendered motion, for the worst-frame benchmark (make bench) and the
 * instruction budgets (make budget, tests/test_budget.py).
 *
 *   bench_frames SEQ --frames N [--features F] [--noise SD] [--seed S]
 *                [--blackout P:L] [--mavlink SPEC] [--runs R] [--json OUT] [--insn-dump | --insn-counts FILE]
 *
 * SEQ is a noise-free sequence rendered by sfm-render over whole periods of
 * its trajectory (orbit-in: 14 s = 420 frames at 30 fps), so frame i of the
 * run is SEQ's frame i mod count and the motion continues smoothly across
 * the wrap; each frame gets fresh Gaussian sensor noise (SD grey levels,
 * seeded by S and the frame index), so no two frames of the run are equal.
 * All frames are decoded into memory first: the loop reads no file.
 * --blackout P:L makes frames i with i mod P >= P - L flat grey (plus the
 * noise): the lens covered for L frames every P, so every track is lost,
 * the filter resets and starts again, and the restart's frames are in the
 * figures too.
 *
 * --runs R (time mode) runs the same N frames R times, each from a fresh
 * pipeline: the work is bit-identical, so each frame's least time over the
 * runs is its own cost without what other load on a shared machine added
 * to one run; the worst of those, its frame and the exact p99 are printed
 * beside one run's raw max (tools/eval.py measures its worst frames so).
 *
 * Clocks: by default the monotonic clock (ms). --insn-dump (run under
 * valgrind --tool=callgrind --instr-atstart=no --combine-dumps=yes): every
 * clock reading is a callgrind dump, so dump k holds the instructions
 * executed between readings k - 1 and k. --insn-counts FILE (native): the
 * clock returns the cumulative counts of those dumps (one integer a line,
 * from tools/budget.py), so every stage figure of the budget table is the
 * exact instruction count of that stage in that frame. The run is
 * deterministic (timing never changes an estimate), so both runs read the
 * clock the same number of times; a difference is reported as an error.
 */
#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <valgrind/callgrind.h>

#include "sfm_pipeline.h"
#include "sfm_runconfig.h"
#include "sfm_sequence.h"
#include "sfm_timing.h"
#include "sfm_transport.h"

static sfm_sequence_t g_seq;
static sfm_pipeline_t g_pl;
static sfm_transport_t g_tx;

/* ---- clocks ----------------------------------------------------------- */
static int g_mode;              /* 0 time, 1 callgrind dumps, 2 counts from file */
static uint64_t g_k;            /* clock readings so far */
static double *g_counts;        /* mode 2: cumulative instructions at reading k */
static uint64_t g_ncounts;

static double clock_fn(void *ctx)
{
    (void)ctx;
    if (g_mode == 1) {
        CALLGRIND_DUMP_STATS;
        return (double)g_k++;
    }
    if (g_mode == 2) {
        uint64_t k = g_k++;
        return k < g_ncounts ? g_counts[k] : (g_ncounts ? g_counts[g_ncounts - 1] : 0.0);
    }
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static int load_counts(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) { fprintf(stderr, "bench_frames: %s: %s\n", path, strerror(errno)); return -1; }
    uint64_t cap = 1u << 16, n = 0;
    g_counts = malloc(cap * sizeof *g_counts);
    double cum = 0.0;
    unsigned long long v;
    while (g_counts && fscanf(f, "%llu", &v) == 1) {
        if (n == cap) {
            cap *= 2;
            double *q = realloc(g_counts, cap * sizeof *g_counts);
            if (!q) { free(g_counts); g_counts = NULL; break; }
            g_counts = q;
        }
        cum += (double)v;   /* exact: sums stay far below 2^53 */
        g_counts[n++] = cum;
    }
    int bad = !feof(f) || !g_counts;
    fclose(f);
    if (bad || n == 0) { fprintf(stderr, "bench_frames: %s: not a list of counts\n", path); return -1; }
    g_ncounts = n;
    return 0;
}

/* ---- sensor noise ----------------------------------------------------- */
static uint64_t rng_next(uint64_t *s)
{
    uint64_t x = *s;   /* xorshift64* */
    x ^= x >> 12; x ^= x << 25; x ^= x >> 27;
    *s = x;
    return x * 2685821657736338717ull;
}

static double rng_unit(uint64_t *s) { return ((double)(rng_next(s) >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

/* Gaussian samples of sd grey levels, 2^16 of them, drawn once (Box-Muller);
 * each pixel takes one by 16 random bits: cheap enough that the noise does
 * not dominate a callgrind run, with no visible pattern at these sizes. */
#define NOISE_TAB 65536
static float g_noise[NOISE_TAB];

static void noise_table(double sd, uint64_t seed)
{
    uint64_t s = seed * 0x9E3779B97F4A7C15ull + 1;
    for (int i = 0; i < NOISE_TAB; i += 2) {
        double r = sqrt(-2.0 * log(rng_unit(&s))), a = 6.283185307179586 * rng_unit(&s);
        g_noise[i] = (float)(sd * r * cos(a));
        g_noise[i + 1] = (float)(sd * r * sin(a));
    }
}

static void add_noise(const uint8_t *src, uint8_t *dst, size_t n, uint64_t seed, uint64_t frame)
{
    uint64_t s = (seed * 0x9E3779B97F4A7C15ull) ^ (frame + 1) * 0xD1B54A32D192ED03ull;
    if (!s) s = 1;
    uint64_t bits = 0;
    for (size_t i = 0; i < n; i++) {
        if ((i & 3) == 0) bits = rng_next(&s);
        float v = (float)src[i] + g_noise[bits & 0xFFFF] + 0.5f;
        bits >>= 16;
        dst[i] = (uint8_t)(v < 0.0f ? 0.0f : v > 255.0f ? 255.0f : v);
    }
}

/* The instruction table: per stage the mean, the exact median and p99 with
 * their frames, the worst frame, against sfm_config.h; returns the stages
 * whose worst frame is more than `slack` (0.10) over budget. */
static int insn_report(FILE *o, FILE *js, const sfm_timing_t *t, double slack)
{
    int over = 0;
    fprintf(o, "stage          mean       median        p99 @frame        max @frame     budget  max/budget\n");
    if (js) fprintf(js, ", \"stages\": {");
    for (int s = 0, first = 1; s < SFM_STAGE_COUNT; s++) {
        const sfm_histo_t *h = &t->h[s];
        double b = sfm_stage_budget_insn((sfm_stage_t)s);
        if (!h->n || !(b > 0.0)) continue;
        sfm_quantile_t med, p99;
        sfm_pipeline_quantiles(h, &med, &p99);
        double mean = h->sum_ms / (double)h->n, r = h->max_ms / b;
        int bad = r > 1.0 + slack;
        over += bad;
        fprintf(o, "%-10s %10.0f %10.0f %10.0f %6u %10.0f %6u %10.0f  %9.3f%s\n", sfm_stage_name((sfm_stage_t)s),
                mean, med.ms, p99.ms, p99.frame, h->max_ms, h->max_frame, b, r, bad ? "  OVER" : "");
        if (js)
            fprintf(js, "%s\"%s\": {\"mean\": %.1f, \"median\": %.0f, \"median_frame\": %u, \"p99\": %.0f, "
                    "\"p99_frame\": %u, \"max\": %.0f, \"max_frame\": %u, \"budget\": %.0f, \"n\": %llu, "
                    "\"exact\": %s, \"over\": %s}", first ? "" : ", ", sfm_stage_name((sfm_stage_t)s), mean, med.ms,
                    med.frame, p99.ms, p99.frame, h->max_ms, h->max_frame, b, (unsigned long long)h->n,
                    med.exact && p99.exact ? "true" : "false", bad ? "true" : "false");
        first = 0;
    }
    if (js) fprintf(js, "}");
    fprintf(o, "(instructions per frame, counted by callgrind; median and p99 exact (nearest rank); "
            "OVER: worst frame more than %.0f %% over its budget)\n", slack * 100.0);
    return over;
}

static double mono_ms(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e3 + (double)t.tv_nsec * 1e-6;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int usage(const char *msg)
{
    fprintf(stderr, "bench_frames: %s\n"
            "usage: bench_frames SEQ --frames N [--features F] [--noise SD] [--seed S] [--blackout P:L]\n"
            "                    [--mavlink SPEC] [--runs R]\n"
            "                    [--json OUT] [--insn-dump | --insn-counts FILE]\n", msg);
    return 2;
}

int main(int argc, char **argv)
{
    const char *seq_path = NULL, *json_path = NULL, *counts_path = NULL, *mav = NULL;
    long frames = 0, feat = 64, bo_p = 0, bo_l = 0, runs = 1;
    double sd = 1.0;
    unsigned long long seed = 1;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--frames") && v) { frames = strtol(v, NULL, 10); i++; }
        else if (!strcmp(a, "--features") && v) { feat = strtol(v, NULL, 10); i++; }
        else if (!strcmp(a, "--noise") && v) { sd = strtod(v, NULL); i++; }
        else if (!strcmp(a, "--seed") && v) { seed = strtoull(v, NULL, 10); i++; }
        else if (!strcmp(a, "--json") && v) { json_path = v; i++; }
        else if (!strcmp(a, "--blackout") && v) {
            if (sscanf(v, "%ld:%ld", &bo_p, &bo_l) != 2 || bo_p < 2 || bo_l < 1 || bo_l >= bo_p)
                return usage("--blackout needs P:L with 1 <= L < P");
            i++;
        }
        else if (!strcmp(a, "--mavlink") && v) { mav = v; i++; }
        else if (!strcmp(a, "--runs") && v) { runs = strtol(v, NULL, 10); i++; }
        else if (!strcmp(a, "--insn-counts") && v) { counts_path = v; g_mode = 2; i++; }
        else if (!strcmp(a, "--insn-dump")) g_mode = 1;
        else if (a[0] == '-') return usage("unknown option or missing value");
        else seq_path = a;
    }
    if (!seq_path || frames < 1 || feat < 8 || feat > SFM_MAX_TRACKS || !(sd >= 0.0) || runs < 1 || runs > 10 ||
        (runs > 1 && g_mode != 0))
        return usage("need SEQ, --frames >= 1, --features 8..track limit, --noise >= 0, --runs 1..10 (time only)");
    if (g_mode == 2 && load_counts(counts_path) != 0)
        return 1;

    char err[1024];
    if (sfm_sequence_open(&g_seq, seq_path, err, sizeof err) != SFM_OK) {
        fprintf(stderr, "bench_frames: %s\n", err);
        return 1;
    }
    sfm_camera_t cam;
    if (!sfm_sequence_camera(&g_seq, &cam)) {
        fprintf(stderr, "bench_frames: %s: no camera.yaml\n", seq_path);
        return 1;
    }
    int count = sfm_sequence_count(&g_seq), w = 0, h = 0;
    double dt = 0.0, t0 = 0.0;
    uint8_t *all = NULL;
    for (int i = 0; i < count; i++) {
        sfm_image_t img;
        double t;
        if (sfm_sequence_read(&g_seq, i, &img, &t, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "bench_frames: %s\n", err);
            return 1;
        }
        if (i == 0) {
            w = img.width; h = img.height; t0 = t;
            all = malloc((size_t)count * (size_t)w * (size_t)h);
            if (!all) { fprintf(stderr, "bench_frames: out of memory for %d frames\n", count); return 1; }
        }
        if (i == 1) dt = t - t0;
        if (img.width != w || img.height != h) { fprintf(stderr, "bench_frames: frame %d changes size\n", i); return 1; }
        for (int y = 0; y < h; y++)
            memcpy(all + ((size_t)i * (size_t)h + (size_t)y) * (size_t)w, img.buf + (size_t)y * (size_t)img.stride,
                   (size_t)w);
    }
    if (count < 2 || !(dt > 0.0)) { fprintf(stderr, "bench_frames: %s: need 2 frames, increasing times\n", seq_path); return 1; }
    sfm_sequence_close(&g_seq);

    static sfm_runconfig_t conf;
    sfm_runconfig_default(&conf);
    conf.fe.target = (int)feat;
    conf.fe.redetect_below = conf.fe.target * 7 / 8;
    sfm_pipeline_sinks_t out;
    memset(&out, 0, sizeof out);
    if (mav) {
        if (sfm_transport_open(&g_tx, mav, err, sizeof err) != 0) { fprintf(stderr, "bench_frames: %s\n", err); return 1; }
        out.tx = &g_tx;
    }
    noise_table(sd, seed);
    uint8_t *frame = malloc((size_t)w * (size_t)h);
    uint8_t *grey = malloc((size_t)w * (size_t)h);
    double *least = runs > 1 ? malloc((size_t)frames * sizeof(double)) : NULL;
    if (!frame || !grey || (runs > 1 && !least)) return 1;
    memset(grey, 128, (size_t)w * (size_t)h);
    int fails = 0;
    double raw_max = 0.0;
    long raw_max_frame = 0;
    for (long run = 0; run < runs; run++) {
        if (run > 0) sfm_pipeline_close(&g_pl);
        if (sfm_pipeline_init(&g_pl, &conf, &cam, &out, 1, clock_fn, err, sizeof err) != SFM_OK) {
            fprintf(stderr, "bench_frames: %s\n", err);
            return 1;
        }
        if (g_mode == 1) CALLGRIND_START_INSTRUMENTATION;
        fails = 0;
        for (long i = 0; i < frames; i++) {
            const uint8_t *src = all + (size_t)(i % count) * (size_t)w * (size_t)h;
            if (bo_p > 0 && i % bo_p >= bo_p - bo_l) src = grey;
            if (sd > 0.0) add_noise(src, frame, (size_t)w * (size_t)h, seed, (uint64_t)i);
            sfm_image_t img = { w, h, w, sd > 0.0 ? frame : src };
            const double ts = runs > 1 ? mono_ms() : 0.0;
            if (sfm_pipeline_step(&g_pl, &img, (double)i * dt, NAN) != SFM_OK) fails++;
            if (runs > 1) {
                const double ms = mono_ms() - ts;
                if (run == 0 && ms > raw_max) { raw_max = ms; raw_max_frame = i; }
                least[i] = run == 0 || ms < least[i] ? ms : least[i];
            }
            sfm_pipeline_tick(&g_pl, (double)i * dt);
        }
        if (g_mode == 1) CALLGRIND_STOP_INSTRUMENTATION;
    }
    sfm_pipeline_close(&g_pl);
    const sfm_ekf_stats_t *st = sfm_ekf_stats(&g_pl.ekf);
    printf("bench_frames: %ld frames of %s (%d distinct, %dx%d), %ld features, noise %.2f, blackout %ld:%ld: "
           "%d frames failed, %u resets, %u starts\n",
           frames, seq_path, count, w, h, feat, sd, bo_p, bo_l, fails, st->resets, st->starts);
    if (g_mode == 1) {
        printf("bench_frames: insn-dump: %" PRIu64 " dumps\n", g_k);
        return 0;
    }
    if (g_mode == 2 && g_k != g_ncounts) {
        fprintf(stderr, "bench_frames: %" PRIu64 " clock readings against %" PRIu64
                " counted dumps: this run is not the counted one\n", g_k, g_ncounts);
        return 1;
    }
    if (g_mode == 0) {
        sfm_pipeline_print_budget(stdout, &g_pl.timing, 0);
        sfm_quantile_t med, p99;
        const sfm_histo_t *hf = &g_pl.timing.h[SFM_STAGE_FRAME];
        sfm_pipeline_quantiles(hf, &med, &p99);
        printf("bench_frames: worst frame %.3f ms at frame %u, p99 %.3f ms at frame %u (%s), against "
               "SFM_BUDGET_MS_FRAME %.1f ms: %s\n", hf->max_ms, hf->max_frame, p99.ms, p99.frame,
               p99.exact ? "exact" : "from the bins, whole run", SFM_BUDGET_MS_FRAME,
               hf->max_ms <= SFM_BUDGET_MS_FRAME ? "met" : "NOT met");
        if (runs > 1) {
            /* each frame's least time over the runs (the step, sfm_pipeline_step's wall time) */
            long wf = 0;
            for (long i = 1; i < frames; i++) if (least[i] > least[wf]) wf = i;
            double *srt = malloc((size_t)frames * sizeof(double));
            if (!srt) return 1;
            memcpy(srt, least, (size_t)frames * sizeof(double));
            qsort(srt, (size_t)frames, sizeof(double), cmp_double);
            const long k99 = (long)ceil(0.99 * (double)frames) - 1;   /* nearest rank */
            long pf = 0;
            for (long i = 0; i < frames; i++) if (least[i] == srt[k99]) { pf = i; break; }
            printf("bench_frames: each frame's least time over %ld runs: median %.3f ms, p99 %.3f ms at frame %ld "
                   "(exact), worst %.3f ms at frame %ld, against SFM_BUDGET_MS_FRAME %.1f ms: %s; one run's raw max "
                   "%.3f ms at frame %ld\n", runs, srt[frames / 2], srt[k99], pf, least[wf], wf, SFM_BUDGET_MS_FRAME,
                   least[wf] <= SFM_BUDGET_MS_FRAME ? "met" : "NOT met", raw_max, raw_max_frame);
            free(srt);
        }
    }
    FILE *js = NULL;
    if (json_path) {
        js = fopen(json_path, "w");
        if (!js) { fprintf(stderr, "bench_frames: %s: cannot write\n", json_path); return 1; }
        fprintf(js, "{\"frames\": %ld, \"distinct\": %d, \"width\": %d, \"height\": %d, \"features\": %ld, "
                "\"failed\": %d, \"resets\": %u, \"unit\": \"%s\"", frames, count, w, h, feat, fails, st->resets,
                g_mode == 2 ? "instructions" : "ms");
        if (g_mode == 0) sfm_pipeline_json_budget(js, &g_pl.timing);
    }
    int over = g_mode == 2 ? insn_report(stdout, js, &g_pl.timing, 0.10) : 0;
    if (js) { fprintf(js, ", \"stages_over\": %d}\n", over); fclose(js); }
    free(frame);
    free(grey);
    free(least);
    free(all);
    free(g_counts);
    return over ? 3 : 0;
}
