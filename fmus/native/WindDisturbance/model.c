/*
 * WindDisturbance, native: the value references of config.h (fmus/variables.py) mapped to the
 * wind kernel of models/native/wind_kernel.c (the seeded Dryden turbulence, the gust and the
 * drag force, with numpy's SeedSequence and PCG64: the Python model's random stream), with
 * the checks of the Python model (models/wind.py WindParameters.validate, in its order) and
 * the messages of the pythonfmu adapter (fmus/wind_fmu.py). A sampled-data model: the
 * layers call qc_model_sample at the instants t0 + kT.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "model.h"
#include "libm_calls.h"
#include "wind_kernel.inc"  /* models/native/wind_kernel.c, as it is */

/* The kernel reads the 3 inputs and writes the 6 outputs in place. */
#if VR_vz != VR_vx + 2 || VR_wind_z != VR_dist_fx + 5
#error "the wind's inputs or outputs are not contiguous"
#endif

const size_t qc_model_size = sizeof(qc_wind);

/* The value of the Real parameter called `name` (the kernel's check names one). */
static double value_of(qc_instance *inst, const char *name) {
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++)
        if (strcmp(qc_variables[vr].name, name) == 0) return QC_REAL_VALUES(inst)[vr];
    return 0.0;
}

static void axes(double out[3], const double *v, int x, int y, int z) {
    out[0] = v[x];
    out[1] = v[y];
    out[2] = v[z];
}

int qc_model_setup(qc_instance *inst, void *model) {
    qc_wind *w = (qc_wind *)model;
    const double *v = QC_REAL_VALUES(inst);
    int seed = QC_INTEGER_VALUES(inst)[VR_seed];
    const char *bad, *expected = "";
    uint32_t word;
    /* models.kernels.CompiledWind */
    memset(w, 0, sizeof *w);
    axes(w->mean, v, VR_mean_wind_x, VR_mean_wind_y, VR_mean_wind_z);
    axes(w->sigma, v, VR_sigma_u, VR_sigma_v, VR_sigma_w);
    axes(w->scale_length, v, VR_scale_length_u, VR_scale_length_v, VR_scale_length_w);
    w->airspeed = v[VR_turbulence_airspeed];
    w->gust_start = v[VR_gust_start];
    w->gust_duration = v[VR_gust_duration];
    axes(w->gust_amplitude, v, VR_gust_x, VR_gust_y, VR_gust_z);
    w->air_density = v[VR_air_density];
    axes(w->drag_area, v, VR_drag_area_x, VR_drag_area_y, VR_drag_area_z);
    axes(w->linear_drag, v, VR_linear_drag_x, VR_linear_drag_y, VR_linear_drag_z);
    w->step = v[VR_sample_time];
    /* WindParameters.validate: the vectors, turbulence_airspeed, then the seed, then the
     * scalars after it (the kernel checks all but the seed, in that order) */
    bad = qc_wind_check(w, &expected);
    if (seed < 0 && (!bad || (strcmp(bad, "gust_start") == 0 || strcmp(bad, "gust_duration") == 0
                              || strcmp(bad, "air_density") == 0
                              || strcmp(bad, "sample_time") == 0))) {
        qc_fail(inst, "parameter 'seed' must be an integer >= 0, got %d", seed);
        return -1;
    }
    if (bad) {
        qc_fail(inst, "parameter '%s' must be %s, got %s", bad, expected,
                qc_repr(inst, value_of(inst, bad)));
        return -1;
    }
    word = (uint32_t)seed;
    if (qc_wind_init(w, &word, 1)) {
        qc_fail(inst, "the wind's turbulence filters cannot be built for these parameters "
                "(their exact discretisation is not finite)");
        return -1;
    }
    return 0;
}

int qc_model_step(qc_instance *inst, void *model, double t, double h) {
    (void)inst; (void)model; (void)t; (void)h;  /* sampled-data: the layers call the sample */
    return 0;
}

int qc_model_sample(qc_instance *inst, void *model, double t) {
    double *v = QC_REAL_VALUES(inst);
    if (qc_wind_sample_io((qc_wind *)model, t, &v[VR_vx], &v[VR_dist_fx])) {
        qc_fail(inst, "the wind model produced a non-finite value at t = %s s",
                qc_repr(inst, t));
        return -1;
    }
    return 0;
}

int qc_model_tunable_changed(qc_instance *inst, void *model, unsigned vr) {
    (void)inst; (void)model; (void)vr;  /* no tunable parameters */
    return 0;
}

void qc_model_release(qc_instance *inst) {
    (void)inst;  /* nothing allocated: the model lives in its bytes */
}

int qc_model_restored(qc_instance *inst, void *model) {
    (void)inst; (void)model;  /* the bytes are the whole model */
    return 0;
}
