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
 *  1. It does not link libpython: a C host cannot load it. load_python() makes libpython's
 *     symbols global first (the same approach as fmi2_wrapper.c; kept in that one function so
 *     it can move to a shared file).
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
 * Compile-time definitions (set by cranefmu.build.fmi3 from sysconfig): CRANEFMU_LIBPYTHON
 * (absolute path of the build machine's shared libpython), CRANEFMU_LIBPYTHON_SONAME (its
 * soname, tried second).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifndef CRANEFMU_LIBPYTHON
#define CRANEFMU_LIBPYTHON ""
#endif
#ifndef CRANEFMU_LIBPYTHON_SONAME
#define CRANEFMU_LIBPYTHON_SONAME ""
#endif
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

/* Makes a libpython's symbols globally visible unless the process has Python already (a
 * Python host such as fmpy, or another cranefmu FMU), so a process never gets a second
 * interpreter. Returns 0 on success; otherwise writes what was tried into err. */
static int load_python(char *err, size_t n) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") != NULL) return 0;
    const char *tried[2] = {CRANEFMU_LIBPYTHON, CRANEFMU_LIBPYTHON_SONAME};
    char why[1024] = "";
    for (int i = 0; i < 2; ++i) {
        if (tried[i][0] == '\0') continue;
        if (dlopen(tried[i], RTLD_NOW | RTLD_GLOBAL) != NULL) return 0;
        const char *e = dlerror();
        size_t k = strlen(why);
        snprintf(why + k, sizeof why - k, "%s%s", k ? "; " : "", e ? e : tried[i]);
    }
    snprintf(err, n, "cranefmu: cannot load libpython (built against '%s', soname '%s'): %s",
             CRANEFMU_LIBPYTHON, CRANEFMU_LIBPYTHON_SONAME, why);
    return -1;
}

/* Starts the interpreter for the life of the process if nobody has: pythonfmu3 would start
 * it itself but finalise it when its state is released, and numpy does not survive
 * Py_Finalize. An interpreter that pythonfmu3 finds running is never finalised. */
static void start_python(void) {
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (is_initialized == NULL || initialize == NULL || save_thread == NULL) return;
    if (is_initialized()) return;
    initialize(0); /* 0: leave the host's signal handlers alone */
    (void)save_thread(); /* release the GIL: pythonfmu3 takes it in every call */
}

static void (*inner_finalize)(void);
static void release_py_state(void) {
    if (inner_finalize != NULL) inner_finalize();
}

static void load_inner(void) {
    if (load_python(load_error, sizeof load_error) != 0) return;
    start_python();
    Dl_info info;
    if (dladdr((void *)&load_inner, &info) == 0 || info.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "cranefmu: cannot locate the wrapper library");
        return;
    }
    char path[4096];
    size_t len = strlen(info.dli_fname);
    if (len > 3 && strcmp(info.dli_fname + len - 3, ".so") == 0) len -= 3;
    snprintf(path, sizeof path, "%.*s.pythonfmu3.so", (int)len, info.dli_fname);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        const char *e = dlerror();
        snprintf(load_error, sizeof load_error, "cranefmu: cannot load %s: %s", path,
                 e ? e : "?");
        return;
    }
#define RESOLVE(name) p_##name = (name##TYPE *)dlsym(lib, #name);
    FORWARDED(RESOLVE)
#define CHECK(name)                                                                          \
    if (p_##name == NULL) {                                                                  \
        snprintf(load_error, sizeof load_error, "cranefmu: %s exports no %s", path, #name);  \
        return;                                                                              \
    }
    FORWARDED(CHECK)
    inner_finalize = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    /* Registered after the inner library's static initialisers, so it runs before them. */
    atexit(release_py_state);
    inner_lib = lib;
}

/* --- instances and logging ------------------------------------------------------------ */
typedef struct {
    fmi3Instance inner;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    size_t n_categories; /* 0: every category */
    char **categories;
} Wrapper;

static fmi3Status map_status(fmi3Status s) {
    return (s == fmi3Discard || s == fmi3Fatal) ? fmi3Error : s;
}

static void free_categories(Wrapper *w) {
    for (size_t i = 0; i < w->n_categories; ++i) free(w->categories[i]);
    free(w->categories);
    w->categories = NULL;
    w->n_categories = 0;
}

