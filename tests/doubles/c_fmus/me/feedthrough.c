/* MEFeedthrough: y = gain u, n_out = n_in, b_out = b_in; no states. positive = u > 0 is a
 * discrete state: it changes only in an event update, at the event of u crossing zero (the
 * event indicator is u), so it shows whether an importer handles input events. */
#include "model.h"

void model_update(Model *m) {
    m->r[vr_y] = m->r[vr_gain] * m->r[vr_u];
    m->i[vr_n_out] = m->i[vr_n_in];
    m->i[vr_b_out] = m->i[vr_b_in];
}

void model_indicators(const Model *m, double z[]) { z[0] = m->r[vr_u]; }

void model_initialize(Model *m) {
    m->next_event_defined = 0;
    m->i[vr_positive] = m->r[vr_u] > 0.0;
}

int model_event(Model *m) {
    m->states_changed = 0;
    m->i[vr_positive] = m->r[vr_u] > 0.0;
    return 0;
}
