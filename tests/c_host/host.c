/*
 * A minimal FMI 2.0 co-simulation host for tests/test_c_host.py (no Python involved).
 *
 * usage: host <binary.so> <resource-uri> <guid> COMMAND...
 *   set <vr> <value>     fmi2SetReal        (prints "status setReal <code>")
 *   setstr <vr> <text>   fmi2SetString
 *   init <t0>            setupExperiment, enter/exitInitializationMode
 *   step <n> <h>         n x fmi2DoStep of size h (stops at the first non-OK status)
 *   get <vr>...          fmi2GetReal        (prints "value <vr> <%.17g>")
 *   save / restore       fmi2GetFMUstate / fmi2SetFMUstate
 *   stepat <t> <h>       one fmi2DoStep from t (any value, e.g. nan)
 *   setint <vr> <value>  fmi2SetInteger
 *   logging <0|1>        fmi2SetDebugLogging(loggingOn) without categories
 *   serialize            fmi2SerializedFMUstateSize + fmi2SerializeFMUstate of the saved state
 *   deserialize <how>    fmi2DeSerializeFMUstate of the serialized bytes: as they are
 *                        ("good"), "garbage" (random bytes), "flip" (one bit flipped),
 *                        "short" (truncated); a good one becomes the saved state
 *   end                  fmi2Terminate, then fmi2FreeInstance
 *   new                  fmi2FreeInstance, then a fresh fmi2Instantiate (t = 0)
 *   newquiet             the same with loggingOn = fmi2False
 * The logger prints "log <status> <category> <message>" on one line per message.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef void (*logger_t)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    logger_t logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
    (void)env;
    (void)name;
    char buf[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(buf, sizeof buf, message, ap);
    va_end(ap);
    for (char *p = buf; *p; ++p)
        if (*p == '\n') *p = ' ';
    printf("log %d %s %s\n", status, category ? category : "", buf);
    fflush(stdout);
}

static void *sym(void *lib, const char *name) {
    void *p = dlsym(lib, name);
    if (p == NULL) {
        printf("missing %s\n", name);
        exit(3);
    }
    return p;
}

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: host <binary.so> <resource-uri> <guid> COMMAND...\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        return 4;
    }
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const fmi2CallbackFunctions *, int, int) =
        sym(lib, "fmi2Instantiate");
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double) =
        sym(lib, "fmi2SetupExperiment");
    fmi2Status (*enter)(fmi2Component) = sym(lib, "fmi2EnterInitializationMode");
    fmi2Status (*exitinit)(fmi2Component) = sym(lib, "fmi2ExitInitializationMode");
    fmi2Status (*setreal)(fmi2Component, const fmi2ValueReference *, size_t, const double *) =
        sym(lib, "fmi2SetReal");
    fmi2Status (*setstring)(fmi2Component, const fmi2ValueReference *, size_t,
                            const char *const *) = sym(lib, "fmi2SetString");
    fmi2Status (*getreal)(fmi2Component, const fmi2ValueReference *, size_t, double *) =
        sym(lib, "fmi2GetReal");
    fmi2Status (*dostep)(fmi2Component, double, double, int) = sym(lib, "fmi2DoStep");
    fmi2Status (*getstate)(fmi2Component, fmi2FMUstate *) = sym(lib, "fmi2GetFMUstate");
    fmi2Status (*setstate)(fmi2Component, fmi2FMUstate) = sym(lib, "fmi2SetFMUstate");
    fmi2Status (*terminate)(fmi2Component) = sym(lib, "fmi2Terminate");
    fmi2Status (*setint)(fmi2Component, const fmi2ValueReference *, size_t, const int *) =
        sym(lib, "fmi2SetInteger");
    fmi2Status (*debuglogging)(fmi2Component, int, size_t, const char *const *) =
        sym(lib, "fmi2SetDebugLogging");
    fmi2Status (*sersize)(fmi2Component, fmi2FMUstate, size_t *) =
        sym(lib, "fmi2SerializedFMUstateSize");
    fmi2Status (*serialize)(fmi2Component, fmi2FMUstate, char *, size_t) =
        sym(lib, "fmi2SerializeFMUstate");
    fmi2Status (*deserialize)(fmi2Component, const char *, size_t, fmi2FMUstate *) =
        sym(lib, "fmi2DeSerializeFMUstate");
    char *blob = NULL;
    size_t blob_size = 0;
    unsigned seed = 12345;
    void (*freeinst)(fmi2Component) = sym(lib, "fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", 1, argv[3], argv[2], &cb, 0, 1);
    printf("instantiate %s\n", c ? "ok" : "null");
    fflush(stdout);
    if (c == NULL) return 5;

    double t = 0.0;
    fmi2FMUstate state = NULL;
    double saved_t = 0.0;
    for (int i = 4; i < argc; ++i) {
        const char *cmd = argv[i];
        fmi2Status s = 0;
        if (strcmp(cmd, "set") == 0 && i + 2 < argc) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            double v = strtod(argv[++i], NULL);
            s = setreal(c, &vr, 1, &v);
            printf("status setReal %d\n", s);
        } else if (strcmp(cmd, "setstr") == 0 && i + 2 < argc) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            const char *v = argv[++i];
            s = setstring(c, &vr, 1, &v);
            printf("status setString %d\n", s);
        } else if (strcmp(cmd, "init") == 0 && i + 1 < argc) {
            t = strtod(argv[++i], NULL);
            s = setup(c, 0, 0.0, t, 0, 0.0);
            printf("status setupExperiment %d\n", s);
            s = enter(c);
            printf("status enterInitializationMode %d\n", s);
            s = exitinit(c);
            printf("status exitInitializationMode %d\n", s);
        } else if (strcmp(cmd, "step") == 0 && i + 2 < argc) {
            int n = atoi(argv[++i]);
            double h = strtod(argv[++i], NULL);
            int k = 0;
            for (; k < n; ++k) {
                s = dostep(c, t, h, 1);
                if (s != 0) break;
                t += h;
            }
            printf("status doStep %d after %d steps t %.17g\n", s, k, t);
        } else if (strcmp(cmd, "get") == 0) {
            while (i + 1 < argc && argv[i + 1][0] >= '0' && argv[i + 1][0] <= '9') {
                fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
                double v = 0.0;
                s = getreal(c, &vr, 1, &v);
                printf("value %u %.17g status %d\n", vr, v, s);
            }
        } else if (strcmp(cmd, "save") == 0) {
            s = getstate(c, &state);
            saved_t = t;
            printf("status getFMUstate %d\n", s);
        } else if (strcmp(cmd, "restore") == 0) {
            s = setstate(c, state);
            t = saved_t;
            printf("status setFMUstate %d\n", s);
        } else if (strcmp(cmd, "stepat") == 0 && i + 2 < argc) {
            double t1 = strtod(argv[++i], NULL);
            double h = strtod(argv[++i], NULL);
            s = dostep(c, t1, h, 1);
            if (s == 0) t = t1 + h;
            printf("status doStep %d\n", s);
        } else if (strcmp(cmd, "setint") == 0 && i + 2 < argc) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[++i]);
            int v = atoi(argv[++i]);
            s = setint(c, &vr, 1, &v);
            printf("status setInteger %d\n", s);
        } else if (strcmp(cmd, "logging") == 0 && i + 1 < argc) {
            s = debuglogging(c, atoi(argv[++i]), 0, NULL);
            printf("status setDebugLogging %d\n", s);
        } else if (strcmp(cmd, "serialize") == 0) {
            s = sersize(c, state, &blob_size);
            printf("status serializedFMUstateSize %d\n", s);
            free(blob);
            blob = malloc(blob_size ? blob_size : 1);
            s = serialize(c, state, blob, blob_size);
            printf("status serializeFMUstate %d\n", s);
        } else if (strcmp(cmd, "deserialize") == 0 && i + 1 < argc) {
            const char *how = argv[++i];
            size_t n = blob_size;
            char *bytes = malloc(n + 1);
            if (blob != NULL) memcpy(bytes, blob, n);
            if (strcmp(how, "garbage") == 0) {
                n = 200 + rand_r(&seed) % 2000;
                bytes = realloc(bytes, n);
                for (size_t k = 0; k < n; ++k) bytes[k] = (char)rand_r(&seed);
            } else if (strcmp(how, "flip") == 0 && n > 0) {
                bytes[n / 2] ^= 0x10;
            } else if (strcmp(how, "short") == 0) {
                n /= 2;
            }
            fmi2FMUstate got = NULL;
            s = deserialize(c, bytes, n, &got);
            printf("status deSerializeFMUstate %d\n", s);
            if (s == 0) state = got;
            free(bytes);
        } else if (strcmp(cmd, "new") == 0 || strcmp(cmd, "newquiet") == 0) {
            freeinst(c);
            c = instantiate("host", 1, argv[3], argv[2], &cb, 0, strcmp(cmd, "new") == 0);
            printf("instantiate %s\n", c ? "ok" : "null");
            t = 0.0;
            if (c == NULL) return 5;
        } else if (strcmp(cmd, "end") == 0) {
            s = terminate(c);
            printf("status terminate %d\n", s);
            freeinst(c);
            printf("freed\n");
            c = NULL;
            break;
        } else {
            printf("bad command %s\n", cmd);
            return 2;
        }
        fflush(stdout);
    }
    if (c != NULL) freeinst(c);
    printf("done\n");
    return 0;
}
