/*
 * cranefmu FMI 2.0 guard: argument and state checks in front of pythonfmu's binary.
 *
 * Included at the end of fmi2_wrapper.c (it uses that file's types, the inner function
 * pointers, Wrapper and map_status); the library-loading part stays there. Everything a
 * host can get wrong is refused here, before Python sees it, with one message naming the
 * FMI function, the variable (name and value reference), the value and the rule:
 *
 *  - the co-simulation state machine of FMI 2.0.4 (section 4.2.4): which function may be
 *    called in which state, and which variables may be set in which state;
 *  - unknown value references, the wrong type, NULL arrays with nvr > 0, non-finite or
 *    negative times, step sizes <= 0, a doStep that does not start where the last ended;
 *  - unknown instance and FMU-state pointers (a registry of live ones: a freed or foreign
 *    pointer is refused instead of dereferenced);
 *  - serialized FMU state: a header (magic, format version, the FMU's GUID, the wrapper's
 *    state, payload length, FNV-1a checksum) verified before any byte reaches Python, so
 *    garbage never meets pythonfmu's exception path (which released references it did not
 *    own and crashed the host on the second failure).
 *
 * The variable table (value reference, type, causality, variability, initial, name), the
 * GUID and the log categories come from <modelIdentifier>.variables next to this library,
 * written by cranefmu.build from modelDescription.xml.
 *
 * Status policy: a refused call changes nothing and returns fmi2Error (the instance stays
 * usable). A model failure in doStep leaves the instance in stepFailed (terminate, reset,
 * restore a saved state or free), a failure in enter/exitInitializationMode, terminate or
 * fmi2SetFMUstate in error (reset, restore, free). fmi2Fatal only when the Python object
 * could not be re-created (fmi2Reset failed); afterwards every call but fmi2FreeInstance
 * returns fmi2Fatal. Error and fatal messages always reach the host's logger; other
 * messages follow loggingOn and fmi2SetDebugLogging's categories.
 */

#include "guard_common.c"

enum { ST_INSTANTIATED, ST_INIT, ST_STEP_COMPLETE, ST_STEP_FAILED, ST_TERMINATED, ST_ERROR,
       ST_FATAL, ST_COUNT };
static const char *const state_names[ST_COUNT] = {
    "instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated",
    "error", "fatal"};

/* Bit masks of states in which a function may be called (FMI 2.0.4, table in 4.2.4). */
#define S(x) (1u << (x))
#define IN_ANY_BUT_FATAL                                                                    \
    (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) |           \
     S(ST_TERMINATED) | S(ST_ERROR))
#define IN_GET (S(ST_INIT) | S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED) | S(ST_ERROR))
#define IN_SET (S(ST_INSTANTIATED) | S(ST_INIT) | S(ST_STEP_COMPLETE))


/* --- per-instance guard --------------------------------------------------------------- */
struct Guard {
    int state;
    char *name;
    char *resources; /* fmuResourceLocation, to park the instance under when freed */
    int logging_on;
    unsigned char *cats_on; /* per table category; all zero: every category */
    int any_cat;
    int call_errors;   /* error messages passed to the host during the current call */
    const char *fn;    /* FMI function being called (for messages of the inner library) */
    double t_start, t_stop, time;
    int stop_defined;
    fmi2Status last_step;
    int holding;       /* in fmi2Reset: pythonfmu's exception report goes to held */
    char held[1024];
};

/* pool_put's reset of a parked instance (guard_common.c); nonzero on success. */
static int reset_inner(void *w) {
    return p_fmi2Reset != NULL &&
           ((fmi2Status (*)(fmi2Component))p_fmi2Reset)(((Wrapper *)w)->inner) == fmi2OK;
}

/* An FMU state as the host sees it: pythonfmu's state plus the wrapper's own. */
typedef struct {
    fmi2FMUstate inner;
    int state, stop_defined;
    double t_start, t_stop, time;
} StateBox;


static const char out_of_memory[] = "cranefmu: out of memory formatting a log message";

