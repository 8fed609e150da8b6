/* sfm_ekf.h - the minimal-realization structure-from-motion filter of
 * Chiuso, Favaro, Jin and Soatto, "Structure from Motion Causally Integrated
 * Over Time", IEEE PAMI 24(4), 2002 ("the paper"), model (2), with the
 * subfilters of model (3) and the reference switching of section 3.2.
 *
 * State vector xi (flat, row-major covariance with a fixed leading dimension
 * SFM_STATE_MAX so that removing a feature never re-lays memory):
 *
 *   index        symbol   frame / unit
 *   0..2         T        world->camera translation: X_cam = R X_w + T, in
 *                         units of the reference depth (metres when the
 *                         reference depth is given in metres)
 *   3..5         Omega    exponential coordinates of R (world->camera), rad
 *   6..8         V        translational velocity, reference units per frame
 *   9..11        omega    rotational velocity, rad per frame (left-applied:
 *                         R(t+1) = exp(omega^) R(t))
 *   12           kappa    focal scale f / f_nominal (only with estimate_focal)
 *   next 6       T0, Omega0  the first camera's pose in the world, as T,
 *                         Omega (never measured: it lets the output be
 *                         expressed in the first camera's frame; exact until
 *                         the gauge changes, then it carries the gauge's
 *                         uncertainty, src/gauge.c, and moves with the
 *                         states it is correlated with)
 *   then per feature, in the order they were inserted:
 *                y0 (2)   normalized direction of the point in the world frame
 *                         (the anchor camera): X_w = [y0; 1] / lambda
 *                lambda   inverse depth of the point in the world frame,
 *                         1 / X_w,z, 1 / reference units
 *   The gauge (paper, Proposition 4): feature 1 has no lambda (the scale)
 *   and the first camera fixes rotation and translation, so the filter's
 *   dimension is 3N+11 (3N+12 with focal), plus T0, Omega0; with the
 *   paper's deferred gauge (Remark 1) features 1-3 lose their y0 states
 *   after the transient: 3N+5 (fix_ref_directions below).
 *
 * Depth as inverse depth. Model (2) writes the point as y0 rho; with
 * lambda = 1 / rho and pi's invariance to scale, its measurement is
 *   h_i = kappa * pi(exp(Omega^) [y0_i; 1] + lambda_i T),
 * the same model with the same states and gauge, but one the extended Kalman
 * filter linearizes far better: h is nearly linear in lambda over a wide
 * uncertainty, and a point at infinity (lambda = 0) or of unknown depth seen
 * without parallax (pure rotation) has a finite, harmless state. Features
 * can then enter the main filter as soon as their measurement is linear
 * enough in them (insertion rule in subfilter.c), not only once their depth
 * has converged (Civera, Davison, Montiel, IEEE T-RO 2008, made the same
 * point for monocular SLAM).
 *
 * The world is the anchor camera: the first camera of the start (the
 * two-view initialization in twoview.c), moved to a recent camera when the
 * motion since it makes the (y0, lambda) chart ill-conditioned
 * (re-anchoring, anchor.c). The output frame (sfm_ekf_pose) stays the first
 * camera across both, and across re-initializations.
 *
 * Measurements are normalized image coordinates z = ((u-cx)/f0, (v-cy)/f0)
 * (undistorted). The time step is one frame: velocities are per frame.
 */
#ifndef SFM_EKF_H
#define SFM_EKF_H

#include <stdint.h>

#include "sfm_config.h"
#include "sfm_status.h"
#include "sfm_timing.h"
#include "sfm_startba.h"
#include "sfm_twoview.h"

/* One measured feature in one frame. A ray more than SFM_WIDE_RAY_DEG off
 * the optical axis (a fisheye's rim, up to and beyond 90 degrees, where the
 * normalized plane x = X/Z cannot hold it or holds it badly) comes as a unit
 * bearing instead (wide = 1): the filter measures it in the tangent plane
 * of that bearing (the gnomonic projection centred on it, measured value 0),
 * whose coordinates are angles at the tangent point, so var is then in
 * rad^2. Both forms use the nominal focal's frame (y scaled by fy / fx, as
 * the normalized coordinates are). */
typedef struct {
    uint32_t id;   /* stable track id */
    double x, y;   /* normalized image coordinates (undistorted), nominal focal; 0 when wide */
    double var;    /* isotropic measurement variance, normalized units^2 (rad^2 when wide); <= 0: default */
    double b[3];   /* wide only: unit bearing of the ray, camera frame (z along the axis, may be <= 0) */
    int wide;      /* 1: the ray is b (x, y unused) */
} sfm_meas_t;

