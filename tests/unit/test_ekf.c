/* test_ekf.c - the filter's structural properties: zero gain on reference
 * states (3.2), symmetric positive-definite P through removal and insertion
 * (3.1), reference switching and switch-back, bad input, divergence handling,
 * determinism. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include "sfm_ekf.h"
#include "sfm_linalg.h"
#include "sfm_so3.h"
#include "sim.h"

#define LDP SFM_STATE_MAX
static sfm_ekf_t E;
static double W[SFM_STATE_MAX * SFM_STATE_MAX];

/* A small deterministic scene: points 1 m ahead, sideways camera motion. */
typedef struct { double X[3]; } pt_t;
static pt_t pts[64];
static unsigned lcg = 1;
static double ur(void) { lcg = lcg * 1103515245u + 12345u; return ((lcg >> 8) & 0xffffff) / 16777216.0 - 0.5; }
static double gauss(void) { double s = 0; for (int i = 0; i < 12; i++) s += ur(); return s; }

static void make_scene(int n)
{
    lcg = 1;
    pts[0].X[0] = 0.05; pts[0].X[1] = -0.03; pts[0].X[2] = 1.0;
    for (int i = 1; i < n; i++) {
        pts[i].X[0] = 0.45 * ur(); pts[i].X[1] = 0.45 * ur(); pts[i].X[2] = 1.0 + 0.45 * ur();
    }
}

static int project(int t, const int *alive, int n, sfm_meas_t *m, double noise)
{
    double c = 0.15 * (1.0 - cos(2.0 * M_PI * t / 200.0)), k = 0;
    (void)k;
    int nm = 0;
    for (int i = 0; i < n; i++) {
        if (alive && !alive[i]) continue;
        double X = pts[i].X[0] - c, Y = pts[i].X[1], Z = pts[i].X[2];
        m[nm].id = (uint32_t)i;
        m[nm].x = X / Z + noise * gauss();
        m[nm].y = Y / Z + noise * gauss();
        m[nm].var = 0.0;
        nm++;
    }
    return nm;
}

/* P restricted to its free (non-zero-diagonal) states is symmetric PD. */
/* With the subfilters' cameras tau (exact copies when taken, so P is only
 * semi-definite): the rest of P positive definite, and the copies'
 * covariance given the rest, P_cc - P_cr P_rr^-1 P_rc, positive
 * semi-definite to rounding (1e-9 of its largest diagonal entry). */
static int p_psd_clones(const sfm_ekf_t *e)
{
    int rest[SFM_STATE_MAX], cl[6 * SFM_SUB_CLONES], k = 0, m = 0;
    for (int i = 0; i < e->n; i++) {
        int c_in = 0;
        for (int c = 0; c < SFM_SUB_CLONES; c++)
            c_in |= e->clone_ix[c] >= 0 && i >= e->clone_ix[c] && i < e->clone_ix[c] + 6;
        if (c_in) cl[m++] = i;
        else if (e->P[(long)i * LDP + i] != 0.0) rest[k++] = i;
    }
    /* semi-definite to a relative 1e-8: reanchor_carry 2 leaves the
     * camera's T one-dimensional (its rows rank 1, singular by design), and
     * with the reference's ray near an axis one component of it is small, so
     * its Cholesky pivot is a difference of near-equal numbers (-3e-10 of
     * its diagonal seen at frame 229 of the switch scene) */
    for (int a = 0; a < k; a++)
        for (int b = 0; b < k; b++)
            W[(long)a * k + b] = e->P[(long)rest[a] * LDP + rest[b]] * (a == b ? 1.0 + 1e-8 : 1.0);
    if (sfm_chol(W, k, k) != SFM_OK) return 0;
    static double X[6 * SFM_SUB_CLONES][SFM_STATE_MAX], S[36 * SFM_SUB_CLONES * SFM_SUB_CLONES], wv[6 * SFM_SUB_CLONES],
        Vv[36 * SFM_SUB_CLONES * SFM_SUB_CLONES];
    for (int c = 0; c < m; c++) {
        for (int a = 0; a < k; a++) X[c][a] = e->P[(long)rest[a] * LDP + cl[c]];
        sfm_trsv_lower(W, k, k, X[c]);
    }
    double dmax = 0.0;
    for (int a = 0; a < m; a++)
        for (int b = 0; b < m; b++) {
            double v = e->P[(long)cl[a] * LDP + cl[b]];
            for (int r = 0; r < k; r++) v -= X[a][r] * X[b][r];
            S[a * m + b] = v;
            if (a == b && e->P[(long)cl[a] * LDP + cl[a]] > dmax) dmax = e->P[(long)cl[a] * LDP + cl[a]];
        }
    if (m == 0) return 1;
    for (int a = 0; a < m; a++)
        for (int b = a + 1; b < m; b++) S[a * m + b] = S[b * m + a] = 0.5 * (S[a * m + b] + S[b * m + a]);
    if (sfm_sym_eig(S, m, m, wv, Vv) != SFM_OK) return 0;
    for (int a = 0; a < m; a++)
        if (wv[a] < -1e-9 * dmax) return 0;
    return 1;
}