/* A message of fmi2Instantiate, before there is an instance. */
static void log_finished(const fmi2CallbackFunctions *f, fmi2String instanceName,
                         fmi2Status status, const char *category, const char *text) {
    char *escaped = escape_percent(text);
    f->logger(f->componentEnvironment, instanceName, status, category,
              escaped ? escaped : out_of_memory);
    free(escaped);
}

/* Sends a finished text to the host as the instance's message; counts errors. */
static void send_log(Wrapper *w, fmi2Status status, const char *category, const char *text) {
    if (w->user.logger == NULL) return;
    if (status >= fmi2Error) w->g->call_errors++;
    char *escaped = escape_percent(text);
    w->user.logger(w->user.componentEnvironment, w->g->name, status, category,
                   escaped ? escaped : out_of_memory);
    free(escaped);
}

/* Refuses a call: one message "<function>: <text>" with status error; returns fmi2Error. */
__attribute__((format(printf, 3, 4)))
static fmi2Status refuse(Wrapper *w, const char *fn, const char *fmt, ...) {
    char text[2048];
    int k = snprintf(text, sizeof text, "%s: ", fn);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text + k, sizeof text - (size_t)k, fmt, ap);
    va_end(ap);
    send_log(w, fmi2Error, "logStatusError", text);
    return fmi2Error;
}

/* Whether a message of the inner library (or the model) is passed on, and as what.
 * Returns NULL to drop it. */
static const char *guard_filter(Wrapper *w, fmi2Status status, const char *category,
                                const char *text, char *buf, size_t bufsize) {
    struct Guard *g = w->g;
    if (g == NULL) return NULL; /* parked (being reset for the pool): nobody listens */
    const char *passed = inner_text(text, g->fn, g->call_errors, g->holding ? g->held : NULL,
                                    sizeof g->held, buf, bufsize);
    if (passed != text) return passed;
    if (status >= fmi2Error) return text;
    if (!g->logging_on) return NULL;
    if (!g->any_cat) return text;
    for (size_t i = 0; i < table.ncats; ++i)
        if (g->cats_on[i] && (strcmp(table.cats[i], "logAll") == 0 ||
                              (category != NULL && strcmp(table.cats[i], category) == 0)))
            return text;
    return NULL;
}

static int guard_instance(fmi2Component c, Wrapper **out) {
    if (!live_has(&live_instances, c)) return 0;
    *out = (Wrapper *)c;
    return 1;
}

/* Checks that fn may be called in the instance's state; fmi2OK, or the refusal's status
 * after one message (what names the call's variables, if any, e.g. " for 'F' (vr 3)"). */
static fmi2Status check_state_for(Wrapper *w, const char *fn, unsigned allowed,
                                  const char *what) {
    struct Guard *g = w->g;
    g->call_errors = 0;
    g->fn = fn;
    if (g->state == ST_FATAL) {
        char text[512];
        fatal_refusal(text, sizeof text, fn, "fmi2");
        send_log(w, fmi2Fatal, "logStatusFatal", text);
        return fmi2Fatal;
    }
    if (allowed & S(g->state)) return fmi2OK;
    char states[256];
    state_list(states, sizeof states, allowed, state_names, ST_COUNT);
    const char *hint = g->state <= ST_INIT && (allowed & S(ST_STEP_COMPLETE)) ?
                           " (before exitInitializationMode)" :
                       g->state == ST_TERMINATED ? " (after fmi2Terminate only fmi2Reset and "
                                                   "fmi2FreeInstance)" :
                       g->state == ST_STEP_FAILED ? " (after a failed step: fmi2Terminate, "
                                                    "fmi2Reset, fmi2SetFMUstate or free)" :
                       g->state == ST_ERROR ? " (after fmi2Error: fmi2Reset, fmi2SetFMUstate "
                                              "or fmi2FreeInstance)" : "";
    return refuse(w, fn, "not allowed in state %s%s%s; allowed in: %s", state_names[g->state],
                  what, hint, states);
}