typedef struct {
    /* Measurement noise (paper 3.3: "diagonal and equal to 0.5 pixel std"),
     * in normalized units: sigma_px / f. */
    double meas_var;
    /* Sigma_w diagonal (paper 3.4). All in state units squared per frame. */
    double q_T, q_Omega;   /* 1e-8 in the paper */
    double q_V, q_omega;   /* sigma_v */
    double q_rho;          /* sigma_rho: random walk of lambda, relative (per frame, (dlambda/lambda)^2) */
    double q_y0;           /* y0 random walk */
    double q_kappa;        /* focal random walk (section 2.2) */
    /* P0 (paper 3.3): y0 blocks get meas_var, the depth gets M, V and omega
     * W. p0_rho is the relative variance of a new point's inverse depth
     * before any parallax ((sigma_lambda / lambda)^2; 1: a depth anywhere
     * from a third of the typical one to infinity at 2 sigma). */
    double p0_rho, p0_V, p0_omega, p0_kappa;
    /* P0 of T and Omega: 0 in the paper (the world is the first camera);
     * > 0 lets the three reference directions alone fix the rotation. */
    double p0_T, p0_Omega;
    double rho_init;       /* initial depth of all points, reference units */
    double ref_depth;      /* depth of reference feature 1 (fixes the scale) */
    int estimate_focal;    /* add kappa to the state */
    double kappa_init;     /* initial focal scale (1: trust the nominal focal) */
    int subminimal;        /* section 2.3: y0 fixed to first measurement */
    int transient_frames;  /* after a start: no gating, camera-fixed gauge (paper: 30) */
    /* Publishing after a start: the pose is held (st.pose_valid 0) until
     * three standard deviations of an update's pose correction (the square
     * root of the trace of P(t|t-1) - P(t|t) over T, and over Omega) are
     * within output_jump_tol: radians, and a fraction of the median scene
     * depth. A start's first updates correct the pose by what its
     * covariance allows (on the paper's fixating scene 0.047 rad with a
     * sigma of 0.033) and a consumer would see that as a jump. The hold ends
     * at transient_frames at the latest. 0 publishes at the start. */
    double output_jump_tol;
    /* Gauge. Always: the depth of reference feature 1 (the scale), passed
     * to a stand-in when it is lost (3.2); the covariance carries that
     * change (gauge.c) only under the three-direction gauge (see
     * ekf_state.c, gauge_switch, for why).
     * SFM_GAUGE_FIRST_CAMERA (default): the first camera fixes rotation and
     *   translation (T0 = Omega0 = 0, P0 zero, as in 3.3) and every y0 stays
     *   a state. No direction is ever frozen, so no reference-direction
     *   switch moves the world: on sfm-sim's paper scenes (10 trials of
     *   800 frames) the position NEES is 2.6 / 11.4 / 2.7 (sideways,
     *   forward, fixating) against 34.3 / 24.3 / 26.3 for the deferred
     *   freeze as it was, and 4.1 / 11.5 / 5.5 for the freeze carried by
     *   gauge.c, whose three-direction gauge fixes the scale badly
     *   (fixating's structure error 0.44 mm here, 0.91 mm with the carried
     *   freeze).
     * SFM_GAUGE_DEFERRED: the first camera during the transient, then the
     *   directions of three references frozen at their estimates (the
     *   minimal realization (2) of dimension 3N+5), the freeze carried by
     *   the covariance (gauge.c); a direction reference's switch is not.
     * SFM_GAUGE_FIRST_MEASUREMENT: features 1-3 frozen at their first,
     *   noisy measurements from frame 0 (the paper read literally). */
    int fix_ref_directions;
    /* Start (twoview.c): an anchor frame, then the first frame whose
     * two-view solution gives three points in four an inverse depth known
     * to init_rel_sigma (relative standard deviation); a rotation-only start
     * when none does within init_max_frames (pure rotation, hover). */
    double init_rel_sigma;
    /* and where h is linear over the solution's uncertainty: the second-
     * order part of the projections along the pose's principal directions
     * (2 sigma, the points moved with the pose) within init_linearity
     * measurement sigmas, RMS over the points (start.c,
     * start_nonlinearity): the insertion rule's bound, sub_linearity */
    double init_linearity;
    int init_max_frames;   /* < SFM_INIT_FRAMES */
    int init_ransac_iters; /* hypotheses per RANSAC candidate */
    int init_ba_iters;     /* Levenberg-Marquardt systems per two-view bundle adjustment */
    /* Levenberg-Marquardt systems per frame of the window bundle adjustment
     * (startba.c: the anchor's points and the poses of frames k, k-1 and
     * of keyframes between, from the two-view solution); 0: the filter
     * starts from the two-view solution alone */
    int init_window_systems;
    /* 1: a late start whose relief the solve left unsettled is compared
     * with the paper's initial condition (7) over the same window (start.c,
     * start_compare); 0: started from the solution's adjustment */
    int init_compare;
    /* the relief (Necker / bas-relief) alternative's extra cost, squared
     * sigmas, before a start is taken without waiting for init_max_frames */
    double init_min_evidence;
    int min_features;      /* fewer visible than this: diverged (paper: N >= 5) */
    int min_init_features; /* features needed to start */
    /* Innovation gate: per-feature Mahalanobis distance, chi-square 2 dof. */
    double gate_chi2;      /* 0 disables; 13.82 = 99.9 % */
    int gate_max_misses;   /* consecutive gated frames before a feature is dropped */
    /* Divergence: mean normalized innovation squared per dof over the window. */
    double nis_diverge;    /* e.g. 25: sustained NIS 25x its expectation */
    /* Subfilters (model (3)). Insertion (paper 3.3: when the subfilter's
     * depth is as good as the filter needs): what the main filter needs is a
     * linear measurement over the new state's uncertainty, since the
     * extended Kalman filter's only approximation is the linearization (11).
     * So a subfilter is inserted once, at the current camera, the
     * second-order term of h over +-2 sigma of the new (y0, lambda) is below
     * sub_linearity measurement standard deviations. */
    int sub_min_frames;    /* probation: minimum updates before insertion */
    int sub_max_frames;    /* dropped if not linear enough by then */
    double sub_linearity;  /* in measurement sigmas (1) */
    /* 1: a subfilter enters through the current camera, correlated with the
     * current pose (subfilter.c, sub_insert_now); 0: through the camera at
     * its first sighting, uncorrelated, as the paper's (4). */
    int sub_insert_now;
    /* 1: rays SFM_WIDE_RAY_DEG or more off the axis (sfm_meas_t.wide) are
     * measured in their tangent plane (subfilters, then the filter); 0:
     * dropped, as a feature leaving the image (for comparison) */
    int wide_rays;
    /* 1: under the first camera's gauge, a stand-in for a lost depth
     * reference takes the role without a freeze (ekf_state.c,
     * ekf_depth_free): its depth stays a state and the scale's uncertainty
     * against the start's reference stays in P. 0 (default): frozen at its
     * estimate (3.2), its relative variance sent in the output's covariance
     * (lost_w). README "Position covariance" has why 0 stays the default. */
    int depth_free;
    /* 1: the pose of a subfilter's first camera tau is a state (a copy of
     * the camera's [T; Omega] at tau, shared by the subfilters started on
     * that frame, at most SFM_SUB_CLONES frames at once, first camera's
     * gauge only): the subfilter reads camera tau from it, so the main
     * filter's later corrections of that pose reach it, and the insertion
     * is (4) at camera tau with the covariance through the copy, exact to
     * first order, and the subfilter's measurement noise holds the motion
     * between camera tau and now as P has it. 1 is the default: `make eval`
     * ATE yaw360 with translation 0.69 -> 0.60 %, orbit looking outward
     * 0.30 -> 0.21 %, the orbit-inward render 0.83 -> 0.73 % (README
     * "Position covariance"). 0: camera tau as estimated then, the
     * insertion through the current camera (sub_insert_now). */
    int sub_clone;
    /* Time-correlated tracking noise (the paper's tuning test, 3.4, done
     * online). A tracker's error is not white: a rendered orbit's tracks,
     * against their points triangulated with the true poses, have a lag-1
     * autocorrelation of 0.84 and an RMS per track from 0.02 px to over
     * 1 px, where the front end gives each a variance floored at
     * 0.05 px. A filter that takes such errors as white with that variance
     * counts each track's information many times over. With noise_adapt
     * the update's variance of feature i is
     *   var_i = var_fe_i * (1 + rho) / (1 - rho) * max(1, s_i),
     * s_i = (noise_prior_frames + sum of its residuals' |r|^2 / (2 var_fe))
     *     / (noise_prior_frames + their count),
     * from the residuals after the update y - h(x(t|t)): s_i its own
     * variance against the front end's (the front end's as a prior of
     * noise_prior_frames frames; never below it), rho the lag-1
     * correlation of consecutive residuals pooled over the features (a
     * running estimate with a time constant of noise_rho_frames frames,
     * kept across resets: it is the tracker's, at most noise_rho_max).
     * (1 + rho) / (1 - rho) is the variance of a mean over many frames of
     * an AR(1) error against a white one of the same variance: the
     * information the filter may take from a track's frames. White noise
     * gives rho ~ 0 and s ~ 1, the model unchanged. The gate and (10)'s
     * Sigma_n use var_i; the frame's NIS and residual health use
     * var_fe_i max(1, s_i). The residuals that teach s_i and rho are taken
     * less their least-squares fit on T, Omega (the filter's lag is common
     * to the features, not the tracker's). README "Time-correlated
     * tracking noise". */
    int noise_adapt;
    double noise_prior_frames, noise_rho_frames, noise_rho_max;
    /* Re-anchoring (anchor.c): when a feature's ray or the camera's optical
     * axis is more than anchor_max_angle (rad) off the anchor's axis, or the
     * camera centre more than anchor_max_dist median scene depths from the
     * anchor, at most every anchor_min_frames frames. */
    double anchor_max_angle, anchor_max_dist;
    int anchor_min_frames;
    /* 1: the new world is the current camera itself, a random variable, not
     * its estimate: before the map, a gauge change (gauge.c) fixes the
     * camera's (T, Omega) and the depth reference at their values, so the
     * camera's error moves into the points, the first camera's copy and
     * the subfilters' cameras, and the camera of the new chart is exact.
     * 0: the estimate's fixed transform, the camera's error kept in its own
     * rows (so a later T is off by it: dh/dlambda = D T linearized at a T
     * whose error stays the size of the drift, README "Position
     * covariance"). Under the first camera's gauge only
     * (fix_ref_directions 0): the others fix the world by constants.
     * 2: the same but for the camera's translation along the depth
     * reference's ray, which keeps its error, so that the unit (that
     * reference's depth from the world camera) does not step (with 1 it
     * steps by the change's log scale at each re-anchoring). Default 2
     * (with anchor_every_frame) since 2026-12-24, 1 before. */
    int reanchor_carry;
    /* 1 (default): re-anchor on every frame (the world always the current
     * camera), whatever anchor_max_angle, anchor_max_dist,
     * anchor_min_frames say; only with reanchor_carry under the first
     * camera's gauge and not with depth_free. The camera's T is then one
     * frame's motion, so the depth column dh/dlambda = D T of (11) is
     * linearized at a T whose error is one frame's, not the drift's */
    int anchor_every_frame;
    /* (3.2) which visible feature takes a lost reference's roles. 0: the
     * lowest variance of the states it will freeze (the oldest, so the
     * first to leave the view). 1: the lowest rate of lost gauge, that
     * variance over the frames it is expected to stay in view (its image
     * velocity against the extent of this frame's measurements): each
     * switch freezes the stand-in's error into the unit (a step of the
     * scale), so the scale's drift per frame is that variance divided by
     * the frames to the next switch */
    int ref_lifetime;
    int max_features;      /* <= SFM_MAX_FEATURES */
    int max_subfilters;    /* <= SFM_MAX_SUBFILTERS */
    int joseph;            /* 1: Joseph form (9); 0: P - B B^T (same in exact arithmetic) */
    int simd;              /* 1: the covariance downdate in AVX2 where the CPU has it (bit-identical); 0: scalar */
} sfm_ekf_params_t;

