/*
 * The 5-DOF nose-gear plant of shimmy_ros as an FMI 2.0 co-simulation slave.
 *
 * Variables, value references and start values come from variables.h (written by
 * shimmy_ros/core/fmu/build.py with modelDescription.xml); the model and its RK4 step from
 * gear_model.h. The gear's parameters are packed into the model's coefficient vector when
 * initialisation ends, as shimmy_ros.core.physics.model.pack does; fmi2DoStep runs whole
 * model steps with the inputs held. A step whose state is non-finite or leaves the model's
 * range (RUNAWAY_LIMITS) keeps the last good state, sets "diverged" and returns fmi2Discard.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_types.h"
#include "gear_model.h"
#include "variables.h"

#define HALF_PI 1.57079632679489661923

enum Phase { INSTANTIATED, INITIALISING, STEPPING, TERMINATED };

typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char name[128];
    enum Phase phase;
    double reals[N_REALS];
    int integers[N_INTEGERS];
    int booleans[N_BOOLEANS];
    double c[N_COEFS];
    double x[N_STATES];
    double time;
    double distance;
    int terminated;
} Gear;

static void say(Gear *g, fmi2Status status, const char *format, ...)
{
    char text[512];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    if (g->logger) g->logger(g->env, g->name, status, status >= fmi2Error ? "error" : "info",
                             "%s", text);
}

static void defaults(Gear *g)
{
    memcpy(g->reals, REAL_START, sizeof g->reals);
    memcpy(g->integers, INTEGER_START, sizeof g->integers);
    memcpy(g->booleans, BOOLEAN_START, sizeof g->booleans);
    memset(g->x, 0, sizeof g->x);
    g->time = 0.0;
    g->distance = 0.0;
    g->terminated = 0;
    g->phase = INSTANTIATED;
}

/* The range checks of GearParameters (the constraint codes of build.py). */
static int check_parameters(Gear *g)
{
    for (int i = 0; i < N_REALS; i++) {
        if (REAL_CAUSALITY[i] != 0) continue;
        double v = g->reals[i];
        int ok = isfinite(v);
        switch (REAL_CONSTRAINT[i]) {
        case 1: ok = ok && v > 0.0; break;
        case 2: ok = ok && v >= 0.0; break;
        case 3: ok = ok && v > 0.0 && v <= 1.0; break;
        case 4: ok = ok && v >= 0.0 && v < HALF_PI; break;
        case 5: ok = ok && v > 0.0 && v < 2.0; break;
        case 6: ok = ok && v <= 0.0; break;
        default: break;
        }
        if (!ok) {
            say(g, fmi2Error, "parameter %s = %g is out of its range", REAL_NAME[i], v);
            return 0;
        }
    }
    if (g->integers[V_TIRE_LAW] < 0 || g->integers[V_TIRE_LAW] >= N_TIRE_LAWS) {
        say(g, fmi2Error, "parameter tire_law = %d is not a tire law code",
            g->integers[V_TIRE_LAW]);
        return 0;
    }
    return 1;
}