static fmi2Status check_state(Wrapper *w, const char *fn, unsigned allowed) {
    return check_state_for(w, fn, allowed, "");
}

/* " for variable 'name' (vr N) = value" of a get/set call's first variable, for messages. */
static const char *first_var(char *buf, size_t size, const fmi2ValueReference vr[], size_t nvr,
                             const void *values, char type, int set) {
    buf[0] = '\0';
    if (nvr == 0 || vr == NULL) return buf;
    const Var *v = find_var(vr[0]);
    int k = snprintf(buf, size, " (variable '%s' (vr %u)", v ? v->name : "?", vr[0]);
    if (set && values != NULL && type == 'R' && k > 0 && (size_t)k < size)
        k += snprintf(buf + k, size - (size_t)k, " = %.17g", ((const fmi2Real *)values)[0]);
    if (nvr > 1 && k > 0 && (size_t)k < size)
        k += snprintf(buf + k, size - (size_t)k, " and %zu more", nvr - 1);
    if (k > 0 && (size_t)k < size) snprintf(buf + k, size - (size_t)k, ")");
    return buf;
}

/* Checks value references: known, of the type, and (for set) settable in this state. */
static fmi2Status check_vrs(Wrapper *w, const char *fn, const fmi2ValueReference vr[],
                            size_t nvr, const void *values, char type, int set) {
    static const char *const type_names[] = {"Real", "Integer", "Boolean", "String"};
    static const char *const articles[] = {"a", "an", "a", "a"};
    const char *tn = type_names[strchr("RIBS", type) - "RIBS"];
    if (nvr == 0) return fmi2OK;
    if (vr == NULL) return refuse(w, fn, "vr is NULL with nvr = %zu", nvr);
    if (values == NULL) return refuse(w, fn, "value is NULL with nvr = %zu", nvr);
    for (size_t i = 0; i < nvr; ++i) {
        const Var *v = find_var(vr[i]);
        char val[128] = "";
        if (set) {
            switch (type) {
            case 'R': snprintf(val, sizeof val, " = %.17g", ((const fmi2Real *)values)[i]); break;
            case 'I': snprintf(val, sizeof val, " = %d", ((const fmi2Integer *)values)[i]); break;
            case 'B': snprintf(val, sizeof val, " = %d", ((const fmi2Boolean *)values)[i]); break;
            default: break;
            }
        }
        if (v == NULL)
            return refuse(w, fn, "unknown value reference %u%s (vr[%zu]); this FMU has no "
                          "such variable", vr[i], val, i);
        if (v->type != type)
        {
            long k = strchr("RIBS", v->type) - "RIBS", t = strchr("RIBS", type) - "RIBS";
            return refuse(w, fn, "variable '%s' (vr %u)%s is %s %s, not %s %s; use fmi2%s%s",
                          v->name, v->vr, val, articles[k], type_names[k], articles[t], tn,
                          set ? "Set" : "Get", type_names[k]);
        }
        if (type == 'S' && set && ((const fmi2String *)values)[i] == NULL)
            return refuse(w, fn, "variable '%s' (vr %u): value[%zu] is NULL", v->name, v->vr, i);
        if (!set) continue;
        const char *why = NULL;
        int st = w->g->state;
        if (v->variability == V_CONSTANT)
            why = "it is a constant";
        else if (v->causality != C_PARAMETER && v->causality != C_INPUT)
            why = v->causality == C_OUTPUT ? "it is an output (computed by the FMU)" :
                  v->causality == C_LOCAL ? "it is a local variable (computed by the FMU)" :
                  v->causality == C_CALCULATED_PARAMETER ? "it is a calculated parameter" :
                  "it is the independent variable";
        else if (st == ST_STEP_COMPLETE && v->causality == C_PARAMETER &&
                 v->variability != V_TUNABLE)
            why = "it is a fixed parameter, which may not change after initialisation "
                  "(only before fmi2ExitInitializationMode)";
        else if ((st == ST_INSTANTIATED || st == ST_INIT) && v->causality == C_PARAMETER &&
                 v->initial == I_CALCULATED)
            why = "its initial value is calculated";
        if (why != NULL)
            return refuse(w, fn, "variable '%s' (vr %u)%s may not be set in state %s: %s "
                          "(causality %s, variability %s); FMI 2.0 allows setting inputs, "
                          "parameters before initialisation ends and tunable parameters "
                          "afterwards", v->name, v->vr, val, state_names[st], why,
                          causality_names[v->causality], variability_names[v->variability]);
    }
    return fmi2OK;
}