/* Gauge choices (sfm_ekf_params_t.fix_ref_directions). */
enum { SFM_GAUGE_FIRST_CAMERA = 0, SFM_GAUGE_FIRST_MEASUREMENT = 1, SFM_GAUGE_DEFERRED = 2 };

/* Roles of a feature in the gauge (paper Remark 1, section 3.2). */
#define SFM_ROLE_DIR 1u    /* its direction y0 is fixed */
#define SFM_ROLE_DEPTH 2u  /* its depth rho is fixed (scale) */

typedef struct {
    uint32_t id;
    int iy, il;           /* state indices of y0 (2) and lambda, -1 when fixed */
    double y0[2];         /* fixed y0 when iy < 0 (world, normalized), or the
                             first image point z0 when y0_img (then y0 = z0 / kappa) */
    int y0_img;           /* fixed direction held as an image point: with the focal
                             state, a direction fixed in normalized units would pin
                             kappa to its initial value (the gauge must not fix f) */
    double lambda;        /* fixed inverse depth when il < 0 (world, 1 / ref units) */
    unsigned roles;       /* SFM_ROLE_* it holds */
    int frozen;           /* states kept but saturated (rows of P, Sigma_w zero) */
    double frozen_var[3]; /* variances it had when frozen (for switch-back) */
    int misses;           /* consecutive gated frames */
    /* its residuals after the update (noise_adapt): sum of |r|^2 / (2 var)
     * with the front end's var, their count, the last one whitened by the
     * front end's sigma and the frame it is from */
    double res_ratio_sum;
    int res_n;
    double res_prev[2];
    uint64_t res_frame;
    int age;              /* frames in the main filter */
    int meas;             /* index into this frame's measurements, -1 if unseen */
    /* where it was last measured (current camera, normalized: x/z, y/z) and
     * its image velocity (normalized units per frame, averaged over up to
     * SFM_REF_VEL_FRAMES frames), z_n frames in a row (ref_lifetime) */
    double z_img[2], z_vel[2];
    int z_n;
} sfm_feature_t;

