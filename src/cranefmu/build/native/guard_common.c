/*
 * cranefmu native wrappers: what the FMI 2.0 guard (fmi2_guard.c) and the FMI 3.0 wrapper
 * (fmi3_wrapper.c) share, independent of the FMI version: the registry of live pointers
 * (instances and FMU states a host passes are used only if listed), the '%'-escaping of
 * finished log texts, and the header of serialized FMU states (magic, format version, the
 * FMU's GUID or instantiation token, the wrapper's state, payload length, FNV-1a checksum),
 * verified by state_header_ok before any payload byte is decoded.
 *
 * The variable table (value reference, type, causality, variability, initial, name), the
 * GUID (FMI 3.0: instantiationToken) and the log categories: <modelIdentifier>.variables next
 * to the library, written by cranefmu.build.vartable.
 *
 * Included (not linked) by both, before their own code; needs <pthread.h>, <stdint.h>,
 * <stdio.h>, <stdlib.h>, <string.h>, <dlfcn.h> (with _GNU_SOURCE).
 */

/* Live instances and FMU states: a pointer a host passes is used only if it is listed. */
typedef struct Node { void *p; struct Node *next; } Node;
static Node *live_instances, *live_states;
static pthread_mutex_t live_lock = PTHREAD_MUTEX_INITIALIZER;

static void live_add(Node **list, void *p) {
    Node *n = malloc(sizeof *n);
    if (n == NULL) return;
    pthread_mutex_lock(&live_lock);
    n->p = p;
    n->next = *list;
    *list = n;
    pthread_mutex_unlock(&live_lock);
}

static int live_has(Node **list, const void *p) {
    if (p == NULL) return 0;
    pthread_mutex_lock(&live_lock);
    Node *n = *list;
    while (n != NULL && n->p != p) n = n->next;
    pthread_mutex_unlock(&live_lock);
    return n != NULL;
}

static void live_remove(Node **list, const void *p) {
    pthread_mutex_lock(&live_lock);
    for (Node **q = list; *q != NULL; q = &(*q)->next)
        if ((*q)->p == p) {
            Node *n = *q;
            *q = n->next;
            free(n);
            break;
        }
    pthread_mutex_unlock(&live_lock);
}

/* Parked instances: fmi2FreeInstance / fmi3FreeInstance reset the library's instance (a
 * fresh Python object, as fmi2Reset / fmi3Reset) and keep it for the next instantiation with
 * the same resource location. pythonfmu's fmi2Instantiate leaks about 5 kB per call,
 * pythonfmu3's fmi3InstantiateCoSimulation about 3 kB over the first few hundred calls, and
 * both cost far more time than a reset (measured: RSS and time per instantiate/free cycle,
 * scripts/soak.py --mode leak [--fmi 3]). The entries are the wrappers' own instance structs
 * (void *: each wrapper has its own). */
#define POOL_MAX 4
static void *pool[POOL_MAX];
static char *pool_keys[POOL_MAX];
static pthread_mutex_t pool_lock = PTHREAD_MUTEX_INITIALIZER;

/* A parked instance parked under key (the resource location), or NULL. */
static void *pool_take(const char *key) {
    void *w = NULL;
    if (key == NULL) return NULL;
    pthread_mutex_lock(&pool_lock);
    for (int i = 0; i < POOL_MAX && w == NULL; ++i)
        if (pool[i] != NULL && pool_keys[i] != NULL && strcmp(pool_keys[i], key) == 0) {
            w = pool[i];
            pool[i] = NULL;
            free(pool_keys[i]);
            pool_keys[i] = NULL;
        }
    pthread_mutex_unlock(&pool_lock);
    return w;
}

/* Parks w under key after reset(w) succeeded (nonzero); 0 if the pool is full, the reset
 * failed or there is no key: the caller frees w then. */
static int pool_put(void *w, const char *key, int (*reset)(void *)) {
    if (key == NULL) return 0;
    char *k = strdup(key);
    if (k == NULL) return 0;
    int slot = -1;
    pthread_mutex_lock(&pool_lock);
    for (int i = 0; i < POOL_MAX && slot < 0; ++i)
        if (pool[i] == NULL) slot = i, pool[i] = w; /* reserved; pool_take skips a NULL key */
    pthread_mutex_unlock(&pool_lock);
    if (slot < 0 || !reset(w)) {
        if (slot >= 0) {
            pthread_mutex_lock(&pool_lock);
            pool[slot] = NULL;
            pthread_mutex_unlock(&pool_lock);
        }
        free(k);
        return 0;
    }
    pthread_mutex_lock(&pool_lock);
    pool_keys[slot] = k;
    pthread_mutex_unlock(&pool_lock);
    return 1;
}