static void test_zero_gain(void)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.fix_ref_directions = SFM_GAUGE_DEFERRED;   /* three directions frozen, as (3.2) switches them */
    sfm_ekf_init(&E, &p);
    make_scene(30);
    sfm_meas_t m[64];
    memset(m, 0, sizeof m);
    int nm = project(0, NULL, 30, m, 0.0);
    sfm_ekf_process(&E, 0.0, m, nm);
    /* past the start and the transient (the deferred gauge frozen) */
    int t1 = 1;
    for (; t1 < 150 && !(E.dirs_fixed && (int)E.st.frames > E.st.last_reset_frame + p.transient_frames + 1); t1++) {
        nm = project(t1, NULL, 30, m, 1e-3);
        sfm_ekf_process(&E, t1 / 30.0, m, nm);
    }
    CHECK(E.dirs_fixed, "the filter did not start and fix its gauge by frame %d", t1);
    /* make feature 5 a reference by hand, as (3.2) does on a switch */
    int j = 5;
    sfm_ekf_make_reference(&E, j, SFM_ROLE_DIR | SFM_ROLE_DEPTH);
    int iy = E.f[j].iy, ir = E.f[j].il;
    CHECK(iy >= 0 && ir >= 0, "feature 5 should have states");
    double y0 = E.x[iy], y1 = E.x[iy + 1], r = E.x[ir];
    for (int t = t1; t < t1 + 40; t++) {
        nm = project(t, NULL, 30, m, 1e-3);
        sfm_ekf_process(&E, t / 30.0, m, nm);
        int n = E.n;
        int zero = E.gain_white_max[iy] == 0.0 && E.gain_white_max[iy + 1] == 0.0 && E.gain_white_max[ir] == 0.0;
        CHECK(E.gain_white_max[ir - 1 > 12 ? 13 : 0] >= 0.0, "gain diagnostics");
        int others = 0;
        for (int c = 0; c < n; c++) others += E.gain_white_max[c] > 0.0;
        CHECK(others > n / 2, "gain diagnostics not filled (%d of %d states)", others, n);
        CHECK(zero, "gain of reference states is not exactly zero at frame %d", t);
        int rowzero = 1;
        for (int c = 0; c < n; c++)
            rowzero &= E.P[(long)ir * LDP + c] == 0.0 && E.P[(long)c * LDP + ir] == 0.0 &&
                       E.P[(long)iy * LDP + c] == 0.0;
        CHECK(rowzero, "P rows of reference states not zero at frame %d", t);
    }
    CHECK(E.x[iy] == y0 && E.x[iy + 1] == y1 && E.x[ir] == r, "reference states moved: eq. (5) violated");
}

/* The turnover scenes' start: the filter, 40 points, all of them alive. */
static void scene_setup(const sfm_ekf_params_t *p, int alive[64], sfm_meas_t m[64])
{
    CHECK(sfm_ekf_init(&E, p) == SFM_OK, "init");
    make_scene(40);
    for (int i = 0; i < 64; i++) alive[i] = i < 40;
    memset(m, 0, 64 * sizeof *m);
}

/* scene_setup with the default parameters and a 1e-3 pixel-noise model */
static void scene_setup_default(int alive[64], sfm_meas_t m[64])
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.meas_var = 1e-6;
    scene_setup(&p, alive, m);
}

