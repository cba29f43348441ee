/* MEStiffLinear: x1' = k (x2 - x1), x2' = (u - x2) / T; eigenvalues -k and -1/T. */
#include "model.h"

void model_update(Model *m) {
    m->r[vr_der_x1] = m->r[vr_k] * (m->r[vr_x2] - m->r[vr_x1]);
    m->r[vr_der_x2] = (m->r[vr_u] - m->r[vr_x2]) / m->r[vr_T];
}

void model_indicators(const Model *m, double z[]) { (void)m; (void)z; }
void model_initialize(Model *m) { m->next_event_defined = 0; }
int model_event(Model *m) { m->states_changed = 0; return 0; }
