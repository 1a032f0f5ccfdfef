/*
 * Python for hosts that have none.
 *
 * pythonfmu's export library calls the Python C API but does not link libpython: it works in
 * a host that runs Python (FMPy, libcosimpy, ecospy), and fails in any other program
 * ("undefined symbol: _Py_NoneStruct"). Before the status shim loads that library,
 * ensure_python() checks for a Python in the process, by looking Py_IsInitialized up in the
 * global symbol scope:
 *
 *  - found and initialised: the host's Python is used, nothing is done here;
 *  - otherwise the installation to use is read from <FMU>/resources/quadcosim_python.txt
 *    (written at build time from the build interpreter: libpython, sys.prefix & co., sys.path),
 *    or, when QUADCOSIM_FMU_PYTHON names a python executable, from what
 *    resources/quadcosim_python_environment.py prints when that executable runs it. Its
 *    libpython is loaded with RTLD_GLOBAL (unless the process already has one loaded), so that
 *    pythonfmu's library and numpy's extension modules resolve the API against it; the
 *    interpreter is initialised from an isolated configuration (no PYTHON* variables, no
 *    signal handlers) with exactly that prefix and module search path, so numpy and the other
 *    packages of the build environment are found without PYTHONHOME or PYTHONPATH.
 *
 * After initialising, this thread releases the GIL (PyEval_SaveThread): pythonfmu takes it
 * with PyGILState_Ensure around every call, from whatever thread the host calls it from
 * (libcosim and ecos step FMUs on worker threads). pythonfmu's own start-up (PyState) sees an
 * initialised interpreter and leaves it alone. The interpreter is never finalised: numpy
 * cannot be initialised twice in one process, and a host may instantiate again at any time.
 *
 * Python.h is included for the PyConfig and PyStatus types only; every function is looked up
 * at run time, so this file links no libpython. PyConfig's layout belongs to one Python
 * version: the interpreter brought up must be the major.minor version the shim was compiled
 * for, which is checked.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "python_runtime.h"

extern char **environ;

#define MAX_PATHS 512
#define COMPILED_VERSION_TEXT(major, minor) #major "." #minor
#define COMPILED_VERSION_OF(major, minor) COMPILED_VERSION_TEXT(major, minor)
#define COMPILED_VERSION COMPILED_VERSION_OF(PY_MAJOR_VERSION, PY_MINOR_VERSION)

typedef struct {
    char origin[4400];  /* where the description comes from, for messages */
    char *text;         /* the description, split in place into the fields below */
    const char *version, *library, *executable, *base_executable, *prefix, *exec_prefix,
        *base_prefix, *base_exec_prefix;
    const char *paths[MAX_PATHS];
    size_t n_paths;
} Environment;

typedef struct {
    int (*IsInitialized)(void);
    const char *(*GetVersion)(void);
    void (*ConfigInitIsolated)(PyConfig *);
    PyStatus (*ConfigSetBytesString)(PyConfig *, wchar_t **, const char *);
    PyStatus (*WideStringListAppend)(PyWideStringList *, const wchar_t *);
    PyStatus (*InitializeFromConfig)(const PyConfig *);
    int (*StatusException)(PyStatus);
    void (*ConfigClear)(PyConfig *);
    wchar_t *(*DecodeLocale)(const char *, size_t *);
    void (*RawFree)(void *);
    PyThreadState *(*SaveThread)(void);
} Api;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready;                /* a usable interpreter runs */
static char fatal[2048];         /* set when initialisation was tried and failed: no retry */

static char *read_all(int fd) {
    size_t used = 0, capacity = 4096;
    char *text = malloc(capacity);
    ssize_t n;
    if (text == NULL) return NULL;
    while ((n = read(fd, text + used, capacity - used - 1)) != 0) {
        if (n < 0) {
            if (errno == EINTR) continue;
            free(text);
            return NULL;
        }
        used += (size_t)n;
        if (capacity - used < 2) {
            char *bigger = realloc(text, capacity *= 2);
            if (bigger == NULL) { free(text); return NULL; }
            text = bigger;
        }
    }
    text[used] = '\0';
    return text;
}