/* depth_free 0: the stand-in's depth is frozen (row and column of P zero,
 * its relative variance kept for the output in lost_w); 1: it stays a state
 * with its variance, nothing in lost_w. Either way the start's own reference
 * comes back with its depth fixed. */
static void test_switch_and_spd(int depth_free)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.meas_var = 1e-6;
    p.depth_free = depth_free;
    int alive[64];
    sfm_meas_t m[64];
    scene_setup(&p, alive, m);
    int spd_ok = 1, sym_ok = 1, finite_ok = 1;
    uint32_t ref0 = 0;
    /* the events run on the filter's clock: frames since its start */
    int ts = -1;
    for (int t = 0; t < 400; t++) {
        if (ts < 0 && E.st.initialized) ts = t;
        int a = ts < 0 ? -1 : t - ts;
        if (a == 60) alive[0] = 0;                 /* the depth reference leaves */
        if (a == 120) alive[0] = 1;                /* and comes back */
        if (a > 40 && a % 7 == 0) alive[(a / 7) % 39 + 1] = 0;   /* lifetimes */
        if (a > 40 && a % 7 == 3) alive[((a - 3) / 7) % 39 + 1] = 1;
        int nm = project(t, alive, 40, m, 1e-3);
        CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process failed at %d", t);
        if (E.st.initialized && ts < 0) ref0 = E.f[0].id;
        if (!p_psd_clones(&E)) spd_ok = 0;   /* the cameras tau held (sub_clone) are copies */
        for (int i = 0; i < E.n; i++)
            for (int k = 0; k < E.n; k++)
                if (E.P[(long)i * LDP + k] != E.P[(long)k * LDP + i]) sym_ok = 0;
        double R[9], pw[3];
        sfm_ekf_pose(&E, R, pw);
        for (int i = 0; i < 3; i++) finite_ok &= isfinite(pw[i]) != 0;
        if (a == 61) {
            CHECK(E.st.switches >= 1, "no switch after the reference was lost");
            int holder = -1;
            for (int k = 0; k < E.nf; k++) if (E.f[k].roles & SFM_ROLE_DEPTH) holder = k;
            CHECK(holder >= 0 && E.f[holder].id != ref0, "no stand-in holds the scale");
            if (holder >= 0) {
                const int il = E.f[holder].il;
                CHECK(il >= 0, "the stand-in's depth is not a state");
                if (il >= 0 && depth_free)
                    CHECK(E.P[(long)il * LDP + il] > 0.0 && E.q[il] > 0.0 && E.lost_w == 0.0,
                          "depth_free: the stand-in's depth was frozen (var %g, q %g, lost_w %g)",
                          E.P[(long)il * LDP + il], E.q[il], E.lost_w);
                if (il >= 0 && !depth_free)
                    CHECK(E.P[(long)il * LDP + il] == 0.0 && E.q[il] == 0.0 && E.lost_w > 0.0,
                          "default: the stand-in's depth not frozen (var %g, q %g, lost_w %g)",
                          E.P[(long)il * LDP + il], E.q[il], E.lost_w);
            }
        }
        if (a == 122) {
            CHECK(E.st.switch_backs >= 1, "no switch-back when the former reference returned");
            int k0 = sfm_ekf_find(&E, ref0);
            CHECK(k0 >= 0 && (E.f[k0].roles & SFM_ROLE_DEPTH), "former reference does not hold the scale again");
            CHECK(k0 >= 0 && E.f[k0].il < 0, "the start's reference came back with its depth free (depth_free %d)",
                  depth_free);
            int holders = 0;
            for (int k = 0; k < E.nf; k++) holders += (E.f[k].roles & SFM_ROLE_DEPTH) != 0;
            CHECK(holders == 1, "%d features hold the scale", holders);
        }
    }
    CHECK(spd_ok, "P lost positive (semi-)definiteness through removal/insertion");
    CHECK(sym_ok, "P not exactly symmetric");
    CHECK(finite_ok, "non-finite pose");
    CHECK(E.st.inserted > 0, "no feature was inserted from a subfilter");
    CHECK(E.st.removed > 0, "no feature was removed");
    CHECK(E.st.resets == 0, "unexpected reset");
}