typedef struct {
    uint32_t id;
    int state;            /* 0 free, 2 filtering */
    int frames;           /* frames since it started */
    int updates;          /* updates since it started */
    int meas;             /* this frame's measurement index, -1 if unseen */
    double s[3];          /* y_tau (x, y) normalized in camera tau (in the frame Q_tau of camera tau when
                           * wide_tau), lambda_tau inverse depth along that frame's z axis */
    double Q_tau[9];      /* wide_tau: the rotation camera tau -> its first bearing's tangent frame */
    int wide_tau;         /* the first sighting was a wide ray (sfm_meas_t.wide) */
    double P[9];          /* covariance of s */
    double R_tau[9];      /* world->camera rotation at tau */
    double T_tau[3];      /* world->camera translation at tau, ref units */
    double Pm_tau[36];    /* covariance of [T; Omega] at tau */
    double kappa_tau;
    int clone;            /* sub_clone: slot of camera tau's pose in the state (sfm_ekf_t.clone_ix), -1: none */
} sfm_subfilter_t;

/* A re-anchoring's Jacobian J, block-diagonal (anchor.c): each block's
 * state indices (m <= 6) and its m x m matrix (row-major). Scratch. */
typedef struct {
    int n;
    int m[SFM_MAX_FEATURES + 2 + SFM_SUB_CLONES];
    int idx[SFM_MAX_FEATURES + 2 + SFM_SUB_CLONES][6];
    double B[SFM_MAX_FEATURES + 2 + SFM_SUB_CLONES][36];
} sfm_ekf_jblocks_t;

typedef struct {
    uint32_t id;
    int valid;
    unsigned roles;       /* roles it held when lost (for switch-back) */
    double X[3];          /* last estimate, world frame, ref units (when lambda > 0) */
    double y0[2], lambda;
    double lambda_var;    /* variance of lambda when lost (0 when it was fixed) */
    double y0_var[3];     /* variance of y0 when lost (xx, xy, yy; 0 when it was fixed) */
    int gated;            /* removed by the innovation gate, not by occlusion */
    int frame;            /* frame it was lost */
} sfm_stored_t;