/* shimmy_ros.core.physics.model.pack, with GearParameters' derived values. */
static void pack(Gear *g)
{
    const double *p = g->reals;
    double *c = g->c;
    memset(c, 0, sizeof g->c);
    double sprung = p[V_NOSE_GEAR_LOAD_FRACTION] * p[V_AIRCRAFT_MASS_KG];
    double fz0 = sprung * STANDARD_GRAVITY;
    double tau = p[V_RAKE_ANGLE_RAD], e = p[V_CASTER_LENGTH_M], r = p[V_WHEEL_RADIUS_M];
    c[C_I_Z] = p[V_YAW_INERTIA_KG_M2];
    c[C_I_X] = p[V_BENDING_INERTIA_KG_M2];
    c[C_M_U] = p[V_UNSPRUNG_MASS_KG];
    c[C_M_S] = sprung;
    c[C_C_PSI] = p[V_TORSIONAL_DAMPING_NM_S_PER_RAD];
    c[C_K_PSI] = p[V_TORSIONAL_STIFFNESS_NM_PER_RAD];
    c[C_C_DELTA] = p[V_BENDING_DAMPING_NM_S_PER_RAD];
    c[C_K_DELTA] = p[V_BENDING_STIFFNESS_NM_PER_RAD];
    c[C_C_S] = p[V_STRUT_DAMPING_N_S_PER_M];
    c[C_K_S] = p[V_STRUT_STIFFNESS_N_PER_M];
    c[C_C_T] = p[V_TIRE_VERTICAL_DAMPING_N_S_PER_M];
    c[C_K_T] = p[V_TIRE_VERTICAL_STIFFNESS_N_PER_M];
    c[C_R] = r;
    c[C_E] = e;
    c[C_A_LAT] = p[V_ATTACHMENT_LATERAL_ARM_M];
    c[C_B_VERT] = p[V_ATTACHMENT_VERTICAL_ARM_M];
    c[C_TAU] = tau;
    c[C_L_G] = p[V_GEAR_LENGTH_M];
    c[C_SIGMA] = p[V_RELAXATION_LENGTH_M];
    c[C_A_PATCH] = p[V_CONTACT_PATCH_LENGTH_M];
    c[C_K1] = p[V_TIRE_C1_N_PER_RAD] + p[V_TIRE_C2_PER_RAD] * fz0;                /* eq (10) */
    c[C_K2] = p[V_TIRE_C2_PER_RAD] * p[V_TIRE_VERTICAL_STIFFNESS_N_PER_M];        /* eq (10) */
    c[C_K3] = p[V_TIRE_C3_N_PER_RAD3];                                           /* eq (10) */
    c[C_E_EFF] = e * cos(tau) + (r + e * sin(tau)) * tan(tau);                   /* eq (13) */
    c[C_COS_TAU] = cos(tau);
    c[C_G_TILT] = g->booleans[V_GYROSCOPIC_TILTING] ? p[V_WHEEL_POLAR_INERTIA_KG_M2] / r : 0.0;
    c[C_G_SWIVEL] = g->booleans[V_GYROSCOPIC_SWIVELLING]
        ? p[V_WHEEL_POLAR_INERTIA_KG_M2] / r : 0.0;
    c[C_G_VERT] = g->booleans[V_GYROSCOPIC_VERTICAL]
        ? p[V_TIRE_POLAR_INERTIA_KG_M2] / (p[V_ATTACHMENT_VERTICAL_ARM_M] * r) : 0.0;
    c[C_TIRE_LAW] = (double)g->integers[V_TIRE_LAW];
    c[C_FZ0] = fz0;
    c[C_C1] = p[V_TIRE_C1_N_PER_RAD];
    c[C_C2] = p[V_TIRE_C2_PER_RAD];
    c[C_MU] = p[V_TIRE_FRICTION_COEFFICIENT];
    c[C_SHAPE] = p[V_TIRE_SHAPE_FACTOR];
    c[C_FREEPLAY] = p[V_TORSIONAL_FREEPLAY_RAD];
    c[C_FREEPLAY_W] = p[V_TORSIONAL_FREEPLAY_SMOOTHING_RAD];
    c[C_FRICTION] = p[V_TORSIONAL_FRICTION_MOMENT_NM];
    c[C_FRICTION_W] = p[V_TORSIONAL_FRICTION_SMOOTHING_RAD_S];
}

