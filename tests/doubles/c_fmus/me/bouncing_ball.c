/* MEBouncingBall: h' = v, v' = g; at h = 0 falling: v := -e v (a bounce), or rest when the
 * rebound would be slower than v_min. */
#include <float.h>
#include "model.h"

void model_update(Model *m) {
    int resting = m->i[vr_resting];
    m->r[vr_der_h] = resting ? 0.0 : m->r[vr_v];
    m->r[vr_der_v] = resting ? 0.0 : m->r[vr_g];
}

void model_indicators(const Model *m, double z[]) {
    z[0] = m->i[vr_resting] ? 1.0 : m->r[vr_h];
}

void model_initialize(Model *m) { m->next_event_defined = 0; }

int model_event(Model *m) {
    m->states_changed = 0;
    if (!m->i[vr_resting] && m->r[vr_h] <= 0.0 && m->r[vr_v] < 0.0) {
        double v = -m->r[vr_e] * m->r[vr_v];
        m->r[vr_h] = DBL_MIN;           /* just above the ground: no second crossing */
        m->i[vr_bounces] += 1;
        if (v < m->r[vr_v_min]) {
            m->r[vr_v] = 0.0;
            m->r[vr_h] = 0.0;
            m->i[vr_resting] = 1;
        } else {
            m->r[vr_v] = v;
        }
        m->states_changed = 1;
    }
    return 0;
}
