/* newt_expm.h - matrix exponential, the algorithm of scipy.linalg.expm (scipy >= 1.9).
 *
 * Pade approximation of order m in {3, 5, 7, 9, 13} with scaling and squaring (Al-Mohy &
 * Higham 2009, "A new scaling and squaring algorithm for the matrix exponential"), the order
 * and the number of squarings s picked from exact 1-norms of A^4, A^6, A^8, A^10 and the
 * 1-norm estimates of |A|^7 ... |A|^27 exactly as scipy's pick_pade_structure does, U and V
 * formed in scipy's operation order (pade_UV_calc), r = I + 2 (V - U)^-1 U by LU with partial
 * pivoting, then s squarings (or Code Fragment 2.1 for triangular input). Diagonal input gives
 * exp of the diagonal. The Python twins use scipy.linalg.expm; this reproduces its branches so
 * that results agree to rounding (~1e-16 relative), not merely to the approximation error.
 */
#ifndef NEWT_EXPM_H
#define NEWT_EXPM_H

/* largest n supported (workspace lives on the stack: no allocation, no global state) */
#define NEWT_EXPM_MAX_N 16

/* e = expm(a) for an n x n row-major matrix a (1 <= n <= NEWT_EXPM_MAX_N; a and e may
 * alias). Returns 0, or -1 if n is out of range or the Pade denominator is exactly singular
 * (only possible for non-finite input); then e is filled with NaN. Non-finite input otherwise
 * propagates into e, as in scipy. */
int newt_expm(int n, const double *a, double *e);

#endif
