/* newt_lift_off.h - unilateral tyre contact of the exact zero-order-hold models (QuarterCar,
 * HalfVehicleBody), the native twin of newt_physics/lift_off.py, float for float.
 *
 * A tyre is airborne while its gap x[pos] - u[road] - gap0 (wheel over the road, less the
 * static deflection N_t0 / k_t) is positive. A model is linear in each mode (bit i set: tyre i
 * airborne), so a held-input step is the mode's exact flow; newt_lift_off_step finds where the
 * mode changes: sub-steps of at most detect_dt, each the mode's cached product unless its end
 * is beyond a boundary at all or one of SAMPLES - 1 interior samples (the cached gap rows) is
 * more than GAP_TOL beyond; such a sub-step is re-done on the exact flow, sampled at SAMPLES
 * points, the earliest switch located by brentq GAP_TOL past the boundary. The work of one step
 * is bounded (MAX_SUBSTEPS, MAX_RESOLVES, MAX_SWITCHES; messages in newt_checks).
 *
 * The mode is a function of the state; the gaps are the event indicators of lift-off and
 * touch-down (newt_lift_off_gaps) and newt_lift_off_mode the mode after such an event.
 *
 * A model gives only its equations: its contacts and the hooks of NewtLiftOff. */
#ifndef NEWT_LIFT_OFF_H
#define NEWT_LIFT_OFF_H

#include "newt_model.h"

#define NEWT_LIFT_OFF_MAX_SUBSTEPS 100000   /* sub-steps of one step (checked first) */
#define NEWT_LIFT_OFF_MAX_RESOLVES 1000     /* sub-steps re-done on the exact flow */
#define NEWT_LIFT_OFF_MAX_SWITCHES 64       /* contact switches in one step, all tyres */
#define NEWT_LIFT_OFF_MAX_SUBSTEP_SWITCHES 16 /* in one sub-step: chattering beyond */
#define NEWT_LIFT_OFF_GAP_TOL 1e-13         /* m: a switch is located this far past the boundary */
#define NEWT_LIFT_OFF_SAMPLES 8             /* gap samples per sub-step and re-done interval */

#define NEWT_LIFT_OFF_MAX_CONTACTS 2
#define NEWT_LIFT_OFF_MAX_NX 8 /* states */
#define NEWT_LIFT_OFF_MAX_NV 8 /* a mode's flow inputs */
/* doubles of the gap rows of one sub-step: per interior sample and contact (contact fastest)
 * the row g_x (nx), g_v (nv), lim */
#define NEWT_LIFT_OFF_ROWS(nc, nx, nv) ((nc) * (NEWT_LIFT_OFF_SAMPLES - 1) * ((nx) + (nv) + 1))

/* one unilateral tyre: gap = x[pos] - u[road] - gap0 (m, > 0 airborne), wheel speed x[vel];
 * u are the held inputs, whose road column is the same in a mode's flow inputs */
typedef struct {
    int pos, vel, road;
    double gap0;
} NewtContact;

typedef struct NewtLiftOff NewtLiftOff;

struct NewtLiftOff {
    int nx, nv, nc; /* states, a mode's flow inputs, contacts */
    NewtContact contact[NEWT_LIFT_OFF_MAX_CONTACTS];
    double detect_dt; /* s: the longest sub-step */
    void *model;      /* the model's cache, for the hooks */
    /* the mode's flow inputs v from the held inputs u (an airborne tyre's N_t0 enters here) */
    void (*mode_inputs)(const NewtLiftOff *lo, const double *u, int mode, double *v);
    /* the sub-step h in mode from x: its end state by the model's cached product into end;
     * returns its gap rows (newt_lift_off_rows, cached by the model), NULL after newt_error */
    const double *(*substep)(NewtInstance *inst, const NewtLiftOff *lo, double h, int mode,
                             const double *x, const double *v, double *end);
    /* the exact flow over tau > 0 from x */
    void (*flow)(const NewtLiftOff *lo, double tau, int mode, const double *x, const double *v,
                 double *out);
    /* (Ad, Bd) of the flow over tau, row-major nx x nx and nx x nv */
    void (*zoh)(const NewtLiftOff *lo, int mode, double tau, double *ad, double *bd);
};

/* the tyre's gap beyond its lift-off point, m (> 0: airborne) */
double newt_lift_off_gap(const NewtContact *c, const double *x, const double *u);

/* the event indicators of lift-off and touch-down: every tyre's gap into z[nc] */
void newt_lift_off_gaps(const NewtLiftOff *lo, const double *x, const double *u, double *z);

/* the mode of x under u: bit i set while tyre i is airborne (gap > 0, or = 0 and rising) */
int newt_lift_off_mode(const NewtLiftOff *lo, const double *x, const double *u);

/* the gap rows of a sub-step h in mode (NEWT_LIFT_OFF_ROWS doubles), from lo->zoh at h / 8 */
void newt_lift_off_rows(const NewtLiftOff *lo, int mode, double h, double *rows);

/* x over dt with the held inputs u, every contact change located; 0, or -1 after newt_error */
int newt_lift_off_step(NewtInstance *inst, const NewtLiftOff *lo, double *x, const double *u,
                       double dt);

#endif