/* What `python probe` prints, or NULL with the reason in `problem`. */
static char *run_probe(const char *python, const char *probe, char *problem, size_t size) {
    int fds[2];
    pid_t pid;
    posix_spawn_file_actions_t actions;
    char *argv[] = {(char *)python, (char *)probe, NULL};
    if (pipe(fds) != 0) {
        snprintf(problem, size, "cannot create a pipe: %s", strerror(errno));
        return NULL;
    }
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fds[0]);
    posix_spawn_file_actions_addclose(&actions, fds[1]);
    int rc = posix_spawnp(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (rc != 0) {
        close(fds[0]);
        snprintf(problem, size, "cannot run it: %s", strerror(rc));
        return NULL;
    }
    char *text = read_all(fds[0]);
    close(fds[0]);
    int status;
    pid_t waited;
    while ((waited = waitpid(pid, &status, 0)) < 0 && errno == EINTR) continue;
    if (waited == pid && !(WIFEXITED(status) && WEXITSTATUS(status) == 0)) {
        snprintf(problem, size, "it failed running %s (exit status %d)", probe,
                 WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        free(text);
        return NULL;
    }
    if (text == NULL) snprintf(problem, size, "cannot read its output");
    return text;
}

static char *read_file(const char *path, char *problem, size_t size) {
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(problem, size, "%s", strerror(errno));
        return NULL;
    }
    char *text = read_all(fileno(f));
    fclose(f);
    if (text == NULL) snprintf(problem, size, "cannot read it");
    return text;
}

/* Split `env->text` ("key=value" lines, see python_environment.py) into the fields. */
static const char *parse(Environment *env, char *problem, size_t size) {
    struct { const char *key; const char **field; } keys[] = {
        {"version", &env->version}, {"library", &env->library},
        {"executable", &env->executable}, {"base_executable", &env->base_executable},
        {"prefix", &env->prefix}, {"exec_prefix", &env->exec_prefix},
        {"base_prefix", &env->base_prefix}, {"base_exec_prefix", &env->base_exec_prefix},
    };
    const size_t n_keys = sizeof keys / sizeof keys[0];
    for (char *line = env->text, *next; line && *line; line = next) {
        next = strchr(line, '\n');
        if (next) *next++ = '\0';
        char *value = strchr(line, '=');
        if (value == NULL) continue;
        *value++ = '\0';
        if (strcmp(line, "path") == 0) {
            if (env->n_paths == MAX_PATHS) {
                snprintf(problem, size, "%s: more than %d path entries", env->origin, MAX_PATHS);
                return problem;
            }
            env->paths[env->n_paths++] = value;
        }
        for (size_t i = 0; i < n_keys; i++)
            if (strcmp(line, keys[i].key) == 0) *keys[i].field = value;
    }
    for (size_t i = 0; i < n_keys; i++) {
        if (*keys[i].field == NULL) {
            snprintf(problem, size, "%s: no '%s=' line (not written by %s)", env->origin,
                     keys[i].key, PYTHON_PROBE);
            return problem;
        }
    }
    return NULL;
}

/* The installation to bring up: QUADCOSIM_FMU_PYTHON's if set, else the build's record. */
static const char *describe_environment(const char *resources, Environment *env, char *problem,
                                        size_t size) {
    char path[4200], reason[1024];
    const char *python = getenv(PYTHON_OVERRIDE_VARIABLE);
    if (python && *python) {
        snprintf(env->origin, sizeof env->origin, "%s=%s", PYTHON_OVERRIDE_VARIABLE, python);
        snprintf(path, sizeof path, "%s/%s", resources, PYTHON_PROBE);
        env->text = run_probe(python, path, reason, sizeof reason);
        if (env->text == NULL) {
            snprintf(problem, size, "there is no Python in this process, and %s cannot be "
                     "used: %s", env->origin, reason);
            return problem;
        }
    } else {
        snprintf(path, sizeof path, "%s/%s", resources, PYTHON_RECORD);
        snprintf(env->origin, sizeof env->origin, "%s (recorded at build time)", path);
        env->text = read_file(path, reason, sizeof reason);
        if (env->text == NULL) {
            snprintf(problem, size, "there is no Python in this process, and the record of the "
                     "build's Python %s cannot be read: %s (or set %s to a python%s "
                     "executable)", path, reason, PYTHON_OVERRIDE_VARIABLE, COMPILED_VERSION);
            return problem;
        }
    }
    return parse(env, problem, size);
}

