/*
 * QuadrotorPlant, native: the value references of config.h (fmus/variables.py) mapped to the
 * plant kernel of models/native/quadrotor_kernels.c, with the checks of the Python model
 * (models/parameters.py, models/plant.py) and the messages of the pythonfmu adapter
 * (fmus/plant_fmu.py).
 */
#include <math.h>
#include <string.h>

#include "model.h"
#include "libm_calls.h"
#include "quadrotor_kernels.inc"  /* models/native/quadrotor_kernels.c, as it is */

/* The kernel reads the 10 inputs, writes the 12 states and the 4 thrusts in place. */
#if VR_dist_tau_psi != VR_U1 + 9 || VR_dpsi != VR_x + 11 || VR_rotor_thrust_4 != VR_rotor_thrust_1 + 3 \
    || VR_dpsi0 != VR_x0 + 11 || VR_rotor_efficiency_4 != VR_rotor_efficiency_1 + 3
#error "the plant's inputs, states, thrusts, initial states or efficiencies are not contiguous"
#endif

const size_t qc_model_size = sizeof(qc_plant);

/* models.parameters._positive */
static int positive(qc_instance *inst, const char *name, double value) {
    if (qc_is_finite(value) && value > 0.0) return 1;
    qc_fail(inst, "parameter '%s' must be a finite number > 0, got %s", name,
            qc_repr(inst, value));
    return 0;
}

/* RotorMixer: 4 values in [0, 1] */
static int efficiencies(qc_instance *inst, const double e[4]) {
    for (int i = 0; i < 4; i++)
        if (!(e[i] >= 0.0 && e[i] <= 1.0)) {
            qc_fail(inst, "parameter 'rotor_efficiency' must be 4 values in [0, 1], got "
                    "(%s, %s, %s, %s)", qc_repr(inst, e[0]), qc_repr(inst, e[1]),
                    qc_repr(inst, e[2]), qc_repr(inst, e[3]));
            return 0;
        }
    return 1;
}

int qc_model_setup(qc_instance *inst, void *model) {
    qc_plant *p = (qc_plant *)model;
    const double *v = QC_REAL_VALUES(inst);
    int rotor_mode = QC_INTEGER_VALUES(inst)[VR_rotor_mode];
    double *out = QC_REAL_VALUES(inst);
    /* QuadrotorParameters.validate, then QuadrotorPlant's internal step, then RotorMixer */
    if (!positive(inst, "m", v[VR_m]) || !positive(inst, "l", v[VR_l])
        || !positive(inst, "Ixx", v[VR_Ixx]) || !positive(inst, "Iyy", v[VR_Iyy])
        || !positive(inst, "Izz", v[VR_Izz]))
        return -1;
    if (!(qc_is_finite(v[VR_g]) && v[VR_g] >= 0.0)) {
        qc_fail(inst, "parameter 'g' must be a finite number >= 0, got %s",
                qc_repr(inst, v[VR_g]));
        return -1;
    }
    if (!(qc_is_finite(v[VR_internal_step]) && v[VR_internal_step] >= 1e-6)) {
        qc_fail(inst, "parameter 'internal_step' must be a finite number >= 1e-06 s, got %s",
                qc_repr(inst, v[VR_internal_step]));
        return -1;
    }
    if (rotor_mode) {
        if (!(qc_is_finite(v[VR_thrust_min]) && v[VR_thrust_min] >= 0.0)) {
            qc_fail(inst, "parameter 'thrust_min' must be a finite number >= 0, got %s",
                    qc_repr(inst, v[VR_thrust_min]));
            return -1;
        }
        if (!(qc_is_finite(v[VR_thrust_max]) && v[VR_thrust_max] > v[VR_thrust_min])) {
            qc_fail(inst, "parameter 'thrust_max' must be a finite number > thrust_min = %s, "
                    "got %s", qc_repr(inst, v[VR_thrust_min]), qc_repr(inst, v[VR_thrust_max]));
            return -1;
        }
        if (!positive(inst, "yaw_coefficient", v[VR_yaw_coefficient])
            || !efficiencies(inst, &v[VR_rotor_efficiency_1]))
            return -1;
    }
    /* models.kernels.CompiledPlant */
    memset(p, 0, sizeof *p);
    p->m = v[VR_m];
    p->g = v[VR_g];
    p->Ixx = v[VR_Ixx];
    p->Iyy = v[VR_Iyy];
    p->Izz = v[VR_Izz];
    p->internal_step = v[VR_internal_step];
    p->rotor_mode = rotor_mode;
    if (rotor_mode) {
        p->l = v[VR_l];
        p->yaw_coefficient = v[VR_yaw_coefficient];
        p->thrust_min = v[VR_thrust_min];
        p->thrust_max = v[VR_thrust_max];
        memcpy(p->efficiency, &v[VR_rotor_efficiency_1], sizeof p->efficiency);
    }
    memcpy(p->state, &v[VR_x0], sizeof p->state);
    p->time = 0.0;
    /* calculated parameter and initial outputs (fmus/plant_fmu.py) */
    out[VR_hover_thrust] = p->m * p->g;
    memcpy(&out[VR_x], p->state, sizeof p->state);
    for (int i = 0; i < 4; i++) out[VR_rotor_thrust_1 + i] = 0.0;
    return 0;
}

int qc_model_step(qc_instance *inst, void *model, double t, double h) {
    qc_plant *p = (qc_plant *)model;
    double *v = QC_REAL_VALUES(inst);
    int status = qc_plant_step_io(p, h, &v[VR_U1], &v[VR_x], &v[VR_rotor_thrust_1]);
    if (status < 0) {
        qc_fail(inst, "communication step %s s needs more than 1e15 RK4 steps of internal_step "
                "= %s s", qc_repr(inst, h), qc_repr(inst, p->internal_step));
        return -1;
    }
    if (status > 0) {
        qc_fail(inst, "the plant state became non-finite at t = %s s", qc_repr(inst, t + h));
        return -1;
    }
    return 0;
}

int qc_model_sample(qc_instance *inst, void *model, double t) {
    (void)inst; (void)model; (void)t;  /* a continuous model */
    return 0;
}

int qc_model_tunable_changed(qc_instance *inst, void *model, unsigned vr) {
    qc_plant *p = (qc_plant *)model;
    const double *v = QC_REAL_VALUES(inst);
    (void)vr;  /* rotor_efficiency_1 .. _4, the tunable parameters */
    if (!p->rotor_mode) return 0;  /* used in rotor mode only */
    if (!efficiencies(inst, &v[VR_rotor_efficiency_1])) return -1;
    memcpy(p->efficiency, &v[VR_rotor_efficiency_1], sizeof p->efficiency);
    return 0;
}

void qc_model_release(qc_instance *inst) {
    (void)inst;  /* nothing allocated: the model lives in its bytes */
}

int qc_model_restored(qc_instance *inst, void *model) {
    (void)inst; (void)model;  /* the bytes are the whole model */
    return 0;
}
