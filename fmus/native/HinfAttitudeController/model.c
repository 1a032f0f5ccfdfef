/*
 * HinfAttitudeController, native: the value references of config.h (fmus/variables.py)
 * mapped to the H-infinity kernel of models/native/quadrotor_kernels.c, with the checks of
 * the Python model (models/parameters.py HinfParameters.validate) and the messages of the
 * pythonfmu adapter (fmus/hinf_fmu.py). The constants the Python model computes once (the
 * gains k_d, k_i, 1/omega_u^2, the reference filter's exact discretisation) are computed here
 * in the same operations and order (models/hinf.py ReferenceFilter, models/discretise.py
 * expm, models/fixed_order.py matmul and norm1), so that the kernel gets the same bits.
 * A sampled-data model: the layers call qc_model_sample at the instants t0 + kT.
 */
#include <math.h>
#include <string.h>

#include "model.h"
#include "libm_calls.h"
#include "quadrotor_kernels.inc"  /* models/native/quadrotor_kernels.c, as it is */

/* The kernel reads the 9 inputs and writes the 9 outputs in place. */
#if VR_dpsi != VR_phi_ref + 8 || VR_int_e_psi != VR_tau_phi + 8 || VR_tau_max_psi != VR_tau_max_phi + 2
#error "the H-infinity controller's inputs, outputs or bounds are not contiguous"
#endif

const size_t qc_model_size = sizeof(qc_hinf);

static int positive(qc_instance *inst, const char *name, double value) {
    if (qc_is_finite(value) && value > 0.0) return 1;
    qc_fail(inst, "parameter '%s' must be a finite number > 0, got %s", name,
            qc_repr(inst, value));
    return 0;
}

/* models.fixed_order.matmul: element (i, j) summed as ((0 + a_i0 b_0j) + a_i1 b_1j) + a_i2 b_2j */
static void matmul3(const double a[3][3], const double b[3][3], double out[3][3]) {
    double result[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double sum = 0.0;
            for (int k = 0; k < 3; k++) sum += a[i][k] * b[k][j];
            result[i][j] = sum;
        }
    memcpy(out, result, sizeof result);
}

/* models.discretise.expm of a 3x3 matrix: scaling and squaring of the Taylor series to degree
 * 19, after scaling the 1-norm (models.fixed_order.norm1) to at most 0.25. 0, or -1 when the
 * norm is not finite (the Python model raises OverflowError there). */
static int expm3(const double a[3][3], double out[3][3]) {
    double sums[3] = {0.0, 0.0, 0.0}, norm, s[3][3], result[3][3], term[3][3];
    int squarings = 0;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) sums[j] += fabs(a[i][j]);
    norm = sums[0];
    for (int j = 1; j < 3; j++)
        if (sums[j] > norm || sums[j] != sums[j]) norm = sums[j];  /* numpy's max: NaN wins */
    if (norm != norm) norm = 0.0 / 0.0;
    if (norm > 0.25) {
        double exponent = qc_libm_log2(norm / 0.25);
        if (!qc_is_finite(exponent)) return -1;
        squarings = (int)ceil(exponent);
        if (squarings < 0) squarings = 0;
    }
    {
        double scale = qc_libm_pow(2.0, (double)squarings);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) s[i][j] = a[i][j] / scale;
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) result[i][j] = term[i][j] = i == j ? 1.0 : 0.0;
    for (int k = 1; k < 20; k++) {
        matmul3(term, s, term);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                term[i][j] = term[i][j] / (double)k;
                result[i][j] = result[i][j] + term[i][j];
            }
    }
    for (int n = 0; n < squarings; n++) matmul3(result, result, result);
    memcpy(out, result, sizeof result);
    return 0;
}

