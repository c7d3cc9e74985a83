/*
 * Finds, loads and starts a Python for a cranefmu FMU in a host without Python (Linux).
 * Shared by the FMI wrappers; see find_python.c for the search order.
 */
#ifndef CRANEFMU_FIND_PYTHON_H
#define CRANEFMU_FIND_PYTHON_H

#include <stddef.h>

typedef struct {
    const char *build_libpython; /* the build machine's libpython, absolute path, or "" */
    const char *build_soname;    /* its soname, or "" */
    const char *check_source;    /* python_check.py plus its call (cranefmu.build) */
} cranefmu_python_config;

/* Makes a libpython's symbols global in the process, starts the interpreter if nobody has
 * and runs cfg->check_source in it. Returns 0 (interpreter started here) or 1 (the host's
 * interpreter was running already, e.g. a Python host) with `info` saying which Python is
 * in use and where numpy comes from, or -1 with `error` holding one message: everything
 * tried and what to install. Call once per loaded wrapper (not thread-safe). */
int cranefmu_load_python(const cranefmu_python_config *cfg, char *info, size_t info_size,
                         char *error, size_t error_size);

/* cranefmu_load_python with the build's configuration (see find_python.c), then dlopen of
 * the library next to the wrapper: the wrapper's file name (found from anchor, an address
 * in it) without ".so", plus suffix (e.g. ".pythonfmu.so"). Returns its handle, or NULL
 * with error holding one message. info: which Python is in use when the wrapper started it,
 * empty in a Python host (which knows its Python). */
void *cranefmu_load_inner(const void *anchor, const char *suffix, char *info, size_t info_size,
                          char *error, size_t error_size);

#endif
