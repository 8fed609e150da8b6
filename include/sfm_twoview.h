/* sfm_twoview.h - the filter's start: structure and motion from two views.
 *
 * The paper initializes (7) at the first frame with every depth rho = 1 and
 * V = omega = 0, and lets the filter converge during a 30-frame transient
 * (3.3). That prior is right only for a camera at rest, and with a narrow
 * field of view the first frames cannot tell the relief of the structure
 * from the rotation (the bas-relief and Necker ambiguities of 4.1): the
 * linearized filter then settles in a wrong branch. This module instead
 * waits for parallax between an anchor frame a and the current frame k and
 * solves the two-view problem there, where geometry, not a prior, settles
 * it:
 *   1. rotation-only fit (Procrustes on the bearings) and the residual
 *      parallax of each track;
 *   2. two candidate motions: that rotation with the translation direction
 *      from a 2-point RANSAC, and an 8-point essential matrix from RANSAC
 *      (its four decompositions resolved by cheirality);
 *   3. for each candidate, a two-view bundle adjustment of the pose of k and
 *      of every inlier's (y0, lambda) in the anchor frame (Gauss-Newton with
 *      the Schur complement on the pose, Huber weights), the scale fixed by
 *      the reference point's inverse depth; the lower cost wins;
 *   4. the joint covariance of the solution (the inverse of the Gauss-Newton
 *      information matrix, assembled block by block through the Schur
 *      complement);
 *   5. the pose of the previous frame by Gauss-Newton resection on that
 *      structure, for the velocities V and omega of model (2).
 * Every loop has a fixed bound (RANSAC hypotheses, iterations), so one call
 * costs O(N) plus O(N^2) for the covariance, whatever happened before.
 *
 * Conventions are the filter's (sfm_ekf.h): normalized image coordinates z;
 * a point is X_a = [y0; 1] / lambda in the anchor camera (inverse depth
 * lambda, paper model (2) with rho = 1 / lambda); the camera at k sees
 * X_k = R X_a + T, so h = pi(R [y0; 1] + lambda T); rotations as exponential
 * coordinates Omega, R = exp(Omega^). Units: the scale is fixed by the
 * reference point's inverse depth (reference units), angles in radians. */
#ifndef SFM_TWOVIEW_H
#define SFM_TWOVIEW_H

#include <stdint.h>

#include "sfm_config.h"
#include "sfm_status.h"

/* One track seen in the anchor frame and in the current frame. */
typedef struct {
    double za[2];   /* anchor frame, normalized */
    double zk[2];   /* current frame k, normalized */
    double zp[2];   /* previous frame k-1, normalized (when has_p) */
    int has_p;
    double var;     /* isotropic measurement variance, normalized units^2 */
} sfm_tv_pair_t;

/* One candidate's unknowns (the solver's working copy). */
typedef struct {
    double T[3], Om[3];
    double y0[SFM_MAX_FRAME_MEAS][2], lam[SFM_MAX_FRAME_MEAS];
} sfm_tv_sol_t;

typedef struct {
    int ransac_iters;   /* hypotheses per candidate model */
    int ba_iters;       /* Gauss-Newton iterations per candidate */
    double gate_chi2;   /* inlier gate on a view's 2-dof residual (in sigmas^2) */
    double lambda_prior;/* prior inverse depth of a point (1 / typical depth) */
    double lambda_prior_rel; /* its relative standard deviation (weak: 1) */
    double ref_lambda;  /* inverse depth of the reference point (scale gauge) */
    uint64_t seed;      /* RANSAC sampling (deterministic per call) */
    /* A warm start, or NULL: the caller's previous solution for the same
     * anchor mapped onto these pairs (caller's gauge; warm_ok[i] where pair
     * i has its y0, lambda), bundle-adjusted as one more candidate. The
     * start solves a growing two-view problem frame after frame; from the
     * last frame's optimum each frame's iterations add up, where the
     * RANSAC candidates alone restart in the relief valley, along which
     * Levenberg-Marquardt crawls (100 -> 59 squared sigmas in 12 systems on
     * the paper's fixating scene, not converged). */
    const sfm_tv_sol_t *warm;
    const unsigned char *warm_ok;
    /* The RANSAC families to run: -1 all, else one of 0 (rotation +
     * 2-point), 1 (essential matrix), 2 (homography). A caller that solves
     * every frame cycles them: the warm start carries the best so far, and
     * each frame costs two candidates instead of five (one on the first
     * solve, which has no warm start). */
    int family;
} sfm_tv_params_t;

