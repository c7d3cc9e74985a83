/*
 * cranefmu FMI 3.0 wrapper, continued: variable access checked against the variable table
 * (guard_common.c), FMU state with the wrapper's state machine and the serialized-state
 * header, and the functions this FMU does not offer. Included at the end of
 * fmi3_wrapper.c (it uses that file's Wrapper, GUARD, refuse, forwarded and the inner
 * function pointers).
 */

/* --- variables ---------------------------------------------------------------------------- */
/* Checks value references against the variable table: known, of the type (R Float64,
 * I Int32, B Boolean, S String; Int64/UInt64 have no variables), and for set: settable in
 * the state (FMI 3.0 section 2.2.4 / 4.2: inputs, parameters before initialisation ends,
 * tunable parameters afterwards; never outputs, locals, calculated parameters, constants,
 * the independent variable). */
static fmi3Status check_vrs(Wrapper *w, const char *fn, const fmi3ValueReference vr[],
                            size_t nvr, const void *values, char type, const char *tname,
                            int set) {
    for (size_t i = 0; i < nvr; ++i) {
        const Var *v = find_var(vr[i]);
        char val[128] = "";
        if (set && type == 'R') snprintf(val, sizeof val, " = %.17g", ((const double *)values)[i]);
        if (set && type == 'I') snprintf(val, sizeof val, " = %d", ((const fmi3Int32 *)values)[i]);
        if (v == NULL)
            return refuse(w, fn, "unknown value reference %u%s (valueReferences[%zu]); this "
                          "FMU has no such variable", vr[i], val, i);
        if (v->type != type) {
            const char *vt = v->type == 'R' ? "Float64" : v->type == 'I' ? "Int32" :
                             v->type == 'B' ? "Boolean" : "String";
            return refuse(w, fn, "variable '%s' (vr %u)%s is a %s, not a %s; use fmi3%s%s",
                          v->name, v->vr, val, vt, tname, set ? "Set" : "Get", vt);
        }
        if (type == 'S' && set && ((const fmi3String *)values)[i] == NULL)
            return refuse(w, fn, "variable '%s' (vr %u): values[%zu] is NULL", v->name, v->vr,
                          i);
        if (!set) continue;
        const char *why = NULL;
        int st = w->state;
        int param = v->causality == C_PARAMETER || v->causality == C_STRUCTURAL_PARAMETER;
        if (v->variability == V_CONSTANT)
            why = "it is a constant";
        else if (!param && v->causality != C_INPUT)
            why = v->causality == C_OUTPUT ? "it is an output (computed by the FMU)" :
                  v->causality == C_LOCAL ? "it is a local variable (computed by the FMU)" :
                  v->causality == C_CALCULATED_PARAMETER ? "it is a calculated parameter" :
                  "it is the independent variable";
        else if ((st == S3_STEP || st == S3_STEP_FAILED) && param &&
                 v->variability != V_TUNABLE)
            why = "it is a fixed parameter, which may not change after initialisation "
                  "(only before fmi3ExitInitializationMode)";
        if (why != NULL)
            return refuse(w, fn, "variable '%s' (vr %u)%s may not be set in state %s: %s "
                          "(causality %s, variability %s)", v->name, v->vr, val,
                          state3_names[st], why, causality_names[v->causality],
                          variability_names[v->variability]);
    }
    return fmi3OK;
}

