/* RoadProfile.c - ground height y_g(x) under the front tyre (thesis sec. 5.6.2, eq. 5.66).
 *
 * The native twin of fmus_src/newt_fmu_road_profile.py over newt_physics/road.py: every kind
 * (flat, bump, pothole, washboard, sine_sweep, iso8608, table) with the same formulas in the
 * same floating-point order, the same tabulation (iso8608 by inverse FFT of harmonics with
 * numpy's seeded random phases, reproduced bit for bit by newt_pcg64), the same rigid-wheel
 * envelope algorithm (grid, offsets, step corners) and the same error messages.
 * Algebraic: the outputs depend on the input x only; no state.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "newt_checks.h"
#include "newt_fft.h"
#include "newt_model.h"
#include "newt_pcg64.h"
#include "newt_table.h"

#define PI 3.141592653589793     /* math.pi */
#define TWO_PI (2.0 * PI)       /* road._TWO_PI */
#define MAX_GRID_POINTS 1000000 /* road.MAX_GRID_POINTS */

const size_t MODEL_STATE_SIZE = 0;

typedef enum { FLAT, BUMP, POTHOLE, WASHBOARD, SINE_SWEEP, ISO8608, TABLE, N_KINDS } Kind;

static const char *const KIND_NAMES[N_KINDS] = {"flat",       "bump",    "pothole", "washboard",
                                                "sine_sweep", "iso8608", "table"};

/* one profile: the analytic kinds by their parameters, the rest as a piecewise-linear table
 * (road._Tabulated: iso8608, table and every kind seen through the rigid-wheel envelope) */
typedef struct {
    Kind kind;
    int tabulated;
    double x_start, length, height, depth, amplitude, wavelength, x_end, n0, n1;
    double da, d;            /* sine_sweep: amplitude_end - amplitude; log: -dlambda/ds */
    int sweep_type;          /* sine_sweep: 0 linear, 1 logarithmic */
    size_t n;                /* table points */
    double *xs, *ys, *sl;    /* sl: n - 1 slopes */
} Profile;

/* ---- messages (newt_physics.errors.ParameterError, newt_checks) --------------------- */

static int bad_text(NewtInstance *inst, const char *name, const char *text, const char *reason)
{
    char buf[1024];
    newt_error(inst, "parameter '%s' = %s is invalid: %s", name,
               newt_repr_str(text, buf, sizeof buf), reason);
    return -1;
}

static int check_finite(NewtInstance *inst, const char *name, double v)
{
    return newt_check_finite(inst, name, v, "m");
}

static int check_positive(NewtInstance *inst, const char *name, double v, int allow_zero)
{
    return newt_check_positive(inst, name, v, "m", allow_zero);
}

/* ---- evaluation: Profile._y / _dy ------------------------------------------------------ */