static const char *load_api(void *library, const char *name, Api *api, char *problem,
                            size_t size) {
    struct { const char *symbol; void **slot; } table[] = {
        {"Py_IsInitialized", (void **)&api->IsInitialized},
        {"Py_GetVersion", (void **)&api->GetVersion},
        {"PyConfig_InitIsolatedConfig", (void **)&api->ConfigInitIsolated},
        {"PyConfig_SetBytesString", (void **)&api->ConfigSetBytesString},
        {"PyWideStringList_Append", (void **)&api->WideStringListAppend},
        {"Py_InitializeFromConfig", (void **)&api->InitializeFromConfig},
        {"PyStatus_Exception", (void **)&api->StatusException},
        {"PyConfig_Clear", (void **)&api->ConfigClear},
        {"Py_DecodeLocale", (void **)&api->DecodeLocale},
        {"PyMem_RawFree", (void **)&api->RawFree},
        {"PyEval_SaveThread", (void **)&api->SaveThread},
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        if ((*table[i].slot = dlsym(library, table[i].symbol)) == NULL) {
            snprintf(problem, size, "%s has no %s: not a CPython %s library", name,
                     table[i].symbol, COMPILED_VERSION);
            return problem;
        }
    }
    return NULL;
}

static const char *initialise(const Api *api, const Environment *env, char *problem,
                              size_t size) {
    PyConfig config;
    PyStatus status;
    const char *what = NULL;
    api->ConfigInitIsolated(&config);
    config.install_signal_handlers = 0;  /* the host owns the signals */
    config.site_import = 1;              /* .pth files of the environment, as its python does */
    struct { wchar_t **field; const char *value; const char *name; } strings[] = {
        {&config.executable, env->executable, "executable"},
        {&config.base_executable, env->base_executable, "base_executable"},
        {&config.prefix, env->prefix, "prefix"},
        {&config.exec_prefix, env->exec_prefix, "exec_prefix"},
        {&config.base_prefix, env->base_prefix, "base_prefix"},
        {&config.base_exec_prefix, env->base_exec_prefix, "base_exec_prefix"},
        {&config.home, env->base_prefix, "home"},
    };
    for (size_t i = 0; i < sizeof strings / sizeof strings[0]; i++) {
        status = api->ConfigSetBytesString(&config, strings[i].field, strings[i].value);
        if (api->StatusException(status)) { what = strings[i].name; goto failed; }
    }
    config.module_search_paths_set = 1;
    for (size_t i = 0; i < env->n_paths; i++) {
        wchar_t *entry = api->DecodeLocale(env->paths[i], NULL);
        if (entry == NULL) {
            snprintf(problem, size, "%s: cannot decode the path entry %s", env->origin,
                     env->paths[i]);
            api->ConfigClear(&config);
            return problem;
        }
        status = api->WideStringListAppend(&config.module_search_paths, entry);
        api->RawFree(entry);
        if (api->StatusException(status)) { what = "path"; goto failed; }
    }
    status = api->InitializeFromConfig(&config);
    what = "Py_InitializeFromConfig";
    api->ConfigClear(&config);
    if (api->StatusException(status)) goto failed_after_init;
    return NULL;
failed:
    api->ConfigClear(&config);
failed_after_init:
    snprintf(problem, size, "initialising Python %s from %s failed (%s): %s%s%s",
             env->executable, env->origin, what, status.func ? status.func : "",
             status.func ? ": " : "", status.err_msg ? status.err_msg : "unknown error");
    return problem;
}

