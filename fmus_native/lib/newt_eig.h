/* newt_eig.h - eigenvalues of a small real general matrix (what numpy.linalg.eig's values
 * are, to rounding): balancing by powers of 2 (Parlett & Reinsch), reduction to upper
 * Hessenberg form by stabilised elementary similarity transformations, and the Francis
 * double-shift QR algorithm (EISPACK balanc/elmhes/hqr). Eigenvectors are not computed: a
 * model that needs one solves its own (often smaller) singular system for it with
 * newt_null_vector (e.g. a mode shape from lambda^2 M + lambda C + K). */
#ifndef NEWT_EIG_H
#define NEWT_EIG_H

/* largest n supported (workspace on the stack: no allocation, no global state) */
#define NEWT_EIG_MAX_N 16

/* The n eigenvalues wr[k] + i wi[k] of the n x n row-major matrix a (not modified), complex
 * conjugate pairs adjacent with the positive imaginary part first and wi exactly 0 for real
 * ones. Returns 0, or -1 if n is out of range, a is not finite or the QR iteration does not
 * converge in 30 iterations per eigenvalue (then wr and wi are NaN). */
int newt_eigvals(int n, const double *a, double *wr, double *wi);

/* A null vector v = vr + i vi of the singular complex n x n matrix ar + i ai (row-major,
 * destroyed) by Gaussian elimination with complete pivoting: the unknown of the last pivot
 * (numerically zero) is 1, the others by back-substitution (any scale: callers normalise). */
void newt_null_vector(int n, double *ar, double *ai, double *vr, double *vi);

#endif
