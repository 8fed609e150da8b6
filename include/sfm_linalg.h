/* sfm_linalg.h - small dense kernels on flat row-major arrays with an explicit
 * leading dimension (ld = elements between rows). No allocation. */
#ifndef SFM_LINALG_H
#define SFM_LINALG_H

#include "sfm_status.h"

/* In-place lower Cholesky A = C C^T of the n x n leading block (upper part is
 * left untouched). SFM_E_NUMERIC when A is not positive definite. */
sfm_status_t sfm_chol(double *A, int n, int ld);
/* Solve C C^T x = b in place, C from sfm_chol. */
void sfm_chol_solve(const double *C, int n, int ld, double *b);
/* Solve C y = b in place (forward substitution). */
void sfm_trsv_lower(const double *C, int n, int ld, double *b);
/* Solve U x = b in place (back substitution), U upper triangular with
 * contiguous rows: use it with U = C^T so that C^T x = b walks memory
 * forward instead of down columns. */
void sfm_trsv_upper(const double *U, int n, int ld, double *b);
/* Symmetric positive-definiteness test on a copy held in work (n*n). */
int sfm_is_spd(const double *A, int n, int ld, double *work);
/* Dot product of two contiguous vectors, four accumulators (fixed order, so
 * results are bit-identical from run to run). */
double sfm_dot(const double *a, const double *b, int n);

#endif