/* Result of a forwarded call: a model refusal (or an error message) is fmi2Error. */
static fmi2Status forwarded(Wrapper *w, fmi2Status inner) {
    fmi2Status s = map_status(inner);
    if (s < fmi2Error && w->g->call_errors > 0) s = fmi2Error;
    w->g->fn = NULL;
    return s;
}

#define GUARD(fn, allowed)                                                                  \
    Wrapper *w;                                                                             \
    if (!guard_instance(c, &w)) return fmi2Error;                                           \
    {                                                                                       \
        fmi2Status chk_ = check_state(w, fn, allowed);                                      \
        if (chk_ != fmi2OK) return chk_;                                                    \
    }

/* --- life cycle ------------------------------------------------------------------------ */

/* Checks fmi2Instantiate's arguments and prepares the guard; NULL with a message if refused. */
static struct Guard *guard_new(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                               fmi2String resourceLocation,
                               const fmi2CallbackFunctions *functions, fmi2Boolean loggingOn,
                               char *why, size_t whysize) {
    pthread_mutex_lock(&table_lock);
    int have = load_table();
    pthread_mutex_unlock(&table_lock);
    if (!have) snprintf(why, whysize, "fmi2Instantiate: %s", table.error);
    else if (functions == NULL || functions->logger == NULL)
        snprintf(why, whysize, "fmi2Instantiate: functions or functions->logger is NULL");
    else if (instanceName == NULL || instanceName[0] == '\0')
        snprintf(why, whysize, "fmi2Instantiate: instanceName is NULL or empty");
    else if (fmuType != fmi2CoSimulation)
        snprintf(why, whysize, "fmi2Instantiate: fmuType %d: this FMU supports co-simulation "
                 "(fmi2CoSimulation = 1) only", (int)fmuType);
    else if (guid == NULL || strcmp(guid, table.guid) != 0)
        snprintf(why, whysize, "fmi2Instantiate: GUID '%s' does not match this FMU's '%s' "
                 "(modelDescription.xml of another FMU or another version?)",
                 guid ? guid : "(NULL)", table.guid);
    else if (resourceLocation == NULL)
        snprintf(why, whysize, "fmi2Instantiate: fmuResourceLocation is NULL");
    else {
        struct Guard *g = calloc(1, sizeof *g);
        unsigned char *cats = calloc(table.ncats + 1, 1);
        char *name = strdup(instanceName), *res = strdup(resourceLocation);
        if (g != NULL && cats != NULL && name != NULL && res != NULL) {
            g->name = name;
            g->resources = res;
            g->cats_on = cats;
            g->logging_on = loggingOn != 0;
            g->state = ST_INSTANTIATED;
            return g;
        }
        free(g);
        free(cats);
        free(name);
        free(res);
        snprintf(why, whysize, "fmi2Instantiate: out of memory");
    }
    return NULL;
}

static void guard_free(struct Guard *g) {
    if (g == NULL) return;
    free(g->name);
    free(g->resources);
    free(g->cats_on);
    free(g);
}