typedef struct {
    int n;                          /* pairs given */
    int ok;                         /* a solution was found */
    int ref;                        /* pair holding the scale (lambda fixed) */
    int inlier[SFM_MAX_FRAME_MEAS];
    int n_inliers;
    double y0[SFM_MAX_FRAME_MEAS][2];  /* refined direction in the anchor frame */
    double lambda[SFM_MAX_FRAME_MEAS]; /* inverse depth in the anchor frame */
    double T[3], Omega[3];          /* anchor -> camera k */
    double Tp[3], Omegap[3];        /* anchor -> camera k-1 (resection) */
    int has_prev;                   /* Tp, Omegap valid */
    double Cp_prev[36];             /* covariance of [Tp; Omegap] given the structure */
    double cost;                    /* final robust cost (sum of squared sigmas) */
    double rms_sigma;               /* RMS residual of the inliers, in sigmas */
    double parallax_median;         /* rad, after the rotation-only fit */
    /* 75th percentile of sigma(lambda) / lambda over inliers: a start needs
     * three depths in four determined, not half; with the median the filter
     * inherited near-free depths that its linearization then misplaced
     * (forward scene, docs/EVAL.md) */
    double lambda_rel_sigma_q75;
    int candidate;                  /* 0: rotation + 2-point, 1: essential matrix, 2-3: homography, 4: warm start */
    /* cost of the best mirrored-relief alternative minus the solution's
     * (squared sigmas: a log-likelihood ratio); INFINITY when none exists */
    double ambiguity;
    /* the empirical depth prior the solution used (inverse depth, relative sd) */
    double lambda_prior_used, lambda_prior_rel_used;
    /* covariance pieces (the information matrix's Schur form):
     * Cov(pose) = Sinv, Cov(pose, p_i) = -Sinv B_i^T, Cov(p_i, p_j) =
     * Hii^-1 delta_ij + B_i Sinv B_j^T, p_i = (y0 x, y0 y, lambda). */
    double Sinv[36];
    double B[SFM_MAX_FRAME_MEAS][18];  /* H_ii^-1 H_ip, 3x6 */
    double Hinv[SFM_MAX_FRAME_MEAS][9];
    /* the solution and its relief alternative, in the bundle adjustment's
     * scale gauge (pair ba_ref); the caller's preferred reference */
    sfm_tv_sol_t best, alt;
    int has_alt, flipped, ba_ref, caller_ref;
    /* scratch (the caller owns all memory) */
    sfm_tv_sol_t sol[5], trial, work;
    double Hpi[SFM_MAX_FRAME_MEAS][18], gi[SFM_MAX_FRAME_MEAS][3], dpt[SFM_MAX_FRAME_MEAS][3];
    int inl[5][SFM_MAX_FRAME_MEAS], act[SFM_MAX_FRAME_MEAS];
    double cvec[SFM_MAX_FRAME_MEAS][3];
} sfm_twoview_t;

void sfm_twoview_default_params(sfm_tv_params_t *p);

/* A point (y0, lambda) of the anchor in a camera (R = exp(Omega^), T):
 * h = pi(R [y0; 1] + lambda T), and when Jp is not NULL its Jacobians in
 * (T, Omega) (2 x 6; Omega additive, dX/dOmega = -(R y)^ J_l, Jl =
 * sfm_so3_jl(Omega)) and in (y0, lambda) (2 x 3). 0 when the point is not
 * in front of the camera. */
int sfm_twoview_project(const double R[9], const double Jl[9], const double T[3], const double y0[2], double lam,
                        double h[2], double Jp[12], double Ji[6]);

/* Median parallax (rad) of the pairs after the best rotation-only fit;
 * R (world-free, anchor -> current) receives that rotation. O(n). */
double sfm_twoview_parallax(const sfm_tv_pair_t *pr, int n, double R[9]);

/* Solve the two-view problem for n pairs (n <= SFM_MAX_FRAME_MEAS); ref is
 * the preferred scale reference (used when it is an inlier, else the
 * first inlier). tv->ok = 1 on success; SFM_E_STATE when no candidate
 * gives a consistent solution (too few inliers, points behind a camera). */
sfm_status_t sfm_twoview_solve(const sfm_tv_pair_t *pr, int n, int ref, const sfm_tv_params_t *p,
                               sfm_twoview_t *tv);

/* More views of the same tracks between the anchor and k (z[i] for pair i
 * when seen[i]). */
typedef struct {
    double z[SFM_MAX_FRAME_MEAS][2];
    unsigned char seen[SFM_MAX_FRAME_MEAS];
} sfm_tv_view_t;

/* Weigh a solution against its relief alternative with nv more views: each
 * is resected on both structures and the costs are summed with the
 * two-view margin. When the alternative explains the views better, it
 * becomes the solution (tv->flipped, covariance recomputed). *evidence is
 * the final margin (squared sigmas; INFINITY when there is no
 * alternative). O(nv N). */
sfm_status_t sfm_twoview_views(const sfm_tv_pair_t *pr, int n, const sfm_tv_params_t *p, sfm_twoview_t *tv,
                               const sfm_tv_view_t *views, int nv, double *evidence);

/* Covariance of inlier i's (y0, lambda) with inlier j's (3x3, row-major),
 * of the pose [T; Omega] with inlier i's (6x3), and of the pose (6x6). */
void sfm_twoview_cov_pp(const sfm_twoview_t *tv, int i, int j, double C[9]);
void sfm_twoview_cov_pose_p(const sfm_twoview_t *tv, int i, double C[18]);

#endif