typedef struct {
    uint64_t frames;
    uint32_t resets;        /* re-initializations after divergence */
    uint32_t switches;      /* reference switches (3.2) */
    uint32_t switch_backs;  /* former reference seen again */
    uint32_t inserted;      /* features inserted from subfilters */
    uint32_t wide_updates;  /* updates of the main filter with a wide ray, all frames */
    uint32_t wide_updates_beyond_90; /* of those, rays more than 90 degrees off the axis */
    uint32_t feature_updates;        /* updates of the main filter with any ray, all frames */
    double feature_nis_sum;          /* their normalized innovations squared (2 dof each), summed */
    double wide_nis_sum;             /* the same over the wide rays' updates */
    uint32_t removed;       /* features removed (lost, gated, behind camera) */
    uint32_t gated;         /* feature measurements rejected by the gate */
    uint32_t starts;        /* filter starts (the first one and every re-initialization) */
    uint32_t reanchors;     /* world frame moved to a recent camera (anchor.c) */
    /* the start's work while it waits (start.c): two-view solves and window
     * adjustments, at most one of the two a frame */
    uint32_t start_solves, start_adjustments;
    /* start_compare's runs, and how many of them (7)'s minimum won */
    uint32_t start_compares, start_compare_wins;
    int start_frames;       /* frames the last start waited for parallax */
    int start_kind;         /* 0 none, 1 two-view, 2 rotation-only */
    double start_scale;     /* output units per filter unit carried into the last start */
    double noise_rho;       /* noise_adapt: the tracking error's lag-1 correlation in use */
    double noise_gain;      /* (1 + noise_rho) / (1 - noise_rho): its variance factor (1: off) */
    /* The unit of every position the filter gives: the depth of the first
     * start's scale reference in its anchor camera (the gauge; a later start
     * carries the unit, start_scale). A consistency test that knows the
     * scene scales by that feature's true depth, not by a fit of the
     * trajectory to the truth. scale_ref_frame: the anchor frame, st.frames
     * numbering (1 = the first frame processed); 0 before the first start. */
    int scale_ref_frame;
    uint32_t scale_ref_id;
    double scale_ref_x, scale_ref_y;   /* its measurement there, normalized, nominal focal (sfm_meas_t) */
    double nis;             /* last frame's NIS per degree of freedom */
    double nis_mean;        /* mean over SFM_NIS_WINDOW frames */
    /* last update's residual y - h(x(t|t)) of the features it measured, RMS
     * per coordinate in measurement standard deviations (below 1 when the
     * model holds: the update absorbs part of the noise); 0 without one */
    double rep_rms_sigma;
    /* last frame's whitened innovation: sum over the features of the two
     * components of Lambda^-1/2 (y - h) (Cholesky, per feature's sequential
     * innovation), divided by sqrt(2 * features); N(0, 1) and white over time
     * when the model and its noise levels are right (the paper's tuning test,
     * 3.4); 0 on frames without an update */
    double innov_white;
    /* 0..100: the product of the health factors in update_quality (ekf.c),
     * each at most 0.1 when its evidence is bad, so any one bad figure (few
     * features, NIS, residuals, pose covariance) holds quality <= 10 */
    int quality;
    int n_features, n_subfilters, n_measured;
    int initialized;
    /* initialized and settled (output_jump_tol): the pose is published */
    int pose_valid;
    int last_reset_frame;   /* frame of the last start */
    int reset_reason;       /* SFM_RESET_* of the last reset */
} sfm_ekf_stats_t;

/* Why the filter re-initialized (sfm_ekf_stats_t.reset_reason). */
enum {
    SFM_RESET_NONE = 0,
    SFM_RESET_NUMERIC,      /* innovation covariance not positive definite */
    SFM_RESET_UNHEALTHY,    /* non-finite state, or P not symmetric positive definite */
    SFM_RESET_FEW_FEATURES, /* fewer than min_features measured */
    SFM_RESET_INNOVATION    /* sustained normalized innovation far above 1 */
};
const char *sfm_ekf_reset_reason_str(int reason);

/* The start's working state (start.c): the anchor frame's measurements and
 * its pose in the output frame, the previous frame's measurements (the
 * resection that gives the velocities), and, after a divergence, what
 * carries the scale and the pose across it: the last healthy frame's
 * features with their depths in that camera (output units) and the
 * output-frame velocity (camera centre per frame; rotation, rad per frame). */