/* sub_clone: the subfilters' cameras tau as state copies. Through the
 * same scene: P stays symmetric and positive definite, features enter, no
 * reset, and the book-keeping holds every frame: each slot in use is six
 * states referenced by exactly its subfilters, a dormant one six zero rows
 * of P referenced by none, and the state size is the features' states plus
 * six per slot. */
static void test_sub_clone(void)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.meas_var = 1e-6;
    p.sub_clone = 1;
    int alive[64];
    sfm_meas_t m[64];
    scene_setup(&p, alive, m);
    int spd_ok = 1, sym_ok = 1, book_ok = 1, max_slots = 0;
    for (int t = 0; t < 300; t++) {
        if (t > 90 && t % 7 == 0) alive[(t / 7) % 39 + 1] = 0;   /* lifetimes */
        if (t > 90 && t % 7 == 3) alive[((t - 3) / 7) % 39 + 1] = 1;
        int nm = project(t, alive, 40, m, 1e-3);
        CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process failed at %d", t);
        if (!p_psd_clones(&E)) spd_ok = 0;
        for (int i = 0; i < E.n; i++)
            for (int k = 0; k < E.n; k++)
                if (E.P[(long)i * LDP + k] != E.P[(long)k * LDP + i]) sym_ok = 0;
        if (!E.st.initialized) continue;
        int slots = 0, nstate = SFM_MOTION_DIM + SFM_CLONE_DIM + (E.i_kappa >= 0);
        for (int k = 0; k < E.nf; k++) nstate += (E.f[k].iy >= 0 ? 2 : 0) + (E.f[k].il >= 0);
        for (int c = 0; c < SFM_SUB_CLONES; c++) {
            int users = 0;
            for (int i = 0; i < SFM_MAX_SUBFILTERS; i++) users += E.sub[i].state && E.sub[i].clone == c;
            if (E.clone_ix[c] >= 0 && E.clone_refs[c] > 0) { slots++; nstate += 6; book_ok &= users == E.clone_refs[c]; }
            else if (E.clone_ix[c] >= 0) {                 /* dormant: zero rows, nobody's */
                nstate += 6;
                book_ok &= users == 0;
                for (int a = 0; a < 6; a++)
                    for (int j = 0; j < E.n; j++) book_ok &= E.P[(long)(E.clone_ix[c] + a) * LDP + j] == 0.0;
            } else
                book_ok &= users == 0;
        }
        book_ok &= nstate == E.n;
        if (slots > max_slots) max_slots = slots;
    }
    printf("  sub_clone: %u inserted, at most %d cameras tau held at once, n %d at the end\n",
           (unsigned)E.st.inserted, max_slots, E.n);
    CHECK(spd_ok, "sub_clone: P not positive semi-definite (the rest definite, the copies given the rest semi-definite)");
    CHECK(sym_ok, "sub_clone: P not exactly symmetric");
    CHECK(book_ok, "sub_clone: slot book-keeping broken (refs, users or state size)");
    CHECK(max_slots > 0, "sub_clone: no camera tau was ever held");
    CHECK(E.st.inserted > 0, "sub_clone: no feature was inserted");
    CHECK(E.st.resets == 0, "sub_clone: unexpected reset");
}

