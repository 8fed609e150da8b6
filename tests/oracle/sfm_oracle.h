/* Dense, independent reference implementation (test oracle) of one EKF step of
 * the structure-from-motion model of Chiuso-Favaro-Jin-Soatto (PAMI 2002),
 * model (2), prediction (8), update (9)-(11). Implemented in C++17 with Eigen;
 * Jacobians come from automatic differentiation, not from hand derivation.
 * All matrices are row-major arrays of doubles. */
#ifndef SFM_ORACLE_H
#define SFM_ORACLE_H

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int iy;          /* index in x of this feature's y0 (two consecutive states x[iy], x[iy+1]), or -1 when y0 is fixed */
    int il;          /* index in x of this feature's inverse depth lambda, or -1 when it is fixed */
    double y0[2];    /* fixed y0 (used only when iy < 0), normalized image coordinates */
    double lambda;   /* fixed inverse depth (used only when il < 0) */
    double z[2];     /* measurement at this step, normalized coordinates */
    double R[4];     /* 2x2 measurement covariance, row-major */
    int y0_img;      /* fixed y0 is an image point z0: y0 = z0 / kappa (with estimate_focal) */
    int wide;        /* a wide ray: measured as kappa pi(Qt X) in the tangent frame Qt, z = (0, 0) */
    double Qt[9];    /* that frame, row-major (rows e1, e2, bearing) */
} sfm_oracle_feat_t;

/* One step: prediction (8) then Joseph update (9) with gain (10), linearization (11).
 * n: state dimension; x[n] state, P[n*n] row-major covariance, both updated in place.
 * Q[n*n] row-major process noise Sigma_w. estimate_focal: when 1, x[12] is kappa (focal scale),
 * otherwise kappa = 1. nf features, all measured at this step. Returns 0, or -1 on a numeric
 * failure (non-SPD innovation covariance). */
int sfm_oracle_step(int n, double *x, double *P, const double *Q, int estimate_focal, int nf, const sfm_oracle_feat_t *f);
/* Also expose the pieces for finer checks: */
void sfm_oracle_predict(int n, double *x, double *P, const double *Q);           /* (8) */
int  sfm_oracle_update(int n, double *x, double *P, int estimate_focal, int nf, const sfm_oracle_feat_t *f); /* (9)-(11) */

#ifdef __cplusplus
}
#endif

#endif /* SFM_ORACLE_H */
