/*
 * A minimal FMI 2.0 co-simulation master in plain C: how the quadcosim FMUs run in a host
 * without Python (docs/hosts.md), and a test of it (tests/fmus/test_host.py). No environment
 * variable is needed: the FMU binary brings up the Python it was built with.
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
 * FMUs); DIR is an FMU unzipped into a folder. Exit status 0, or 1 when an FMI call fails
 * (its messages go to stderr), 2 for bad arguments.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define STEP 1e-3
#define MAX_EVENTS 16

typedef struct {
    char dir[4096];
    char *xml;  /* modelDescription.xml */
    char guid[128], id[128];
    fmi2Component c;
    fmi2InstantiateTYPE *Instantiate;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2SetRealTYPE *SetReal;
    fmi2GetRealTYPE *GetReal;
    fmi2DoStepTYPE *DoStep;
    fmi2TerminateTYPE *Terminate;
    fmi2FreeInstanceTYPE *FreeInstance;
} Fmu;

static const char *STATE[12] = {"x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi",
                                "dphi", "dtheta", "dpsi"};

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
static fmi2ValueReference vr(const Fmu *f, const char *name) {
    char key[128], value[32];
    snprintf(key, sizeof key, "<ScalarVariable name=\"%s\"", name);
    const char *tag = strstr(f->xml, key);
    if (!tag || !attribute(tag, "valueReference", value, sizeof value)) {
        fprintf(stderr, "%s: no variable '%s'\n", f->dir, name);
        exit(2);
    }
    return (fmi2ValueReference)strtoul(value, NULL, 10);
}

#define CHECK(call) do { if ((call) > fmi2Warning) { \
    fprintf(stderr, "%s: %s failed\n", f->id, #call); exit(1); } } while (0)
#define LOAD(field) do { if (!(f->field = (fmi2##field##TYPE *)dlsym(lib, "fmi2" #field))) { \
    fprintf(stderr, "%s: missing fmi2%s\n", path, #field); exit(1); } } while (0)

/* Load, instantiate and initialise the FMU extracted in `dir`. */
static void open_fmu(Fmu *f, const char *dir) {
    char path[8400], resources[4200];
    snprintf(f->dir, sizeof f->dir, "%s", dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f->xml = read_text(path);
    const char *root = f->xml ? strstr(f->xml, "<fmiModelDescription") : NULL;
    const char *cs = f->xml ? strstr(f->xml, "<CoSimulation") : NULL;
    if (!root || !cs || !attribute(root, "guid", f->guid, sizeof f->guid) ||
        !attribute(cs, "modelIdentifier", f->id, sizeof f->id)) {
        fprintf(stderr, "%s: not an extracted FMI 2.0 co-simulation FMU\n", dir);
        exit(2);
    }
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, f->id);
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); exit(1); }
    LOAD(Instantiate); LOAD(SetupExperiment); LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode); LOAD(SetReal); LOAD(GetReal); LOAD(DoStep); LOAD(Terminate);
    LOAD(FreeInstance);
    f->c = f->Instantiate(f->id, fmi2CoSimulation, f->guid, resources, &callbacks, fmi2False,
                          fmi2False);
    if (!f->c) { fprintf(stderr, "%s: instantiation failed\n", f->id); exit(1); }
    CHECK(f->SetupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(f->EnterInitializationMode(f->c));
}

static void close_fmu(Fmu *f) {
    CHECK(f->Terminate(f->c));
    f->FreeInstance(f->c);
    free(f->xml);
}

static void set(Fmu *f, const char *name, double value) {
    fmi2ValueReference r = vr(f, name);
    CHECK(f->SetReal(f->c, &r, 1, &value));
}

/* The outputs `names` of `from` feeding the same-named inputs of `to`; the value references
   are looked up once, not at every step. */
typedef struct {
    Fmu *from, *to;
    int n;
    fmi2ValueReference src[12], dst[12];
} Link;

static Link link(Fmu *from, const char **names, int n, Fmu *to) {
    Link l = {from, to, n, {0}, {0}};
    for (int i = 0; i < n; i++) {
        l.src[i] = vr(from, names[i]);
        l.dst[i] = vr(to, names[i]);
    }
    return l;
}

/* One exchange over a link: fmi2GetReal of `from`, fmi2SetReal of `to`. */
static void transfer(const Link *l) {
    fmi2Real values[12];
    Fmu *f = l->from;
    CHECK(f->GetReal(f->c, l->src, (size_t)l->n, values));
    f = l->to;
    CHECK(f->SetReal(f->c, l->dst, (size_t)l->n, values));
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
    fmi2ValueReference out = vr(f, argv[argc - 1]);
    for (int k = 0; k < n; k++) {
        fmi2Real value;
        CHECK(f->DoStep(f->c, k * h, h, fmi2True));
        CHECK(f->GetReal(f->c, &out, 1, &value));
        printf("%.17g %.17g\n", (k + 1) * h, value);
    }
    close_fmu(f);
    return 0;
}

/* Print t and the plant's 12 states (value references `r`, looked up once). */
static void print_state(Fmu *plant, const fmi2ValueReference *r, double t) {
    fmi2Real y[12];
    Fmu *f = plant;
    CHECK(f->GetReal(f->c, r, 12, y));
    printf("%.17g", t);
    for (int i = 0; i < 12; i++) printf(" %.17g", y[i]);
    printf("\n");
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
    fmi2ValueReference state[12];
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
        CHECK(f->DoStep(f->c, t, STEP, fmi2True));
        transfer(&refs);
        transfer(&attitude);
        f = &hinf;
        CHECK(f->DoStep(f->c, t, STEP, fmi2True));
        transfer(&thrust);
        transfer(&torques);
        f = &plant;
        CHECK(f->DoStep(f->c, t, STEP, fmi2True));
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
