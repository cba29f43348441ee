/* TorqueProfile.c - wheel torques over time from a CSV table: the native twin of
 * fmus_src/newt_fmu_torque_profile.py on newt_physics.manoeuvre.TorqueTable (read_csv, scaled,
 * __call__), same checks in the same order with the same messages. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "newt_model.h"
#include "newt_table.h"

typedef struct {
    double time; /* the time the outputs are evaluated at (end of the last step) */
} State;

const size_t MODEL_STATE_SIZE = sizeof(State);

enum { COL_TIME, COL_T_F, COL_T_R };

/* TorqueTable.read_csv: each time greater than the previous */
static int check_time(NewtInstance *inst, const char *parameter, const char *path, long row_no,
                      const double *vals, const double *prev)
{
    char q[1100];
    if (prev && vals[COL_TIME] <= prev[COL_TIME]) {
        newt_error(inst, "parameter '%s' = %s is invalid: row %ld, column 'time': %g is not "
                   "greater than the previous %g", parameter, newt_repr_str(path, q, sizeof q),
                   row_no, vals[COL_TIME], prev[COL_TIME]);
        return -1;
    }
    return 0;
}

/* TorqueTable.__init__ on the scaled arrays (numpy values: repr "np.float64(...)") */
static int check_table(NewtInstance *inst, const NewtTable *tab, const char *source)
{
    static const char *const names[] = {"time", "T_f", "T_r"};
    static const char *const units[] = {"s", "N.m", "N.m"};
    char v[32];
    size_t j, k;
    for (j = 0; j < 3; j++) {
        for (k = 0; k < tab->n; k++) {
            if (!isfinite(tab->col[j][k])) {
                newt_error(inst, "parameter '%s' = np.float64(%s) %s is invalid: must be finite "
                           "(%s, point %lu)", names[j], newt_repr(tab->col[j][k], v), units[j],
                           source, (unsigned long)k);
                return -1;
            }
        }
    }
    for (k = 1; k < tab->n; k++) {
        const double *t = tab->col[COL_TIME];
        if (t[k] - t[k - 1] <= 0.0) {
            newt_error(inst, "parameter 'time' = np.float64(%s) s is invalid: must be strictly "
                       "increasing (%s, point %lu: %g after %g)", newt_repr(t[k], v), source,
                       (unsigned long)k, t[k], t[k - 1]);
            return -1;
        }
    }
    return 0;
}

int model_build(NewtInstance *inst)
{
    static const char *const columns[] = {"time", "T_f", "T_r"};
    char path[4096], v[32];
    double torque_scale = inst->r[VR_torque_scale], time_scale = inst->r[VR_time_scale];
    NewtTable *tab;
    size_t k;

    model_free_cache(inst);
    if (newt_resolve_file(inst, "table_file", inst->s[VR_table_file], path, sizeof path) != 0)
        return -1;
    tab = (NewtTable *)calloc(1, sizeof(NewtTable));
    if (!tab) {
        newt_error(inst, "out of memory");
        return -1;
    }
    if (newt_table_read_csv(inst, "table_file", path, 3, columns, check_time, tab) != 0) {
        free(tab);
        return -1;
    }
    inst->cache = tab;
    /* TorqueTable.scaled: check_finite(torque_scale), check_positive(time_scale) */
    if (!isfinite(torque_scale)) {
        newt_error(inst, "parameter 'torque_scale' = %s is invalid: must be finite",
                   newt_repr(torque_scale, v));
        return -1;
    }
    if (!isfinite(time_scale) || time_scale <= 0.0) {
        newt_error(inst, "parameter 'time_scale' = %s is invalid: must be %s",
                   newt_repr(time_scale, v), isfinite(time_scale) ? "> 0" : "finite");
        return -1;
    }
    for (k = 0; k < tab->n; k++) {
        tab->col[COL_TIME][k] *= time_scale;
        tab->col[COL_T_F][k] *= torque_scale;
        tab->col[COL_T_R][k] *= torque_scale;
    }
    return check_table(inst, tab, path);
}

void model_initial_state(NewtInstance *inst)
{
    ((State *)inst->state)->time = inst->time; /* start time from fmi2SetupExperiment */
}

int model_advance(NewtInstance *inst, double t, double h)
{
    ((State *)inst->state)->time = t + h;
    return 0;
}

int model_evaluate(NewtInstance *inst)
{
    NewtTable *tab = (NewtTable *)inst->cache;
    double t = ((State *)inst->state)->time;
    inst->r[VR_T_f] = newt_table_eval(tab, COL_T_F, t);
    inst->r[VR_T_r] = newt_table_eval(tab, COL_T_R, t);
    return 0;
}

void model_free_cache(NewtInstance *inst)
{
    if (inst->cache) {
        newt_table_free((NewtTable *)inst->cache);
        free(inst->cache);
    }
    inst->cache = NULL;
}

/* ---- Model Exchange: no states; the table's breakpoints (kinks of the linear interpolation)
 * are time events ------------------------------------------------------------------------- */

void model_set_states(NewtInstance *inst, const double *x)
{
    (void)inst, (void)x;
}

void model_set_time(NewtInstance *inst, double t)
{
    ((State *)inst->state)->time = t;
}

void model_event_indicators(NewtInstance *inst, double *z)
{
    (void)inst, (void)z;
}

/* the next time event: the first breakpoint after the current time */
int model_event_update(NewtInstance *inst, int *states_changed, double *next_time)
{
    const NewtTable *tab = (const NewtTable *)inst->cache;
    double t = ((const State *)inst->state)->time;
    size_t k;
    (void)states_changed;
    for (k = 0; k < tab->n; k++) {
        if (tab->col[COL_TIME][k] > t) {
            *next_time = tab->col[COL_TIME][k];
            break;
        }
    }
    return 0;
}