typedef fmi2Status (*st0_t)(fmi2Component);

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                                      const fmi2String categories[]) {
    GUARD("fmi2SetDebugLogging", IN_ANY_BUT_FATAL)
    if (n > 0 && categories == NULL)
        return refuse(w, "fmi2SetDebugLogging", "categories is NULL with nCategories = %zu", n);
    for (size_t i = 0; i < n; ++i) {
        size_t k = 0;
        while (k < table.ncats && (categories[i] == NULL || strcmp(categories[i], table.cats[k])))
            ++k;
        if (k == table.ncats) {
            char known[1024] = "";
            for (size_t j = 0; j < table.ncats; ++j) {
                size_t m = strlen(known);
                snprintf(known + m, sizeof known - m, "%s%s", j ? ", " : "", table.cats[j]);
            }
            return refuse(w, "fmi2SetDebugLogging", "unknown log category '%s' "
                          "(categories[%zu]); known: %s",
                          categories[i] ? categories[i] : "(NULL)", i, known);
        }
    }
    w->g->logging_on = loggingOn != 0;
    memset(w->g->cats_on, 0, table.ncats + 1);
    w->g->any_cat = 0;
    for (size_t i = 0; i < n; ++i)
        for (size_t k = 0; k < table.ncats; ++k)
            if (strcmp(categories[i], table.cats[k]) == 0) w->g->cats_on[k] = 1, w->g->any_cat = 1;
    /* The inner library keeps logging everything; guard_filter decides what the host sees. */
    return fmi2OK;
}

typedef fmi2Status (*setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                              fmi2Real);
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                                      fmi2Real t0, fmi2Boolean stopDef, fmi2Real stop) {
    static const char fn[] = "fmi2SetupExperiment";
    GUARD(fn, S(ST_INSTANTIATED))
    if (tolDef && !(is_finite(tol) && tol > 0))
        return refuse(w, fn, "tolerance = %.17g must be finite and > 0 (toleranceDefined)", tol);
    if (!is_finite(t0) || t0 < 0)
        return refuse(w, fn, "startTime = %.17g s must be finite and >= 0", t0);
    if (stopDef && !(is_finite(stop) && stop >= t0))
        return refuse(w, fn, "stopTime = %.17g s must be finite and >= startTime = %.17g s",
                      stop, t0);
    fmi2Status s = forwarded(w, ((setup_t)p_fmi2SetupExperiment)(w->inner, tolDef, tol, t0,
                                                                 stopDef, stop));
    if (s <= fmi2Warning) {
        w->g->t_start = w->g->time = t0;
        w->g->stop_defined = stopDef != 0;
        w->g->t_stop = stop;
    }
    return s;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GUARD("fmi2EnterInitializationMode", S(ST_INSTANTIATED))
    fmi2Status s = forwarded(w, ((st0_t)p_fmi2EnterInitializationMode)(w->inner));
    w->g->state = s <= fmi2Warning ? ST_INIT : ST_ERROR;
    return s;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GUARD("fmi2ExitInitializationMode", S(ST_INIT))
    fmi2Status s = forwarded(w, ((st0_t)p_fmi2ExitInitializationMode)(w->inner));
    w->g->state = s <= fmi2Warning ? ST_STEP_COMPLETE : ST_ERROR;
    w->g->time = w->g->t_start;
    return s;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c) {
    GUARD("fmi2Terminate", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED))
    fmi2Status s = forwarded(w, ((st0_t)p_fmi2Terminate)(w->inner));
    w->g->state = s <= fmi2Warning ? ST_TERMINATED : ST_ERROR;
    return s;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c) {
    GUARD("fmi2Reset", IN_ANY_BUT_FATAL)
    w->g->holding = 1;
    w->g->held[0] = '\0';
    fmi2Status s = forwarded(w, ((st0_t)p_fmi2Reset)(w->inner));
    w->g->holding = 0;
    if (s <= fmi2Warning) {
        w->g->state = ST_INSTANTIATED;
        w->g->t_start = w->g->time = w->g->t_stop = 0.0;
        w->g->stop_defined = 0;
        return s;
    }
    /* The Python object could not be re-created: nothing left to continue with. */
    w->g->state = ST_FATAL;
    char text[1400];
    snprintf(text, sizeof text, "fmi2Reset: the model could not be re-created (%s); the "
             "instance is unusable, only fmi2FreeInstance remains",
             w->g->held[0] ? w->g->held : "see the message before");
    send_log(w, fmi2Fatal, "logStatusFatal", text);
    return fmi2Fatal;
}

