/*
 * What a C host relies on besides single runs (tests/test_c_host.py): each scenario runs
 * the same simulation and prints a bit-exact hash (FNV-1a of every output double after
 * every step), which must equal the plain run's.
 *
 * usage: keep <A.so> <A-resource-uri> <A-guid> <A-out-vrs> <A-in-vr> <A-in-value>
 *             <B.so> <B-resource-uri> <B-guid> <B-out-vrs> <B-in-vr> <B-in-value> <steps> <h>
 *   out-vrs: comma-separated output value references; in-vr/in-value: one input set before
 *   every step (in-vr -1: none).
 * Prints "<scenario> <hash>" lines:
 *   plain          instantiate, initialise, steps, terminate, free
 *   free_early     a run freed without fmi2Terminate first, then plain
 *   reset          a run, fmi2Reset, the run again on the same instance
 *   thread2/4      2 and 4 instances stepped concurrently from pthreads (one line each)
 *   hopping        one instance whose every call comes from a new thread
 *   reloaded       dlclose, dlopen, plain
 *   B / B_mixed    the second FMU alone, and interleaved step by step with the first
 */
#include <dlfcn.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct { void *logger, *alloc, *free, *step, *env; } Callbacks;
typedef struct {
    void *lib;
    const char *path, *res, *guid;
    unsigned vrs[64];
    int nvr;
    int in_vr;
    double in_value;
    void *(*inst)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    void (*freei)(void *);
    int (*setup)(void *, int, double, double, int, double);
    int (*enter)(void *), (*exitm)(void *), (*term)(void *), (*reset)(void *);
    int (*step)(void *, double, double, int);
    int (*get)(void *, const unsigned *, size_t, double *);
    int (*set)(void *, const unsigned *, size_t, const double *);
} Fmu;

static int steps;
static double h;

static void logger(void *e, const char *n, int s, const char *c, const char *m, ...) {
    (void)e, (void)n, (void)c;
    if (s >= 2) printf("log %d %s\n", s, m);
}
static Callbacks cb = {logger, calloc, free, NULL, NULL};

static void *sym(Fmu *f, const char *name) {
    void *p = dlsym(f->lib, name);
    if (p == NULL) {
        printf("missing %s\n", name);
        exit(3);
    }
    return p;
}

static void load(Fmu *f) {
    f->lib = dlopen(f->path, RTLD_NOW | RTLD_LOCAL);
    if (f->lib == NULL) {
        printf("dlopen failed: %s\n", dlerror());
        exit(4);
    }
    f->inst = sym(f, "fmi2Instantiate");
    f->freei = sym(f, "fmi2FreeInstance");
    f->setup = sym(f, "fmi2SetupExperiment");
    f->enter = sym(f, "fmi2EnterInitializationMode");
    f->exitm = sym(f, "fmi2ExitInitializationMode");
    f->term = sym(f, "fmi2Terminate");
    f->reset = sym(f, "fmi2Reset");
    f->step = sym(f, "fmi2DoStep");
    f->get = sym(f, "fmi2GetReal");
    f->set = sym(f, "fmi2SetReal");
}

static void check(int s, const char *what) {
    if (s != 0) {
        printf("status %d from %s\n", s, what);
        exit(5);
    }
}

static uint64_t fnv(uint64_t x, const void *p, size_t n) {
    for (size_t i = 0; i < n; ++i) x = (x ^ ((const unsigned char *)p)[i]) * 1099511628211ull;
    return x;
}

/* One call of a run: k < 0 initialises, 0..steps-1 steps, steps terminates. */
static void call(Fmu *f, void *c, int k, uint64_t *hash) {
    if (k < 0) {
        check(f->setup(c, 0, 0, 0, 0, 0), "setupExperiment");
        check(f->enter(c), "enterInitializationMode");
        check(f->exitm(c), "exitInitializationMode");
        return;
    }
    if (k == steps) {
        check(f->term(c), "terminate");
        return;
    }
    if (f->in_vr >= 0) {
        unsigned vr = (unsigned)f->in_vr;
        check(f->set(c, &vr, 1, &f->in_value), "setReal");
    }
    check(f->step(c, k * h, h, 1), "doStep");
    double v[64];
    check(f->get(c, f->vrs, (size_t)f->nvr, v), "getReal");
    *hash = fnv(*hash, v, sizeof(double) * (size_t)f->nvr);
}

