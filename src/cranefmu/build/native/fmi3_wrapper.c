/*
 * cranefmu native FMI 3.0 co-simulation wrapper (Linux).
 *
 * Becomes binaries/x86_64-linux/<modelIdentifier>.so of every cranefmu FMI 3.0 FMU and
 * forwards the co-simulation functions to pythonfmu3's binary, shipped renamed next to it as
 * <modelIdentifier>.pythonfmu3.so (the name is derived from this library's own file name,
 * so one build serves every FMU). Compiled by cranefmu.build.fmi3 against the FMI 3.0
 * headers pythonfmu3 ships (fmi3Functions.h: every prototype below is checked against them).
 *
 * Why it exists (pythonfmu3 0.3.4's binary, measured or read in its PySlaveInstance.cpp and
 * fmi_functions.cpp):
 *  1. It does not link libpython: a C host cannot load it. find_python.c (shared with
 *     fmi2_wrapper.c) finds a libpython and numpy at load time, makes its symbols global and
 *     starts the interpreter for the life of the process (pythonfmu3 would finalise one it
 *     started itself, and numpy does not survive Py_Finalize).
 *  2. fmi3EnterInitializationMode drops startTime. The wrapper passes it on as a Float64 set
 *     of the reserved value reference CRANEFMU_START_TIME_VR (runtime/fmus/fmi3.py).
 *  3. fmi3DoStep leaves *eventHandlingNeeded and *earlyReturn unset (and *terminateSimulation
 *     when the step returns a plain bool): the wrapper sets all three to false first.
 *  4. Its not-implemented functions (Float32/Int8/.../Binary/Clock access, intervals, variable
 *     dependencies, scheduled execution) throw a C++ exception through C, which aborts the
 *     host; the model-exchange and event-mode functions call Python methods that do not
 *     exist. The wrapper answers all of them itself with fmi3Error and a message.
 *  5. Status mapping as in FMI 2.0: a refused step (fmi3Discard) and a Python exception
 *     (fmi3Fatal, the instance stays usable) are deliberate refusals here: fmi3Error, in the
 *     return value and in the logged status; exception messages get the category
 *     logStatusError instead of "".
 *  6. fmi3SetDebugLogging's categories would filter out pythonfmu3's exception messages
 *     (logged with category ""): the wrapper filters by category itself, after (5).
 *  7. fmi3GetFMUState overwrites a state passed in for reuse without freeing it, and
 *     fmi3FreeFMUState does not set the pointer to NULL: both done here.
 *  8. Its global interpreter state is released twice at exit (as in pythonfmu 0.7.0): the
 *     wrapper calls its exported finalizePythonInterpreter() from atexit first.
 * Compile-time definitions: those of the Python search in find_python.c.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "find_python.h"
#include "guard_common.c"
/* Must match START_TIME_VR in runtime/fmus/fmi3.py. */
#define CRANEFMU_START_TIME_VR 0x7FFFFFFEu /* below 2^31: pythonfmu3 passes references as C int */

#define EXPORT /* the prototypes in fmi3Functions.h carry the visibility */

/* --- loading Python and the inner (pythonfmu3) library -------------------------------- */
#define FORWARDED(X)                                                                         \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3SetDebugLogging)                \
    X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) X(fmi3EnterStepMode)        \
    X(fmi3Terminate) X(fmi3Reset) X(fmi3GetFloat64) X(fmi3GetInt32) X(fmi3GetInt64)          \
    X(fmi3GetUInt64) X(fmi3GetBoolean) X(fmi3GetString) X(fmi3SetFloat64) X(fmi3SetInt32)    \
    X(fmi3SetInt64) X(fmi3SetUInt64) X(fmi3SetBoolean) X(fmi3SetString) X(fmi3GetFMUState)   \
    X(fmi3SetFMUState) X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize)                     \
    X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState) X(fmi3DoStep)

#define DECLARE_PTR(name) static name##TYPE *p_##name;
FORWARDED(DECLARE_PTR)

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static void *inner_lib;
static char load_error[8192];

/* Which Python is in use when this wrapper started it (see find_python.c): empty in a
 * Python host, which knows its Python. */
static char python_info[8192];

static void (*inner_finalize)(void);
static void release_py_state(void) {
    if (inner_finalize != NULL) inner_finalize();
}