/* bisect.bisect_right(xs, x) */
static size_t bisect_right(const double *xs, size_t n, double x)
{
    size_t lo = 0, hi = n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (x < xs[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    return lo;
}

/* road._Tabulated._y and _dy; -1 where Python indexes past the slopes (x = NaN) */
static int tab_eval(const Profile *p, double x, double *y, double *dy)
{
    size_t n = p->n, i;
    if (x <= p->xs[0])
        *y = p->ys[0];
    else if (x >= p->xs[n - 1])
        *y = p->ys[n - 1];
    else {
        i = bisect_right(p->xs, n, x) - 1;
        if (i >= n - 1)
            return -1;
        *y = p->ys[i] + p->sl[i] * (x - p->xs[i]);
    }
    if (x < p->xs[0] || x >= p->xs[n - 1])
        *dy = 0.0;
    else {
        i = bisect_right(p->xs, n, x) - 1;
        if (i >= n - 1)
            return -1;
        *dy = p->sl[i];
    }
    return 0;
}

/* road.SineSweep._phase and _n: linear or logarithmic sweep */
static double sweep_phase(const Profile *p, double s)
{
    if (p->sweep_type == 1) {
        if (p->d == 0.0)
            return TWO_PI * s / p->wavelength;
        return -(TWO_PI / p->d) * log1p(-p->d * s / p->wavelength);
    }
    return TWO_PI * (p->n0 * s + (p->n1 - p->n0) * s * s / (2.0 * p->length));
}

static double sweep_n(const Profile *p, double s)
{
    if (p->sweep_type == 1)
        return 1.0 / (p->wavelength - p->d * s);
    return p->n0 + (p->n1 - p->n0) * s / p->length;
}

/* height of an analytic kind (the scalar and the numpy paths are the same formulas) */
static double analytic_y(const Profile *p, double x)
{
    double s = x - p->x_start;
    switch (p->kind) {
    case BUMP:
        if (s <= 0.0 || s >= p->length)
            return 0.0;
        return 0.5 * p->height * (1.0 - cos(TWO_PI * s / p->length));
    case POTHOLE:
        return p->x_start <= x && x < p->x_start + p->length ? -p->depth : 0.0;
    case WASHBOARD:
        if (x <= p->x_start || x >= p->x_end)
            return 0.0;
        return p->amplitude * sin(TWO_PI * (x - p->x_start) / p->wavelength);
    case SINE_SWEEP:
        if (s <= 0.0 || s >= p->length)
            return 0.0;
        return (p->amplitude + p->da * s / p->length) * sin(sweep_phase(p, s));
    default:
        return 0.0;
    }
}

static double analytic_dy(const Profile *p, double x)
{
    double s = x - p->x_start, ph;
    switch (p->kind) {
    case BUMP:
        if (s <= 0.0 || s >= p->length)
            return 0.0;
        return 0.5 * p->height * TWO_PI / p->length * sin(TWO_PI * s / p->length);
    case WASHBOARD:
        if (x <= p->x_start || x >= p->x_end)
            return 0.0;
        return p->amplitude * TWO_PI / p->wavelength
               * cos(TWO_PI * (x - p->x_start) / p->wavelength);
    case SINE_SWEEP:
        if (s <= 0.0 || s >= p->length)
            return 0.0;
        ph = sweep_phase(p, s);
        return (p->amplitude + p->da * s / p->length) * TWO_PI * sweep_n(p, s) * cos(ph)
               + p->da / p->length * sin(ph);
    default:
        return 0.0;
    }
}

/* ---- tables ----------------------------------------------------------------------------- */

static void free_table(Profile *p)
{
    free(p->xs);
    free(p->ys);
    free(p->sl);
    p->xs = p->ys = p->sl = NULL;
    p->n = 0;
}

/* road._Tabulated._set_table: takes xs, ys (malloc'ed, n >= 1); slopes diff(ys) / diff(xs) */
static int set_table(NewtInstance *inst, Profile *p, double *xs, double *ys, size_t n)
{
    size_t i;
    double *sl = (double *)malloc((n > 1 ? n - 1 : 1) * sizeof *sl);
    if (sl == NULL) {
        free(xs);
        free(ys);
        newt_error(inst, "out of memory");
        return -1;
    }
    for (i = 0; i + 1 < n; i++)
        sl[i] = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]);
    free_table(p);
    p->xs = xs;
    p->ys = ys;
    p->sl = sl;
    p->n = n;
    p->tabulated = 1;
    return 0;
}

static int no_memory(NewtInstance *inst, void *a, void *b, void *c)
{
    free(a);
    free(b);
    free(c);
    newt_error(inst, "out of memory");
    return -1;
}

/* Python's str.strip() on UTF-8 text: the length in bytes of the whitespace character (the
 * code points of str.isspace) starting at s, 0 if none */
static size_t space_at(const unsigned char *s)
{
    unsigned c = s[0], cp;
    if (c == ' ' || (c >= '\t' && c <= '\r') || (c >= 0x1c && c <= 0x1f))
        return 1;
    if (c == 0xc2 && (s[1] == 0x85 || s[1] == 0xa0))
        return 2;
    if (c != 0xe1 && c != 0xe2 && c != 0xe3)
        return 0;
    if ((s[1] & 0xc0) != 0x80 || (s[2] & 0xc0) != 0x80)
        return 0;
    cp = ((c & 0x0fu) << 12) | ((s[1] & 0x3fu) << 6) | (s[2] & 0x3fu);
    return cp == 0x1680 || (cp >= 0x2000 && cp <= 0x200a) || cp == 0x2028 || cp == 0x2029
                   || cp == 0x202f || cp == 0x205f || cp == 0x3000 ? 3 : 0;
}