typedef struct {
    int have_anchor, anchor_frame, n_anchor;
    sfm_meas_t anchor[SFM_MAX_FRAME_MEAS];
    double R_oa[9], p_oa[3];     /* anchor camera -> output frame */
    int n_prev, prev_frame;
    sfm_meas_t prev[SFM_MAX_FRAME_MEAS];
    int n_snap, snap_frame, have_snap;
    uint32_t snap_id[SFM_MAX_FEATURES];
    double snap_depth[SFM_MAX_FEATURES]; /* output units, camera at snap_frame */
    double snap_scale;           /* s_o of the filter that made the snapshot */
    double v_out[3], w_out[3];       /* output-frame velocity at the last healthy frame */
    double last_good_R[9], last_good_p[3];
    int last_good_frame;
    /* at the last healthy frame: the covariance of the pose sent
     * (sfm_ekf_pose_cov, output frame) and the moments of the scale the
     * depth switches fixed (sfm_ekf_t.lost_*), for a restart to carry */
    double last_good_C[36];
    double snap_lost_w, snap_lost_p[3], snap_lost_pp[9];
    sfm_tv_pair_t pairs[SFM_MAX_FRAME_MEAS];
    int pair_meas[SFM_MAX_FRAME_MEAS];
    sfm_twoview_t tv;
    /* frames between the anchor and now, for the relief's evidence */
    sfm_meas_t kf[SFM_START_KEYFRAMES][SFM_MAX_FRAME_MEAS];
    int kf_n[SFM_START_KEYFRAMES], kf_frame[SFM_START_KEYFRAMES], n_kf, kf_step;
    sfm_tv_view_t views[SFM_START_KEYFRAMES];
    double evidence;                 /* relief evidence of the last start (squared sigmas) */
    double nonlinearity;             /* start_nonlinearity of the last two-view solve (measurement sigmas) */
    /* the last solve for this anchor, by anchor measurement (the next
     * solve's warm start, sfm_tv_params_t.warm; anchor-frame units) */
    int warm_valid, warm_anchor_frame;
    double warm_T[3], warm_Om[3];
    double warm_y0[SFM_MAX_FRAME_MEAS][2], warm_lam[SFM_MAX_FRAME_MEAS];
    unsigned char warm_have[SFM_MAX_FRAME_MEAS];
    sfm_tv_sol_t warm_sol;           /* mapped onto the current pairs */
    unsigned char warm_ok[SFM_MAX_FRAME_MEAS];
    /* the window bundle adjustment of this frame (start.c, start_window;
     * mv_active: its solution and covariance are in tv, and
     * sfm_startba_cov_pp gives the points') */
    sfm_startba_t mv;
    sfm_tv_view_t mv_views[SFM_STARTBA_CAMS - 1];
    int mv_view_frame[SFM_STARTBA_CAMS - 1];
    sfm_startba_sol_t mv_init;
    int mv_active;
    /* A late start whose relief the solve left unsettled takes three
     * waiting frames, one bounded job each (start.c): the window adjustment
     * of the solution (its problem kept in cmp_*), then on the next frame
     * the paper's initial condition (7) adjusted on that same problem into
     * mv_alt, the lower cost the solution (in tv), then its adjustment on
     * the frame after, which starts. cmp_phase: 1 the second job is due,
     * 2 the third (the jobs run on consecutive frames). */
    int cmp_phase, cmp_np, cmp_nv, cmp_ref;
    int cmp_act[SFM_MAX_FEATURES];
    sfm_tv_pair_t cmp_pairs[SFM_MAX_FEATURES];
    sfm_tv_params_t cmp_tp;
    sfm_startba_t mv_alt;
    sfm_startba_sol_t mv_init_alt;
    /* A waiting frame does one of two bounded jobs (start.c): the
     * two-view solve with its relief evidence, or the window adjustment
     * of the previous frame's solution. ba_turn: the frame whose job is
     * the adjustment (0: none), for the anchor ba_anchor, of the solution
     * in tv on the pairs of ba_pair_meas (ba_np of them);
     * ba_failed_anchor: 1 + an anchor whose adjustment gave no start once
     * its window was over (its next solve is then a start as it is) */
    int ba_turn, ba_anchor, ba_np, ba_failed_anchor;
    int ba_pair_meas[SFM_MAX_FRAME_MEAS];
} sfm_ekf_start_t;

