/* TableHumanPlantNative.fmu as FMI 2.0 Model Exchange: the plant as a sampled-data system.
 *
 * The co-simulation plant advances in steps of h with every force held over the step
 * (table_plant.c, phri_plant_step). As Model Exchange the same plant samples every Ts
 * (the parameter Ts) by time events at t0 + k Ts: at a sample, fmi2NewDiscreteStates
 * runs the discrete part of phri_plant_step (phri_plant_sample: the history the
 * human sees, the sensor noise, the actuator's delay and lag, the human force), and
 * between samples the host integrates the two continuous states
 *     x' = v,  v' = (F_h + F_act) / M        (2.5)
 * with both forces constant. No event indicators.
 *
 * The input F_r is sampled at the sample times. A host that changes the input at a
 * sample time after it handled the time event there (a co-simulation master reaches
 * t, handles t's event, then sets the inputs for its next step) enters Event Mode at
 * that time again: the plant then takes that sample once more with the new input. An
 * event at any other time changes nothing. So with Ts = h, stepped by a master that
 * gives an event at each communication point, the plant's outputs at the communication
 * points are the co-simulation plant's up to the integrator's error (none for x, v in
 * exact arithmetic: the motion is a parabola; RK4 integrates it exactly).
 *
 * Errors as in co-simulation: a refused value is logged at once and the next
 * fmi2NewDiscreteStates returns fmi2Error naming it.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2_plant.h"

#define N_STATES 2

/* fmi2Error unless `in` was instantiated as Model Exchange */
static fmi2Status not_me(Instance *in, const char *call)
{
    if (in->fi.model_exchange)
        return fmi2OK;
    fi_log(&in->fi, fmi2Error, "plant: %s needs a Model Exchange instance (this one is "
           "fmi2CoSimulation)", call);
    return fmi2Error;
}

static fmi2Status bad_size(Instance *in, const char *call, size_t n, size_t expected)
{
    fi_log(&in->fi, fmi2Error, "plant: %s with %zu values; the plant has %zu", call, n,
           expected);
    return fmi2Error;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    Instance *in = c;
    char r[40];
    if (not_me(in, "fmi2SetTime"))
        return fmi2Error;
    if (!isfinite(time)) {
        fi_log(&in->fi, fmi2Error, "plant: fmi2SetTime(%s): the time must be finite",
               py_repr(time, r, sizeof r));
        return fmi2Error;
    }
    in->fi.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Instance *in = c;
    char r1[40], r2[40];
    if (not_me(in, "fmi2SetContinuousStates"))
        return fmi2Error;
    if (nx != N_STATES)
        return bad_size(in, "fmi2SetContinuousStates", nx, N_STATES);
    if (!(isfinite(x[0]) && isfinite(x[1]))) {
        fi_log(&in->fi, fmi2Error, "plant: fmi2SetContinuousStates(x = %s, v = %s): the states "
               "must be finite; they keep their values", py_repr(x[0], r1, sizeof r1),
               py_repr(x[1], r2, sizeof r2));
        return fmi2Error;
    }
    fi_ensure_core(&in->fi);
    if (in->fi.has_core) {
        in->core.x = x[0];
        in->core.v = x[1];
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Instance *in = c;
    if (not_me(in, "fmi2GetContinuousStates"))
        return fmi2Error;
    if (nx != N_STATES)
        return bad_size(in, "fmi2GetContinuousStates", nx, N_STATES);
    fi_ensure_core(&in->fi);
    x[0] = in->fi.has_core ? in->core.x : 0.0;
    x[1] = in->fi.has_core ? in->core.v : 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    Instance *in = c;
    if (not_me(in, "fmi2GetDerivatives"))
        return fmi2Error;
    if (nx != N_STATES)
        return bad_size(in, "fmi2GetDerivatives", nx, N_STATES);
    fi_ensure_core(&in->fi);
    dx[0] = dx[1] = 0.0;
    if (in->fi.has_core)
        phri_plant_derivatives(&in->core, &dx[0], &dx[1]);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    Instance *in = c;
    if (not_me(in, "fmi2GetNominalsOfContinuousStates"))
        return fmi2Error;
    if (nx != N_STATES)
        return bad_size(in, "fmi2GetNominalsOfContinuousStates", nx, N_STATES);
    x_nominal[0] = x_nominal[1] = 1.0; /* m and m/s */
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    (void)z;
    Instance *in = c;
    if (not_me(in, "fmi2GetEventIndicators"))
        return fmi2Error;
    return nz == 0 ? fmi2OK : bad_size(in, "fmi2GetEventIndicators", nz, 0);
}

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    return not_me(c, "fmi2EnterEventMode");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    return not_me(c, "fmi2EnterContinuousTimeMode");
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return not_me(c, "fmi2CompletedIntegratorStep");
}

/* the sample time after the last sample: t0 + (k + 1) Ts, k that sample's number */
static double next_sample(const Instance *in)
{
    const phri_plant *p = &in->core;
    if (p->n_samples == 0)
        return in->fi.t0;
    double k = round((p->t_sample - in->fi.t0) / in->Ts);
    return in->fi.t0 + (k + 1.0) * in->Ts;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    Instance *in = c;
    char buf[FI_MSG], r1[40], r2[40];
    memset(info, 0, sizeof *info);
    if (not_me(in, "fmi2NewDiscreteStates"))
        return fmi2Error;
    fi_ensure_core(&in->fi);
    const char *problem = fi_refusal(&in->fi, buf, sizeof buf);
    if (!problem && !in->fi.has_core)
        problem = "no plant (its parameters were refused)";
    if (problem) {
        fi_log(&in->fi, fmi2Error, "plant: fmi2NewDiscreteStates at t = %s refused: %s",
               py_repr(in->fi.time, r1, sizeof r1), problem);
        return fmi2Error;
    }
    phri_plant *p = &in->core;
    double t = in->fi.time, next = next_sample(in);
    int rc = 0;
    if (p->n_samples > 0 && fi_is_close(t, p->t_sample, PHRI_TIME_TOL))
        rc = phri_plant_sample(p, p->t_sample, in->Ts, in->F_r, 1);
    else if (t > next || fi_is_close(t, next, PHRI_TIME_TOL))
        rc = phri_plant_sample(p, t, in->Ts, in->F_r, 0);
    if (rc != 0) {
        fi_set_broken(&in->fi, "out of memory");
        return fmi2Error;
    }
    double dx, dv;
    phri_plant_derivatives(p, &dx, &dv);
    if (!isfinite(dv)) {
        snprintf(buf, sizeof buf, "non-finite acceleration %s m/s2 after the sample at t = %s s",
                 py_repr(dv, r1, sizeof r1), py_repr(t, r2, sizeof r2));
        fi_set_broken(&in->fi, buf);
        return fmi2Error;
    }
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = next_sample(in);
    return fmi2OK;
}