static void load_inner(void) {
    void *lib = cranefmu_load_inner((const void *)&load_inner, ".pythonfmu3.so", python_info,
                                    sizeof python_info, load_error, sizeof load_error);
    if (lib == NULL) return;
#define RESOLVE(name) p_##name = (name##TYPE *)dlsym(lib, #name);
    FORWARDED(RESOLVE)
#define CHECK(name)                                                                          \
    if (p_##name == NULL) {                                                                  \
        snprintf(load_error, sizeof load_error, "cranefmu: the wrapper's "                 \
                 "<model>.pythonfmu3.so exports no %s", #name);                              \
        return;                                                                              \
    }
    FORWARDED(CHECK)
    inner_finalize = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    /* Registered after the inner library's static initialisers, so it runs before them. */
    atexit(release_py_state);
    inner_lib = lib;
}

/* --- instances, state machine and logging --------------------------------------------
 * The co-simulation state machine of FMI 3.0 (section 4.2, without event mode), checked
 * here before pythonfmu3 sees a call. A refused call changes nothing and returns fmi3Error
 * with one message "<function>: <why>". A model failure in fmi3DoStep leaves the instance in
 * "StepMode after a failed step" (no further doStep: terminate, reset, restore a state or
 * free), one in initialisation or terminate in "error" (reset, restore or free); only a
 * failed fmi3Reset is fatal. Error messages always reach the host's logger; others follow
 * loggingOn and fmi3SetDebugLogging's categories. */
enum { S3_INSTANTIATED, S3_INIT, S3_STEP, S3_STEP_FAILED, S3_TERMINATED, S3_ERROR, S3_FATAL,
       S3_COUNT };
static const char *const state3_names[S3_COUNT] = {
    "Instantiated", "InitializationMode", "StepMode", "StepMode after a failed step",
    "Terminated", "error", "fatal"};
#define S(x) (1u << (x))
#define IN_ANY (S(S3_INSTANTIATED) | S(S3_INIT) | S(S3_STEP) | S(S3_STEP_FAILED) |            \
                S(S3_TERMINATED) | S(S3_ERROR))
#define IN_GET (S(S3_INIT) | S(S3_STEP) | S(S3_STEP_FAILED) | S(S3_TERMINATED) | S(S3_ERROR))
#define IN_SET (S(S3_INSTANTIATED) | S(S3_INIT) | S(S3_STEP) | S(S3_STEP_FAILED))

typedef struct {
    fmi3Instance inner;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    size_t n_categories; /* 0: every category */
    char **categories;
    char *token;         /* instantiationToken: the GUID in serialized states */
    char *resources;     /* resourcePath: the key the instance is parked under when freed */
    int state, logging_on;
    int call_errors;     /* error messages passed to the host during the current call */
    const char *fn;      /* the FMI function being called (for the inner library's messages) */
    int holding;         /* in fmi3Reset: pythonfmu3's exception report goes to held */
    char held[1024];
    double time, t_stop;
    int stop_defined;
} Wrapper;


static fmi3Status map_status(fmi3Status s) {
    return (s == fmi3Discard || s == fmi3Fatal) ? fmi3Error : s;
}

/* The instance behind a pointer a host passes, NULL unless it is a live one of ours. */
static Wrapper *live3(fmi3Instance instance) {
    return live_has(&live_instances, instance) ? (Wrapper *)instance : NULL;
}

static void free_categories(Wrapper *w) {
    for (size_t i = 0; i < w->n_categories; ++i) free(w->categories[i]);
    free(w->categories);
    w->categories = NULL;
    w->n_categories = 0;
}

/* Passes a message on: errors always (and counted), others only with logging on and in a
 * chosen category. */
static void emit(Wrapper *w, fmi3Status status, const char *category, const char *message) {
    if (w == NULL || w->log == NULL) return;
    if (status >= fmi3Error) {
        w->call_errors++;
    } else {
        if (!w->logging_on) return;
        if (w->n_categories > 0) {
            size_t i = 0;
            while (i < w->n_categories && strcmp(w->categories[i], category) != 0 &&
                   strcmp(w->categories[i], "logAll") != 0)
                ++i;
            if (i == w->n_categories) return;
        }
    }
    w->log(w->env, status, category, message ? message : "");
}

