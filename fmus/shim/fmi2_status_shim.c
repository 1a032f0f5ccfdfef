/*
 * FMI 2.0 status shim for pythonfmu FMUs.
 *
 * pythonfmu's export library can only return fmi2OK, fmi2Discard (do_step returned False) or
 * fmi2Fatal (any Python exception, after which the instance's Python objects are released and
 * the instance can no longer be freed safely). An FMU that reports a bad parameter or a
 * non-finite input must return fmi2Error and stay freeable.
 *
 * This library is the FMU's binary; it loads pythonfmu's library (shipped beside it as
 * PYTHONFMU_LIBRARY) and forwards every FMI function to it. The Python slaves of quadcosim never
 * raise: they log a message with a status instead. The shim always enables logging in the
 * inner library, and the status a function returns is the worst of the status of the inner call
 * and of the statuses logged during that call. Messages are passed on to the environment's
 * logger: always for fmi2Warning and worse, and for other statuses when the environment enabled
 * debug logging for their category (fmi2SetDebugLogging), as the standard asks.
 *
 * Before pythonfmu's library is loaded, ensure_python() (python_runtime.c) makes sure that a
 * Python interpreter runs in the process: the host's, or the one recorded at build time, so
 * that hosts without Python (C/C++ masters, command-line tools) load the FMU unmodified.
 *
 * Shared values: pythonfmu answers fmi2GetReal/fmi2SetReal by building Python lists under the
 * GIL. The quadcosim slave keeps its Real values in a C array of doubles (fmus/base.py); right
 * after each instantiation (and reset) the shim asks for its address, with fmi2GetString of the
 * reserved value reference SHARED_VALUES_VR, which the slave answers once. From then on the
 * shim serves a get whose value references are all Real, outside initialisation mode, and a set
 * whose value references are all Real inputs and whose values are all finite, from that array
 * directly; every other call (wrong types, non-finite values, parameters, outputs, calculated
 * values in initialisation mode) goes to the slave, which checks it and logs what is wrong, as
 * before. After a call returned fmi2Fatal (pythonfmu may then have released the slave, and its
 * array) the shim no longer touches the array.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "python_runtime.h"

#ifndef PYTHONFMU_LIBRARY
#define PYTHONFMU_LIBRARY "pythonfmu-export.so"
#endif

#define MAX_CATEGORIES 32

/* The slave's side of this is fmus/base.py (SHARED_VALUES_*, SHARED_REAL*). */
#define SHARED_VALUES_VR 0x7FFFFFFFu
#define SHARED_VALUES_TAG "quadcosim-shared-values"
#define SHARED_VALUES_VERSION 1
#define SHARED_REAL 1u
#define SHARED_REAL_INPUT 2u

typedef struct {
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2GetVersionTYPE *GetVersion;
    fmi2SetDebugLoggingTYPE *SetDebugLogging;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
    fmi2GetRealStatusTYPE *GetRealStatus;
} Inner;

typedef struct {
    fmi2Component inner;
    Inner fn;                           /* pythonfmu's functions */
    void (*finalize_py_state)(void);    /* pythonfmu's finalizePythonInterpreter, or NULL */
    fmi2CallbackFunctions environment;  /* the host's callbacks */
    fmi2CallbackFunctions wrapped;      /* given to the inner library: our logger */
    fmi2Status worst;                   /* worst status logged during the current call */
    int logging_on;
    size_t n_categories;
    char *categories[MAX_CATEGORIES];
    /* the slave's shared values (NULL: every get and set goes to the slave) */
    double *reals;                      /* Real values by value reference */
    const unsigned char *flags;         /* SHARED_REAL | SHARED_REAL_INPUT by value reference */
    const volatile int *initialising;   /* nonzero in initialisation mode */
    size_t n_values;
} Shim;

/* The file system path of the FMU's resources/ folder from the resource location URI
 * (file:///..., file:/..., file://localhost/..., percent-encoded). */
static const char *resource_dir(const char *resource_location, char *path, size_t size) {
    const char *p = resource_location;
    size_t j = 0;
    if (p == NULL) return "no resource location";
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    for (; *p && j + 1 < size; p++) {  /* percent-decoding of the URI path */
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            path[j++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            path[j++] = *p;
        }
    }
    if (*p) return "resource location too long";
    while (j > 0 && path[j - 1] == '/') j--;
    path[j] = '\0';
    return NULL;
}

/* pythonfmu's library is found from the resource location of each instantiation
 * (<FMU>/resources -> <FMU>/binaries/linux64/), not from this library's own file name: a host
 * that extracts FMUs into temporary folders and deletes them can have a new copy of this file
 * get the inode of a deleted one, and the dynamic loader then hands back the old, already
 * loaded copy, whose file name points into the deleted folder. The library is never closed:
 * unloading pythonfmu's library while Python objects it created live crashes the host. */
static const char *load_inner(Shim *s, const char *resources, char *problem, size_t size) {
    Inner *fn = &s->fn;
    char path[4200];
    snprintf(path, sizeof path, "%s/../binaries/linux64/" PYTHONFMU_LIBRARY, resources);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        snprintf(problem, size, "cannot load the pythonfmu library: %s", dlerror());
        return problem;
    }
    int missing = 0;
