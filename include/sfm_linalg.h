/* sfm_linalg.h - small dense kernels on flat row-major arrays with an explicit
 * leading dimension (ld = elements between rows). No allocation. */
#ifndef SFM_LINALG_H
#define SFM_LINALG_H

#include "sfm_status.h"

/* In-place lower Cholesky A = C C^T of the n x n leading block (upper part is
 * left untouched). SFM_E_NUMERIC when A is not positive definite. */
sfm_status_t sfm_chol(double *A, int n, int ld);
/* sfm_chol a part at a time: columns *j, *j + 1, ... until about `work`
 * multiply-adds are spent (at least one column) or the factor is done
 * (*j == n); *j is where the next call goes on. The same arithmetic as
 * sfm_chol, so the finished factor is bit-identical. SFM_E_NUMERIC as
 * sfm_chol (at the column that fails). */
sfm_status_t sfm_chol_part(double *A, int n, int ld, int *j, double work);
/* Solve C C^T x = b in place, C from sfm_chol. */
void sfm_chol_solve(const double *C, int n, int ld, double *b);
/* Solve C y = b in place (forward substitution). */
void sfm_trsv_lower(const double *C, int n, int ld, double *b);
/* Solve U x = b in place (back substitution), U upper triangular with
 * contiguous rows: use it with U = C^T so that C^T x = b walks memory
 * forward instead of down columns. */
void sfm_trsv_upper(const double *U, int n, int ld, double *b);
/* The strictly lower triangle of a symmetric n x n matrix (row stride ld)
 * copied from its upper one: normal matrices accumulated on the upper
 * triangle only (each product is the same either way, so this is exact). */
void sfm_sym_from_upper(double *A, int n, int ld);
/* Symmetric positive-definiteness test on a copy held in work (n*n). */
int sfm_is_spd(const double *A, int n, int ld, double *work);
/* Dot product of two contiguous vectors, four accumulators (fixed order, so
 * results are bit-identical from run to run). */
double sfm_dot(const double *a, const double *b, int n);
/* Eigen-decomposition of a symmetric n x n matrix (n <= SFM_EIG_MAX) by the
 * cyclic Jacobi method: a fixed maximum number of sweeps (bounded work), no
 * allocation. A (ld) is destroyed. On return w[i] are the eigenvalues in
 * ascending order and column i of V (row-major n x n, contiguous) is the
 * unit eigenvector of w[i]. SFM_E_NUMERIC on non-finite input. */
/* Ascending insertion sort of n doubles in place (n small: the features of
 * one frame; O(n^2) worst case, bounded by the caller's n). */
void sfm_sort(double *v, int n);
#define SFM_EIG_MAX 9
sfm_status_t sfm_sym_eig(double *A, int n, int ld, double *w, double *V);
/* Singular value decomposition of a 3x3 matrix: A = U diag(s) V^T with
 * s[0] >= s[1] >= s[2] >= 0, U and V orthogonal (row-major). From the
 * eigenvectors of A^T A; the left vector of the smallest singular value is
 * completed by a cross product, so U is orthogonal even when A is singular
 * (an essential matrix). */
sfm_status_t sfm_svd3(const double A[9], double U[9], double s[3], double V[9]);
/* Inverse of a 3x3 matrix by its adjugate; 0 (B untouched) when the
 * determinant is zero or not finite. */
int sfm_mat3_inv(const double A[9], double B[9]);

#endif