/* advances *s past leading whitespace and returns the length without the trailing one */
static size_t strip(const char **s)
{
    const unsigned char *u = (const unsigned char *)*s;
    size_t len, k, end = 0;
    while ((k = space_at(u)) > 0)
        u += k;
    *s = (const char *)u;
    len = strlen(*s);
    for (k = 0; k < len;) { /* end of the last non-space character */
        size_t w = space_at(u + k);
        if (w == 0) {
            k++;
            while (k < len && (u[k] & 0xc0) == 0x80) /* the rest of a UTF-8 sequence */
                k++;
            end = k;
        } else {
            k += w;
        }
    }
    return end;
}

/* road.ISO8608 with n_min = 0.011, n_max = 2.83 cycles/m, dx = 0.02 m, taper = None */
static int build_iso8608(NewtInstance *inst, Profile *p, const char *iso_class, int seed)
{
    const double n_min = 0.011, n_max = 2.83, dx = 0.02;
    const char *c = iso_class;
    size_t len = strip(&c), k, j, n_grid, nk;
    int cls = len == 1 ? (c[0] >= 'a' && c[0] <= 'h' ? c[0] - 'a' : c[0] - 'A') : -1;
    double gd_n0, dn, taper, L, *re, *im, *raw, *xs;
    int any = 0;
    NewtPcg64 rng;
    if (cls < 0 || cls > 7) /* str(iso_class).strip().upper() not in ISO8608_GD_N0 */
        return bad_text(inst, "iso_class", iso_class, "must be one of A-H (ISO 8608 road class)");
    if (check_finite(inst, "x_start", p->x_start) || check_positive(inst, "length", p->length, 0))
        return -1;
    gd_n0 = 16e-6 * pow(4.0, (double)cls);
    if (!(p->length / dx <= MAX_GRID_POINTS))
        return newt_param_error(inst, "length", p->length, "m", "needs more than %d grid "
                                "points of dx = %g m (length <= %g m)", MAX_GRID_POINTS, dx,
                                MAX_GRID_POINTS * dx);
    n_grid = (size_t)ceil(p->length / dx);
    dn = 1.0 / ((double)n_grid * dx); /* harmonic spacing of the period n_grid * dx */
    nk = n_grid / 2 + 1;
    for (k = 0; k < nk && !any; k++)
        any = (double)k * dn >= n_min && (double)k * dn <= n_max;
    if (!any) {
        char buf[32];
        newt_error(inst, "parameter 'length' = %s m is invalid: too short to contain a harmonic "
                   "in [%g, %g] cycles/m", newt_repr(p->length, buf), n_min, n_max);
        return -1;
    }
    if (seed < 0) { /* numpy.random.default_rng(-1) */
        newt_error(inst, "expected non-negative integer");
        return -1;
    }
    re = (double *)malloc(nk * sizeof *re);
    im = (double *)malloc(nk * sizeof *im);
    raw = (double *)malloc((n_grid + 1) * sizeof *raw);
    if (re == NULL || im == NULL || raw == NULL)
        return no_memory(inst, re, im, raw);
    /* amplitudes sqrt(2 Gd(n_k) dn) in the band, phases uniform from default_rng(seed) for
     * every k; y_j = sum_k amp_k cos(2 pi k j / N + phase_k) = irfft(N/2 amp e^{i phase}) */
    newt_pcg64_seed(&rng, (uint64_t)seed);
    for (k = 0; k < nk; k++) {
        double n = (double)k * dn, amp = 0.0, ph, a;
        if (n >= n_min && n <= n_max)
            amp = sqrt(2.0 * (gd_n0 * pow(n / 0.1, -2.0)) * dn);
        ph = newt_pcg64_uniform(&rng, 0.0, TWO_PI);
        a = 0.5 * (double)n_grid * amp;
        re[k] = a * cos(ph);
        im[k] = a * sin(ph);
    }
    if (newt_irfft(re, im, n_grid, raw))
        return no_memory(inst, re, im, raw);
    free(re);
    free(im);
    raw[n_grid] = raw[0]; /* periodic: close the last interval */
    xs = (double *)malloc((n_grid + 1) * sizeof *xs);
    if (xs == NULL)
        return no_memory(inst, raw, NULL, NULL);
    for (j = 0; j <= n_grid; j++)
        xs[j] = p->x_start + dx * (double)j;
    /* cosine tapers of length min(5, 0.1 length) at both ends */
    taper = 0.1 * p->length < 5.0 ? 0.1 * p->length : 5.0;
    if (taper > 0.0) {
        L = xs[n_grid] - p->x_start;
        for (j = 0; j <= n_grid; j++) {
            double s = xs[j] - p->x_start, w = 1.0;
            if (s < taper)
                w = 0.5 * (1.0 - cos(PI * s / taper));
            if (L - s < taper)
                w = 0.5 * (1.0 - cos(PI * (L - s) / taper));
            raw[j] = raw[j] * w;
        }
    }
    return set_table(inst, p, xs, raw, n_grid + 1);
}