typedef struct {
    sfm_ekf_params_t p;
    int n;                       /* state dimension in use */
    int i_kappa;                 /* index of kappa or -1 */
    int i_clone;                 /* index of T0 (Omega0 follows) or -1 */
    double x[SFM_STATE_MAX];
    double P[SFM_STATE_MAX * SFM_STATE_MAX];
    double q[SFM_STATE_MAX];     /* diagonal of Sigma_w */
    int nf;
    sfm_feature_t f[SFM_MAX_FEATURES];
    sfm_subfilter_t sub[SFM_MAX_SUBFILTERS];
    sfm_stored_t store[SFM_MAX_STORE];
    int store_next;
    uint32_t orig_ref[3];        /* ids of the initial references 1..3 */
    /* World frame of the current filter relative to the output world frame
     * (identity until the first reset): X_out = scale R_o X_filter + p_o. */
    double R_o[9], p_o[3], s_o;
    double last_Rwc[9], last_pwc[3]; /* last emitted pose (output frame) */
    /* The scale each depth switch not carried by the covariance fixed (3.2:
     * the stand-in's inverse depth becomes a constant at its estimate, and
     * every displacement after it is in that estimate's scale): switch s
     * with relative variance w_s = var(lambda) / lambda^2 at output position
     * p_s adds w_s (p - p_s)(p - p_s)^T to the position covariance sent
     * (sfm_ekf_pose_cov). Held as the moments sum w_s (dimensionless), sum
     * w_s p_s (output units) and sum w_s p_s p_s^T (output units^2, 3x3). */
    double lost_w, lost_p[3], lost_pp[9];
    /* After a restart the output frame hangs on the new anchor's pose as
     * the old filter sent it: that pose's covariance (output frame, [p;
     * theta], 6x6) and position, added to every later pose's covariance
     * through the lever p - carry_p (sfm_ekf_pose_cov); the carried scale's
     * relative variance is one more lost_* term at the anchor. carry_on 0:
     * none (before the first restart). */
    double carry_C[36], carry_p[3];
    int carry_on;
    double t_last;               /* timestamp of the last frame, s */
    double nis_hist[SFM_NIS_WINDOW];
    int nis_count;
    sfm_ekf_stats_t st;
    /* optional stage timing (set after init; NULL: off) */
    sfm_timing_t *timing;
    sfm_clock_fn clock;
    void *clock_ctx;
    /* Scratch for the update, sized at compile time. */
    int hcol[SFM_MAX_FEATURES][10];
    double hval[SFM_MEAS_MAX][10];
    int hnz[SFM_MAX_FEATURES];
    double r[SFM_MEAS_MAX];
    /* Lambda of one block of the update (m x m, m = 2 SFM_EKF_BLOCK), then
     * its Cholesky factor in place */
    double Lam[2 * SFM_EKF_BLOCK * 2 * SFM_EKF_BLOCK];
    double gain_white_max[SFM_STATE_MAX];     /* max |C^-1 H P| per state in the last update (the
                                               * whitened gain: zero exactly where the gain is) */
    /* scratch: the SPD test's copy of P; in the update, one block's rows of
     * n (stride SFM_STATE_MAX): 0..m-1 G = H P, m..2m-1 Y = C^-1 G, 2m..3m-1
     * the gain L^T (the plain form only), then the packed downdate operands */
    double W[SFM_STATE_MAX * SFM_STATE_MAX];
    int meas_used[SFM_MAX_FRAME_MEAS];
    sfm_ekf_jblocks_t jb;        /* scratch of a re-anchoring (anchor.c) */
    /* the health check's copy of P's free block (state_healthy), factored
     * a part a frame: its size, the next column, 1 while in progress */
    double health_A[SFM_STATE_MAX * SFM_STATE_MAX];
    int health_k, health_col, health_active;
    /* the extent of this frame's measurements (normalized, current camera:
     * x min, x max, y min, y max): the part of the view tracks live in */
    double meas_box[4];
    /* this frame's measurements without the wide rays (the start's) */
    sfm_meas_t narrow[SFM_MAX_FRAME_MEAS];
    int dirs_fixed;              /* deferred gauge: directions frozen */
    int settled;                 /* the pose has settled since the last start (output_jump_tol) */
    int last_anchor_frame;       /* frame of the last start or re-anchoring */
    /* The last re-anchoring's map G: X' = anchor_R X + anchor_T (world
     * before -> world after, ref units), for a caller that holds a truth in
     * the filter's world (tools/sim.c). */
    double anchor_R[9], anchor_T[3];
    /* Diagnostic, never set in production: when sub_truth_valid, the
     * subfilters take [T (ref units); Omega (rad)] of the current camera in
     * the filter's world from sub_truth instead of the estimate (model (3)
     * with the main filter's motion known exactly), and the insertion maps
     * their point through the estimate as always (and sub_clone takes no
     * copy of camera tau for the subfilters started under it). sfm-sim
     * --subfilter-truth sets it, to measure what the subfilters' use of
     * the estimated motion costs the covariance (README, "Position
     * covariance"). */
    double sub_truth[6];
    int sub_truth_valid;
    /* Diagnostic, never set in production: when jac_truth_valid, the main
     * filter's measurement Jacobians (11) are taken at the true translation
     * sub_truth[0:3] (the innovation still at the estimate). sfm-sim
     * --jacobian-truth sets it, to measure what linearizing
     * dh/dlambda = D T at the estimated T costs the covariance's
     * consistency (README, "Position covariance"). */
    int jac_truth_valid;
    /* Diagnostic, never set in production: the true inverse depths (filter
     * units, world chart) of the features with these ids; when jac_lam_n > 0
     * the main filter's Jacobians (11) take them in place of the estimates
     * (dX/dT = lambda I and the projection's derivative), h stays at the
     * estimate. sfm-sim --jacobian-depth-truth sets it. */
    uint32_t jac_lam_id[SFM_MAX_FEATURES];
    double jac_lam[SFM_MAX_FEATURES];
    int jac_lam_n;
    /* sub_clone: state index of each slot's [T; Omega] (-1: free), the frame
     * it was taken at (st.frames), and how many subfilters use it */
    int clone_ix[SFM_SUB_CLONES], clone_frame[SFM_SUB_CLONES], clone_refs[SFM_SUB_CLONES];
    int few_frames;              /* consecutive frames with fewer than min_features measured */
    /* noise_adapt: decayed sums over consecutive residual pairs of
     * r_k . r_(k-1) and |r_k|^2 (whitened by the front end's sigma); their
     * ratio is the tracker's lag-1 correlation. Not cleared by a reset. */
    double noise_rho_num, noise_rho_den;
    sfm_ekf_start_t start;
} sfm_ekf_t;

void sfm_ekf_default_params(sfm_ekf_params_t *p);
/* Set one parameter by its field name (configuration files, --param).
 * SFM_E_NOTFOUND for an unknown name, SFM_E_ARG for a non-finite value, a
 * value outside its documented range (sfm_ekf_params_range) or a
 * non-integer for an integer field; p is then unchanged. */
sfm_status_t sfm_ekf_params_set(sfm_ekf_params_t *p, const char *name, double v);
/* The same from "name=value" (--param): SFM_E_PARSE without a name and an
 * '=', SFM_E_NUMERIC when the value is not a finite number, else
 * sfm_ekf_params_set's status. */
sfm_status_t sfm_ekf_params_set_kv(sfm_ekf_params_t *p, const char *kv);
/* 1 when a re-anchoring moves the world to the camera itself
 * (reanchor_carry, under the first camera's gauge, not with depth_free);
 * 0 when it is the estimate's fixed transform (src/anchor.c). */
