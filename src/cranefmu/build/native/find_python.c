/*
 * Finds a libpython for a cranefmu FMU at instantiation (Linux), for hosts without Python.
 *
 * pythonfmu's binary does not link libpython: its Py* symbols must already be global in the
 * process when it is loaded. It uses the limited API (stable ABI) only, so any CPython 3
 * with a shared libpython serves (the FMU's numpy must match that Python, see
 * python_check.py). Tried in this order, the first that loads wins:
 *   1. the file named by CRANEFMU_LIBPYTHON (when set, nothing else is tried: an explicit
 *      choice that fails is an error, not a reason to run another Python);
 *   2. a Python already in the process (a Python host such as fmpy, a preload, or a
 *      libpython some other plug-in loaded privately, which is then made global);
 *   3. the build machine's libpython (absolute path), then its soname;
 *   4. the libpython of the `python3` on PATH (its sysconfig LIBDIR with INSTSONAME or
 *      LDLIBRARY, also below LIBDIR/MULTIARCH; found by running it), then that soname;
 *   5. the sonames libpython3.14.so.1.0 ... libpython3.10.so.1.0 (library search path).
 * The interpreter is then started (if nobody has) and python_check.py makes numpy
 * importable or explains why it is not.
 *
 * cranefmu_load_inner then loads the FMI library the wrapper forwards to, with the build's
 * configuration: compile-time definitions CRANEFMU_LIBPYTHON (absolute path of the build
 * machine's shared libpython), CRANEFMU_LIBPYTHON_SONAME (its soname) and, from the
 * generated header cranefmu_python_check.h, CRANEFMU_PYTHON_CHECK (python_check.py with what
 * the build environment recorded), all set by cranefmu.build.native.
 */
#define _GNU_SOURCE
#include "find_python.h"
#ifdef CRANEFMU_HAVE_PYTHON_CHECK
#include "cranefmu_python_check.h"
#else
#define CRANEFMU_PYTHON_CHECK "_ok, _message = True, 'numpy not checked'"
#endif

#ifndef CRANEFMU_LIBPYTHON
#define CRANEFMU_LIBPYTHON ""
#endif
#ifndef CRANEFMU_LIBPYTHON_SONAME
#define CRANEFMU_LIBPYTHON_SONAME ""
#endif

#include <dlfcn.h>
#include <fcntl.h>
#include <link.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

/* A bounded text buffer that never overflows (excess is cut off). */
typedef struct {
    char *buf;
    size_t size;
} Text;

static void text_add(Text *t, const char *fmt, ...) {
    size_t n = strlen(t->buf);
    if (n + 1 >= t->size) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(t->buf + n, t->size - n, fmt, ap);
    va_end(ap);
}

/* dlopen with RTLD_GLOBAL; on failure records "label: reason" in `tried`. */
static void *open_global(const char *label, const char *file, Text *tried) {
    void *h = dlopen(file, RTLD_NOW | RTLD_GLOBAL);
    if (h == NULL) {
        const char *e = dlerror();
        text_add(tried, "%s%s %s: %s", tried->buf[0] ? "; " : "", label, file, e ? e : "?");
    }
    return h;
}

static int find_loaded_cb(struct dl_phdr_info *info, size_t size, void *data) {
    (void)size;
    const char *name = info->dlpi_name ? info->dlpi_name : "";
    const char *base = strrchr(name, '/');
    base = base ? base + 1 : name;
    if (strncmp(base, "libpython3", 10) != 0) return 0;
    snprintf((char *)data, 4096, "%s", name);
    return 1;
}

/* 2: Python in the process. Returns 1 and describes it in `desc`. */
static int python_in_process(char *desc, size_t n) {
    void *sym = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    Dl_info info;
    if (sym != NULL) {
        const char *file = (dladdr(sym, &info) && info.dli_fname) ? info.dli_fname : "?";
        snprintf(desc, n, "%s, already in the host process", file);
        return 1;
    }
    char loaded[4096] = "";
    dl_iterate_phdr(find_loaded_cb, loaded);
    if (loaded[0] && dlopen(loaded, RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD) != NULL) {
        snprintf(desc, n, "%s, already in the host process (made global)", loaded);
        return 1;
    }
    return 0;
}

