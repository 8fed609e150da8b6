/* sfm_so3.h - rotations: hat, Rodrigues' exponential, Log_SO(3), Jacobians.
 *
 * Matrices are 3x3 row-major double[9]. Vectors are exponential coordinates
 * in radians. J_l is the left Jacobian of SO(3):
 *   exp(hat(a + d)) ~= exp(hat(J_l(a) d)) exp(hat(a)) for small d.
 */
#ifndef SFM_SO3_H
#define SFM_SO3_H

void sfm_so3_hat(const double a[3], double A[9]);
/* Rodrigues' formula (paper, section 1.1); series below 1e-4 rad so that the
 * result stays orthogonal to machine precision near 0. */
void sfm_so3_exp(const double w[3], double R[9]);
/* Log_SO(3): inverse of Rodrigues' formula, |result| in [0, pi]. Near pi the
 * antisymmetric part vanishes, so the axis is taken from R + I. */
void sfm_so3_log(const double R[9], double w[3]);
void sfm_so3_jl(const double w[3], double J[9]);      /* left Jacobian */
void sfm_so3_jl_inv(const double w[3], double J[9]);  /* its inverse */
/* Angle of R (radians, 0..pi). */
double sfm_so3_angle(const double R[9]);
/* Angle (radians) of exp(a^) exp(b^)^T: how far apart two rotation
 * vectors' rotations are. */
double sfm_so3_apart(const double a[3], const double b[3]);
/* How far R (row-major) is from a rotation: max |R^T R - I| over the
 * elements, and det R in *det (configuration checks). */
double sfm_so3_orth_error(const double R[9], double *det);

/* Small 3x3 helpers shared by the core (row-major). */
void sfm_mat3_mul(const double A[9], const double B[9], double C[9]);      /* C = A B */
void sfm_mat3_mul_tn(const double A[9], const double B[9], double C[9]);   /* C = A^T B */
void sfm_mat3_mul_nt(const double A[9], const double B[9], double C[9]);   /* C = A B^T */
void sfm_mat3_vec(const double A[9], const double x[3], double y[3]);      /* y = A x */
void sfm_mat3_tvec(const double A[9], const double x[3], double y[3]);     /* y = A^T x */
void sfm_vec3_cross(const double a[3], const double b[3], double c[3]);
double sfm_vec3_dot(const double a[3], const double b[3]);
double sfm_vec3_norm(const double a[3]);
/* The tangent frame of a unit bearing b: Q's rows e1, e2, b, right-handed
 * (e1 x e2 = b), e1 the unit part of the world axis least aligned with b
 * orthogonal to it (a fixed rule: the same b gives the same Q). A point X
 * seen along b projects to pi(Q X) = (e1.X, e2.X) / (b.X) ~ (0, 0), angles
 * at the tangent point: the measurement frame of a wide ray (sfm_meas_t). */
void sfm_tangent_frame(const double b[3], double Q[9]);
/* C = A Q for a 2x3 A (row-major): dpi/dX' Q, the projection's Jacobian
 * carried out of a tangent frame Q back to the camera's coordinates. */
void sfm_mat23_mul3(const double A[6], const double Q[9], double C[6]);
/* The camera-frame ray of (y, 1) given in tangent frame Q (Q^T [y; 1]), or
 * [y; 1] itself when Q is NULL. */
void sfm_tangent_ray(const double *Q, const double y[2], double Y[3]);

#endif
