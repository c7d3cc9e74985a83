/*
 * cranefmu native FMI 2.0 co-simulation wrapper (Linux).
 *
 * Becomes binaries/linux64/<modelIdentifier>.so of every cranefmu FMU and forwards each
 * fmi2* call to pythonfmu's binary, shipped renamed next to it as <modelIdentifier>.pythonfmu.so
 * (the name is derived from this library's own file name, so one build serves every FMU).
 *
 * Why it exists:
 *  1. pythonfmu's binary does not link libpython; in a C host (no Python in the process)
 *     its Py* symbols are undefined and dlopen fails. Before loading it, this wrapper finds
 *     a Python on the importing machine and makes its libpython's symbols global
 *     (find_python.c: search order, interpreter start, numpy check). If the process
 *     already has Python (a Python host such as fmpy, or a preload), that one is used, so
 *     a process never gets a second interpreter.
 *  2. Status mapping: pythonfmu reports a refused step (do_step returned False) as
 *     fmi2Discard and any Python exception (refused parameter or input, refused
 *     initialisation) as fmi2Fatal, although the instance stays usable. cranefmu refuses
 *     on purpose with a message naming the variable, so users get fmi2Error for both, in
 *     the return value and in the status passed to the logger. The instance can then be
 *     terminated, reset, restored from a saved FMU state or freed, as FMI allows after
 *     fmi2Error.
 * Compile-time definitions (set by cranefmu.build.native): CRANEFMU_FINALIZE_DELTA (see
 * release_py_state); those of the Python search in find_python.c.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "find_python.h"

#define EXPORT __attribute__((visibility("default")))

/* --- FMI 2.0 types (fmi2TypesPlatform.h / fmi2FunctionTypes.h, standard platform) --- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated
} fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* --- the inner (pythonfmu) library ---------------------------------------------------- */
#define FMI2_FUNCTIONS(X)                                                                    \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment)     \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate)            \
    X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString)         \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString)                      \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate)                                \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate)        \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives)                           \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus)         \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus)                     \
    X(fmi2GetStringStatus)

#define DECLARE_PTR(name) static void *p_##name;
FMI2_FUNCTIONS(DECLARE_PTR)

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static void *inner_lib;
static char load_error[8192];

#ifdef CRANEFMU_FINALIZE_DELTA
/* pythonfmu (the version the build requires, PYTHONFMU_VERSION in
 * src/cranefmu/runtime/fmus/base.py: 0.7.0) keeps its interpreter state in a global std::shared_ptr whose destructor
 * runs at exit (atexit); afterwards its ELF destructor resets that destroyed shared_ptr
 * again, a double free that corrupts the heap of every host that used a numpy model (seen
 * as "free(): corrupted unsorted chunks" in libgfortran at exit). Calling pythonfmu's own
 * finalizePythonInterpreter() first empties the shared_ptr, so both later resets do nothing.
 * The function is not exported; cranefmu.build.native reads its offset from fmi2Instantiate out of
 * the binary's symbol table. */
static void release_py_state(void) {
    if (p_fmi2Instantiate == NULL) return;
    void (*finalize)(void) =
        (void (*)(void))((char *)p_fmi2Instantiate + (long long)(CRANEFMU_FINALIZE_DELTA));
    finalize();
}
#endif

/* Which Python is in use, logged at every instantiation when the wrapper started it. In a
 * Python host (interpreter already running) it stays empty: the host knows its Python, and
 * a message at every instantiation would go through host loggers that are only exercised
 * on errors (fmpy's logger proxy keeps one process-wide target, which a host may have
 * freed). */
static char python_info[8192];

static void load_inner(void) {
    inner_lib = cranefmu_load_inner((const void *)&load_inner, ".pythonfmu.so", python_info,
                                    sizeof python_info, load_error, sizeof load_error);
    if (inner_lib == NULL) return;
#define RESOLVE(name) p_##name = dlsym(inner_lib, #name);
    FMI2_FUNCTIONS(RESOLVE)
    if (p_fmi2Instantiate == NULL) {
        snprintf(load_error, sizeof load_error, "cranefmu: the wrapper's <model>.pythonfmu.so "
                 "exports no fmi2Instantiate");
        inner_lib = NULL;
        return;
    }
#ifdef CRANEFMU_FINALIZE_DELTA
    /* Registered after the inner library's static initialisers, so it runs before them. */
    atexit(release_py_state);
#endif
}

/* --- instances ------------------------------------------------------------------------ */
typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions user; /* the host's callbacks */
    fmi2CallbackFunctions own;  /* what the inner library gets: our logger */
    struct Guard *g;            /* state machine and logging filter (fmi2_guard.c) */
} Wrapper;

