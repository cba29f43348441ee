/* newt_eig.c - see newt_eig.h. The three steps of EISPACK's rg without vectors (balanc,
 * elmhes, hqr; as in Numerical Recipes 2nd ed. sec. 11.5-11.6), 0-based, row-major. */
#include "newt_eig.h"

#include <math.h>

#define NMAX NEWT_EIG_MAX_N
#define A_(i, j) a[(i) * NMAX + (j)]
#define SIGN(x, y) ((y) >= 0.0 ? fabs(x) : -fabs(x))
#define MAX_BALANCE_SWEEPS 100 /* bounded work (it converges in a few) */
#define MAX_ITS 30             /* QR iterations per eigenvalue, as EISPACK */

/* scale rows and columns by powers of 2 so that their off-diagonal 1-norms are close: the
 * eigenvalues are exact, their rounding errors smaller (numpy's dgeev balances too) */
static void balance(int n, double *a)
{
    int sweep, i, j, done = 0;
    for (sweep = 0; sweep < MAX_BALANCE_SWEEPS && !done; sweep++) {
        done = 1;
        for (i = 0; i < n; i++) {
            double r = 0.0, c = 0.0, f = 1.0, g, s;
            for (j = 0; j < n; j++) {
                if (j != i) {
                    c += fabs(A_(j, i));
                    r += fabs(A_(i, j));
                }
            }
            if (c == 0.0 || r == 0.0)
                continue;
            g = r / 2.0;
            s = c + r;
            while (c < g) {
                f *= 2.0;
                c *= 4.0;
            }
            g = r * 2.0;
            while (c > g) {
                f /= 2.0;
                c /= 4.0;
            }
            if ((c + r) / f < 0.95 * s) {
                done = 0;
                for (j = 0; j < n; j++)
                    A_(i, j) /= f;
                for (j = 0; j < n; j++)
                    A_(j, i) *= f;
            }
        }
    }
}

/* upper Hessenberg form by Gaussian elimination with partial pivoting (similarity) */
static void hessenberg(int n, double *a)
{
    int m, i, j;
    for (m = 1; m < n - 1; m++) {
        double x = 0.0, y;
        int piv = m;
        for (j = m; j < n; j++) {
            if (fabs(A_(j, m - 1)) > fabs(x)) {
                x = A_(j, m - 1);
                piv = j;
            }
        }
        if (piv != m) {
            for (j = m - 1; j < n; j++) {
                double t = A_(piv, j);
                A_(piv, j) = A_(m, j);
                A_(m, j) = t;
            }
            for (j = 0; j < n; j++) {
                double t = A_(j, piv);
                A_(j, piv) = A_(j, m);
                A_(j, m) = t;
            }
        }
        if (x == 0.0)
            continue;
        for (i = m + 1; i < n; i++) {
            y = A_(i, m - 1);
            if (y == 0.0)
                continue;
            y /= x;
            A_(i, m - 1) = 0.0; /* the multiplier is not kept: hqr sees a clean Hessenberg */
            for (j = m; j < n; j++)
                A_(i, j) -= y * A_(m, j);
            for (j = 0; j < n; j++)
                A_(j, m) += y * A_(j, i);
        }
    }
}