#define LOAD(field) \
    if ((fn->field = (fmi2##field##TYPE *)dlsym(h, "fmi2" #field)) == NULL) missing = 1
    LOAD(GetTypesPlatform); LOAD(GetVersion); LOAD(SetDebugLogging); LOAD(Instantiate);
    LOAD(FreeInstance); LOAD(SetupExperiment); LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode); LOAD(Terminate); LOAD(Reset); LOAD(GetReal); LOAD(GetInteger);
    LOAD(GetBoolean); LOAD(GetString); LOAD(SetReal); LOAD(SetInteger); LOAD(SetBoolean);
    LOAD(SetString); LOAD(GetFMUstate); LOAD(SetFMUstate); LOAD(FreeFMUstate);
    LOAD(SerializedFMUstateSize); LOAD(SerializeFMUstate); LOAD(DeSerializeFMUstate);
    LOAD(DoStep); LOAD(GetRealStatus);
#undef LOAD
    s->finalize_py_state = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    if (!missing) return NULL;
    snprintf(problem, size, "%s: a function is missing in the pythonfmu library", path);
    return problem;
}

static int category_enabled(const Shim *s, fmi2String category) {
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++)
        if (category && strcmp(s->categories[i], category) == 0) return 1;
    return 0;
}

/* pythonfmu passes its messages as the format string without arguments. They are forwarded
 * as a format string without arguments too, with every '%' doubled: a printf-style logger
 * prints the text unchanged, and a logger that cannot take variadic arguments (ctypes
 * callbacks, FMPy's) still receives the text itself rather than a bare "%s". */
static void log_text(const fmi2CallbackFunctions *to, fmi2String name, fmi2Status status,
                     fmi2String category, const char *message) {
    char escaped[4096];
    size_t j = 0;
    for (size_t i = 0; message && message[i] && j + 2 < sizeof escaped; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    to->logger(to->componentEnvironment, name, status, category, escaped);
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    if (status > s->worst) s->worst = status;
    if (!s->environment.logger || (status < fmi2Warning && !category_enabled(s, category)))
        return;
    log_text(&s->environment, name, status, category, message);
}

static fmi2Status result(Shim *s, fmi2Status status) {
    /* a Python exception in the inner library is fmi2Fatal; our slaves log their errors */
    fmi2Status worst = status > s->worst ? status : s->worst;
    if (worst >= fmi2Fatal) s->reals = NULL;  /* the slave may be gone */
    return worst;
}

/* Ask the slave for its shared values (see the header); without an answer in the expected
 * form nothing is shared. */
static void share_values(Shim *s) {
    fmi2ValueReference vr = SHARED_VALUES_VR;
    fmi2String text = NULL;
    unsigned version;
    size_t n;
    unsigned long long reals, flags, initialising;
    int end = 0;
    s->reals = NULL;
    s->worst = fmi2OK;
    if (s->fn.GetString(s->inner, &vr, 1, &text) != fmi2OK || s->worst != fmi2OK || !text)
        return;
    if (sscanf(text, SHARED_VALUES_TAG " %u %zu %llx %llx %llx%n", &version, &n, &reals, &flags,
               &initialising, &end) != 5 || text[end] != '\0' ||
        version != SHARED_VALUES_VERSION || !reals || !flags || !initialising)
        return;
    s->n_values = n;
    s->flags = (const unsigned char *)(uintptr_t)flags;
    s->initialising = (const volatile int *)(uintptr_t)initialising;
    s->reals = (double *)(uintptr_t)reals;
}

/* keep_thread_state: one Python thread state per host thread (python_runtime.h) */
#define BEGIN(c)                         \
    Shim *s = (Shim *)(c);               \
    if (s == NULL) return fmi2Error;     \
    keep_thread_state();                 \
    s->worst = fmi2OK

/* pythonfmu 0.7 keeps a static shared_ptr<PyState> (the helper that would initialise Python
 * in a thread of its own) and releases it twice at process exit: its C++ static destructor
 * runs, then its destructor function finalizePythonInterpreter assigns nullptr to the
 * destroyed object, a use-after-free that aborts hosts at exit ("free(): corrupted unsorted
 * chunks"). The interpreter is never that helper's (ensure_python brought it up before), so
 * the helper is released right after each instantiation, leaving nothing to release at exit.
 * Instantiations are serialised: the helper is not guarded against concurrent release. */
static pthread_mutex_t instantiation = PTHREAD_MUTEX_INITIALIZER;

static fmi2Component inner_instantiate(Shim *s, fmi2String instanceName, fmi2Type fmuType,
                                       fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                       fmi2Boolean visible) {
    pthread_mutex_lock(&instantiation);
    fmi2Component inner = s->fn.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation,
                                            &s->wrapped, visible, fmi2True);
    if (s->finalize_py_state) s->finalize_py_state();
    pthread_mutex_unlock(&instantiation);
    return inner;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    char resources[4096], problem[4096];
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    const char *failure = resource_dir(fmuResourceLocation, resources, sizeof resources);
    if (failure == NULL) failure = ensure_python(resources, problem, sizeof problem);
    if (failure == NULL) failure = load_inner(s, resources, problem, sizeof problem);
    if (failure == NULL) keep_thread_state();
    if (failure) {
        if (functions && functions->logger)
            log_text(functions, instanceName, fmi2Fatal, "logStatusFatal", failure);
        free(s);
        return NULL;
    }
    if (functions) s->environment = *functions;
    s->wrapped = s->environment;
    s->wrapped.logger = shim_logger;
    s->wrapped.componentEnvironment = s;
    s->logging_on = loggingOn == fmi2True;
    s->inner = inner_instantiate(s, instanceName, fmuType, fmuGUID, fmuResourceLocation,
                                 visible);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    share_values(s);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    keep_thread_state();
    s->fn.FreeInstance(s->inner);
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(c);
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    s->n_categories = 0;
    s->logging_on = loggingOn == fmi2True;
    for (size_t i = 0; i < nCategories && i < MAX_CATEGORIES; i++)
        s->categories[s->n_categories++] = strdup(categories[i]);
    return fmi2OK;  /* the inner library keeps logging everything to the shim */
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    BEGIN(c);
    return result(s, s->fn.SetupExperiment(s->inner, toleranceDefined, tolerance, startTime,
                                           stopTimeDefined, stopTime));
}