/* The outputs at the present state and inputs (model.outputs_into, the rig's sensors). */
static void update_outputs(Gear *g)
{
    double *v = g->reals;
    const double *c = g->c;
    double q = v[V_RUNWAY_ELEVATION], q_dot = v[V_RUNWAY_ELEVATION_RATE];
    for (int i = 0; i < N_STATES; i++) v[V_PSI + i] = g->x[i];
    double f_r = lateral_force(g->x, q, c);
    double f_s = c[C_C_S] * (g->x[S_Z_S_DOT] - g->x[S_Z_T_DOT])
        + c[C_K_S] * (g->x[S_Z_S] - g->x[S_Z_T]);
    double f_v = c[C_K_T] * (q - c[C_A_LAT] * c[C_TAU] * g->x[S_PSI] - g->x[S_Z_T]) + f_s;
    v[V_LATERAL_FORCE] = f_r;
    v[V_VERTICAL_FORCE] = f_v;
    v[V_STRUT_AXIS_MOMENT] = f_v * c[C_A_LAT] * c[C_TAU] - f_r * (c[C_R] * c[C_TAU] + c[C_E]);
    double dx[N_STATES];
    rhs(dx, g->x, v[V_FORWARD_SPEED], q, q_dot, v[V_ACTUATOR_MOMENT], c);
    v[V_GYRO_YAW_RATE] = g->x[S_PSI_DOT] + v[V_GYRO_BIAS_RAD_S];
    v[V_AXLE_LATERAL_ACCELERATION] = c[C_L_G] * dx[S_DELTA_DOT] - c[C_E] * dx[S_PSI_DOT]
        + v[V_ACCEL_BIAS_M_S2];
    double res = v[V_ENCODER_RESOLUTION_RAD];
    v[V_ENCODER_PSI] = res > 0.0 ? res * nearbyint(g->x[S_PSI] / res) : g->x[S_PSI];
    v[V_WHEEL_ANGLE] = g->distance / c[C_R];
    v[V_DISTANCE] = g->distance;
}

FMI2_EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
FMI2_EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String categories[])
{
    (void)c; (void)on; (void)n; (void)categories;
    return fmi2OK;
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean logging)
{
    (void)guid; (void)resources; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "error",
                              "shimmy_gear is a co-simulation FMU only");
        return NULL;
    }
    Gear *g = calloc(1, sizeof(Gear));
    if (!g) return NULL;
    if (functions) {
        g->logger = functions->logger;
        g->env = functions->componentEnvironment;
    }
    snprintf(g->name, sizeof g->name, "%s", name ? name : "shimmy_gear");
    defaults(g);
    return g;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined,
                                           fmi2Real tolerance, fmi2Real start,
                                           fmi2Boolean stop_defined, fmi2Real stop)
{
    (void)tolerance_defined; (void)tolerance; (void)stop_defined; (void)stop;
    Gear *g = c;
    if (!isfinite(start)) return fmi2Error;
    g->time = start;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ((Gear *)c)->phase = INITIALISING;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Gear *g = c;
    if (!check_parameters(g)) return fmi2Error;
    pack(g);
    memset(g->x, 0, sizeof g->x);
    g->x[S_PSI] = g->reals[V_INITIAL_PSI_RAD];
    g->distance = 0.0;
    g->booleans[V_DIVERGED] = 0;
    g->phase = STEPPING;
    update_outputs(g);
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Gear *)c)->phase = TERMINATED;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    defaults((Gear *)c);
    return fmi2OK;
}