int sfm_ekf_reanchor_carried(const sfm_ekf_t *e);
/* SFM_OK when the parameters are acceptable to sfm_ekf_init. */
sfm_status_t sfm_ekf_params_check(const sfm_ekf_params_t *p);
/* The documented range of parameter `name` (inclusive; src/ekf.c k_params):
 * SFM_OK, or SFM_E_NOTFOUND for an unknown name. sfm_ekf_params_set refuses
 * (SFM_E_ARG) a value outside it or a fraction for an integer. */
sfm_status_t sfm_ekf_params_range(const char *name, double *lo, double *hi, int *is_int);
/* NULL when every parameter is in range and consistent, else the name of
 * the first that is not (with the reason for a cross-parameter rule). */
const char *sfm_ekf_params_fault(const sfm_ekf_params_t *p);
/* The quality the filter's own evidence supports now (0..100; what each
 * frame stores in st.quality): see update_quality in src/ekf.c. */
int sfm_ekf_health_quality(const sfm_ekf_t *e);
sfm_status_t sfm_ekf_init(sfm_ekf_t *e, const sfm_ekf_params_t *p);
/* Process one frame: prediction (8), occlusions (3.1), switching (3.2),
 * update (9)-(11), subfilters (12)-(13), insertion (4), health.
 * t_s must increase strictly. m: the frame's measurements (nm of them); the
 * first measurement in the first frame becomes reference feature 1. */
sfm_status_t sfm_ekf_process(sfm_ekf_t *e, double t_s, const sfm_meas_t *m, int nm);

/* Pieces, exposed for tests and the oracle comparison. */
void sfm_ekf_predict(sfm_ekf_t *e);                         /* (8) */
/* Update with the features whose .meas index into m is >= 0. */
sfm_status_t sfm_ekf_update(sfm_ekf_t *e, const sfm_meas_t *m);   /* (9)-(11) */
/* Dynamics f and its Jacobian F over the 12 (or 13) motion states only
 * (F is the identity elsewhere). Fm is 12x12 row-major. */
void sfm_ekf_motion_f(const double xm[12], double xm_next[12], double Fm[144]);
/* Measurement of feature k at the current state, and the nonzero Jacobian
 * entries: cols[10], vals[2][10]; returns the count (<= 10). */
int sfm_ekf_measure(const sfm_ekf_t *e, int k, double h[2], int cols[10], double vals[2][10]);
/* The same in the tangent frame Q of a wide ray (sfm_tangent_frame; NULL:
 * the normalized plane, sfm_ekf_measure): h = kappa pi(Q X), measured value
 * (0, 0). Returns -1 when the point is behind that frame's plane. */
int sfm_ekf_measure_frame(const sfm_ekf_t *e, int k, const double *Q, double h[2], int cols[10], double vals[2][10]);
/* Direction and inverse depth of feature k in the world (anchor) frame. */
void sfm_ekf_feature_y0lambda(const sfm_ekf_t *e, int k, double y0[2], double *lambda);
/* Feature k in the current camera, scaled by its inverse depth:
 * X = exp(Omega^) [y0; 1] + lambda T (the ray the filter predicts, pi(X)). */
void sfm_ekf_feature_camera(const sfm_ekf_t *e, int k, double X[3]);
/* Remove feature k (3.1): its states and rows/columns of P go away, its last
 * estimate goes to the store, a lost reference is switched (3.2). */
void sfm_ekf_remove_feature(sfm_ekf_t *e, int k);
/* Make feature j the holder of the given roles: rows and columns of P and
 * Sigma_w for the corresponding states are zeroed (3.2). */
void sfm_ekf_make_reference(sfm_ekf_t *e, int j, unsigned roles);

/* Outputs, in the output world frame (camera at the first frame, or the
 * continued frame after a reset). R_wc camera->world, p_wc camera centre. */
void sfm_ekf_pose(const sfm_ekf_t *e, double R_wc[9], double p_wc[3]);
/* Point of feature k in the output world frame. */
void sfm_ekf_point(const sfm_ekf_t *e, int k, double X[3]);
/* Covariance of [p_wc; theta] (6x6, world frame, small-angle rotation of
 * R_wc about world axes), from P. */
void sfm_ekf_pose_cov(const sfm_ekf_t *e, double C[36]);
/* The camera's motion over the last frame, in its own frame (x right, y
 * down, z forward), output units: the displacement of its centre d_c =
 * -s_o V (model (1): T(t+1) = exp(omega^) T(t) + V moves the centre by
 * -R(t+1)^T V) and its rotation w_c = -omega, rad (R_wc(t+1) = R_wc(t)
 * exp(-omega^)). C: covariance of [d_c; w_c] (6x6) from P's V and omega
 * blocks, plus the scale the depth switches fixed (lost_w d_c d_c^T); no
 * world-frame term: a pose error of the world rotates neither. Zeros before
 * the filter has started. */
void sfm_ekf_motion_cov(const sfm_ekf_t *e, double d_c[3], double w_c[3], double C[36]);
const sfm_ekf_stats_t *sfm_ekf_stats(const sfm_ekf_t *e);
int sfm_ekf_find(const sfm_ekf_t *e, uint32_t id);

#endif