/* road.read_table_csv: columns x, y_g (m) of a CSV, x strictly increasing */
static int x_increasing(NewtInstance *inst, const char *parameter, const char *path,
                        long row_no, const double *vals, const double *prev)
{
    char buf[1024];
    if (prev == NULL || vals[0] > prev[0])
        return 0;
    newt_error(inst, "parameter '%s' = %s is invalid: row %ld: x = %g is not greater than the "
               "previous x = %g (x must increase strictly)", parameter,
               newt_repr_str(path, buf, sizeof buf), row_no, vals[0], prev[0]);
    return -1;
}

static int read_table_csv(NewtInstance *inst, Profile *p, const char *path)
{
    static const char *const names[2] = {"x", "y_g"};
    NewtTable t;
    double *xs, *ys;
    size_t n;
    if (newt_table_read_csv(inst, "table_file", path, 2, names, x_increasing, &t))
        return -1;
    n = t.n;
    xs = (double *)malloc(n * sizeof *xs);
    ys = (double *)malloc(n * sizeof *ys);
    if (xs == NULL || ys == NULL) {
        newt_table_free(&t);
        return no_memory(inst, xs, ys, NULL);
    }
    memcpy(xs, t.col[0], n * sizeof *xs);
    memcpy(ys, t.col[1], n * sizeof *ys);
    newt_table_free(&t);
    return set_table(inst, p, xs, ys, n);
}

/* ---- rigid-wheel envelope (road.RigidWheelEnvelope, dx = r / 200) ----------------------- */

static double profile_y(const Profile *p, double x)
{
    double y = 0.0, dy;
    if (!p->tabulated)
        return analytic_y(p, x);
    (void)tab_eval(p, x, &y, &dy); /* finite x: numpy.interp gives the same value */
    return y;
}

