/* MEStair: counter + 1 at every time event t = n period (n = 1, 2, ...), y = height counter;
 * asks to end the simulation when the counter reaches n_stop (0: never). */
#include <math.h>
#include "model.h"

void model_update(Model *m) { m->r[vr_y] = m->r[vr_height] * m->i[vr_counter]; }
void model_indicators(const Model *m, double z[]) { (void)m; (void)z; }

void model_initialize(Model *m) {
    m->next_event = m->time + m->r[vr_period];
    m->next_event_defined = 1;
}

int model_event(Model *m) {
    m->states_changed = 0;
    if (m->next_event_defined && m->time >= m->next_event - 1e-12 * fmax(1.0, fabs(m->time))) {
        m->i[vr_counter] += 1;
        m->next_event += m->r[vr_period];
    }
    if (m->i[vr_n_stop] > 0 && m->i[vr_counter] >= m->i[vr_n_stop]) m->terminate = 1;
    model_update(m);
    return 0;
}
