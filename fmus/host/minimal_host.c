/*
 * A minimal FMI co-simulation master in plain C: how the quadcosim FMUs run in a host without
 * Python (docs/hosts.md), and a test of it (tests/fmus/test_host.py,
 * tests/fmus/test_native_hosts.py). One source for FMI 2.0 and FMI 3.0, Linux and Windows:
 *
 *   cc -O2 -I<FMI headers> -o minimal_host minimal_host.c -ldl -lm                  FMI 2.0
 *   cc -O2 -DFMI_VERSION=3 -I<FMI headers> -o minimal_host3 minimal_host.c -ldl -lm FMI 3.0
 *   x86_64-w64-mingw32-gcc -O2 [-DFMI_VERSION=3] -I<FMI headers> -o minimal_host.exe \
 *       minimal_host.c                                                             Windows
 *
 * (<FMI headers>: the standard's, fmus/include/ or FMPy's c-code/.) No environment variable is
 * needed: a native FMU needs nothing but the C runtime, and a pythonfmu FMU's binary brings up
 * the Python it was built with.
 *
 *   minimal_host fmu DIR STEP N INPUT=VALUE... OUTPUT
 *       one extracted FMU: set the inputs, take N steps of STEP seconds, print "t value" of
 *       OUTPUT after each step.
 *   minimal_host loop PLANT_DIR MPC_DIR HINF_DIR STOP [AT:INPUT=VALUE]...
 *       the paper's closed loop of the three extracted FMUs, every FMU stepped at 1 ms in the
 *       Gauss-Seidel order E-SSPC -> H-infinity -> plant (the controllers sample internally at
 *       their sample_time); AT:INPUT=VALUE sets a plant input from time AT on (a disturbance
 *       step, e.g. 5:dist_tau_psi=0.5). Prints "t x y z vx vy vz phi theta psi dphi dtheta
 *       dpsi" of the plant at t = 0, 1 ms, ..., STOP.
 *
 * Variables are found by name in modelDescription.xml (a plain text scan, enough for these
 * FMUs: ScalarVariable in FMI 2.0, Float64 in FMI 3.0); DIR is an FMU unzipped into a folder,
 * whose binaries/linux64 (FMI 3.0: x86_64-linux) or, on Windows, binaries/win64
 * (x86_64-windows) is loaded. Exit status 0, or 1 when an FMI call fails (its messages go to
 * stderr), 2 for bad arguments.
 */
#ifndef FMI_VERSION
#define FMI_VERSION 2
#endif
#ifdef _WIN32
#define __USE_MINGW_ANSI_STDIO 1 /* mingw-w64's C99 printf: the same %.17g digits as glibc's */
#define WIN32_LEAN_AND_MEAN      /* LoadLibrary, GetProcAddress: 40 % less time to compile */
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ----------------------------------------------------- what differs between FMI 2.0 and 3.0 */
#if FMI_VERSION == 3
#include "fmi3Functions.h"
typedef fmi3Instance Instance;
typedef fmi3ValueReference Ref;
typedef fmi3Float64 Real;
#define WARNING fmi3Warning
#define PREFIX "fmi3"
#define TOKEN "instantiationToken"
#define VARIABLE "<Float64 name=\"%s\""
#define LINUX "x86_64-linux"
#define WINDOWS "x86_64-windows"
#define TYPE(name) fmi3##name##TYPE
#define FUNCTIONS(X) X(InstantiateCoSimulation) X(EnterInitializationMode) \
    X(ExitInitializationMode) X(SetFloat64) X(GetFloat64) X(DoStep) X(Terminate) X(FreeInstance)
#else
#include "fmi2Functions.h"
typedef fmi2Component Instance;
typedef fmi2ValueReference Ref;
typedef fmi2Real Real;
#define WARNING fmi2Warning
#define PREFIX "fmi2"
#define TOKEN "guid"
#define VARIABLE "<ScalarVariable name=\"%s\""
#define LINUX "linux64"
#define WINDOWS "win64"
#define TYPE(name) fmi2##name##TYPE
#define FUNCTIONS(X) X(Instantiate) X(SetupExperiment) X(EnterInitializationMode) \
    X(ExitInitializationMode) X(SetReal) X(GetReal) X(DoStep) X(Terminate) X(FreeInstance)
#endif