/* eigenvalues of the upper Hessenberg a (destroyed): Francis double-shift QR */
static int hqr(int n, double *a, double *wr, double *wi)
{
    int nn, m, l, k, j, its, i, mmin;
    double z = 0.0, y, x, w, v, u, t = 0.0, s, r = 0.0, q = 0.0, p = 0.0, anorm = 0.0;

    for (i = 0; i < n; i++)
        for (j = i > 0 ? i - 1 : 0; j < n; j++)
            anorm += fabs(A_(i, j));
    nn = n - 1;
    while (nn >= 0) {
        its = 0;
        do {
            for (l = nn; l >= 1; l--) {
                s = fabs(A_(l - 1, l - 1)) + fabs(A_(l, l));
                if (s == 0.0)
                    s = anorm;
                if (fabs(A_(l, l - 1)) + s == s) {
                    A_(l, l - 1) = 0.0;
                    break;
                }
            }
            x = A_(nn, nn);
            if (l == nn) { /* one root found */
                wr[nn] = x + t;
                wi[nn] = 0.0;
                nn--;
            } else {
                y = A_(nn - 1, nn - 1);
                w = A_(nn, nn - 1) * A_(nn - 1, nn);
                if (l == nn - 1) { /* two roots found */
                    p = 0.5 * (y - x);
                    q = p * p + w;
                    z = sqrt(fabs(q));
                    x += t;
                    if (q >= 0.0) {
                        z = p + SIGN(z, p);
                        wr[nn - 1] = wr[nn] = x + z;
                        if (z != 0.0)
                            wr[nn] = x - w / z;
                        wi[nn - 1] = wi[nn] = 0.0;
                    } else {
                        wr[nn - 1] = wr[nn] = x + p;
                        wi[nn - 1] = z;
                        wi[nn] = -z;
                    }
                    nn -= 2;
                } else {
                    if (its == MAX_ITS)
                        return -1;
                    if (its == 10 || its == 20) { /* exceptional shift */
                        t += x;
                        for (i = 0; i <= nn; i++)
                            A_(i, i) -= x;
                        s = fabs(A_(nn, nn - 1)) + fabs(A_(nn - 1, nn - 2));
                        y = x = 0.75 * s;
                        w = -0.4375 * s * s;
                    }
                    ++its;
                    for (m = nn - 2; m >= l; m--) {
                        z = A_(m, m);
                        r = x - z;
                        s = y - z;
                        p = (r * s - w) / A_(m + 1, m) + A_(m, m + 1);
                        q = A_(m + 1, m + 1) - z - r - s;
                        r = A_(m + 2, m + 1);
                        s = fabs(p) + fabs(q) + fabs(r);
                        p /= s;
                        q /= s;
                        r /= s;
                        if (m == l)
                            break;
                        u = fabs(A_(m, m - 1)) * (fabs(q) + fabs(r));
                        v = fabs(p) * (fabs(A_(m - 1, m - 1)) + fabs(z) + fabs(A_(m + 1, m + 1)));
                        if (u + v == v)
                            break;
                    }
                    for (i = m + 2; i <= nn; i++) {
                        A_(i, i - 2) = 0.0;
                        if (i != m + 2)
                            A_(i, i - 3) = 0.0;
                    }
                    for (k = m; k <= nn - 1; k++) {
                        if (k != m) {
                            p = A_(k, k - 1);
                            q = A_(k + 1, k - 1);
                            r = 0.0;
                            if (k != nn - 1)
                                r = A_(k + 2, k - 1);
                            if ((x = fabs(p) + fabs(q) + fabs(r)) != 0.0) {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        if ((s = SIGN(sqrt(p * p + q * q + r * r), p)) != 0.0) {
                            if (k == m) {
                                if (l != m)
                                    A_(k, k - 1) = -A_(k, k - 1);
                            } else {
                                A_(k, k - 1) = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            z = r / s;
                            q /= p;
                            r /= p;
                            for (j = k; j <= nn; j++) {
                                p = A_(k, j) + q * A_(k + 1, j);
                                if (k != nn - 1) {
                                    p += r * A_(k + 2, j);
                                    A_(k + 2, j) -= p * z;
                                }
                                A_(k + 1, j) -= p * y;
                                A_(k, j) -= p * x;
                            }
                            mmin = nn < k + 3 ? nn : k + 3;
                            for (i = l; i <= mmin; i++) {
                                p = x * A_(i, k) + y * A_(i, k + 1);
                                if (k != nn - 1) {
                                    p += z * A_(i, k + 2);
                                    A_(i, k + 2) -= p * r;
                                }
                                A_(i, k + 1) -= p * q;
                                A_(i, k) -= p;
                            }
                        }
                    }
                }
            }
        } while (nn >= 0 && l < nn - 1);
    }
    return 0;
}

int newt_eigvals(int n, const double *a_in, double *wr, double *wi)
{
    double a[NMAX * NMAX];
    int i, j;
    if (n < 1 || n > NMAX)
        return -1;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            if (!isfinite(a_in[i * n + j])) {
                for (i = 0; i < n; i++)
                    wr[i] = wi[i] = NAN;
                return -1;
            }
            A_(i, j) = a_in[i * n + j];
        }
    }
    balance(n, a);
    hessenberg(n, a);
    if (hqr(n, a, wr, wi) != 0) {
        for (i = 0; i < n; i++)
            wr[i] = wi[i] = NAN;
        return -1;
    }
    return 0;
}

static void swap(double *x, double *y)
{
    double t = *x;
    *x = *y;
    *y = t;
}

void newt_null_vector(int n, double *ar, double *ai, double *vr, double *vi)
{
    int col[NMAX], i, j, k;
    for (i = 0; i < n; i++)
        col[i] = i;
    for (k = 0; k < n - 1; k++) {
        int pi = k, pj = k;
        double best = -1.0;
        for (i = k; i < n; i++) {
            for (j = k; j < n; j++) {
                double v = hypot(ar[n * i + j], ai[n * i + j]);
                if (v > best) {
                    best = v;
                    pi = i;
                    pj = j;
                }
            }
        }
        for (j = 0; j < n; j++) { /* rows k <-> pi */
            swap(&ar[n * k + j], &ar[n * pi + j]);
            swap(&ai[n * k + j], &ai[n * pi + j]);
        }
        for (i = 0; i < n; i++) { /* columns k <-> pj */
            swap(&ar[n * i + k], &ar[n * i + pj]);
            swap(&ai[n * i + k], &ai[n * i + pj]);
        }
        j = col[k];
        col[k] = col[pj];
        col[pj] = j;
        if (best == 0.0)
            continue;
        for (i = k + 1; i < n; i++) {
            double d = best * best, xr = ar[n * i + k], xi = ai[n * i + k];
            double pr = ar[n * k + k], pim = ai[n * k + k];
            double fr = (xr * pr + xi * pim) / d, fi = (xi * pr - xr * pim) / d;
            for (j = k; j < n; j++) {
                double br = ar[n * k + j], bi = ai[n * k + j];
                ar[n * i + j] -= fr * br - fi * bi;
                ai[n * i + j] -= fr * bi + fi * br;
            }
        }
    }
    /* in pivot order, then scattered back to the original unknowns */
    {
        double ur[NMAX], ui[NMAX];
        ur[n - 1] = 1.0;
        ui[n - 1] = 0.0;
        for (k = n - 2; k >= 0; k--) {
            double sr = 0.0, si = 0.0, pr = ar[n * k + k], pim = ai[n * k + k], d;
            for (j = k + 1; j < n; j++) {
                sr += ar[n * k + j] * ur[j] - ai[n * k + j] * ui[j];
                si += ar[n * k + j] * ui[j] + ai[n * k + j] * ur[j];
            }
            d = pr * pr + pim * pim;
            if (d == 0.0) {
                ur[k] = ui[k] = 0.0;
                continue;
            }
            ur[k] = -(sr * pr + si * pim) / d;
            ui[k] = -(si * pr - sr * pim) / d;
        }
        for (k = 0; k < n; k++) {
            vr[col[k]] = ur[k];
            vi[col[k]] = ui[k];
        }
    }
}