static void test_bad_input(void)
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    p.meas_var = -1.0;
    CHECK(sfm_ekf_init(&E, &p) == SFM_E_ARG, "negative variance accepted");
    sfm_ekf_default_params(&p);
    p.max_features = SFM_MAX_FEATURES + 1;
    CHECK(sfm_ekf_init(&E, &p) == SFM_E_ARG, "too many features accepted");
    CHECK(sfm_ekf_init(NULL, &p) == SFM_E_ARG, "NULL accepted");
    sfm_ekf_default_params(&p);
    sfm_ekf_init(&E, &p);
    make_scene(20);
    sfm_meas_t m[64];
    memset(m, 0, sizeof m);
    int nm = project(0, NULL, 20, m, 0.0);
    CHECK(sfm_ekf_process(&E, 1.0, m, nm) == SFM_OK, "first frame");
    CHECK(sfm_ekf_process(&E, 1.0, m, nm) == SFM_E_TIME, "repeated timestamp accepted");
    CHECK(sfm_ekf_process(&E, 0.5, m, nm) == SFM_E_TIME, "timestamp going back accepted");
    m[3].x = NAN;
    CHECK(sfm_ekf_process(&E, 2.0, m, nm) == SFM_E_ARG, "NaN measurement accepted");
    CHECK(sfm_ekf_process(&E, NAN, m, nm) == SFM_E_ARG, "NaN time accepted");
    CHECK(sfm_ekf_process(&E, 3.0, m, -1) == SFM_E_ARG, "negative count accepted");
    CHECK(sfm_ekf_process(&E, 3.0, m, SFM_MAX_FRAME_MEAS + 1) == SFM_E_ARG, "too many measurements accepted");
    /* a wide ray must be a unit bearing (sfm_meas_t.wide) */
    m[3].x = 0.0;
    m[3].wide = 1;
    m[3].b[0] = 0.0; m[3].b[1] = 0.0; m[3].b[2] = 0.5;
    CHECK(sfm_ekf_process(&E, 4.0, m, nm) == SFM_E_ARG, "a wide ray that is not a unit vector accepted");
    m[3].b[2] = NAN;
    CHECK(sfm_ekf_process(&E, 4.0, m, nm) == SFM_E_ARG, "a NaN bearing accepted");
    m[3].b[0] = 0.6; m[3].b[1] = 0.0; m[3].b[2] = -0.8;   /* 127 degrees off the axis */
    CHECK(sfm_ekf_process(&E, 4.0, m, nm) == SFM_OK, "a unit bearing beyond 90 degrees refused");
}

/* The filter at its defaults on make_scene(n), no measurement yet. */
static void default_filter_scene(int n, sfm_meas_t m[64])
{
    sfm_ekf_params_t p;
    sfm_ekf_default_params(&p);
    sfm_ekf_init(&E, &p);
    make_scene(n);
    memset(m, 0, 64 * sizeof m[0]);
}

static void test_divergence(void)
{
    sfm_meas_t m[64];
    default_filter_scene(30, m);
    int nan_seen = 0, corrupted = 0;
    for (int t = 0; t < 300; t++) {
        int nm = project(t, NULL, 30, m, 1e-3);
        if (t >= 100 && t < 140)            /* the tracker goes mad */
            for (int i = 0; i < nm; i++) { m[i].x = 0.5 * ur(); m[i].y = 0.5 * ur(); }
        if (t >= 150 && E.st.initialized && !corrupted) { E.x[0] = NAN; corrupted = 1; }   /* corrupt state */
        sfm_ekf_process(&E, t / 30.0, m, nm);
        double R[9], pw[3];
        sfm_ekf_pose(&E, R, pw);
        for (int i = 0; i < 3; i++) if (!isfinite(pw[i])) nan_seen = 1;
        for (int i = 0; i < 9; i++) if (!isfinite(R[i])) nan_seen = 1;
        CHECK(E.st.quality >= 0 && E.st.quality <= 100, "quality out of range");
    }
    CHECK(!nan_seen, "a non-finite pose was emitted");
    CHECK(corrupted, "the filter had not started again after the mad tracker by frame 300");
    CHECK(E.st.resets >= 2, "divergence not detected: %u resets", E.st.resets);
    CHECK(E.st.initialized, "not re-initialized after divergence");
}

/* The health check's Cholesky, spread over frames (state_healthy,
 * SFM_HEALTH_WORK). sfm_chol_part a little at a time gives sfm_chol's
 * factor bit for bit and fails where it fails; in the filter, with 60
 * features, the factor of a check runs over several frames and a clean run
 * never resets. */