static void emit(Wrapper *w, fmi3Status status, const char *category, const char *message) {
    if (w == NULL || w->log == NULL) return;
    if (w->n_categories > 0) {
        size_t i = 0;
        while (i < w->n_categories && strcmp(w->categories[i], category) != 0) ++i;
        if (i == w->n_categories) return;
    }
    w->log(w->env, status, category, message ? message : "");
}

static void own_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                       fmi3String message) {
    fmi3Status mapped = map_status(status);
    /* pythonfmu3 logs exceptions with an empty category; name the one a host filters on. */
    if (category == NULL || category[0] == '\0')
        category = mapped == fmi3Error ? "logStatusError" : "logAll";
    emit((Wrapper *)env, mapped, category, message);
}

static fmi3Status unsupported(fmi3Instance instance, const char *function) {
    char msg[256];
    snprintf(msg, sizeof msg, "cranefmu: %s is not supported by this FMU (co-simulation "
             "without event mode, clocks, derivatives or configuration mode)", function);
    emit((Wrapper *)instance, fmi3Error, "logStatusError", msg);
    return fmi3Error;
}

static fmi3Status no_such_variables(fmi3Instance instance, const char *function,
                                    const char *type, size_t n) {
    if (n == 0) return fmi3OK;
    char msg[256];
    snprintf(msg, sizeof msg, "cranefmu: %s: this FMU has no %s variables (it has Float64 "
             "and String variables only)", function, type);
    emit((Wrapper *)instance, fmi3Error, "logStatusError", msg);
    return fmi3Error;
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
    Wrapper *w = calloc(1, sizeof *w);
    if (w == NULL) return NULL;
    w->env = instanceEnvironment;
    w->log = logMessage;
    /* Event mode and intermediate updates are not offered (hasEventMode="false"). */
    (void)eventModeUsed;
    (void)intermediateUpdate;
    w->inner = p_fmi3InstantiateCoSimulation(
        instanceName, instantiationToken, resourcePath, visible, loggingOn, fmi3False,
        earlyReturnAllowed, requiredIntermediateVariables, nRequiredIntermediateVariables, w,
        own_logger, NULL);
    if (w->inner == NULL) {
        free(w);
        return NULL;
    }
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
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL) return;
    p_fmi3FreeInstance(w->inner);
    free_categories(w);
    free(w);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                      size_t nCategories, const fmi3String categories[]) {
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL) return fmi3Error;
    free_categories(w);
    if (nCategories > 0 && categories != NULL) {
        w->categories = calloc(nCategories, sizeof *w->categories);
        if (w->categories == NULL) return fmi3Error;
        for (size_t i = 0; i < nCategories; ++i)
            w->categories[w->n_categories++] = strdup(categories[i] ? categories[i] : "");
    }
    return map_status(p_fmi3SetDebugLogging(w->inner, loggingOn, 0, NULL));
}

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                              fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined,
                                              fmi3Float64 stopTime) {
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL) return fmi3Error;
    const fmi3ValueReference vr = CRANEFMU_START_TIME_VR;
    fmi3Status s = map_status(p_fmi3SetFloat64(w->inner, &vr, 1, &startTime, 1));
    if (s > fmi3Warning) return s;
    return map_status(p_fmi3EnterInitializationMode(w->inner, toleranceDefined, tolerance,
                                                    startTime, stopTimeDefined, stopTime));
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize,
                             fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL || eventHandlingNeeded == NULL || terminateSimulation == NULL ||
        earlyReturn == NULL || lastSuccessfulTime == NULL)
        return fmi3Error;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    return map_status(p_fmi3DoStep(w->inner, currentCommunicationPoint, communicationStepSize,
                                   noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded,
                                   terminateSimulation, earlyReturn, lastSuccessfulTime));
}

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL || FMUState == NULL) return fmi3Error;
    if (*FMUState != NULL) { /* a state handed back for reuse: free it, take a new one */
        p_fmi3FreeFMUState(w->inner, FMUState);
        *FMUState = NULL;
    }
    return map_status(p_fmi3GetFMUState(w->inner, FMUState));
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Wrapper *w = (Wrapper *)instance;
    if (w == NULL) return fmi3Error;
    if (FMUState == NULL || *FMUState == NULL) return fmi3OK;
    fmi3Status s = map_status(p_fmi3FreeFMUState(w->inner, FMUState));
    *FMUState = NULL;
    return s;
}