/* Discard (refused step) and Fatal (Python exception) are deliberate refusals here. */
static fmi2Status map_status(fmi2Status s) {
    return (s == fmi2Discard || s == fmi2Fatal) ? fmi2Error : s;
}

/* Argument and state checks of every FMI function but fmi2Instantiate/FreeInstance. */
#include "fmi2_guard.c"

/* Formats the inner library's message and passes it through the guard's filter to the
 * host as finished text (send_log in fmi2_guard.c). */
static void own_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                       fmi2String category, fmi2String message, ...) {
    Wrapper *w = (Wrapper *)env;
    (void)instance; /* a parked and reused inner instance knows an older name */
    if (w == NULL || w->user.logger == NULL) return;
    va_list ap;
    va_start(ap, message);
    char *text = NULL;
    if (vasprintf(&text, message ? message : "", ap) < 0) text = NULL;
    va_end(ap);
    char replaced[2048];
    fmi2Status mapped = map_status(status);
    const char *src = guard_filter(w, mapped, category, text ? text : (message ? message : ""),
                                   replaced, sizeof replaced);
    /* pythonfmu logs exceptions with an empty category; name the one a host filters on. */
    if (mapped != status && (category == NULL || category[0] == '\0'))
        category = "logStatusError";
    if (src != NULL) send_log(w, mapped, category, src);
    free(text);
}

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

typedef fmi2Component (*instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);

/* Hands the host a finished text as the format argument ('%' doubled, no variable
 * arguments), like own_logger, so that hosts that cannot read variable arguments get it. */
static void log_text(const fmi2CallbackFunctions *f, fmi2String instance, fmi2Status status,
                     fmi2String category, const char *text) {
    if (f == NULL || f->logger == NULL || text == NULL || text[0] == '\0') return;
    size_t n = 0;
    for (const char *p = text; *p; ++p) n += (*p == '%') ? 2 : 1;
    char *escaped = malloc(n + 1);
    if (escaped == NULL) return;
    char *q = escaped;
    for (const char *p = text; *p; ++p) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    f->logger(f->componentEnvironment, instance, status, category, escaped);
    free(escaped);
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                                     fmi2String resourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    pthread_once(&load_once, load_inner);
    if (loggingOn && inner_lib != NULL)
        log_text(functions, instanceName, fmi2OK, "logAll", python_info);
    if (inner_lib == NULL) {
        if (functions != NULL && functions->logger != NULL)
            log_text(functions, instanceName, fmi2Error, "logStatusError", load_error);
        else
            fprintf(stderr, "%s\n", load_error);
        return NULL;
    }
    char why[1024];
    struct Guard *g = guard_new(instanceName, fmuType, guid, resourceLocation, functions,
                                loggingOn, why, sizeof why);
    if (g == NULL) {
        if (functions != NULL && functions->logger != NULL)
            log_finished(functions, instanceName, fmi2Error, "logStatusError", why);
        else
            fprintf(stderr, "%s\n", why);
        return NULL;
    }
    Wrapper *w = (Wrapper *)pool_take(resourceLocation); /* parked, reset when freed */
    int parked = w != NULL;
    if (w == NULL) w = calloc(1, sizeof *w);
    if (w == NULL) {
        guard_free(g);
        return NULL;
    }
    w->g = g;
    w->user = *functions;
    w->own = w->user; /* same address: a parked inner instance keeps this pointer */
    w->own.logger = own_logger;
    w->own.componentEnvironment = w;
    /* The inner library logs only with loggingOn; guard_filter applies the host's choice
     * (errors always reach the host). */
    if (!parked)
        w->inner = ((instantiate_t)p_fmi2Instantiate)(instanceName, fmuType, guid,
                                                      resourceLocation, &w->own, visible, 1);
    if (w->inner == NULL) {
        guard_free(g);
        free(w);
        return NULL;
    }
    live_add(&live_instances, w);
    return w;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Wrapper *w;
    if (!guard_instance(c, &w)) return; /* NULL, freed already, or not ours */
    live_remove(&live_instances, w);
    struct Guard *g = w->g;
    w->g = NULL;
    if (g->state == ST_FATAL) {
        /* The failed fmi2Reset left pythonfmu's instance half-released (its exception path
         * drops references it does not own); its destructor would release them again. */
        guard_free(g);
        free(w);
        return;
    }
    int parked = pool_put(w, g->resources, reset_inner);
    guard_free(g);
    if (parked) return;
    if (p_fmi2FreeInstance != NULL) ((void (*)(fmi2Component))p_fmi2FreeInstance)(w->inner);
    free(w);
}