static void test_health_spread(void)
{
    enum { N = 180 };
    static double A[N * N], B[N * N], C[N * N];
    for (int i = 0; i < N * N; i++) C[i] = ur();
    for (int i = 0; i < N; i++)          /* A = C C^T + N I: positive definite */
        for (int j = 0; j < N; j++) {
            double v = i == j ? N : 0.0;
            for (int k = 0; k < N; k++) v += C[i * N + k] * C[j * N + k];
            A[i * N + j] = B[i * N + j] = v;
        }
    CHECK(sfm_chol(A, N, N) == SFM_OK, "sfm_chol refused a positive definite matrix");
    int j = 0, calls = 0;
    while (j < N && calls < 10 * N) {
        CHECK(sfm_chol_part(B, N, N, &j, 2.0e4) == SFM_OK, "sfm_chol_part refused it at column %d", j);
        calls++;
    }
    CHECK(j == N && calls > 5, "sfm_chol_part: %d calls, column %d", calls, j);
    CHECK(!memcmp(A, B, sizeof A), "sfm_chol_part's factor differs from sfm_chol's");
    memset(B, 0, sizeof B);              /* indefinite: -1 at (100, 100) */
    for (int i = 0; i < N; i++) B[i * N + i] = i == 100 ? -1.0 : 1.0;
    j = 0;
    sfm_status_t st = SFM_OK;
    for (calls = 0; calls < 10 * N && st == SFM_OK && j < N; calls++) st = sfm_chol_part(B, N, N, &j, 2.0e4);
    CHECK(st == SFM_E_NUMERIC && j == 100, "sfm_chol_part on an indefinite matrix: status %d at column %d", (int)st, j);

    sfm_meas_t m[64];
    default_filter_scene(60, m);
    int factor_frames = 0, longest = 0, run = 0;
    for (int t = 0; t < 300; t++) {
        int nm = project(t, NULL, 60, m, 1e-3);
        CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process failed at %d", t);
        factor_frames += E.health_active;
        run = E.health_active ? run + 1 : 0;
        if (run > longest) longest = run;
    }
    printf("  health: n %d at the end, %d frames with a check's factor in progress, at most %d in a row\n", E.n,
           factor_frames, longest);
    CHECK(longest >= 1 && longest < SFM_HEALTH_FRAMES, "a check's factor ran %d frames in a row", longest);
    CHECK(E.st.resets == 0, "%u resets in a clean run", E.st.resets);
}

static void test_determinism(void)
{
    sim_config_t c;
    sim_default_config(&c);
    c.motion = SIM_GENERAL; c.frames = 300; c.trials = 1; c.insert_rate = 10;
    char err[256];
    static char buf1[1 << 20], buf2[1 << 20], buf3[1 << 20];
    for (int r = 0; r < 3; r++) {
        FILE *f = fmemopen(r == 0 ? buf1 : r == 1 ? buf2 : buf3, sizeof buf1, "w");
        c.csv = f;
        /* the third run with the scalar covariance downdate (simd 0): the
         * AVX2 one, where the CPU has it, must give the same bits */
        c.nparams = 0;
        if (r == 2) c.params[c.nparams++] = "simd=0";
        sim_result_t res;
        CHECK(sim_run(&c, &res, err, sizeof err) == 0, "sim failed: %s", err);
        fclose(f);
    }
    CHECK(strlen(buf1) > 1000 && strcmp(buf1, buf2) == 0, "two runs of the same input differ");
    CHECK(strcmp(buf1, buf3) == 0, "the scalar and the SIMD covariance downdate differ");
}

/* The start's window ends early when half of the anchor's tracks are gone
 * (start.c): on the sideways scene the start waits for the relief and for
 * linearity, to the end of the 60-frame window here; with 25 of the 40
 * tracks lost at frame 30 it starts within four frames of the loss instead
 * of waiting while the geometry dwindles. */
static void test_start_window(void)
{
    int start[2] = { -1, -1 };
    for (int run = 0; run < 2; run++) {
        int alive[64];
        sfm_meas_t m[64];
        scene_setup_default(alive, m);
        for (int t = 0; t < 90 && start[run] < 0; t++) {
            if (run == 1 && t == 30)
                for (int i = 15; i < 40; i++) alive[i] = 0;
            int nm = project(t, alive, 40, m, 1e-3);
            CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process failed at %d", t);
            if (E.st.initialized) start[run] = t;
        }
    }
    printf("test_ekf: start at frame %d with every track, %d with 25 of 40 lost at frame 30\n", start[0], start[1]);
    CHECK(start[0] > 40, "the full scene started at frame %d: the window is no longer exercised", start[0]);
    /* two frames for the solve and its adjustment, two more when the
     * relief is unsettled there (start.c, start_compare) */
    CHECK(start[1] >= 30 && start[1] <= 34, "with half the anchor's tracks gone at frame 30 the start came at %d",
          start[1]);
}