#define FORWARD0(NAME)                                      \
    fmi2Status fmi2##NAME(fmi2Component c) {                \
        BEGIN(c);                                           \
        return result(s, s->fn.NAME(s->inner));             \
    }
FORWARD0(EnterInitializationMode)
FORWARD0(ExitInitializationMode)
FORWARD0(Terminate)

/* pythonfmu's reset makes a new slave object, with new values: ask again */
fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(c);
    s->reals = NULL;
    fmi2Status status = result(s, s->fn.Reset(s->inner));
    if (status < fmi2Error) share_values(s);
    return status;
}

#define FORWARD_GET(NAME, T)                                                             \
    fmi2Status fmi2##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,    \
                          T value[]) {                                                   \
        BEGIN(c);                                                                        \
        return result(s, s->fn.NAME(s->inner, vr, nvr, value));                          \
    }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    BEGIN(c);
    if (s->reals && !*s->initialising) {
        size_t i = 0;
        for (; i < nvr; i++) {
            fmi2ValueReference r = vr[i];
            if (r >= s->n_values || !(s->flags[r] & SHARED_REAL)) break;
            value[i] = s->reals[r];
        }
        if (i == nvr) return fmi2OK;  /* else the slave writes every value and the error */
    }
    return result(s, s->fn.GetReal(s->inner, vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    BEGIN(c);
    if (s->reals) {
        size_t i = 0;
        for (; i < nvr; i++) {
            fmi2ValueReference r = vr[i];
            /* v - v is 0 for a finite v, NaN for NaN and the infinities */
            if (r >= s->n_values || !(s->flags[r] & SHARED_REAL_INPUT) ||
                !(value[i] - value[i] == 0.0))
                break;
        }
        if (i == nvr) {  /* all valid: the slave would store them all, and nothing else */
            for (i = 0; i < nvr; i++) s->reals[vr[i]] = value[i];
            return fmi2OK;
        }
    }
    return result(s, s->fn.SetReal(s->inner, vr, nvr, value));
}

FORWARD_GET(GetInteger, fmi2Integer)
FORWARD_GET(GetBoolean, fmi2Boolean)
FORWARD_GET(GetString, fmi2String)
FORWARD_GET(SetInteger, const fmi2Integer)
FORWARD_GET(SetBoolean, const fmi2Boolean)
FORWARD_GET(SetString, const fmi2String)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN(c);
    return result(s, s->fn.GetFMUstate(s->inner, state));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    BEGIN(c);
    return result(s, s->fn.SetFMUstate(s->inner, state));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN(c);
    return result(s, s->fn.FreeFMUstate(s->inner, state));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    BEGIN(c);
    return result(s, s->fn.SerializedFMUstateSize(s->inner, state, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    BEGIN(c);
    return result(s, s->fn.SerializeFMUstate(s->inner, state, bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    BEGIN(c);
    return result(s, s->fn.DeSerializeFMUstate(s->inner, bytes, size, state));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN(c);
    return result(s, s->fn.DoStep(s->inner, currentCommunicationPoint, communicationStepSize,
                                  noSetFMUStatePriorToCurrentPoint));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Real *value) {
    BEGIN(c);
    return result(s, s->fn.GetRealStatus(s->inner, kind, value));
}

static fmi2Status unsupported(fmi2Component c, const char *what) {
    Shim *s = (Shim *)c;
    char message[256];
    snprintf(message, sizeof message, "%s is not supported by this FMU", what);
    if (s && s->environment.logger)
        log_text(&s->environment, "", fmi2Error, "logStatusError", message);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Status *value) {
    (void)kind; (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value) {
    (void)kind; (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    (void)kind; (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind kind, fmi2String *value) {
    (void)kind; (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