#define FIELD(name) TYPE(name) *name;
typedef struct {
    char dir[4096];
    char *xml;  /* modelDescription.xml */
    char token[128], id[128];  /* guid or instantiationToken, modelIdentifier */
    Instance c;
    FUNCTIONS(FIELD)  /* the FMI functions, by their names without the prefix */
} Fmu;

#if FMI_VERSION == 3
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    fprintf(stderr, "[%s] status %d %s: %s\n", ((Fmu *)env)->id, (int)status,
            category ? category : "", message);
}

static Instance instantiate(Fmu *f, const char *dir) {
    char resources[4200];  /* a path, ending with a separator */
    snprintf(resources, sizeof resources, "%s/resources/", dir);
    return f->InstantiateCoSimulation(f->id, f->token, resources, fmi3False, fmi3False,
                                      fmi3False, fmi3False, NULL, 0, f, logger, NULL);
}

static fmi3Status enter_initialization(Fmu *f) {
    return f->EnterInitializationMode(f->c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
}

static fmi3Status set_real(Fmu *f, const Ref *r, size_t n, const Real *v) {
    return f->SetFloat64(f->c, r, n, v, n);
}

static fmi3Status get_real(Fmu *f, const Ref *r, size_t n, Real *v) {
    return f->GetFloat64(f->c, r, n, v, n);
}

static fmi3Status do_step(Fmu *f, double t, double h) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return f->DoStep(f->c, t, h, fmi3True, &event, &terminate, &early, &last);
}
#else
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%s] status %d %s: ", name, (int)status, category ? category : "");
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static Instance instantiate(Fmu *f, const char *dir) {
    char resources[4200];  /* a URI: file:///tmp/x/resources, file:///C:/x/resources */
    snprintf(resources, sizeof resources, "file://%s%s/resources", dir[0] == '/' ? "" : "/",
             dir);
    return f->Instantiate(f->id, fmi2CoSimulation, f->token, resources, &callbacks, fmi2False,
                          fmi2False);
}

static fmi2Status enter_initialization(Fmu *f) {
    fmi2Status status = f->SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    return status > fmi2Warning ? status : f->EnterInitializationMode(f->c);
}

static fmi2Status set_real(Fmu *f, const Ref *r, size_t n, const Real *v) {
    return f->SetReal(f->c, r, n, v);
}

static fmi2Status get_real(Fmu *f, const Ref *r, size_t n, Real *v) {
    return f->GetReal(f->c, r, n, v);
}

static fmi2Status do_step(Fmu *f, double t, double h) {
    return f->DoStep(f->c, t, h, fmi2True);
}
#endif

/* ----------------------------------------------------- what differs between Linux and Windows */
#ifdef _WIN32
#define PLATFORM WINDOWS
#define EXTENSION ".dll"
static void *open_library(char *path) {
    for (char *p = path; *p; p++)
        if (*p == '/') *p = '\\';
    return (void *)LoadLibraryA(path);
}

static void *symbol(void *lib, const char *name) {
    return (void *)GetProcAddress((HMODULE)lib, name);
}

