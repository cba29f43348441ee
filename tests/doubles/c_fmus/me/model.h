/* The interface between a Model Exchange test double's equations (<model>.c) and the FMI
 * layers (fmi2_me.c, fmi3_me.c), which are written once for every model, as in the Modelica
 * Reference FMUs. model_vars.h is generated from the model's declaration in models.py. */
#ifndef MODEL_H
#define MODEL_H

#include "model_vars.h"

typedef struct {
    double time;
    double r[NV];            /* Real values by value reference */
    int i[NV];               /* Integer and Boolean values by value reference */
    double next_event;       /* time of the next time event, if next_event_defined */
    int next_event_defined;
    int terminate;           /* the model asks to end the simulation */
    int states_changed;      /* the last event update changed continuous states */
} Model;

/* derived values (derivatives, outputs, event indicator inputs) from states, inputs and
 * parameters; called before every read */
void model_update(Model *m);
/* the event indicators (NZ values) */
void model_indicators(const Model *m, double z[]);
/* set up discrete states at the end of initialisation (first time event, ...) */
void model_initialize(Model *m);
/* one event update at m->time; returns 1 when another update is needed at the same time */
int model_event(Model *m);

#endif