/* The first executable `name` on PATH (glibc's execvp default when PATH is unset). */
static int find_on_path(const char *name, char *out, size_t n) {
    const char *path = getenv("PATH");
    if (path == NULL || path[0] == '\0') path = "/bin:/usr/bin";
    while (*path) {
        const char *end = strchr(path, ':');
        size_t len = end ? (size_t)(end - path) : strlen(path);
        struct stat st;
        snprintf(out, n, "%.*s/%s", (int)len, len ? path : ".", name);
        if (stat(out, &st) == 0 && S_ISREG(st.st_mode) && access(out, X_OK) == 0) return 1;
        path += len + (end ? 1 : 0);
    }
    return 0;
}

/* Runs `exe -S -c code` and returns its standard output in `out` (stdin and stderr
 * /dev/null). Returns 0 on exit status 0. */
static int run_capture(const char *exe, const char *code, char *out, size_t n) {
    int fd[2];
    if (pipe2(fd, O_CLOEXEC) != 0) return -1;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
    posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
    char *argv[] = {(char *)exe, "-S", "-c", (char *)code, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, exe, &fa, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    close(fd[1]);
    size_t len = 0;
    if (rc == 0) {
        ssize_t r;
        while (len + 1 < n && (r = read(fd[0], out + len, n - 1 - len)) > 0) len += (size_t)r;
    }
    out[len] = '\0';
    close(fd[0]);
    if (rc != 0) return -1;
    int status = 0;
    if (waitpid(pid, &status, 0) != pid) return 0; /* SIGCHLD ignored by the host: no status */
    return (WIFEXITED(status) && WEXITSTATUS(status) == 0) ? 0 : -1;
}

/* 4: the libpython of the python3 on PATH. */
static void *python_on_path(Text *tried, char *desc, size_t n) {
    char exe[4096];
    if (!find_on_path("python3", exe, sizeof exe)) {
        text_add(tried, "%spython3 on PATH: none", tried->buf[0] ? "; " : "");
        return NULL;
    }
    static const char code[] =
        "import sysconfig as s\n"
        "for k in ('LIBDIR', 'MULTIARCH', 'INSTSONAME', 'LDLIBRARY'):\n"
        "    print(s.get_config_var(k) or '')\n";
    char out[8192];
    if (run_capture(exe, code, out, sizeof out) != 0) {
        text_add(tried, "%spython3 on PATH (%s): running it for its sysconfig failed",
                 tried->buf[0] ? "; " : "", exe);
        return NULL;
    }
    /* One field per line; empty lines are empty fields. */
    char *field[4] = {"", "", "", ""};
    char *p = out;
    for (int i = 0; i < 4 && p != NULL; ++i) {
        field[i] = p;
        char *nl = strchr(p, '\n');
        if (nl) *nl = '\0';
        p = nl ? nl + 1 : NULL;
    }
    const char *libdir = field[0], *multiarch = field[1], *soname = field[2], *ld = field[3];
    char cand[3][4096];
    int nc = 0;
    if (libdir[0] && soname[0]) snprintf(cand[nc++], sizeof cand[0], "%s/%s", libdir, soname);
    if (libdir[0] && multiarch[0] && soname[0])
        snprintf(cand[nc++], sizeof cand[0], "%s/%s/%s", libdir, multiarch, soname);
    if (libdir[0] && strstr(ld, ".so")) snprintf(cand[nc++], sizeof cand[0], "%s/%s", libdir, ld);
    char label[4200];
    snprintf(label, sizeof label, "python3 on PATH (%s):", exe);
    for (int i = 0; i < nc; ++i) {
        void *h = open_global(label, cand[i], tried);
        if (h) {
            snprintf(desc, n, "%s, the libpython of %s on PATH", cand[i], exe);
            return h;
        }
    }
    if (soname[0]) {
        void *h = open_global(label, soname, tried);
        if (h) {
            snprintf(desc, n, "%s (soname), the libpython of %s on PATH", soname, exe);
            return h;
        }
    }
    if (nc == 0 && !soname[0])
        text_add(tried, "%s%s no shared libpython in its sysconfig", tried->buf[0] ? "; " : "",
                 label);
    return NULL;
}

/* Loads a libpython (steps 1-5). Returns 1 with `desc`, 0 with `error`. */
static int load_libpython(const cranefmu_python_config *cfg, char *desc, size_t ndesc,
                          Text *error) {
    char tried_buf[6144] = "";
    Text tried = {tried_buf, sizeof tried_buf};
    const char *explicit = getenv("CRANEFMU_LIBPYTHON");
    if (explicit != NULL && explicit[0] != '\0') {
        if (open_global("CRANEFMU_LIBPYTHON", explicit, &tried)) {
            snprintf(desc, ndesc, "%s, from CRANEFMU_LIBPYTHON", explicit);
            return 1;
        }
        text_add(error,
                 "cranefmu: cannot load the libpython that CRANEFMU_LIBPYTHON names: %s. Set it "
                 "to the full path of an existing shared libpython (e.g. "
                 "/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0), or unset it to let the FMU "
                 "search for one.",
                 tried_buf);
        return 0;
    }
    if (python_in_process(desc, ndesc)) return 1;
    text_add(&tried, "CRANEFMU_LIBPYTHON not set; no Python in the host process");
    const char *build[2] = {cfg->build_libpython, cfg->build_soname};
    for (int i = 0; i < 2; ++i) {
        if (build[i] == NULL || build[i][0] == '\0') continue;
        if (open_global("the build machine's", build[i], &tried)) {
            snprintf(desc, ndesc, "%s, the build machine's libpython%s", build[i],
                     i ? " (soname)" : "");
            return 1;
        }
    }
    if (python_on_path(&tried, desc, ndesc)) return 1;
    for (int minor = 14; minor >= 10; --minor) {
        char soname[64];
        snprintf(soname, sizeof soname, "libpython3.%d.so.1.0", minor);
        if (open_global("soname", soname, &tried)) {
            snprintf(desc, ndesc, "%s (soname, found on the library search path)", soname);
            return 1;
        }
    }
    text_add(error,
             "cranefmu: no libpython could be loaded; the FMU needs a CPython 3 (3.10 to 3.14) "
             "with its shared library and numpy. Tried, in order: %s. Install one, e.g. on "
             "Debian/Ubuntu `apt-get install libpython3-dev python3-numpy` (or python3 with "
             "numpy from python.org, pyenv or conda), or set CRANEFMU_LIBPYTHON to the full "
             "path of a libpython3.X.so.1.0.",
             tried_buf);
    return 0;
}

/* --- the interpreter, through the stable ABI (no Python headers) ----------------------- */
typedef void *PyObj;
#define PY_FUNCTIONS(X)                                                                      \
    X(int, Py_IsInitialized, (void))                                                         \
    X(void, Py_InitializeEx, (int))                                                          \
    X(void *, PyEval_SaveThread, (void))                                                     \
    X(int, PyGILState_Ensure, (void))                                                        \
    X(void, PyGILState_Release, (int))                                                       \
    X(PyObj, PyDict_New, (void))                                                             \
    X(int, PyDict_SetItemString, (PyObj, const char *, PyObj))                               \
    X(PyObj, PyDict_GetItemString, (PyObj, const char *))                                    \
    X(PyObj, PyImport_ImportModule, (const char *))                                          \
    X(PyObj, PyUnicode_FromString, (const char *))                                           \
    X(PyObj, PyUnicode_AsUTF8String, (PyObj))                                               \
    X(char *, PyBytes_AsString, (PyObj))                                                     \
    X(PyObj, PyObject_Str, (PyObj))                                                          \
    X(int, PyObject_IsTrue, (PyObj))                                                         \
    X(PyObj, Py_CompileString, (const char *, const char *, int))                            \
    X(PyObj, PyEval_EvalCode, (PyObj, PyObj, PyObj))                                         \
    X(void, PyErr_Fetch, (PyObj *, PyObj *, PyObj *))                                        \
    X(void, PyErr_Clear, (void))                                                             \
    X(void, Py_DecRef, (PyObj))

#define PY_DECLARE(ret, name, args) ret(*name) args;
typedef struct {
    PY_FUNCTIONS(PY_DECLARE)
} PyApi;

static int resolve_api(PyApi *api, Text *error) {
#define PY_RESOLVE(ret, name, args)                                                          \
    *(void **)&api->name = dlsym(RTLD_DEFAULT, #name);                                        \
    if (api->name == NULL) {                                                                 \
        text_add(error, "cranefmu: the libpython loaded lacks %s (not CPython 3?)", #name);  \
        return 0;                                                                            \
    }
    PY_FUNCTIONS(PY_RESOLVE)
    return 1;
}

/* Python text of `o` into `out` (UTF-8), or `fallback`. */
static void py_text(PyApi *api, PyObj o, char *out, size_t n, const char *fallback) {
    snprintf(out, n, "%s", fallback);
    if (o == NULL) return;
    PyObj s = api->PyObject_Str(o);
    PyObj b = s ? api->PyUnicode_AsUTF8String(s) : NULL;
    const char *c = b ? api->PyBytes_AsString(b) : NULL;
    if (c) snprintf(out, n, "%s", c);
    if (b) api->Py_DecRef(b);
    if (s) api->Py_DecRef(s);
    if (c == NULL) api->PyErr_Clear();
}

/* Runs cfg->check_source with `_libpython` = desc; it sets `_ok` and `_message`. */
static int run_check(PyApi *api, const char *source, const char *desc, char *msg, size_t n) {
    int ok = 0;
    int gil = api->PyGILState_Ensure();
    PyObj globals = api->PyDict_New();
    PyObj builtins = api->PyImport_ImportModule("builtins");
    PyObj d = api->PyUnicode_FromString(desc);
    snprintf(msg, n, "cranefmu: the Python check could not run in %s", desc);
    if (globals && builtins && d) {
        api->PyDict_SetItemString(globals, "__builtins__", builtins);
        api->PyDict_SetItemString(globals, "_libpython", d);
        PyObj code = api->Py_CompileString(source, "<cranefmu python_check.py>", 257);
        PyObj res = code ? api->PyEval_EvalCode(code, globals, globals) : NULL;
        if (res == NULL) {
            PyObj t = NULL, v = NULL, tb = NULL;
            api->PyErr_Fetch(&t, &v, &tb);
            char why[2048];
            py_text(api, v, why, sizeof why, "?");
            snprintf(msg, n, "cranefmu: the Python check failed in %s: %s", desc, why);
            if (t) api->Py_DecRef(t);
            if (v) api->Py_DecRef(v);
            if (tb) api->Py_DecRef(tb);
        } else {
            PyObj o = api->PyDict_GetItemString(globals, "_ok"); /* borrowed */
            PyObj m = api->PyDict_GetItemString(globals, "_message");
            ok = o != NULL && api->PyObject_IsTrue(o) == 1;
            py_text(api, m, msg, n, "cranefmu: the Python check gave no message");
            api->Py_DecRef(res);
        }
        if (code) api->Py_DecRef(code);
    }
    if (d) api->Py_DecRef(d);
    if (builtins) api->Py_DecRef(builtins);
    if (globals) api->Py_DecRef(globals);
    api->PyGILState_Release(gil);
    return ok;
}

int cranefmu_load_python(const cranefmu_python_config *cfg, char *info, size_t info_size,
                         char *error, size_t error_size) {
    Text err = {error, error_size};
    error[0] = '\0';
    info[0] = '\0';
    char desc[4400];
    if (!load_libpython(cfg, desc, sizeof desc, &err)) return -1;
    PyApi api;
    if (!resolve_api(&api, &err)) return -1;
    /* Started here for the life of the process if nobody has. pythonfmu would start it in
     * a worker thread itself, but it finalises it when its last instance is freed; numpy
     * does not survive Py_Finalize (heap corruption at exit, no re-initialisation), so a C
     * host that frees an FMU would crash. An interpreter pythonfmu finds running is never
     * finalised. */
    int running = api.Py_IsInitialized();
    if (!running) {
        api.Py_InitializeEx(0); /* 0: leave the host's signal handlers alone */
        /* Release the GIL: pythonfmu takes it with PyGILState_Ensure in every call. */
        (void)api.PyEval_SaveThread();
    }
    char msg[8192];
    if (!run_check(&api, cfg->check_source, desc, msg, sizeof msg)) {
        text_add(&err, "%s", msg);
        return -1;
    }
    snprintf(info, info_size, "cranefmu: using %s", msg);
    return running ? 1 : 0;
}

void *cranefmu_load_inner(const void *anchor, const char *suffix, char *info, size_t info_size,
                          char *error, size_t error_size) {
    const cranefmu_python_config cfg = {CRANEFMU_LIBPYTHON, CRANEFMU_LIBPYTHON_SONAME,
                                        CRANEFMU_PYTHON_CHECK};
    int rc = cranefmu_load_python(&cfg, info, info_size, error, error_size);
    if (rc < 0) return NULL;
    if (rc == 1) info[0] = '\0'; /* a Python host knows its Python */
    Dl_info dl;
    if (dladdr(anchor, &dl) == 0 || dl.dli_fname == NULL) {
        snprintf(error, error_size, "cranefmu: cannot locate the wrapper library");
        return NULL;
    }
    char path[4096];
    size_t len = strlen(dl.dli_fname);
    if (len > 3 && strcmp(dl.dli_fname + len - 3, ".so") == 0) len -= 3;
    snprintf(path, sizeof path, "%.*s%s", (int)len, dl.dli_fname, suffix);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        const char *e = dlerror();
        snprintf(error, error_size, "cranefmu: cannot load %s: %s", path, e ? e : "?");
    }
    return lib;
}