/* The text with '%' doubled (malloc'd, NULL without memory): hosts get finished text as
 * the format with no arguments, which printf-style hosts print right and hosts that cannot
 * read variable arguments (ctypes callbacks such as fmpy's) still get whole. */
static char *escape_percent(const char *text) {
    size_t n = 0;
    for (const char *p = text; *p; ++p) n += (*p == '%') ? 2 : 1;
    char *escaped = malloc(n + 1);
    if (escaped == NULL) return NULL;
    char *q = escaped;
    for (const char *p = text; *p; ++p) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    return escaped;
}

/* pythonfmu's and pythonfmu3's own report of a Python exception that reached their C layer
 * ("Fatal py exception encountered: [<method>] <C-API call>\n<repr of the exception, or
 * 'unknown error'>"), logged after whatever the model logged about the failure: the part
 * after the first line, or NULL for any other message. The model's refusals have said why
 * already (one message per failure: the wrappers drop the report then); otherwise the report
 * is the only word on an unexpected exception (a bug) and the wrappers pass it on as
 * "<function>: the model failed (internal error): <what>" (or, in a failed reset, as part of
 * the fatal message). */
static const char *py_exception_what(const char *text) {
    static const char report[] = "Fatal py exception encountered";
    if (text == NULL || strncmp(text, report, sizeof report - 1) != 0) return NULL;
    const char *nl = strchr(text, '\n');
    const char *what = nl ? nl + 1 : text;
    /* pythonfmu's words when the exception carried no value (seen with Cython-compiled
     * runtimes in a failed reset): library text, not a reason the host can act on. */
    if (strcmp(what, "unknown error") == 0) return "the model raised no details";
    return what;
}

/* What a wrapper passes on for the inner library's message text (fn: the FMI function being
 * called, model_errors: error messages sent during the call so far, held: where a failed
 * reset keeps the report for its fatal message, or NULL): text itself, the reworded report in
 * buf, or NULL to drop it. */
static const char *inner_text(const char *text, const char *fn, int model_errors, char *held,
                              size_t heldsize, char *buf, size_t bufsize) {
    const char *what = py_exception_what(text);
    if (what == NULL) return text;
    if (model_errors > 0) return NULL;
    if (held != NULL) {
        snprintf(held, heldsize, "%s", what);
        return NULL;
    }
    snprintf(buf, bufsize, "%s: the model failed (internal error): %s", fn ? fn : "?", what);
    return buf;
}

/* The message of every call but free on a fatal instance (prefix "fmi2" or "fmi3"). */
static void fatal_refusal(char *buf, size_t size, const char *fn, const char *prefix) {
    snprintf(buf, size, "%s: not allowed after %sFatal; the instance is unusable, only "
             "%sFreeInstance may be called", fn, prefix, prefix);
}

/* The names of the states in the bit mask allowed, comma-separated, into buf. */
static void state_list(char *buf, size_t size, unsigned allowed, const char *const names[],
                       int count) {
    buf[0] = '\0';
    for (int s = 0; s < count; ++s)
        if (allowed & (1u << s)) {
            size_t n = strlen(buf);
            snprintf(buf + n, size - n, "%s%s", n ? ", " : "", names[s]);
        }
}

/* Serialized state: header (little-endian, as the Linux targets) then pythonfmu's payload. */
#define STATE_MAGIC "CRANEFMU"
#define STATE_FORMAT 1u
typedef struct {
    char magic[8];
    uint32_t format, header_size;
    char guid[64];
    uint32_t state, stop_defined;
    double t_start, t_stop, time;
    uint64_t payload_size;
    uint64_t checksum; /* FNV-1a 64 of the header (this field zero) and the payload */
} StateHeader;

static uint64_t fnv1a(uint64_t h, const void *data, size_t n) {
    const unsigned char *p = data;
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
    return h;
}