int qc_model_setup(qc_instance *inst, void *model) {
    qc_hinf *c = (qc_hinf *)model;
    double *v = QC_REAL_VALUES(inst);
    const int *iv = QC_INTEGER_VALUES(inst);
    double step = v[VR_sample_time], omega = v[VR_ref_filter_omega], zeta = v[VR_ref_filter_zeta];
    double a[3][3], e[3][3];
    int torque_limits = iv[VR_torque_limits], anti_windup = iv[VR_anti_windup];
    /* HinfParameters.validate */
    if (!positive(inst, "w1", v[VR_w1]) || !positive(inst, "w2", v[VR_w2])
        || !positive(inst, "w3", v[VR_w3]) || !positive(inst, "wu", v[VR_wu])
        || !positive(inst, "Ixx", v[VR_Ixx]) || !positive(inst, "Iyy", v[VR_Iyy])
        || !positive(inst, "Izz", v[VR_Izz]) || !positive(inst, "ref_filter_omega", omega)
        || !positive(inst, "ref_filter_zeta", zeta)
        || !positive(inst, "tau_max_phi", v[VR_tau_max_phi])
        || !positive(inst, "tau_max_theta", v[VR_tau_max_theta])
        || !positive(inst, "tau_max_psi", v[VR_tau_max_psi]))
        return -1;
    if (anti_windup && !torque_limits) {
        qc_fail(inst, "parameter 'anti_windup' must be used with torque_limits = true (it acts "
                "while the command is saturated), got True");
        return -1;
    }
    /* ReferenceFilter: e^{A step} of the filter augmented with the held reference */
    a[0][0] = 0.0 * step; a[0][1] = 1.0 * step; a[0][2] = 0.0 * step;
    a[1][0] = -qc_libm_pow(omega, 2.0) * step;
    a[1][1] = -2.0 * zeta * omega * step;
    a[1][2] = qc_libm_pow(omega, 2.0) * step;
    a[2][0] = a[2][1] = a[2][2] = 0.0 * step;
    if (expm3(a, e)) {
        qc_fail(inst, "parameter 'ref_filter_omega' = %s with sample_time = %s s overflows the "
                "reference filter's discretisation", qc_repr(inst, omega), qc_repr(inst, step));
        return -1;
    }
    /* models.kernels.CompiledHinf */
    memset(c, 0, sizeof *c);
    c->Ixx = v[VR_Ixx];
    c->Iyy = v[VR_Iyy];
    c->Izz = v[VR_Izz];
    c->kd = sqrt(qc_libm_pow(v[VR_w2], 2.0) + 2.0 * v[VR_w1] * v[VR_w3]) / v[VR_w1];
    c->ki = v[VR_w3] / v[VR_w1];
    c->r_inv = 1.0 / qc_libm_pow(v[VR_wu], 2.0);
    c->step = step;
    c->omega2 = qc_libm_pow(omega, 2.0);
    c->damping = 2.0 * zeta * omega;
    c->phi[0] = e[0][0];
    c->phi[1] = e[0][1];
    c->phi[2] = e[1][0];
    c->phi[3] = e[1][1];
    c->gamma[0] = e[0][2];
    c->gamma[1] = e[1][2];
    c->torque_limits = torque_limits != 0;
    c->anti_windup = anti_windup != 0;
    memcpy(c->tau_max, &v[VR_tau_max_phi], sizeof c->tau_max);
    /* calculated parameters (fmus/hinf_fmu.py: HinfParameters.kd, .ki) */
    v[VR_kd] = c->kd;
    v[VR_ki] = c->ki;
    return 0;
}

int qc_model_step(qc_instance *inst, void *model, double t, double h) {
    (void)inst; (void)model; (void)t; (void)h;  /* sampled-data: the layers call the sample */
    return 0;
}

int qc_model_sample(qc_instance *inst, void *model, double t) {
    double *v = QC_REAL_VALUES(inst);
    if (qc_hinf_compute_io((qc_hinf *)model, &v[VR_phi_ref], &v[VR_tau_phi])) {
        qc_fail(inst, "the attitude controller produced a non-finite moment at t = %s s",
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