static int settable(Gear *g, int causality_parameter)
{
    return !causality_parameter || g->phase == INSTANTIATED || g->phase == INITIALISING;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS) return fmi2Error;
        value[i] = g->reals[vr[i]];
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REALS || REAL_CAUSALITY[vr[i]] == 2) return fmi2Error;
        if (!settable(g, REAL_CAUSALITY[vr[i]] == 0)) {
            say(g, fmi2Error, "parameter %s is fixed after initialisation", REAL_NAME[vr[i]]);
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            say(g, fmi2Error, "%s must be finite, got %g", REAL_NAME[vr[i]], value[i]);
            return fmi2Error;
        }
        if (vr[i] == V_FORWARD_SPEED && value[i] < 0.0) {
            say(g, fmi2Error, "forward_speed must be non-negative, got %g m/s", value[i]);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < n; i++) g->reals[vr[i]] = value[i];
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t n, fmi2Integer value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_INTEGERS) return fmi2Error;
        value[i] = g->integers[vr[i]];
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t n, const fmi2Integer value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++)
        if (vr[i] >= N_INTEGERS || !INTEGER_IS_PARAMETER[vr[i]] || !settable(g, 1))
            return fmi2Error;
    for (size_t i = 0; i < n; i++) g->integers[vr[i]] = value[i];
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t n, fmi2Boolean value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_BOOLEANS) return fmi2Error;
        value[i] = g->booleans[vr[i]];
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[],
                                      size_t n, const fmi2Boolean value[])
{
    Gear *g = c;
    for (size_t i = 0; i < n; i++)
        if (vr[i] >= N_BOOLEANS || !BOOLEAN_IS_PARAMETER[vr[i]] || !settable(g, 1))
            return fmi2Error;
    for (size_t i = 0; i < n; i++) g->booleans[vr[i]] = value[i] ? 1 : 0;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t n, fmi2String value[])
{
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[],
                                     size_t n, const fmi2String value[])
{
    (void)c; (void)vr; (void)value;
    return n == 0 ? fmi2OK : fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{ (void)c; (void)s; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{ (void)c; (void)s; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{ (void)c; (void)s; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{ (void)c; (void)s; (void)n; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n)
{ (void)c; (void)s; (void)b; (void)n; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s)
{ (void)c; (void)b; (void)n; (void)s; return fmi2Error; }
FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(
    fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference k[],
    size_t nk, const fmi2Real dk[], fmi2Real du[])
{ (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du; return fmi2Error; }

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(
    fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
    const fmi2Real value[])
{ (void)c; (void)vr; (void)order; (void)value; return n == 0 ? fmi2OK : fmi2Error; }
FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(
    fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
    fmi2Real value[])
{ (void)c; (void)vr; (void)order; (void)value; return n == 0 ? fmi2OK : fmi2Error; }

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean keep)
{
    (void)keep;
    Gear *g = c;
    if (g->phase != STEPPING) return fmi2Error;
    if (g->booleans[V_DIVERGED]) {
        say(g, fmi2Error, "the gear diverged at t = %g s: reset the FMU", g->time);
        return fmi2Error;
    }
    double dt = g->reals[V_MODEL_STEP_S];
    if (!(h > 0.0) || !isfinite(h)) return fmi2Error;
    double steps = nearbyint(h / dt);
    if (steps < 1.0 || fabs(steps * dt - h) > 1e-9 * h) {
        say(g, fmi2Error, "communication step %g s is not a whole number of model steps of "
            "%g s", h, dt);
        return fmi2Error;
    }
    (void)t;
    const double *v = g->reals;
    double speed = v[V_FORWARD_SPEED], m_a = v[V_ACTUATOR_MOMENT];
    double q = v[V_RUNWAY_ELEVATION], q_dot = v[V_RUNWAY_ELEVATION_RATE];
    double x_new[N_STATES];
    long n = (long)steps;
    for (long k = 0; k < n; k++) {
        rk4_step_held(g->x, speed, m_a, q, q_dot, dt, g->c, x_new);
        int bad = 0;
        for (int i = 0; i < N_STATES; i++)
            if (!isfinite(x_new[i])) bad = 1;
        for (int j = 0; j < N_LIMITS; j++)
            if (fabs(x_new[LIMIT_INDEX[j]]) > LIMIT_VALUE[j]) bad = 1;
        if (bad) {
            g->booleans[V_DIVERGED] = 1;
            g->terminated = 1;
            update_outputs(g);
            say(g, fmi2Warning, "the gear diverged at t = %g s (state held)", g->time);
            return fmi2Discard;
        }
        memcpy(g->x, x_new, sizeof x_new);
        g->distance = g->distance + speed * dt;
        g->time += dt;
    }
    update_outputs(g);
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s,
                                     fmi2Status *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s,
                                         fmi2Real *value)
{
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Gear *)c)->time;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Boolean *value)
{
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Gear *)c)->terminated;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String *value)
{ (void)c; (void)s; (void)value; return fmi2Discard; }