/* Forwarders: fmi3Status name(fmi3Instance instance, PARAMS) -> inner(w->inner, ARGS). */
#define FORWARD(name, PARAMS, ARGS)                                                          \
    EXPORT fmi3Status name(fmi3Instance instance, PARAMS) {                                  \
        Wrapper *w = (Wrapper *)instance;                                                    \
        if (w == NULL) return fmi3Error;                                                     \
        return map_status(p_##name(w->inner, ARGS));                                         \
    }
#define FORWARD0(name)                                                                       \
    EXPORT fmi3Status name(fmi3Instance instance) {                                          \
        Wrapper *w = (Wrapper *)instance;                                                    \
        if (w == NULL) return fmi3Error;                                                     \
        return map_status(p_##name(w->inner));                                               \
    }
#define P(...) __VA_ARGS__
#define GETSET(T)                                                                            \
    FORWARD(fmi3Get##T, P(const fmi3ValueReference vr[], size_t nvr, fmi3##T v[], size_t n), \
            P(vr, nvr, v, n))                                                                \
    FORWARD(fmi3Set##T,                                                                      \
            P(const fmi3ValueReference vr[], size_t nvr, const fmi3##T v[], size_t n),       \
            P(vr, nvr, v, n))

FORWARD0(fmi3ExitInitializationMode)
FORWARD0(fmi3EnterStepMode)
FORWARD0(fmi3Terminate)
FORWARD0(fmi3Reset)
GETSET(Float64)
GETSET(Int32)
GETSET(Int64)
GETSET(UInt64)
GETSET(Boolean)
GETSET(String)
FORWARD(fmi3SetFMUState, P(fmi3FMUState s), P(s))
FORWARD(fmi3SerializedFMUStateSize, P(fmi3FMUState s, size_t *size), P(s, size))
FORWARD(fmi3SerializeFMUState, P(fmi3FMUState s, fmi3Byte b[], size_t size), P(s, b, size))
FORWARD(fmi3DeserializeFMUState, P(const fmi3Byte b[], size_t size, fmi3FMUState *s),
        P(b, size, s))

/* --- answered here: not offered by this FMU (see 4. above) ---------------------------- */
EXPORT fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetFloat32", "Float32", nValueReferences);
}
EXPORT fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetFloat32", "Float32", nValueReferences);
}
EXPORT fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetInt8", "Int8", nValueReferences);
}
EXPORT fmi3Status fmi3SetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetInt8", "Int8", nValueReferences);
}
EXPORT fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetUInt8", "Int8", nValueReferences);
}
EXPORT fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetUInt8", "Int8", nValueReferences);
}
EXPORT fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetInt16", "Int16", nValueReferences);
}
EXPORT fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetInt16", "Int16", nValueReferences);
}
EXPORT fmi3Status fmi3GetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetUInt16", "Int16", nValueReferences);
}
EXPORT fmi3Status fmi3SetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetUInt16", "Int16", nValueReferences);
}
EXPORT fmi3Status fmi3GetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetUInt32", "UInt32", nValueReferences);
}
EXPORT fmi3Status fmi3SetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetUInt32", "UInt32", nValueReferences);
}
EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3GetBinary", "Binary", nValueReferences);
}
EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)valueSizes; (void)values; (void)nValues;
    return no_such_variables(instance, "fmi3SetBinary", "Binary", nValueReferences);
}
EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return no_such_variables(instance, "fmi3GetClock", "Clock", nValueReferences);
}
EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return no_such_variables(instance, "fmi3SetClock", "Clock", nValueReferences);
}
EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterConfigurationMode");
}
EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3ExitConfigurationMode");
}
EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterEventMode");
}
EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}
EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}
EXPORT fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}
EXPORT fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}
EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal");
}
EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction");
}
EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal");
}
EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction");
}
EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal");
}
EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction");
}
EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal");
}
EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction");
}
EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EvaluateDiscreteStates");
}
EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterContinuousTimeMode");
}
EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}
EXPORT fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return unsupported(instance, "fmi3SetTime");
}
EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates");
}
EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}
EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators");
}
EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates");
}
EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}
EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) {
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}
EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) {
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}
EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}
EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition");
}