#define GETSET(T, L)                                                                         \
    EXPORT fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[],        \
                                 size_t nvr, fmi3##T v[], size_t n) {                        \
        GUARD("fmi3Get" #T, IN_GET)                                                          \
        if (nvr == 0) return fmi3OK;                                                         \
        if (vr == NULL || v == NULL)                                                         \
            return refuse(w, "fmi3Get" #T, "valueReferences or values is NULL with "        \
                          "nValueReferences = %zu", nvr);                                    \
        fmi3Status chk = check_vrs(w, "fmi3Get" #T, vr, nvr, v, L, #T, 0);                  \
        if (chk != fmi3OK) return chk;                                                       \
        return forwarded(w, p_fmi3Get##T(w->inner, vr, nvr, v, n));                          \
    }                                                                                        \
    EXPORT fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[],        \
                                 size_t nvr, const fmi3##T v[], size_t n) {                  \
        GUARD("fmi3Set" #T, IN_SET)                                                          \
        if (nvr == 0) return fmi3OK;                                                         \
        if (vr == NULL || v == NULL)                                                         \
            return refuse(w, "fmi3Set" #T, "valueReferences or values is NULL with "        \
                          "nValueReferences = %zu", nvr);                                    \
        fmi3Status chk = check_vrs(w, "fmi3Set" #T, vr, nvr, v, L, #T, 1);                  \
        if (chk != fmi3OK) return chk;                                                       \
        return forwarded(w, p_fmi3Set##T(w->inner, vr, nvr, v, n));                          \
    }
GETSET(Float64, 'R')
GETSET(Int32, 'I')
GETSET(Int64, 'L') /* no variable has this type: every reference is refused */
GETSET(UInt64, 'U')
GETSET(Boolean, 'B')
GETSET(String, 'S')

/* --- FMU state ------------------------------------------------------------------------- */
/* An FMU state as the host sees it: pythonfmu3's state plus the wrapper's own. */
typedef struct {
    fmi3FMUState inner;
    int state, stop_defined;
    double time, t_stop;
} StateBox;

static void free_box(Wrapper *w, StateBox *b) {
    live_remove(&live_states, b);
    if (b->inner != NULL) p_fmi3FreeFMUState(w->inner, &b->inner);
    free(b);
}

static fmi3Status check_box(Wrapper *w, const char *fn, fmi3FMUState s) {
    if (s == NULL) return refuse(w, fn, "FMUState is NULL");
    if (!live_has(&live_states, s))
        return refuse(w, fn, "FMUState %p is not a live state of this FMU (freed already, or "
                      "from another FMU)", s);
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    static const char fn[] = "fmi3GetFMUState";
    GUARD(fn, IN_ANY)
    if (FMUState == NULL) return refuse(w, fn, "FMUState is NULL");
    StateBox *b = calloc(1, sizeof *b);
    if (b == NULL) return refuse(w, fn, "out of memory");
    fmi3Status s = forwarded(w, p_fmi3GetFMUState(w->inner, &b->inner));
    if (s > fmi3Warning) {
        free(b);
        return s;
    }
    b->state = w->state, b->stop_defined = w->stop_defined;
    b->time = w->time, b->t_stop = w->t_stop;
    /* FMI: a non-NULL *FMUState is a previous state to overwrite. */
    if (live_has(&live_states, *FMUState)) free_box(w, (StateBox *)*FMUState);
    live_add(&live_states, b);
    *FMUState = b;
    return s;
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    GUARD("fmi3SetFMUState", IN_ANY)
    fmi3Status chk = check_box(w, "fmi3SetFMUState", FMUState);
    if (chk != fmi3OK) return chk;
    StateBox *b = (StateBox *)FMUState;
    fmi3Status s = forwarded(w, p_fmi3SetFMUState(w->inner, b->inner));
    if (s > fmi3Warning) {
        w->state = S3_ERROR;
        return s;
    }
    w->state = b->state, w->stop_defined = b->stop_defined;
    w->time = b->time, w->t_stop = b->t_stop;
    return s;
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    GUARD("fmi3FreeFMUState", IN_ANY)
    if (FMUState == NULL) return refuse(w, "fmi3FreeFMUState", "FMUState is NULL");
    if (*FMUState == NULL) return fmi3OK; /* FMI: nothing to free */
    fmi3Status chk = check_box(w, "fmi3FreeFMUState", *FMUState);
    if (chk != fmi3OK) return chk;
    free_box(w, (StateBox *)*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                             size_t *size) {
    static const char fn[] = "fmi3SerializedFMUStateSize";
    GUARD(fn, IN_ANY)
    fmi3Status chk = check_box(w, fn, FMUState);
    if (chk != fmi3OK) return chk;
    if (size == NULL) return refuse(w, fn, "size is NULL");
    size_t n = 0;
    fmi3Status s = forwarded(w, p_fmi3SerializedFMUStateSize(
                                    w->inner, ((StateBox *)FMUState)->inner, &n));
    if (s <= fmi3Warning) *size = sizeof(StateHeader) + n;
    return s;
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                        fmi3Byte bytes[], size_t size) {
    static const char fn[] = "fmi3SerializeFMUState";
    GUARD(fn, IN_ANY)
    fmi3Status chk = check_box(w, fn, FMUState);
    if (chk != fmi3OK) return chk;
    if (bytes == NULL) return refuse(w, fn, "serializedState is NULL");
    StateBox *b = (StateBox *)FMUState;
    size_t n = 0;
    fmi3Status s = forwarded(w, p_fmi3SerializedFMUStateSize(w->inner, b->inner, &n));
    if (s > fmi3Warning) return s;
    if (size != sizeof(StateHeader) + n)
        return refuse(w, fn, "size = %zu bytes, but this state needs %zu (from "
                      "fmi3SerializedFMUStateSize)", size, sizeof(StateHeader) + n);
    s = forwarded(w, p_fmi3SerializeFMUState(w->inner, b->inner,
                                             bytes + sizeof(StateHeader), n));
    if (s > fmi3Warning) return s;
    StateHeader hd;
    memset(&hd, 0, sizeof hd);
    memcpy(hd.magic, STATE_MAGIC, 8);
    hd.format = STATE_FORMAT;
    hd.header_size = sizeof hd;
    snprintf(hd.guid, sizeof hd.guid, "%s", w->token);
    hd.state = (uint32_t)b->state;
    hd.stop_defined = (uint32_t)b->stop_defined;
    hd.t_stop = b->t_stop;
    hd.time = b->time;
    hd.payload_size = n;
    hd.checksum = state_checksum(&hd, bytes + sizeof hd, n);
    memcpy(bytes, &hd, sizeof hd);
    return s;
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[],
                                          size_t size, fmi3FMUState *FMUState) {
    static const char fn[] = "fmi3DeserializeFMUState";
    GUARD(fn, IN_ANY)
    if (FMUState == NULL) return refuse(w, fn, "FMUState is NULL");
    if (bytes == NULL && size > 0) return refuse(w, fn, "serializedState is NULL");
    StateHeader hd;
    char why[1024];
    char guid[sizeof hd.guid];
    snprintf(guid, sizeof guid, "%s", w->token); /* as written: truncated to the field */
    if (!state_header_ok(bytes, size, guid, &hd, why, sizeof why))
        return refuse(w, fn, "%s", why);
    if (hd.state >= S3_FATAL)
        return refuse(w, fn, "the state records FMU state %u, which is not restorable",
                      hd.state);
    StateBox *b = calloc(1, sizeof *b);
    if (b == NULL) return refuse(w, fn, "out of memory");
    fmi3Status s = forwarded(w, p_fmi3DeserializeFMUState(w->inner, bytes + sizeof hd,
                                                          size - sizeof hd, &b->inner));
    if (s > fmi3Warning) {
        free(b);
        return s;
    }
    b->state = (int)hd.state, b->stop_defined = (int)hd.stop_defined;
    b->time = hd.time, b->t_stop = hd.t_stop;
    live_add(&live_states, b);
    *FMUState = b;
    return s;
}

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
