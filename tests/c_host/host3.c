/*
 * A minimal FMI 3.0 co-simulation host for tests/test_fmi3.py (no Python involved).
 * Compiled against fmpy's copy of the FMI 3.0 headers (an independent copy from the one
 * the FMU's wrapper is built with).
 *
 * usage: host3 <binary.so> <resource-path> <instantiation-token> COMMAND...
 *   set <vr> <value>     fmi3SetFloat64     (prints "status setFloat64 <code>")
 *   setstr <vr> <text>   fmi3SetString
 *   init <t0>            fmi3EnterInitializationMode(startTime = t0), ExitInitializationMode
 *   step <n> <h>         n x fmi3DoStep of size h (stops at the first non-OK status); the
 *                        output flags are set to true before each call and printed after
 *   get <vr>...          fmi3GetFloat64     (prints "value <vr> <%.17g> status <code>")
 *   save / restore       fmi3GetFMUState / fmi3SetFMUState
 *   roundtrip            serialise the saved state, free it, deserialise it as the saved one
 *   garbage              deserialise 5 bytes that are no FMU state, then set that state
 *   debuglog <category>  fmi3SetDebugLogging(on, that one category)
 *   unsupported          Float32 get, Binary get, Clock get, UpdateDiscreteStates,
 *                        GetDirectionalDerivative, EnterConfigurationMode (statuses printed)
 *   stepat <t> <h>       one fmi3DoStep(t, h) as given (NaN, inf, negative: "nan", "-1")
 *   setint <vr> <value>  fmi3SetInt32 (the wrong type for a Float64)
 *   nullset              fmi3SetFloat64 with NULL arrays and nValueReferences = 1
 *   bad <how>            deserialise the saved state's bytes spoilt: "truncated" (last
 *                        byte missing), "flipped" (one payload bit), "foreign" (another
 *                        FMU's token in the header, checksum recomputed by nobody)
 *   quiet                fmi3FreeInstance, then fmi3InstantiateCoSimulation with loggingOn
 *                        = false (t = 0)
 *   reset                fmi3Reset (t = 0)
 *   end                  fmi3Terminate, then fmi3FreeInstance
 *   new                  fmi3FreeInstance, then a fresh fmi3InstantiateCoSimulation (t = 0)
 * The logger prints "log <status> <category> <message>" on one line per message.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    char buf[8192];
    snprintf(buf, sizeof buf, "%s", message ? message : "");
    for (char *p = buf; *p; ++p)
        if (*p == '\n') *p = ' ';
    printf("log %d %s %s\n", (int)status, category ? category : "", buf);
    fflush(stdout);
}

static void *lib;
static void *sym(const char *name) {
    void *p = dlsym(lib, name);
    if (p == NULL) {
        printf("missing %s\n", name);
        exit(3);
    }
    return p;
}
#define LOAD(name) name##TYPE *name = (name##TYPE *)sym(#name)

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: host3 <binary.so> <resource-path> <token> COMMAND...\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        return 4;
    }
    LOAD(fmi3GetVersion);
    LOAD(fmi3InstantiateCoSimulation);
    LOAD(fmi3EnterInitializationMode);
    LOAD(fmi3ExitInitializationMode);
    LOAD(fmi3SetFloat64);
    LOAD(fmi3SetString);
    LOAD(fmi3SetInt32);
    LOAD(fmi3GetFloat64);
    LOAD(fmi3GetFloat32);
    LOAD(fmi3GetBinary);
    LOAD(fmi3GetClock);
    LOAD(fmi3UpdateDiscreteStates);
    LOAD(fmi3GetDirectionalDerivative);
    LOAD(fmi3EnterConfigurationMode);
    LOAD(fmi3DoStep);
    LOAD(fmi3GetFMUState);
    LOAD(fmi3SetFMUState);
    LOAD(fmi3FreeFMUState);
    LOAD(fmi3SerializedFMUStateSize);
    LOAD(fmi3SerializeFMUState);
    LOAD(fmi3DeserializeFMUState);
    LOAD(fmi3SetDebugLogging);
    LOAD(fmi3Reset);
    LOAD(fmi3Terminate);
    LOAD(fmi3FreeInstance);
    printf("version %s\n", fmi3GetVersion());

#define INSTANTIATE()                                                                        \
    fmi3InstantiateCoSimulation("host3", argv[3], argv[2], fmi3False, fmi3True, fmi3False,   \
                                fmi3False, NULL, 0, NULL, logger, NULL)
    fmi3Instance c = INSTANTIATE();
    printf("instantiate %s\n", c ? "ok" : "null");
    fflush(stdout);
    if (c == NULL) return 5;

    double t = 0.0, saved_t = 0.0;
    fmi3FMUState state = NULL;
    for (int i = 4; i < argc; ++i) {
        const char *cmd = argv[i];
        fmi3Status s = fmi3OK;
        if (strcmp(cmd, "set") == 0 && i + 2 < argc) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[++i], NULL, 10);
            double v = strtod(argv[++i], NULL);
            s = fmi3SetFloat64(c, &vr, 1, &v, 1);
            printf("status setFloat64 %d\n", (int)s);
        } else if (strcmp(cmd, "setstr") == 0 && i + 2 < argc) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[++i], NULL, 10);
            fmi3String v = argv[++i];
            s = fmi3SetString(c, &vr, 1, &v, 1);
            printf("status setString %d\n", (int)s);
        } else if (strcmp(cmd, "init") == 0 && i + 1 < argc) {
            t = strtod(argv[++i], NULL);
            s = fmi3EnterInitializationMode(c, fmi3False, 0.0, t, fmi3False, 0.0);
            printf("status enterInitializationMode %d\n", (int)s);
            s = fmi3ExitInitializationMode(c);
            printf("status exitInitializationMode %d\n", (int)s);
        } else if (strcmp(cmd, "step") == 0 && i + 2 < argc) {
            int n = atoi(argv[++i]);
            double h = strtod(argv[++i], NULL);
            int k = 0;
            fmi3Boolean ev = fmi3True, term = fmi3True, early = fmi3True;
            double last = -1.0;
            for (; k < n; ++k) {
                ev = term = early = fmi3True; /* what an uninitialised host variable may hold */
                s = fmi3DoStep(c, t, h, fmi3False, &ev, &term, &early, &last);
                if (s != fmi3OK) break;
                t += h;
            }
            printf("status doStep %d after %d steps t %.17g flags %d %d %d last %.17g\n", (int)s,
                   k, t, (int)ev, (int)term, (int)early, last);
        } else if (strcmp(cmd, "get") == 0) {
            while (i + 1 < argc && argv[i + 1][0] >= '0' && argv[i + 1][0] <= '9') {
                fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[++i], NULL, 10);
                double v = 0.0;
                s = fmi3GetFloat64(c, &vr, 1, &v, 1);
                printf("value %u %.17g status %d\n", vr, v, (int)s);
            }
        } else if (strcmp(cmd, "save") == 0) {
            s = fmi3GetFMUState(c, &state);
            saved_t = t;
            printf("status getFMUState %d\n", (int)s);
        } else if (strcmp(cmd, "restore") == 0) {
            s = fmi3SetFMUState(c, state);
            t = saved_t;
            printf("status setFMUState %d\n", (int)s);
        } else if (strcmp(cmd, "roundtrip") == 0) {
            size_t size = 0;
            s = fmi3SerializedFMUStateSize(c, state, &size);
            fmi3Byte *bytes = malloc(size ? size : 1);
            fmi3Status s2 = fmi3SerializeFMUState(c, state, bytes, size);
            fmi3Status s3 = fmi3FreeFMUState(c, &state);
            printf("freed state %s\n", state == NULL ? "null" : "dangling");
            fmi3Status s4 = fmi3DeserializeFMUState(c, bytes, size, &state);
            free(bytes);
            printf("status roundtrip %d %d %d %d size %zu\n", (int)s, (int)s2, (int)s3, (int)s4,
                   size);
        } else if (strcmp(cmd, "garbage") == 0) {
            const fmi3Byte junk[5] = {'{', 'x', 0x01, 0xff, '!'};
            fmi3FMUState g = NULL;
            s = fmi3DeserializeFMUState(c, junk, sizeof junk, &g);
            fmi3Status s2 = g ? fmi3SetFMUState(c, g) : fmi3Error;
            fmi3Status s3 = fmi3FreeFMUState(c, &g);
            printf("status garbage %d %d %d\n", (int)s, (int)s2, (int)s3);
        } else if (strcmp(cmd, "debuglog") == 0 && i + 1 < argc) {
            fmi3String cat = argv[++i];
            s = fmi3SetDebugLogging(c, fmi3True, 1, &cat);
            printf("status setDebugLogging %d\n", (int)s);
        } else if (strcmp(cmd, "unsupported") == 0) {
            fmi3ValueReference vr = 0;
            float f32 = 0.0f;
            size_t sz = 0;
            fmi3Binary bin = NULL;
            fmi3Clock clk = fmi3False;
            fmi3Boolean a = 0, b = 0, d = 0, e = 0, f = 0;
            double next = 0.0, dv = 1.0, dz = 0.0;
            printf("status getFloat32 %d\n", (int)fmi3GetFloat32(c, &vr, 1, &f32, 1));
            printf("status getFloat32-empty %d\n", (int)fmi3GetFloat32(c, NULL, 0, NULL, 0));
            printf("status getBinary %d\n", (int)fmi3GetBinary(c, &vr, 1, &sz, &bin, 1));
            printf("status getClock %d\n", (int)fmi3GetClock(c, &vr, 1, &clk));
            printf("status updateDiscreteStates %d\n",
                   (int)fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &next));
            printf("status getDirectionalDerivative %d\n",
                   (int)fmi3GetDirectionalDerivative(c, &vr, 1, &vr, 1, &dv, 1, &dz, 1));
            printf("status enterConfigurationMode %d\n", (int)fmi3EnterConfigurationMode(c));
        } else if (strcmp(cmd, "stepat") == 0 && i + 2 < argc) {
            double t1 = strtod(argv[++i], NULL), h = strtod(argv[++i], NULL), last = -1.0;
            fmi3Boolean ev, term, early;
            s = fmi3DoStep(c, t1, h, fmi3False, &ev, &term, &early, &last);
            printf("status doStepAt %d\n", (int)s);
        } else if (strcmp(cmd, "setint") == 0 && i + 2 < argc) {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(argv[++i], NULL, 10);
            fmi3Int32 v = (fmi3Int32)atoi(argv[++i]);
            s = fmi3SetInt32(c, &vr, 1, &v, 1);
            printf("status setInt32 %d\n", (int)s);
        } else if (strcmp(cmd, "nullset") == 0) {
            s = fmi3SetFloat64(c, NULL, 1, NULL, 1);
            printf("status nullset %d\n", (int)s);
        } else if (strcmp(cmd, "bad") == 0 && i + 1 < argc) {
            const char *how = argv[++i];
            size_t size = 0;
            fmi3SerializedFMUStateSize(c, state, &size);
            fmi3Byte *bytes = calloc(size ? size : 1, 1);
            fmi3SerializeFMUState(c, state, bytes, size);
            if (strcmp(how, "truncated") == 0 && size > 0) size -= 1;
            if (strcmp(how, "flipped") == 0 && size > 0) bytes[size - 1] ^= 0x10;
            if (strcmp(how, "foreign") == 0 && size > 20) bytes[20] ^= 0x01; /* in the token */
            fmi3FMUState g = NULL;
            s = fmi3DeserializeFMUState(c, bytes, size, &g);
            free(bytes);
            printf("status bad %d %s\n", (int)s, g == NULL ? "null" : "state");
            if (g != NULL) fmi3FreeFMUState(c, &g);
        } else if (strcmp(cmd, "quiet") == 0) {
            if (state != NULL) fmi3FreeFMUState(c, &state);
            fmi3FreeInstance(c);
            c = fmi3InstantiateCoSimulation("host3", argv[3], argv[2], fmi3False, fmi3False,
                                            fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
            printf("instantiate %s\n", c ? "ok" : "null");
            t = 0.0;
            if (c == NULL) return 5;
        } else if (strcmp(cmd, "reset") == 0) {
            s = fmi3Reset(c);
            t = 0.0;
            printf("status reset %d\n", (int)s);
        } else if (strcmp(cmd, "new") == 0) {
            if (state != NULL) fmi3FreeFMUState(c, &state);
            fmi3FreeInstance(c);
            c = INSTANTIATE();
            printf("instantiate %s\n", c ? "ok" : "null");
            t = 0.0;
            if (c == NULL) return 5;
        } else if (strcmp(cmd, "end") == 0) {
            if (state != NULL) fmi3FreeFMUState(c, &state);
            s = fmi3Terminate(c);
            printf("status terminate %d\n", (int)s);
            fmi3FreeInstance(c);
            printf("freed\n");
            c = NULL;
            break;
        } else {
            printf("bad command %s\n", cmd);
            return 2;
        }
        fflush(stdout);
    }
    if (c != NULL) fmi3FreeInstance(c);
    printf("done\n");
    return 0;
}
