/*
 * A minimal non-Python FMI 2.0 co-simulation host, used to test (and document) how the
 * quadcosim FMUs run outside Python: it loads binaries/linux64/<id>.so of an extracted FMU,
 * instantiates it, sets one real input, steps N times and prints one real output per step.
 *
 *   usage: minimal_host UNZIPPED_DIR MODEL_IDENTIFIER GUID STEP N VR_IN VALUE VR_OUT
 *
 * The FMU embeds Python: the host process must provide libpython (LD_PRELOAD) and tell the
 * interpreter where the standard library and numpy are (PYTHONHOME, PYTHONPATH); see
 * docs/fmus.md.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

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

#define GET(T, name) T *name = (T *)dlsym(lib, #name); if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
    if (argc != 9) {
        fprintf(stderr, "usage: %s DIR ID GUID STEP N VR_IN VALUE VR_OUT\n", argv[0]);
        return 2;
    }
    char path[4096], resources[4200];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    GET(fmi2InstantiateTYPE, fmi2Instantiate)
    GET(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    GET(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    GET(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    GET(fmi2SetRealTYPE, fmi2SetReal)
    GET(fmi2GetRealTYPE, fmi2GetReal)
    GET(fmi2DoStepTYPE, fmi2DoStep)
    GET(fmi2TerminateTYPE, fmi2Terminate)
    GET(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], resources, &callbacks,
                                      fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "instantiation failed\n"); return 1; }
    double h = atof(argv[4]);
    int n = atoi(argv[5]);
    fmi2ValueReference vr_in = (fmi2ValueReference)atoi(argv[6]);
    fmi2ValueReference vr_out = (fmi2ValueReference)atoi(argv[8]);
    fmi2Real value = atof(argv[7]), out = 0.0;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        fmi2EnterInitializationMode(c) > fmi2Warning ||
        fmi2ExitInitializationMode(c) > fmi2Warning) {
        fprintf(stderr, "initialisation failed\n");
        fmi2FreeInstance(c);
        return 1;
    }
    for (int k = 0; k < n; k++) {
        fmi2Status s = fmi2SetReal(c, &vr_in, 1, &value);
        if (s <= fmi2Warning) s = fmi2DoStep(c, k * h, h, fmi2True);
        if (s <= fmi2Warning) s = fmi2GetReal(c, &vr_out, 1, &out);
        if (s > fmi2Warning) { fprintf(stderr, "step %d failed with status %d\n", k, (int)s); return 1; }
        printf("%.17g %.17g\n", (k + 1) * h, out);
    }
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    return 0;
}