static int build_envelope(NewtInstance *inst, Profile *p, double r)
{
    double dx = r / 200.0, h, n_float, x_lo, x_hi, *xs, *best, *ye;
    size_t m, n, i;
    long j;
    if (p->kind == FLAT) { /* extent None: the table of one point */
        xs = (double *)malloc(sizeof *xs);
        best = (double *)malloc(sizeof *best);
        if (xs == NULL || best == NULL)
            return no_memory(inst, xs, best, NULL);
        xs[0] = 0.0;
        best[0] = profile_y(p, 0.0);
        return set_table(inst, p, xs, best, 1);
    }
    if (p->tabulated) {
        x_lo = p->xs[0];
        x_hi = p->xs[p->n - 1];
    } else {
        x_lo = p->x_start;
        x_hi = p->kind == WASHBOARD ? p->x_end : p->x_start + p->length;
    }
    if (!(dx > 0.0)) /* a subnormal radius: r/200 underflows */
        return newt_param_error(inst, "envelope_radius", r, "m",
                                "is too small for a grid of r/200");
    m = (size_t)ceil(r / dx);
    h = r / (double)m; /* offsets s_j = j h, j = -m..m, exactly spanning [-r, r] */
    n_float = (x_hi - x_lo + 2.0 * r) / h;
    if (!(n_float + 2.0 * (double)m <= MAX_GRID_POINTS))
        return newt_param_error(inst, "envelope_radius", r, "m", "is too small for the "
                                "profile's %g m: its envelope needs more than %d grid points "
                                "of r/%lu", x_hi - x_lo, MAX_GRID_POINTS, (unsigned long)m);
    n = (size_t)ceil(n_float);
    xs = (double *)malloc((n + 1) * sizeof *xs);
    best = (double *)malloc((n + 1) * sizeof *best);
    ye = (double *)malloc((n + 1 + 2 * m) * sizeof *ye);
    if (xs == NULL || best == NULL || ye == NULL)
        return no_memory(inst, xs, best, ye);
    for (i = 0; i <= n; i++) {
        xs[i] = (x_lo - r) + h * (double)i;
        best[i] = -INFINITY;
    }
    for (i = 0; i < n + 1 + 2 * m; i++) /* the profile under every x + s */
        ye[i] = profile_y(p, (x_lo - r - r) + h * (double)i);
    for (j = -(long)m; j <= (long)m; j++) {
        double s = (double)j * h, lift = sqrt(fmax(r * r - s * s, 0.0));
        const double *cand = ye + m + j;
        for (i = 0; i <= n; i++)
            if (cand[i] + lift > best[i])
                best[i] = cand[i] + lift;
    }
    if (p->kind == POTHOLE) { /* step corners exactly (sampling would shift them by up to dx) */
        double up = fmax(0.0, -p->depth), xb[2];
        int b;
        xb[0] = p->x_start;
        xb[1] = p->x_start + p->length;
        for (b = 0; b < 2; b++)
            for (i = 0; i <= n; i++)
                if (fabs(xs[i] - xb[b]) <= r) {
                    double d = xs[i] - xb[b], c = up + sqrt(fmax(r * r - d * d, 0.0));
                    if (c > best[i])
                        best[i] = c;
                }
    }
    free(ye);
    for (i = 0; i <= n; i++)
        best[i] = best[i] - r;
    return set_table(inst, p, xs, best, n + 1);
}

/* ---- the kinds (road.make_profile's factories, their checks in their order) ----------- */

static int build_kind(NewtInstance *inst, Profile *p, const char *table_path)
{
    const double *r = inst->r;
    double q, wl_end, ratio;
    int sweep_type;
    char buf[32];
    switch (p->kind) {
    case BUMP:
        return check_finite(inst, "x_start", p->x_start)
               || check_positive(inst, "length", p->length, 0)
               || check_finite(inst, "height", p->height) ? -1 : 0;
    case POTHOLE:
        return check_finite(inst, "x_start", p->x_start)
               || check_positive(inst, "length", p->length, 0)
               || check_finite(inst, "depth", p->depth) ? -1 : 0;
    case WASHBOARD:
        if (check_finite(inst, "x_start", p->x_start)
            || check_positive(inst, "length", p->length, 0)
            || check_finite(inst, "amplitude", p->amplitude)
            || check_positive(inst, "wavelength", p->wavelength, 0))
            return -1;
        q = p->length / p->wavelength;
        if (isinf(q)) { /* round(inf) in Python */
            newt_error(inst, "cannot convert float infinity to integer");
            return -1;
        }
        q = rint(q); /* Python's round(): half to even */
        p->x_end = p->x_start + (q > 1.0 ? q : 1.0) * p->wavelength; /* n_waves >= 1 */
        return 0;
    case SINE_SWEEP:
        wl_end = r[VR_wavelength_end];
        if (check_finite(inst, "x_start", p->x_start)
            || check_positive(inst, "length", p->length, 0)
            || check_finite(inst, "amplitude", p->amplitude)
            || check_positive(inst, "wavelength", p->wavelength, 0)
            || check_positive(inst, "wavelength_end", wl_end, 0))
            return -1;
        if (wl_end > p->wavelength) {
            newt_error(inst, "parameter 'wavelength_end' = %s m is invalid: must be <= "
                       "wavelength = %g m (decreasing wavelengths)", newt_repr(wl_end, buf),
                       p->wavelength);
            return -1;
        }
        ratio = r[VR_amplitude_ratio];
        if (newt_check_positive(inst, "amplitude_ratio", ratio, "", 1))
            return -1;
        sweep_type = inst->i[VR_sweep_type];
        if (sweep_type != 0 && sweep_type != 1) {
            newt_error(inst, "parameter 'sweep_type' = %d is invalid: must be 0 (linear) or 1 "
                       "(logarithmic)", sweep_type);
            return -1;
        }
        p->sweep_type = sweep_type;
        p->n0 = 1.0 / p->wavelength;
        p->n1 = 1.0 / wl_end;
        p->da = p->amplitude * ratio - p->amplitude;
        p->d = (p->wavelength - wl_end) / p->length;
        return 0;
    case ISO8608:
        return build_iso8608(inst, p, inst->s[VR_iso_class], inst->i[VR_seed]);
    case TABLE:
        return read_table_csv(inst, p, table_path);
    default:
        return 0;
    }
}