static uint64_t state_checksum(const StateHeader *hd, const void *payload, size_t n) {
    StateHeader copy = *hd;
    copy.checksum = 0;
    return fnv1a(fnv1a(14695981039346656037ull, &copy, sizeof copy), payload, n);
}

/* Whether bytes[0, size) is a serialized state of the FMU with this GUID; the header in *hd.
 * Otherwise 0 with the reason in why (a sentence without the function name). */
static int state_header_ok(const void *bytes, size_t size, const char *guid, StateHeader *hd,
                           char *why, size_t whysize) {
    if (size < sizeof *hd) {
        snprintf(why, whysize, "%zu bytes are not a cranefmu FMU state (at least %zu: header "
                 "and payload); truncated?", size, sizeof *hd);
        return 0;
    }
    memcpy(hd, bytes, sizeof *hd);
    if (memcmp(hd->magic, STATE_MAGIC, 8) != 0) {
        snprintf(why, whysize, "the bytes are not a serialized cranefmu FMU state (no '%s' "
                 "magic at the start)", STATE_MAGIC);
        return 0;
    }
    if (hd->format != STATE_FORMAT || hd->header_size != sizeof *hd) {
        snprintf(why, whysize, "state format version %u (header %u bytes); this FMU reads "
                 "version %u (%zu bytes): the state comes from another version of cranefmu",
                 hd->format, hd->header_size, STATE_FORMAT, sizeof *hd);
        return 0;
    }
    hd->guid[sizeof hd->guid - 1] = '\0';
    if (strcmp(hd->guid, guid) != 0) {
        snprintf(why, whysize, "the state belongs to the FMU with GUID '%s', this FMU's GUID "
                 "is '%s': a state from another FMU or another build of this one", hd->guid,
                 guid);
        return 0;
    }
    if (hd->payload_size != size - sizeof *hd) {
        snprintf(why, whysize, "%zu bytes, but the header announces %llu: truncated or "
                 "padded state", size, (unsigned long long)(hd->payload_size + sizeof *hd));
        return 0;
    }
    if (hd->checksum != state_checksum(hd, (const char *)bytes + sizeof *hd, size - sizeof *hd)) {
        snprintf(why, whysize, "checksum mismatch: the serialized state is corrupted");
        return 0;
    }
    return 1;
}

enum { C_PARAMETER, C_CALCULATED_PARAMETER, C_INPUT, C_OUTPUT, C_LOCAL, C_INDEPENDENT,
       C_STRUCTURAL_PARAMETER /* FMI 3.0 only */ };
enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS };
enum { I_NONE, I_EXACT, I_APPROX, I_CALCULATED };
static const char *const causality_names[] = {"parameter", "calculatedParameter", "input",
                                              "output", "local", "independent",
                                              "structuralParameter"};
static const char *const variability_names[] = {"constant", "fixed", "tunable", "discrete",
                                                "continuous"};

typedef struct {
    unsigned vr;
    char type; /* 'R', 'I', 'B', 'S' */
    unsigned char causality, variability, initial;
    char *name;
} Var;

typedef struct {
    int loaded;
    char guid[128];
    Var *vars; /* sorted by value reference */
    size_t n;
    char **cats;
    size_t ncats;
    char error[1024];
} Table;

static Table table;
static pthread_mutex_t table_lock = PTHREAD_MUTEX_INITIALIZER;

static int lookup_index(const char *const *names, int n, const char *s) {
    for (int i = 0; i < n; ++i)
        if (strcmp(names[i], s) == 0) return i;
    return -1;
}

static int cmp_var(const void *a, const void *b) {
    unsigned x = ((const Var *)a)->vr, y = ((const Var *)b)->vr;
    return x < y ? -1 : x > y;
}