/* sfm_ekf_motion_cov: the camera's motion over the last frame in its own
 * frame is the state's -s_o V and -omega (model (1)), the quantities the
 * ODOMETRY message sends as velocity and body rates. Checked against the
 * output poses' own difference R_wc(t)^T (p_wc(t) - p_wc(t-1)) and the
 * truth's direction (the camera moves along +x here, without turning), and
 * its covariance symmetric with a positive diagonal. */
static void test_motion_cov(void)
{
    int alive[64];
    sfm_meas_t m[64];
    scene_setup_default(alive, m);
    (void)alive;
    double prevp[3] = { 0 }, worst_rel = 0.0, worst_dir = 1.0, worst_w = 0.0, rels[160];
    int have_prev = 0, n = 0, cov_ok = 1;
    for (int t = 0; t < 160; t++) {
        int nm = project(t, NULL, 40, m, 1e-3);
        CHECK(sfm_ekf_process(&E, t / 30.0, m, nm) == SFM_OK, "process failed at %d", t);
        if (!E.st.pose_valid) { have_prev = 0; continue; }
        double R[9], pw[3], d[3], w[3], C[36];
        sfm_ekf_pose(&E, R, pw);
        sfm_ekf_motion_cov(&E, d, w, C);
        for (int i = 0; i < 6; i++) {
            cov_ok &= C[i * 6 + i] > 0.0 && isfinite(C[i * 6 + i]);
            for (int j = 0; j < 6; j++) cov_ok &= C[i * 6 + j] == C[j * 6 + i];
        }
        const double speed = 0.15 * 2.0 * M_PI / 200.0 * fabs(sin(2.0 * M_PI * t / 200.0));
        if (have_prev && t > 90 && speed > 0.5 * 0.15 * 2.0 * M_PI / 200.0) {
            double dw[3] = { pw[0] - prevp[0], pw[1] - prevp[1], pw[2] - prevp[2] }, fd[3];
            for (int i = 0; i < 3; i++) fd[i] = R[0 * 3 + i] * dw[0] + R[1 * 3 + i] * dw[1] + R[2 * 3 + i] * dw[2];
            const double nf = sqrt(fd[0] * fd[0] + fd[1] * fd[1] + fd[2] * fd[2]);
            const double nd = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            const double e = sqrt((d[0] - fd[0]) * (d[0] - fd[0]) + (d[1] - fd[1]) * (d[1] - fd[1]) +
                                  (d[2] - fd[2]) * (d[2] - fd[2])) / nf;
            /* the truth moves the camera along +x while t < 100, along -x after */
            const double dir = (t < 100 ? 1.0 : -1.0) * d[0] / nd;
            if (e > worst_rel) worst_rel = e;
            rels[n] = e;
            if (dir < worst_dir) worst_dir = dir;
            const double wn = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            if (wn > worst_w) worst_w = wn;
            n++;
        }
        memcpy(prevp, pw, sizeof prevp);
        have_prev = 1;
    }
    sfm_sort(rels, n);
    const double med_rel = n > 0 ? rels[n / 2] : INFINITY;
    printf("test_ekf: motion over a frame: %d frames, -s_o V against the poses' difference: median %.3f of it "
           "(max %.3f: the difference carries each update's correction), direction cosine with the truth >= %.4f, "
           "|omega| <= %.2e rad\n", n, med_rel, worst_rel, worst_dir, worst_w);
    CHECK(n > 20, "only %d frames compared", n);
    CHECK(med_rel < 0.25, "the state's motion is %.3f of the poses' difference away from it (median)", med_rel);
    /* the sign (a reversed V points at -1); the frame is checked where the
     * camera turns, tests/test_fc.py's orbit (the velocity within 15 % of
     * the motion's) */
    CHECK(worst_dir > 0.9, "the state's motion points %.4f along the truth's", worst_dir);
    CHECK(worst_w < 1e-3, "a camera that does not turn has a rotation rate of %.2e rad per frame", worst_w);
    CHECK(cov_ok, "the motion covariance is not symmetric with a positive diagonal");
}

int main(void)
{
    test_zero_gain();
    test_switch_and_spd(0);
    test_switch_and_spd(1);
    test_sub_clone();
    test_bad_input();
    test_divergence();
    test_health_spread();
    test_determinism();
    test_start_window();
    test_motion_cov();
    return CHECK_DONE("test_ekf");
}