/* The text of a Python exception as pythonfmu3 logs it, without the exception machinery:
 * the last line of a traceback, without a leading "SomeError: " class name. */
static const char *exception_text(const char *m) {
    if (m == NULL) return "";
    const char *last = m;
    for (const char *p = m; *p; ++p)
        if (*p == '\n' && p[1] != '\0') last = p + 1;
    const char *colon = strstr(last, ": ");
    if (colon != NULL && colon > last) {
        const char *q = last;
        while (q < colon && ((*q >= 'A' && *q <= 'Z') || (*q >= 'a' && *q <= 'z') ||
                             (*q >= '0' && *q <= '9') || *q == '_' || *q == '.'))
            ++q;
        if (q == colon && strstr(last, "Error") != NULL && strstr(last, "Error") < colon)
            return colon + 2;
    }
    return last;
}

static void own_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                       fmi3String message) {
    Wrapper *w = (Wrapper *)env;
    if (w == NULL || w->log == NULL) return; /* parked (being reset for the pool) */
    char reworded[2048];
    const char *passed = inner_text(message, w->fn, w->call_errors,
                                    w->holding ? w->held : NULL, sizeof w->held, reworded,
                                    sizeof reworded);
    if (passed != message) {
        if (passed != NULL) emit(w, fmi3Error, "logStatusError", passed);
        return;
    }
    fmi3Status mapped = map_status(status);
    /* pythonfmu3 logs exceptions with an empty category; name the one a host filters on. */
    if (category == NULL || category[0] == '\0')
        category = mapped == fmi3Error ? "logStatusError" : "logAll";
    emit(w, mapped, category, mapped >= fmi3Error ? exception_text(message) : message);
}

/* Refuses a call: one message "<fn>: <text>" with status error; returns fmi3Error. */
__attribute__((format(printf, 3, 4)))
static fmi3Status refuse(Wrapper *w, const char *fn, const char *fmt, ...) {
    char text[2048];
    int k = snprintf(text, sizeof text, "%s: ", fn);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text + k, sizeof text - (size_t)k, fmt, ap);
    va_end(ap);
    emit(w, fmi3Error, "logStatusError", text);
    return fmi3Error;
}

/* Whether fn may be called in w's state; fmi3OK or the refusal's status (one message). */
static fmi3Status check_state(Wrapper *w, const char *fn, unsigned allowed) {
    w->call_errors = 0;
    w->fn = fn;
    if (w->state == S3_FATAL) {
        char text[512];
        fatal_refusal(text, sizeof text, fn, "fmi3");
        emit(w, fmi3Fatal, "logStatusFatal", text);
        return fmi3Fatal;
    }
    if (allowed & S(w->state)) return fmi3OK;
    char states[256];
    state_list(states, sizeof states, allowed, state3_names, S3_COUNT);
    return refuse(w, fn, "not allowed in state %s; allowed in: %s", state3_names[w->state],
                  allowed ? states : "no state of this FMU");
}

/* Result of a forwarded call: a model refusal (or an error message) is fmi3Error. */
static fmi3Status forwarded(Wrapper *w, fmi3Status inner) {
    fmi3Status s = map_status(inner);
    if (s < fmi3Error && w->call_errors > 0) s = fmi3Error;
    return s;
}

#define GUARD(fn, allowed)                                                                   \
    Wrapper *w = live3(instance);                                                            \
    if (w == NULL) return fmi3Error;                                                         \
    {                                                                                        \
        fmi3Status chk_ = check_state(w, fn, allowed);                                       \
        if (chk_ != fmi3OK) return chk_;                                                     \
    }

static fmi3Status unsupported(fmi3Instance instance, const char *function) {
    GUARD(function, IN_ANY)
    return refuse(w, function, "not supported by this FMU (co-simulation without event "
                  "mode, clocks, derivatives or configuration mode)");
}

static fmi3Status no_such_variables(fmi3Instance instance, const char *function,
                                    const char *type, size_t n) {
    GUARD(function, IN_ANY)
    if (n == 0) return fmi3OK;
    return refuse(w, function, "this FMU has no %s variables (it has Float64 and String "
                  "variables only)", type);
}