/* Reads <this library without .so>.variables once per process (under table_lock). */
static int load_table(void) {
    if (table.loaded) return 1;
    Dl_info info;
    if (dladdr((void *)&load_table, &info) == 0 || info.dli_fname == NULL) {
        snprintf(table.error, sizeof table.error, "cannot locate the wrapper library");
        return 0;
    }
    /* Pinned: a host that dlcloses and dlopens the FMU per instance (fmpy's FMU2Slave
     * does) keeps the table, the registries and the pool of parked instances (their
     * memory would otherwise leak with every reload; pythonfmu's binary stays loaded
     * anyway, its interpreter thread holds it). */
    (void)dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    char path[4096];
    size_t len = strlen(info.dli_fname);
    if (len > 3 && strcmp(info.dli_fname + len - 3, ".so") == 0) len -= 3;
    snprintf(path, sizeof path, "%.*s.variables", (int)len, info.dli_fname);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(table.error, sizeof table.error, "cannot read the variable table %s", path);
        return 0;
    }
    char line[4096];
    size_t cap = 0;
    int ok = fgets(line, sizeof line, f) != NULL && strncmp(line, "cranefmu-variables 1", 20) == 0;
    while (ok && fgets(line, sizeof line, f) != NULL) {
        char a[64], b[64], c[64], d[64], name[2048];
        unsigned vr;
        if (sscanf(line, "guid %127s", table.guid) == 1) continue;
        if (sscanf(line, "category %2047s", name) == 1) {
            char **cats = realloc(table.cats, (table.ncats + 1) * sizeof *cats);
            if (cats == NULL) { ok = 0; break; }
            table.cats = cats;
            table.cats[table.ncats++] = strdup(name);
            continue;
        }
        if (sscanf(line, "var %u %63s %63s %63s %63s %2047s", &vr, a, b, c, d, name) != 6) {
            ok = 0;
            break;
        }
        int ca = lookup_index(causality_names, 7, b), va = lookup_index(variability_names, 5, c);
        const char *const initials[] = {"-", "exact", "approx", "calculated"};
        int in = lookup_index(initials, 4, d);
        if (strchr("RIBS", a[0]) == NULL || ca < 0 || va < 0 || in < 0) { ok = 0; break; }
        if (table.n == cap) {
            cap = cap ? 2 * cap : 64;
            Var *v = realloc(table.vars, cap * sizeof *v);
            if (v == NULL) { ok = 0; break; }
            table.vars = v;
        }
        table.vars[table.n++] = (Var){vr, a[0], (unsigned char)ca, (unsigned char)va,
                                      (unsigned char)in, strdup(name)};
    }
    fclose(f);
    if (!ok || table.guid[0] == '\0') {
        snprintf(table.error, sizeof table.error, "the variable table %s is malformed", path);
        return 0;
    }
    qsort(table.vars, table.n, sizeof *table.vars, cmp_var);
    table.loaded = 1;
    return 1;
}

static const Var *find_var(unsigned vr) {
    size_t lo = 0, hi = table.n;
    while (lo < hi) {
        size_t mid = (lo + hi) / 2;
        if (table.vars[mid].vr == vr) return &table.vars[mid];
        if (table.vars[mid].vr < vr) lo = mid + 1; else hi = mid;
    }
    return NULL;
}


static int is_finite(double x) { return (x - x) == 0.0; }
static double dabs(double x) { return x < 0 ? -x : x; }

/* Whether a doStep from t by h may run for an FMU at time `time` (with a stop time if
 * stop_defined, named by the function that set it); otherwise 0 with the reason in why. */
static int step_ok(double t, double h, double time, int stop_defined, double t_stop,
                   const char *stop_from, char *why, size_t whysize) {
    if (!is_finite(t) || t < 0) {
        snprintf(why, whysize, "currentCommunicationPoint = %.17g s must be finite and >= 0", t);
        return 0;
    }
    if (!is_finite(h) || !(h > 0)) {
        snprintf(why, whysize, "communicationStepSize = %.17g s: the communication step size "
                 "must be finite and > 0", h);
        return 0;
    }
    /* The master's t = t0 + k h and the FMU's sum of steps differ by rounding only. */
    double tol = 1e-9 * (dabs(time) > 1.0 ? dabs(time) : 1.0) + 1e-6 * h;
    if (dabs(t - time) > tol) {
        snprintf(why, whysize, "currentCommunicationPoint = %.17g s, but the FMU is at t = "
                 "%.17g s (the last step ended there); restore an FMU state to go back",
                 t, time);
        return 0;
    }
    if (stop_defined && t + h > t_stop + tol) {
        snprintf(why, whysize, "the step from t = %.17g s by %.17g s ends after stopTime = "
                 "%.17g s set in %s", t, h, t_stop, stop_from);
        return 0;
    }
    return 1;
}