/* ---- the model ----------------------------------------------------------------------- */

int model_build(NewtInstance *inst)
{
    const double *r = inst->r;
    char kind[256], path[4096];
    Profile *p;
    int k;
    const char *ks = inst->s[VR_kind];
    size_t len = strip(&ks), i;
    for (i = 0; i < len && i + 1 < sizeof kind; i++) /* str(kind).strip().lower() */
        kind[i] = ks[i] >= 'A' && ks[i] <= 'Z' ? (char)(ks[i] - 'A' + 'a') : ks[i];
    kind[i] = '\0';
    for (k = 0; k < N_KINDS && strcmp(kind, KIND_NAMES[k]) != 0; k++)
        ;
    if (k == N_KINDS)
        return bad_text(inst, "kind", kind, "must be one of flat, bump, pothole, washboard, "
                        "sine_sweep, iso8608, table");
    /* the table file is resolved before make_profile checks anything */
    if (k == TABLE && newt_resolve_file(inst, "table_file", inst->s[VR_table_file], path,
                                        sizeof path))
        return -1;
    if (check_positive(inst, "envelope_radius", r[VR_envelope_radius], 1))
        return -1;
    p = (Profile *)calloc(1, sizeof *p);
    if (p == NULL) {
        newt_error(inst, "out of memory");
        return -1;
    }
    p->kind = (Kind)k;
    p->x_start = r[VR_x_start];
    p->length = r[VR_length];
    p->height = r[VR_height];
    p->depth = r[VR_depth];
    p->amplitude = r[VR_amplitude];
    p->wavelength = r[VR_wavelength];
    if (build_kind(inst, p, path)
        || (r[VR_envelope_radius] > 0.0 && build_envelope(inst, p, r[VR_envelope_radius]))) {
        free_table(p);
        free(p);
        return -1;
    }
    model_free_cache(inst);
    inst->cache = p;
    return 0;
}

void model_initial_state(NewtInstance *inst)
{
    (void)inst; /* algebraic: no state */
}

int model_advance(NewtInstance *inst, double t, double h)
{
    (void)inst;
    (void)t;
    (void)h;
    return 0;
}

int model_evaluate(NewtInstance *inst)
{
    const Profile *p = (const Profile *)inst->cache;
    double x = inst->r[VR_x];
    if (!p->tabulated) {
        inst->r[VR_y_g] = analytic_y(p, x);
        inst->r[VR_slope] = analytic_dy(p, x);
        return 0;
    }
    if (tab_eval(p, x, &inst->r[VR_y_g], &inst->r[VR_slope])) {
        newt_error(inst, "list index out of range"); /* the Python twin's IndexError for NaN */
        return -1;
    }
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    Profile *p = (Profile *)inst->cache;
    if (p != NULL) {
        free_table(p);
        free(p);
    }
    inst->cache = NULL;
}

/* ---- Model Exchange: algebraic (no states, no events): outputs of the current inputs ---- */

NEWT_ALGEBRAIC_MODEL_EXCHANGE