static void *instantiate(Fmu *f, const char *name) {
    void *c = f->inst(name, 1, f->guid, f->res, &cb, 0, 0);
    if (c == NULL) {
        printf("instantiate failed\n");
        exit(6);
    }
    return c;
}

static uint64_t run_on(Fmu *f, void *c) {
    uint64_t hash = 14695981039346656037ull;
    for (int k = -1; k <= steps; ++k) call(f, c, k, &hash);
    return hash;
}

static uint64_t plain(Fmu *f) {
    void *c = instantiate(f, "plain");
    uint64_t hash = run_on(f, c);
    f->freei(c);
    return hash;
}

typedef struct { Fmu *f; uint64_t hash; } Job;
static void *thread_run(void *arg) {
    Job *j = arg;
    j->hash = plain(j->f);
    return NULL;
}

typedef struct { Fmu *f; void *c; int k; uint64_t *hash; } Hop;
static void *hop(void *arg) {
    Hop *x = arg;
    call(x->f, x->c, x->k, x->hash);
    return NULL;
}

static void parse(Fmu *f, char **a) {
    f->path = a[0];
    f->res = a[1];
    f->guid = a[2];
    f->nvr = 0;
    for (char *s = strtok(a[3], ","); s && f->nvr < 64; s = strtok(NULL, ","))
        f->vrs[f->nvr++] = (unsigned)atoi(s);
    f->in_vr = atoi(a[4]);
    f->in_value = strtod(a[5], NULL);
}

int main(int argc, char **argv) {
    if (argc != 15) {
        fprintf(stderr, "usage: see keep.c\n");
        return 2;
    }
    Fmu a, b;
    parse(&a, argv + 1);
    parse(&b, argv + 7);
    steps = atoi(argv[13]);
    h = strtod(argv[14], NULL);
    load(&a);
    printf("plain %016llx\n", (unsigned long long)plain(&a));

    void *c = instantiate(&a, "early");
    uint64_t ignored = 0;
    for (int k = -1; k < steps / 2; ++k) call(&a, c, k, &ignored);
    a.freei(c); /* no fmi2Terminate */
    printf("free_early %016llx\n", (unsigned long long)plain(&a));

    c = instantiate(&a, "reset");
    (void)run_on(&a, c);
    check(a.reset(c), "reset");
    printf("reset %016llx\n", (unsigned long long)run_on(&a, c));
    a.freei(c);

    for (int n = 2; n <= 4; n += 2) {
        pthread_t t[4];
        Job j[4];
        for (int i = 0; i < n; ++i) {
            j[i].f = &a;
            pthread_create(&t[i], NULL, thread_run, &j[i]);
        }
        for (int i = 0; i < n; ++i) {
            pthread_join(t[i], NULL);
            printf("thread%d %016llx\n", n, (unsigned long long)j[i].hash);
        }
    }

    c = instantiate(&a, "hopping");
    uint64_t hash = 14695981039346656037ull;
    for (int k = -1; k <= steps; ++k) {
        pthread_t t;
        Hop x = {&a, c, k, &hash};
        pthread_create(&t, NULL, hop, &x);
        pthread_join(t, NULL);
    }
    a.freei(c);
    printf("hopping %016llx\n", (unsigned long long)hash);

    dlclose(a.lib);
    load(&a);
    printf("reloaded %016llx\n", (unsigned long long)plain(&a));

    load(&b);
    printf("B %016llx\n", (unsigned long long)plain(&b));
    void *ca = instantiate(&a, "mixA"), *cb2 = instantiate(&b, "mixB");
    uint64_t ha = 14695981039346656037ull, hb = ha;
    for (int k = -1; k <= steps; ++k) {
        call(&a, ca, k, &ha);
        call(&b, cb2, k, &hb);
    }
    a.freei(ca);
    b.freei(cb2);
    printf("mixed %016llx\n", (unsigned long long)ha);
    printf("B_mixed %016llx\n", (unsigned long long)hb);
    printf("done\n");
    return 0;
}