/* --- variables ------------------------------------------------------------------------- */
#define GETSET(name, ctype, T, set, allowed)                                                 \
    typedef fmi2Status (*name##_t)(fmi2Component, const fmi2ValueReference *, size_t, ctype); \
    EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                           ctype value) {                                                    \
        Wrapper *w;                                                                          \
        if (!guard_instance(c, &w)) return fmi2Error;                                        \
        char what[512];                                                                      \
        fmi2Status chk = check_state_for(w, #name, allowed,                                  \
                                         first_var(what, sizeof what, vr, nvr, value, T, set)); \
        if (chk != fmi2OK) return chk;                                                       \
        chk = check_vrs(w, #name, vr, nvr, value, T, set);                        \
        if (chk != fmi2OK) return chk;                                                       \
        if (nvr == 0) return fmi2OK;                                                         \
        return forwarded(w, ((name##_t)p_##name)(w->inner, vr, nvr, value));                 \
    }
GETSET(fmi2GetReal, fmi2Real *, 'R', 0, IN_GET)
GETSET(fmi2GetInteger, fmi2Integer *, 'I', 0, IN_GET)
GETSET(fmi2GetBoolean, fmi2Boolean *, 'B', 0, IN_GET)
GETSET(fmi2GetString, fmi2String *, 'S', 0, IN_GET)
GETSET(fmi2SetReal, const fmi2Real *, 'R', 1, IN_SET)
GETSET(fmi2SetInteger, const fmi2Integer *, 'I', 1, IN_SET)
GETSET(fmi2SetBoolean, const fmi2Boolean *, 'B', 1, IN_SET)
GETSET(fmi2SetString, const fmi2String *, 'S', 1, IN_SET)

/* --- stepping -------------------------------------------------------------------------- */
typedef fmi2Status (*dostep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    static const char fn[] = "fmi2DoStep";
    GUARD(fn, S(ST_STEP_COMPLETE))
    struct Guard *g = w->g;
    char why[1024];
    if (!step_ok(t, h, g->time, g->stop_defined, g->t_stop, "fmi2SetupExperiment", why,
                 sizeof why))
        return refuse(w, fn, "%s", why);
    fmi2Status s = forwarded(w, ((dostep_t)p_fmi2DoStep)(w->inner, t, h, noSetPrior));
    g->last_step = s;
    if (s <= fmi2Warning) g->time = t + h;
    else g->state = ST_STEP_FAILED;
    return s;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c) {
    GUARD("fmi2CancelStep", 0)
    return fmi2Error; /* unreachable: doStep is synchronous, there is no stepInProgress */
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    GUARD("fmi2GetStatus", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED))
    if (v == NULL) return refuse(w, "fmi2GetStatus", "value is NULL");
    if (k != fmi2DoStepStatus)
        return refuse(w, "fmi2GetStatus", "status kind %d: only fmi2DoStepStatus (0) is "
                      "answered (doStep is synchronous)", (int)k);
    *v = w->g->last_step;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    GUARD("fmi2GetRealStatus", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED))
    if (v == NULL) return refuse(w, "fmi2GetRealStatus", "value is NULL");
    if (k != fmi2LastSuccessfulTime)
        return refuse(w, "fmi2GetRealStatus", "status kind %d: only fmi2LastSuccessfulTime "
                      "(2) is a Real status", (int)k);
    *v = w->g->time;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Integer *v) {
    GUARD("fmi2GetIntegerStatus", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED))
    (void)v;
    return refuse(w, "fmi2GetIntegerStatus", "status kind %d: FMI 2.0 defines no Integer "
                  "status", (int)k);
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                       fmi2Boolean *v) {
    GUARD("fmi2GetBooleanStatus", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED))
    if (v == NULL) return refuse(w, "fmi2GetBooleanStatus", "value is NULL");
    if (k != fmi2Terminated)
        return refuse(w, "fmi2GetBooleanStatus", "status kind %d: only fmi2Terminated (3) is "
                      "a Boolean status", (int)k);
    *v = 0; /* the FMU never asks the master to end the simulation */
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    GUARD("fmi2GetStringStatus", S(ST_STEP_COMPLETE) | S(ST_STEP_FAILED) | S(ST_TERMINATED))
    (void)v;
    return refuse(w, "fmi2GetStringStatus", "status kind %d: no String status (fmi2Pending "
                  "is never returned)", (int)k);
}

