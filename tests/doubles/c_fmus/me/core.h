/* What both FMI layers of the ME test doubles share: the instance's model, its mode, the
 * value access by value reference and the event update. Status codes are FMI's (0 ok, 3 error),
 * equal in FMI 2.0 and 3.0. */
#ifndef CORE_H
#define CORE_H

#include <stddef.h>
#include "model.h"

enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONTINUOUS, M_TERMINATED };

typedef struct Core {
    Model m;
    int mode;
    char name[64];
    void (*log)(struct Core *c, int status, const char *text);   /* set by the layer */
} Core;

void core_init(Core *c, const char *name);
void core_log(Core *c, int status, const char *fmt, ...);
int core_get_real(Core *c, const unsigned vr[], size_t n, double v[]);
int core_set_real(Core *c, const unsigned vr[], size_t n, const double v[]);
/* Integer ("I") or Boolean ("B") values as int */
int core_get_int(Core *c, const char *type, const unsigned vr[], size_t n, int v[]);
int core_set_int(Core *c, const char *type, const unsigned vr[], size_t n, const int v[]);
int core_exit_init(Core *c);
/* one discrete-state update; the flags of fmi2EventInfo / fmi3UpdateDiscreteStates */
int core_event(Core *c, int *again, int *terminate, int *states_changed, int *next_defined,
               double *next);
int core_states(Core *c, double x[], size_t nx, int set);
int core_derivatives(Core *c, double dx[], size_t nx);
int core_indicators(Core *c, double z[], size_t nz);

#endif
