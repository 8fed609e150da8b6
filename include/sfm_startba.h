/* sfm_startba.h - the start's window bundle adjustment.
 *
 * The two-view solve (sfm_twoview.h) uses the anchor a and the current
 * frame k only; the frames between them serve only to pick the relief. On
 * the paper's sideways and fixating scenes the start therefore came 60
 * frames after the anchor with the relief-rotation error of two views
 * (0.035 and 0.041 rad), where a bundle adjustment of the same 60 frames
 * of tracks gives 0.003 rad (docs/EVAL.md): the filter inherited an error
 * ten times what the data allowed, and took 60 more frames to work it off.
 *
 * This module adjusts jointly the anchor's points and the poses of every
 * frame the start kept (the current frame k, the previous frame k-1 for the
 * velocities, and up to SFM_START_KEYFRAMES keyframes between), so the
 * filter starts from the window's own optimum and its joint covariance,
 * marginalized onto what the filter holds (the pose of k and the points):
 * the paper's 3.3 asks the initial condition to be "as good as the filter
 * needs"; this is the best the frames so far can give.
 *
 * Model and units are the two-view solve's: a point is X_a = [y0; 1] /
 * lambda in the anchor camera; camera c sees lambda X_c = R_c [y0; 1] +
 * lambda T_c, h = pi(X_c), R_c = exp(Omega_c^). The anchor itself measures
 * y0 directly; a weak prior on each inverse depth keeps points of little
 * parallax regular; the reference pair's lambda is fixed (the scale
 * gauge). Normalized image coordinates, angles in radians, lengths in
 * reference units. Huber weights at 2 sigmas.
 *
 * Cost: one Levenberg-Marquardt system is O(N C^2) to assemble (the Schur
 * complement on the points' 3 x 3 blocks) plus O(C^3) to factor, C <=
 * SFM_STARTBA_CAMS; the number of systems is the caller's bound. The full
 * covariance (sfm_startba_cov_prepare) is O(N C^2) more, done only at the
 * frame the filter starts. */
#ifndef SFM_STARTBA_H
#define SFM_STARTBA_H

#include "sfm_config.h"
#include "sfm_status.h"
#include "sfm_twoview.h"

#define SFM_STARTBA_DIM (6 * SFM_STARTBA_CAMS)

typedef struct {
    double T[SFM_STARTBA_CAMS][3], Om[SFM_STARTBA_CAMS][3];  /* anchor -> camera c (reference units, rad) */
    double y0[SFM_MAX_FEATURES][2], lam[SFM_MAX_FEATURES];    /* anchor frame: normalized, 1 / reference units */
} sfm_startba_sol_t;

typedef struct {
    int n, ncam, ref;
    int act[SFM_MAX_FEATURES];
    unsigned char obs[SFM_STARTBA_CAMS][SFM_MAX_FEATURES];   /* camera c measures point i */
    sfm_startba_sol_t s;            /* the solution */
    double cost;                    /* robust cost at the solution (squared sigmas) */
    int systems;                    /* Levenberg-Marquardt systems solved */
    /* the last accepted system gained under 0.05 squared sigmas (within
     * ~0.1 of its own sigma of the minimum): only then does the covariance
     * describe the solution's error */
    int converged;
    double rms_sigma;               /* RMS residual per coordinate, in sigmas */
    int n_obs;                      /* image measurements used (the anchor's included) */
    /* 75th percentile of sigma(lambda) / lambda over the points, the
     * reference excluded (sfm_twoview_t's start criterion) */
    double lambda_rel_sigma_q75;
    /* covariance at the solution (the undamped Gauss-Newton system):
     * Cov(cameras) = Sig, Cov(p_i, cameras) = -Bf_i Sig,
     * Cov(p_i, p_j) = Hinv_i delta_ij + Bf_i Sig Bf_j^T, p = (y0 x, y0 y, lambda) */
    double Sig[SFM_STARTBA_DIM * SFM_STARTBA_DIM];
    double Hinv[SFM_MAX_FEATURES][9];
    double Bf[SFM_MAX_FEATURES][3 * SFM_STARTBA_DIM];
    double BS[SFM_MAX_FEATURES][3 * SFM_STARTBA_DIM];   /* Bf_i Sig, after sfm_startba_cov_prepare */
    int cov_ready;
    /* scratch (the caller owns all memory) */
    sfm_startba_sol_t trial;
    double S[SFM_STARTBA_DIM * SFM_STARTBA_DIM], L[SFM_STARTBA_DIM * SFM_STARTBA_DIM];
    double Hci[SFM_MAX_FEATURES][SFM_STARTBA_CAMS][18];
    double gi[SFM_MAX_FEATURES][3], dp[SFM_MAX_FEATURES][3];
    double gc[SFM_STARTBA_DIM], dc[SFM_STARTBA_DIM];
} sfm_startba_t;

/* Adjust the window. Camera 0 is frame k (pairs' zk, every active pair);
 * cameras 1..nv are views[0..nv-1] (their z where seen). init gives the
 * starting point: camera poses init->T/Om[0..nv], points init->y0/lam for
 * the active pairs (act[i]); ref is an active pair whose lambda stays at
 * init->lam[ref]. Every camera's pose is first resected on the initial
 * points (views with fewer than 6 active points seen are left out: b->obs
 * all 0 for them, and their pose stays the guess). Then at most `systems`
 * Levenberg-Marquardt systems, and the covariance of the solution.
 * SFM_E_ARG: n > SFM_MAX_FEATURES or nv + 1 > SFM_STARTBA_CAMS;
 * SFM_E_STATE: no solution (a point behind a camera at the start, a
 * singular system). */
sfm_status_t sfm_startba_solve(sfm_startba_t *b, const sfm_tv_pair_t *pr, int n, const int *act, int ref,
                               const sfm_tv_view_t *views, int nv, const sfm_startba_sol_t *init,
                               const sfm_tv_params_t *p, int systems);

/* Bf_i Sig for every point: needed by sfm_startba_cov_pp. */
void sfm_startba_cov_prepare(sfm_startba_t *b);

/* Covariance of point i's (y0, lambda) with point j's (3 x 3, row-major). */
void sfm_startba_cov_pp(const sfm_startba_t *b, int i, int j, double C[9]);

/* Covariance of camera c's pose [T; Omega] (6 x 6), and the regression of
 * every point on camera c: B_i with Cov(pose_c, p_i) = -Cov(pose_c) B_i^T
 * (3 x 6, the form sfm_twoview_t holds). 0 when the block is singular. */
int sfm_startba_cam_cov(const sfm_startba_t *b, int c, double C[36]);
int sfm_startba_regression(const sfm_startba_t *b, int c, int i, double B[18]);

#endif