#define UNSUPPORTED(name, allowed, why, ...)                                                 \
    EXPORT fmi2Status name(fmi2Component c, __VA_ARGS__) {                                   \
        GUARD(#name, allowed)                                                                \
        return refuse(w, #name, why);                                                        \
    }
UNSUPPORTED(fmi2GetDirectionalDerivative, IN_GET,
            "not provided (providesDirectionalDerivative = false)",
            const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,
            const fmi2Real dv[], fmi2Real dz[])
UNSUPPORTED(fmi2SetRealInputDerivatives, IN_SET,
            "not provided (canInterpolateInputs = false)", const fmi2ValueReference vr[],
            size_t n, const fmi2Integer order[], const fmi2Real v[])
UNSUPPORTED(fmi2GetRealOutputDerivatives, IN_GET & ~S(ST_INIT),
            "not provided (maxOutputDerivativeOrder = 0)", const fmi2ValueReference vr[],
            size_t n, const fmi2Integer order[], fmi2Real v[])

/* --- FMU state -------------------------------------------------------------------------- */
typedef fmi2Status (*getstate_t)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*setstate_t)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*sersize_t)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*ser_t)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*deser_t)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

static void free_box(Wrapper *w, StateBox *b) {
    live_remove(&live_states, b);
    if (b->inner != NULL)
        ((getstate_t)p_fmi2FreeFMUstate)(w->inner, &b->inner);
    free(b);
}

static void box_from(StateBox *b, const struct Guard *g) {
    b->state = g->state;
    b->stop_defined = g->stop_defined;
    b->t_start = g->t_start;
    b->t_stop = g->t_stop;
    b->time = g->time;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    GUARD("fmi2GetFMUstate", IN_ANY_BUT_FATAL)
    if (s == NULL) return refuse(w, "fmi2GetFMUstate", "FMUstate is NULL");
    StateBox *b = calloc(1, sizeof *b);
    if (b == NULL) return refuse(w, "fmi2GetFMUstate", "out of memory");
    fmi2Status st = forwarded(w, ((getstate_t)p_fmi2GetFMUstate)(w->inner, &b->inner));
    if (st > fmi2Warning) {
        free(b);
        return st;
    }
    box_from(b, w->g);
    /* FMI: a non-NULL *s is a previous state to overwrite. */
    if (live_has(&live_states, *s)) free_box(w, (StateBox *)*s);
    live_add(&live_states, b);
    *s = b;
    return st;
}

static fmi2Status check_box(Wrapper *w, const char *fn, fmi2FMUstate s) {
    if (s == NULL) return refuse(w, fn, "FMUstate is NULL");
    if (!live_has(&live_states, s))
        return refuse(w, fn, "FMUstate %p is not a live state of this FMU (freed already, or "
                      "from another FMU)", s);
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    GUARD("fmi2SetFMUstate", IN_ANY_BUT_FATAL)
    fmi2Status chk = check_box(w, "fmi2SetFMUstate", s);
    if (chk != fmi2OK) return chk;
    StateBox *b = (StateBox *)s;
    fmi2Status st = forwarded(w, ((setstate_t)p_fmi2SetFMUstate)(w->inner, b->inner));
    struct Guard *g = w->g;
    if (st > fmi2Warning) {
        g->state = ST_ERROR;
        return st;
    }
    g->state = b->state;
    g->stop_defined = b->stop_defined;
    g->t_start = b->t_start;
    g->t_stop = b->t_stop;
    g->time = b->time;
    return st;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    GUARD("fmi2FreeFMUstate", IN_ANY_BUT_FATAL)
    if (s == NULL) return refuse(w, "fmi2FreeFMUstate", "FMUstate is NULL");
    if (*s == NULL) return fmi2OK; /* FMI: nothing to free */
    fmi2Status chk = check_box(w, "fmi2FreeFMUstate", *s);
    if (chk != fmi2OK) return chk;
    free_box(w, (StateBox *)*s);
    *s = NULL;
    return fmi2OK;
}


EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    GUARD("fmi2SerializedFMUstateSize", IN_ANY_BUT_FATAL)
    fmi2Status chk = check_box(w, "fmi2SerializedFMUstateSize", s);
    if (chk != fmi2OK) return chk;
    if (size == NULL) return refuse(w, "fmi2SerializedFMUstateSize", "size is NULL");
    size_t n = 0;
    fmi2Status st = forwarded(
        w, ((sersize_t)p_fmi2SerializedFMUstateSize)(w->inner, ((StateBox *)s)->inner, &n));
    if (st <= fmi2Warning) *size = sizeof(StateHeader) + n;
    return st;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[],
                                        size_t size) {
    static const char fn[] = "fmi2SerializeFMUstate";
    GUARD(fn, IN_ANY_BUT_FATAL)
    fmi2Status chk = check_box(w, fn, s);
    if (chk != fmi2OK) return chk;
    if (bytes == NULL) return refuse(w, fn, "serializedState is NULL");
    StateBox *b = (StateBox *)s;
    size_t n = 0;
    fmi2Status st = forwarded(w, ((sersize_t)p_fmi2SerializedFMUstateSize)(w->inner, b->inner, &n));
    if (st > fmi2Warning) return st;
    if (size != sizeof(StateHeader) + n)
        return refuse(w, fn, "size = %zu bytes, but this state needs %zu (from "
                      "fmi2SerializedFMUstateSize)", size, sizeof(StateHeader) + n);
    st = forwarded(w, ((ser_t)p_fmi2SerializeFMUstate)(w->inner, b->inner,
                                                       bytes + sizeof(StateHeader), n));
    if (st > fmi2Warning) return st;
    StateHeader hd;
    memset(&hd, 0, sizeof hd);
    memcpy(hd.magic, STATE_MAGIC, 8);
    hd.format = STATE_FORMAT;
    hd.header_size = sizeof hd;
    snprintf(hd.guid, sizeof hd.guid, "%s", table.guid);
    hd.state = (uint32_t)b->state;
    hd.stop_defined = (uint32_t)b->stop_defined;
    hd.t_start = b->t_start;
    hd.t_stop = b->t_stop;
    hd.time = b->time;
    hd.payload_size = n;
    hd.checksum = state_checksum(&hd, bytes + sizeof hd, n);
    memcpy(bytes, &hd, sizeof hd);
    return st;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *s) {
    static const char fn[] = "fmi2DeSerializeFMUstate";
    GUARD(fn, IN_ANY_BUT_FATAL)
    if (s == NULL) return refuse(w, fn, "FMUstate is NULL");
    if (bytes == NULL && size > 0) return refuse(w, fn, "serializedState is NULL");
    StateHeader hd;
    char why[1024];
    if (!state_header_ok(bytes, size, table.guid, &hd, why, sizeof why))
        return refuse(w, fn, "%s", why);
    if (hd.state >= ST_FATAL)
        return refuse(w, fn, "the state records FMU state %u, which is not restorable",
                      hd.state);
    StateBox *b = calloc(1, sizeof *b);
    if (b == NULL) return refuse(w, fn, "out of memory");
    fmi2Status st = forwarded(w, ((deser_t)p_fmi2DeSerializeFMUstate)(
                                     w->inner, bytes + sizeof hd, size - sizeof hd, &b->inner));
    if (st > fmi2Warning) {
        free(b);
        return st;
    }
    b->state = (int)hd.state;
    b->stop_defined = (int)hd.stop_defined;
    b->t_start = hd.t_start;
    b->t_stop = hd.t_stop;
    b->time = hd.time;
    live_add(&live_states, b);
    *s = b;
    return st;
}