/* pool_put's reset of a parked instance (guard_common.c); nonzero on success. */
static int reset_inner(void *w) {
    return p_fmi3Reset(((Wrapper *)w)->inner) == fmi3OK;
}

EXPORT const char *fmi3GetVersion(void) { return fmi3Version; }

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    pthread_once(&load_once, load_inner);
    if (inner_lib == NULL) {
        if (logMessage != NULL)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", load_error);
        else
            fprintf(stderr, "%s\n", load_error);
        return NULL;
    }
    pthread_mutex_lock(&table_lock);
    int have = load_table();
    pthread_mutex_unlock(&table_lock);
    char why[1024] = "";
    if (!have)
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: %s", table.error);
    else if (instantiationToken == NULL || strcmp(instantiationToken, table.guid) != 0)
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: instantiationToken '%s' does "
                 "not match this FMU's '%s' (modelDescription.xml of another FMU or another "
                 "version?)", instantiationToken ? instantiationToken : "(NULL)", table.guid);
    if (why[0] != '\0') {
        if (logMessage != NULL) logMessage(instanceEnvironment, fmi3Error, "logStatusError", why);
        return NULL;
    }
    /* A parked instance (reset when freed; the same struct: the inner instance logs to it),
     * or a new one. */
    Wrapper *w = (Wrapper *)pool_take(resourcePath);
    int parked = w != NULL;
    if (!parked) w = calloc(1, sizeof *w);
    if (w == NULL) return NULL;
    fmi3Instance inner = w->inner;
    char *resources = w->resources;
    free(w->token);
    memset(w, 0, sizeof *w);
    w->inner = inner;
    w->resources = parked ? resources : (resourcePath ? strdup(resourcePath) : NULL);
    w->env = instanceEnvironment;
    w->log = logMessage;
    w->logging_on = loggingOn != 0;
    w->state = S3_INSTANTIATED;
    w->token = strdup(instantiationToken);
    /* Event mode and intermediate updates are not offered (hasEventMode="false"). */
    (void)eventModeUsed;
    (void)intermediateUpdate;
    if (!parked)
        w->inner = p_fmi3InstantiateCoSimulation(
            instanceName, instantiationToken, resourcePath, visible, fmi3True, fmi3False,
            earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables,
            w, own_logger, NULL);
    if (w->inner == NULL || w->token == NULL) {
        if (w->inner != NULL) p_fmi3FreeInstance(w->inner);
        free(w->token);
        free(w->resources);
        free(w);
        return NULL;
    }
    /* The inner library logs everything; emit decides what the host sees. */
    if (!parked) (void)p_fmi3SetDebugLogging(w->inner, fmi3True, 0, NULL);
    live_add(&live_instances, w);
    if (loggingOn && logMessage != NULL && python_info[0] != '\0')
        logMessage(instanceEnvironment, fmi3OK, "logAll", python_info);
    return w;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "cranefmu: this FMU is co-simulation only (no model exchange)");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible;
    (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "cranefmu: this FMU is co-simulation only (no scheduled execution)");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance instance) {
    Wrapper *w = live3(instance);
    if (w == NULL) return;
    live_remove(&live_instances, w);
    free_categories(w);
    w->log = NULL; /* nobody listens any more (messages of the reset below are dropped) */
    /* After a failed fmi3Reset pythonfmu3's instance is half-released (its exception path
     * drops references it does not own); its destructor would release them again. */
    if (w->state != S3_FATAL) {
        if (pool_put(w, w->resources, reset_inner)) return; /* parked */
        p_fmi3FreeInstance(w->inner);
    }
    free(w->token);
    free(w->resources);
    free(w);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                      size_t nCategories, const fmi3String categories[]) {
    GUARD("fmi3SetDebugLogging", IN_ANY)
    if (nCategories > 0 && categories == NULL)
        return refuse(w, "fmi3SetDebugLogging", "categories is NULL with nCategories = %zu",
                      nCategories);
    free_categories(w);
    if (nCategories > 0) {
        w->categories = calloc(nCategories, sizeof *w->categories);
        if (w->categories == NULL) return refuse(w, "fmi3SetDebugLogging", "out of memory");
        for (size_t i = 0; i < nCategories; ++i)
            w->categories[w->n_categories++] = strdup(categories[i] ? categories[i] : "");
    }
    w->logging_on = loggingOn != 0;
    return fmi3OK;
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                              fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined,
                                              fmi3Float64 stopTime) {
    static const char fn[] = "fmi3EnterInitializationMode";
    GUARD(fn, S(S3_INSTANTIATED))
    if (toleranceDefined && !(is_finite(tolerance) && tolerance > 0))
        return refuse(w, fn, "tolerance = %.17g must be finite and > 0 (toleranceDefined)",
                      tolerance);
    if (!is_finite(startTime) || startTime < 0)
        return refuse(w, fn, "startTime = %.17g s must be finite and >= 0", startTime);
    if (stopTimeDefined && !(is_finite(stopTime) && stopTime >= startTime))
        return refuse(w, fn, "stopTime = %.17g s must be finite and >= startTime = %.17g s",
                      stopTime, startTime);
    const fmi3ValueReference vr = CRANEFMU_START_TIME_VR;
    fmi3Status s = forwarded(w, p_fmi3SetFloat64(w->inner, &vr, 1, &startTime, 1));
    if (s <= fmi3Warning)
        s = forwarded(w, p_fmi3EnterInitializationMode(w->inner, toleranceDefined, tolerance,
                                                       startTime, stopTimeDefined, stopTime));
    w->state = s <= fmi3Warning ? S3_INIT : S3_ERROR;
    w->time = startTime;
    w->stop_defined = stopTimeDefined != 0;
    w->t_stop = stopTime;
    return s;
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    GUARD("fmi3ExitInitializationMode", S(S3_INIT))
    fmi3Status s = forwarded(w, p_fmi3ExitInitializationMode(w->inner));
    w->state = s <= fmi3Warning ? S3_STEP : S3_ERROR;
    return s;
}

EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    GUARD("fmi3EnterStepMode", 0)
    return fmi3Error; /* unreachable: no event mode, exitInitializationMode enters StepMode */
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance instance) {
    GUARD("fmi3Terminate", S(S3_STEP) | S(S3_STEP_FAILED))
    fmi3Status s = forwarded(w, p_fmi3Terminate(w->inner));
    w->state = s <= fmi3Warning ? S3_TERMINATED : S3_ERROR;
    return s;
}

EXPORT fmi3Status fmi3Reset(fmi3Instance instance) {
    GUARD("fmi3Reset", IN_ANY)
    w->holding = 1;
    w->held[0] = '\0';
    fmi3Status s = forwarded(w, p_fmi3Reset(w->inner));
    w->holding = 0;
    if (s <= fmi3Warning) {
        w->state = S3_INSTANTIATED;
        w->time = w->t_stop = 0.0;
        w->stop_defined = 0;
        return s;
    }
    w->state = S3_FATAL;
    char text[1400];
    snprintf(text, sizeof text, "fmi3Reset: the model could not be re-created (%s); the "
             "instance is unusable, only fmi3FreeInstance remains",
             w->held[0] ? w->held : "see the message before");
    emit(w, fmi3Fatal, "logStatusFatal", text);
    return fmi3Fatal;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize,
                             fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    static const char fn[] = "fmi3DoStep";
    GUARD(fn, S(S3_STEP))
    const double t = currentCommunicationPoint, h = communicationStepSize;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL ||
        lastSuccessfulTime == NULL)
        return refuse(w, fn, "eventHandlingNeeded, terminateSimulation, earlyReturn and "
                      "lastSuccessfulTime must not be NULL");
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = w->time;
    char why[1024];
    if (!step_ok(t, h, w->time, w->stop_defined, w->t_stop, "fmi3EnterInitializationMode",
                 why, sizeof why))
        return refuse(w, fn, "%s", why);
    fmi3Status s = forwarded(w, p_fmi3DoStep(w->inner, t, h, noSetFMUStatePriorToCurrentPoint,
                                             eventHandlingNeeded, terminateSimulation,
                                             earlyReturn, lastSuccessfulTime));
    if (s <= fmi3Warning) w->time = t + h;
    else w->state = S3_STEP_FAILED;
    *lastSuccessfulTime = w->time;
    return s;
}

/* Variable access, FMU state and the functions this FMU does not offer. */
#include "fmi3_guard.c"