static const char *library_error(void) {
    static char text[64];
    snprintf(text, sizeof text, "LoadLibrary failed, error %lu", (unsigned long)GetLastError());
    return text;
}
#else
#define PLATFORM LINUX
#define EXTENSION ".so"
static void *open_library(char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(void *lib, const char *name) { return dlsym(lib, name); }
static const char *library_error(void) { return dlerror(); }
#endif

/* ----------------------------------------------------- the host */
#define STEP 1e-3
#define MAX_EVENTS 16

static const char *STATE[12] = {"x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
                                "dphi", "dtheta", "dpsi"};

static char *read_text(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = malloc((size_t)n + 1);
    if (text && fread(text, 1, (size_t)n, f) != (size_t)n) { free(text); text = NULL; }
    if (text) text[n] = '\0';
    fclose(f);
    return text;
}

/* The value of attribute `name` in the XML tag that starts at `tag`. */
static int attribute(const char *tag, const char *name, char *out, size_t size) {
    char key[64];
    const char *end = strchr(tag, '>');
    snprintf(key, sizeof key, " %s=\"", name);
    const char *p = strstr(tag, key);
    if (!p || (end && p > end)) return 0;
    p += strlen(key);
    size_t n = strcspn(p, "\"");
    if (n >= size) return 0;
    memcpy(out, p, n);
    out[n] = '\0';
    return 1;
}

/* The value reference of the variable `name`, or exits. */
static Ref vr(const Fmu *f, const char *name) {
    char key[128], value[32];
    snprintf(key, sizeof key, VARIABLE, name);
    const char *tag = strstr(f->xml, key);
    if (!tag || !attribute(tag, "valueReference", value, sizeof value)) {
        fprintf(stderr, "%s: no variable '%s'\n", f->dir, name);
        exit(2);
    }
    return (Ref)strtoul(value, NULL, 10);
}

#define CHECK(call) do { if ((call) > WARNING) { \
    fprintf(stderr, "%s: %s failed\n", f->id, #call); exit(1); } } while (0)
#define LOAD(name) if (!(f->name = (TYPE(name) *)symbol(lib, PREFIX #name))) { \
    fprintf(stderr, "%s: missing %s%s\n", path, PREFIX, #name); exit(1); }

/* Load, instantiate and initialise the FMU extracted in `dir`. */
static void open_fmu(Fmu *f, const char *dir) {
    char path[8400];
    snprintf(f->dir, sizeof f->dir, "%s", dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f->xml = read_text(path);
    const char *root = f->xml ? strstr(f->xml, "<fmiModelDescription") : NULL;
    const char *cs = f->xml ? strstr(f->xml, "<CoSimulation") : NULL;
    if (!root || !cs || !attribute(root, TOKEN, f->token, sizeof f->token) ||
        !attribute(cs, "modelIdentifier", f->id, sizeof f->id)) {
        fprintf(stderr, "%s: not an extracted FMI %d.0 co-simulation FMU\n", dir, FMI_VERSION);
        exit(2);
    }
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM "/%s" EXTENSION, dir, f->id);
    void *lib = open_library(path);
    if (!lib) { fprintf(stderr, "%s: %s\n", path, library_error()); exit(1); }
    FUNCTIONS(LOAD)
    f->c = instantiate(f, dir);
    if (!f->c) { fprintf(stderr, "%s: instantiation failed\n", f->id); exit(1); }
    CHECK(enter_initialization(f));
}

static void close_fmu(Fmu *f) {
    CHECK(f->Terminate(f->c));
    f->FreeInstance(f->c);
    free(f->xml);
}

static void set(Fmu *f, const char *name, double value) {
    Ref r = vr(f, name);
    CHECK(set_real(f, &r, 1, &value));
}

/* The outputs `names` of `from` feeding the same-named inputs of `to`; the value references
   are looked up once, not at every step. */
typedef struct {
    Fmu *from, *to;
    int n;
    Ref src[12], dst[12];
} Link;

static Link link(Fmu *from, const char **names, int n, Fmu *to) {
    Link l = {from, to, n, {0}, {0}};
    for (int i = 0; i < n; i++) {
        l.src[i] = vr(from, names[i]);
        l.dst[i] = vr(to, names[i]);
    }
    return l;
}

/* One exchange over a link: get the reals of `from`, set those of `to`. */
static void transfer(const Link *l) {
    Real values[12];
    Fmu *f = l->from;
    CHECK(get_real(f, l->src, (size_t)l->n, values));
    f = l->to;
    CHECK(set_real(f, l->dst, (size_t)l->n, values));
}

static int single(int argc, char **argv) {
    if (argc < 5) {
        fprintf(stderr, "usage: %s fmu DIR STEP N INPUT=VALUE... OUTPUT\n", argv[0]);
        return 2;
    }
    Fmu fmu = {0}, *f = &fmu;
    open_fmu(f, argv[2]);
    double h = atof(argv[3]);
    int n = atoi(argv[4]);
    for (int i = 5; i < argc - 1; i++) {
        char *eq = strchr(argv[i], '=');
        if (!eq) { fprintf(stderr, "expected INPUT=VALUE, got %s\n", argv[i]); return 2; }
        *eq = '\0';
        set(f, argv[i], atof(eq + 1));
    }
    CHECK(f->ExitInitializationMode(f->c));
    Ref out = vr(f, argv[argc - 1]);
    for (int k = 0; k < n; k++) {
        Real value;
        CHECK(do_step(f, k * h, h));
        CHECK(get_real(f, &out, 1, &value));
        printf("%.17g %.17g\n", (k + 1) * h, value);
    }
    close_fmu(f);
    return 0;
}

/* Print t and the plant's 12 states (value references `r`, looked up once), the line formatted
   whole and written at once (a printf call per number: 1.5 times the time under Wine). */
static void print_state(Fmu *plant, const Ref *r, double t) {
    Real y[12];
    char line[13 * 32];  /* 13 numbers of at most 25 characters ("-1.2345678901234567e-308 ") */
    Fmu *f = plant;
    CHECK(get_real(f, r, 12, y));
    int n = snprintf(line, sizeof line, "%.17g", t);
    for (int i = 0; i < 12; i++)
        n += snprintf(line + n, sizeof line - (size_t)n, " %.17g", y[i]);
    line[n++] = '\n';
    fwrite(line, 1, (size_t)n, stdout);
}

static int loop(int argc, char **argv) {
    static const char *ATTITUDE[6] = {"phi", "theta", "psi", "dphi", "dtheta", "dpsi"};
    static const char *REFS[3] = {"phi_ref", "theta_ref", "psi_ref"};
    static const char *TORQUES[3] = {"tau_phi", "tau_theta", "tau_psi"};
    static const char *THRUST[1] = {"U1"};
    struct { long step; char input[64]; double value; } events[MAX_EVENTS];
    int n_events = 0;
    if (argc < 6) {
        fprintf(stderr, "usage: %s loop PLANT_DIR MPC_DIR HINF_DIR STOP [AT:INPUT=VALUE]...\n",
                argv[0]);
        return 2;
    }
    for (int i = 6; i < argc && n_events < MAX_EVENTS; i++, n_events++) {
        double at;
        if (sscanf(argv[i], "%lf:%63[^=]=%lf", &at, events[n_events].input,
                   &events[n_events].value) != 3) {
            fprintf(stderr, "expected AT:INPUT=VALUE, got %s\n", argv[i]);
            return 2;
        }
        events[n_events].step = (long)ceil(at / STEP - 1e-9);  /* first step starting >= AT */
    }
    Fmu plant = {0}, mpc = {0}, hinf = {0};
    open_fmu(&plant, argv[2]);
    open_fmu(&mpc, argv[3]);
    open_fmu(&hinf, argv[4]);
    Fmu *all[3] = {&mpc, &hinf, &plant};
    for (int i = 0; i < 3; i++) {
        Fmu *f = all[i];
        CHECK(f->ExitInitializationMode(f->c));
    }
    long n = lround(atof(argv[5]) / STEP);
    Ref state[12];
    for (int i = 0; i < 12; i++) state[i] = vr(&plant, STATE[i]);
    const Link to_mpc = link(&plant, STATE, 12, &mpc), refs = link(&mpc, REFS, 3, &hinf),
               attitude = link(&plant, ATTITUDE, 6, &hinf), thrust = link(&mpc, THRUST, 1, &plant),
               torques = link(&hinf, TORQUES, 3, &plant);
    print_state(&plant, state, 0.0);
    for (long k = 0; k < n; k++) {
        double t = k * STEP;
        for (int e = 0; e < n_events; e++)
            if (events[e].step == k) set(&plant, events[e].input, events[e].value);
        transfer(&to_mpc);  /* the E-SSPC samples at t0 + kT itself */
        Fmu *f = &mpc;
        CHECK(do_step(f, t, STEP));
        transfer(&refs);
        transfer(&attitude);
        f = &hinf;
        CHECK(do_step(f, t, STEP));
        transfer(&thrust);
        transfer(&torques);
        f = &plant;
        CHECK(do_step(f, t, STEP));
        print_state(&plant, state, (k + 1) * STEP);
    }
    for (int i = 0; i < 3; i++) close_fmu(all[i]);
    return 0;
}

int main(int argc, char **argv) {
    if (argc > 1 && strcmp(argv[1], "fmu") == 0) return single(argc, argv);
    if (argc > 1 && strcmp(argv[1], "loop") == 0) return loop(argc, argv);
    fprintf(stderr, "usage: %s fmu DIR STEP N INPUT=VALUE... OUTPUT\n"
                    "       %s loop PLANT_DIR MPC_DIR HINF_DIR STOP [AT:INPUT=VALUE]...\n",
            argv[0], argv[0]);
    return 2;
}