static const char *bring_up(const char *resources, char *problem, size_t size) {
    int (*host_is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (host_is_initialized && host_is_initialized()) return NULL;  /* the host's Python */

    Environment env;
    memset(&env, 0, sizeof env);
    const char *failure = describe_environment(resources, &env, problem, size);
    void *library = RTLD_DEFAULT;  /* a libpython the process has loaded but not initialised */
    const char *library_name = "the libpython of this process";
    if (failure == NULL && strcmp(env.version, COMPILED_VERSION) != 0) {
        snprintf(problem, size, "%s describes Python %s, but this FMU's binary was compiled "
                 "for Python %s (set %s to a python%s executable)", env.origin, env.version,
                 COMPILED_VERSION, PYTHON_OVERRIDE_VARIABLE, COMPILED_VERSION);
        failure = problem;
    }
    if (failure == NULL && host_is_initialized == NULL) {
        library_name = env.library;
        if (*env.library == '\0') {
            snprintf(problem, size, "there is no Python in this process, and %s (from %s) has "
                     "no shared libpython to load (a Python built without --enable-shared)",
                     env.executable, env.origin);
            failure = problem;
        } else if ((library = dlopen(env.library, RTLD_NOW | RTLD_GLOBAL)) == NULL) {
            snprintf(problem, size, "there is no Python in this process, and its libpython "
                     "%s (from %s) cannot be loaded: %s", env.library, env.origin, dlerror());
            failure = problem;
        }
    }
    Api api;
    if (failure == NULL) failure = load_api(library, library_name, &api, problem, size);
    if (failure == NULL && !api.IsInitialized()) {
        const char *running = api.GetVersion();
        size_t n = strlen(COMPILED_VERSION);
        if (strncmp(running, COMPILED_VERSION, n) != 0 || running[n] != '.') {
            snprintf(problem, size, "%s is Python %.20s, but this FMU's binary was compiled for "
                     "Python %s", library_name, running, COMPILED_VERSION);
            failure = problem;
        } else {
            failure = initialise(&api, &env, problem, size);
            if (failure) snprintf(fatal, sizeof fatal, "%s", failure);
            else api.SaveThread();  /* release the GIL: pythonfmu takes it in every call */
        }
    }
    free(env.text);
    return failure;
}

/* ------------------------------------------------------------ one thread state per thread */

typedef struct {
    void *(*this_thread_state)(void);     /* PyGILState_GetThisThreadState */
    int (*ensure)(void);                  /* PyGILState_Ensure */
    void *(*save_thread)(void);           /* PyEval_SaveThread */
} ThreadApi;

static ThreadApi thread_api;  /* resolved once Python runs (NULL members: do nothing) */
static __thread int thread_state_kept;

static void resolve_thread_api(void) {
    ThreadApi api;
    api.this_thread_state = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyGILState_GetThisThreadState");
    api.ensure = (int (*)(void))dlsym(RTLD_DEFAULT, "PyGILState_Ensure");
    api.save_thread = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
    if (api.this_thread_state && api.ensure && api.save_thread) thread_api = api;
}

void keep_thread_state(void) {
    if (thread_state_kept) return;
    thread_state_kept = 1;
    if (!thread_api.ensure || thread_api.this_thread_state()) return;  /* a Python thread */
    /* A thread Python does not know (a host's worker): give it a thread state that stays, and
     * release the GIL again. pythonfmu's PyGILState_Ensure/Release around each call then find
     * it (counter 1 -> 2 -> 1) instead of creating and destroying one per call. The state is
     * the thread's until the process ends (the interpreter's finalisation frees it): freeing
     * it when the thread ends would take the GIL in the thread's exit, and a host that joins
     * its workers while holding the GIL (a Python host destroying an execution) would
     * deadlock. */
    thread_api.ensure();
    thread_api.save_thread();
}

const char *ensure_python(const char *resources, char *problem, size_t size) {
    const char *failure = NULL;
    pthread_mutex_lock(&lock);
    if (fatal[0]) {
        snprintf(problem, size, "%s", fatal);
        failure = problem;
    } else if (!ready) {
        failure = bring_up(resources, problem, size);
        ready = failure == NULL;
        if (ready) resolve_thread_api();
    }
    pthread_mutex_unlock(&lock);
    return failure;
}
