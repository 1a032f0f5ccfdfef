/*
 * Compiled kernels of the quadrotor models: the plant's RK4 step (models/plant.py, with
 * models/rigid_body.py) in both of its modes, the H-infinity law with its reference filter,
 * error integral and torque saturation (models/hinf.py), and the in-process loop of
 * models/closed_loop.py between two E-SSPC samples.
 *
 * The Python modules are the reference; this file is the same arithmetic, operation for
 * operation and in the same order (C and Python both evaluate a + b * c * d as
 * a + ((b * c) * d)), so that it gives the same bits (tested over whole runs). For that it
 * is compiled with -O2 -ffp-contract=off (no fused multiply-add) and never -ffast-math, and
 * sin and cos are those of libm, as Python's math module calls them (-fno-builtin-sin
 * -fno-builtin-cos keeps the compiler from merging a sin and a cos into one sincos call).
 * Python's min and max are spelled out as the comparisons Python makes, so that signed
 * zeros and NaN come out the same. Constants that Python computes once (the gains k_d, k_i,
 * 1/omega_u^2, the filter's transition matrix) are passed in, never recomputed here.
 *
 * No Python API: the library is loaded with ctypes (models/kernels.py), by any Python.
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

/* Bumped whenever a structure below changes; models/kernels.py refuses another value. */
#define QC_ABI_VERSION 1

/* QuadrotorPlant: parameters, rotor mode, state and the last rotor allocation. */
typedef struct {
    double m, g, Ixx, Iyy, Izz;
    double internal_step;
    double l, yaw_coefficient, thrust_min, thrust_max;
    double efficiency[4];
    double state[12];
    double time;
    /* last rotor allocation (RotorAllocation): applied thrusts, U1, body moment */
    double thrusts[4];
    double applied_U1;
    double body_torque[3];
    int rotor_mode;
    int saturated;
} qc_plant;

/* HinfAttitudeController: nominal inertia, gains, reference filter, limits and state. */
typedef struct {
    double Ixx, Iyy, Izz;
    double kd, ki, r_inv;          /* k_d, k_i, 1/omega_u^2 */
    double step;
    double omega2, damping;        /* omega_f^2 and 2 zeta_f omega_f of the filter */
    double phi[4];                 /* filter transition ((a, b), (c, d)) */
    double gamma[2];               /* filter input gains */
    double tau_max[3];
    double eta_d[3], deta_d[3], integral[3];
    double last_eta_d[3], last_deta_d[3], last_dd[3];  /* last_reference */
    int torque_limits, anti_windup, initialised, unused;
} qc_hinf;

int qc_abi_version(void) { return QC_ABI_VERSION; }
size_t qc_plant_size(void) { return sizeof(qc_plant); }
size_t qc_hinf_size(void) { return sizeof(qc_hinf); }

/* ------------------------------------------------------------------ rigid body (eq. 10, 16) */

/* M(eta) of models.rigid_body.inertia_matrix, from sin/cos of phi and theta. */
static void inertia_matrix(double sp, double cp, double st, double ct, double Ixx, double Iyy,
                           double Izz, double M[3][3]) {
    double m13 = -Ixx * st;
    double m22 = Iyy * cp * cp + Izz * sp * sp;
    double m23 = (Iyy - Izz) * sp * cp * ct;
    double m33 = Ixx * st * st + (Iyy * sp * sp + Izz * cp * cp) * ct * ct;
    M[0][0] = Ixx; M[0][1] = 0.0; M[0][2] = m13;
    M[1][0] = 0.0; M[1][1] = m22; M[1][2] = m23;
    M[2][0] = m13; M[2][1] = m23; M[2][2] = m33;
}

/* C(eta, deta) of models.rigid_body.coriolis_matrix. */
static void coriolis_matrix(double sp, double cp, double st, double ct, double dphi,
                            double dtheta, double dpsi, double Ixx, double Iyy, double Izz,
                            double C[3][3]) {
    double d = Iyy - Izz;
    double scp = sp * cp;
    double c2p = cp * cp - sp * sp;
    double b = Ixx + d * c2p;
    double b_ = Ixx - d * c2p;
    double a = Iyy * sp * sp + Izz * cp * cp - Ixx;
    double ctst = ct * st;
    double ct2 = ct * ct;
    double c12 = -0.5 * b * ct * dpsi + d * scp * dtheta;
    double c13 = -0.5 * b * ct * dtheta - d * scp * ct2 * dpsi;
    double c21 = -c12;
    double c22 = -d * scp * dphi;
    double c23 = 0.5 * b * ct * dphi + a * ctst * dpsi;
    double c31 = -0.5 * b_ * ct * dtheta + d * scp * ct2 * dpsi;
    double c32 = -0.5 * b_ * ct * dphi - d * scp * st * dtheta - a * ctst * dpsi;
    double c33 = d * scp * ct2 * dphi - a * ctst * dtheta;
    C[0][0] = 0.0; C[0][1] = c12; C[0][2] = c13;
    C[1][0] = c21; C[1][1] = c22; C[1][2] = c23;
    C[2][0] = c31; C[2][1] = c32; C[2][2] = c33;
}

/* models.rigid_body.mat_vec */
static void mat_vec(double A[3][3], const double v[3], double out[3]) {
    out[0] = A[0][0] * v[0] + A[0][1] * v[1] + A[0][2] * v[2];
    out[1] = A[1][0] * v[0] + A[1][1] * v[1] + A[1][2] * v[2];
    out[2] = A[2][0] * v[0] + A[2][1] * v[1] + A[2][2] * v[2];
}

/* models.rigid_body.solve_symmetric3 (adjugate). */
static void solve_symmetric3(double A[3][3], const double rhs[3], double x[3]) {
    double a11 = A[0][0], a12 = A[0][1], a13 = A[0][2];
    double a22 = A[1][1], a23 = A[1][2];
    double a33 = A[2][2];
    double k11 = a22 * a33 - a23 * a23;
    double k12 = a13 * a23 - a12 * a33;
    double k13 = a12 * a23 - a13 * a22;
    double k22 = a11 * a33 - a13 * a13;
    double k23 = a12 * a13 - a11 * a23;
    double k33 = a11 * a22 - a12 * a12;
    double det = a11 * k11 + a12 * k12 + a13 * k13;
    double b1 = rhs[0], b2 = rhs[1], b3 = rhs[2];
    x[0] = (k11 * b1 + k12 * b2 + k13 * b3) / det;
    x[1] = (k12 * b1 + k22 * b2 + k23 * b3) / det;
    x[2] = (k13 * b1 + k23 * b2 + k33 * b3) / det;
}

/* ------------------------------------------------------------------------ plant (eq. 15, 17) */

/* QuadrotorPlant.derivatives */
static void derivatives(const qc_plant *p, const double s[12], double U1, const double torque[3],
                        const double force[3], int body_torque, double ds[12]) {
    double vx = s[3], vy = s[4], vz = s[5], phi = s[6], theta = s[7], psi = s[8];
    double dphi = s[9], dtheta = s[10], dpsi = s[11];
    double sp = sin(phi), cp = cos(phi), st = sin(theta), ct = cos(theta);
    double ss = sin(psi), cs = cos(psi);
    double inv_m = 1.0 / p->m;
    double ax = ((cs * st * cp + ss * sp) * U1 + force[0]) * inv_m;
    double ay = ((ss * st * cp - cs * sp) * U1 + force[1]) * inv_m;
    double az = -p->g + (ct * cp * U1 + force[2]) * inv_m;
    double t1 = torque[0], t2 = torque[1], t3 = torque[2];
    if (body_torque) { /* tau_eta = W^T tau_body */
        double n2 = cp * t2 - sp * t3;
        double n3 = -st * t1 + sp * ct * t2 + cp * ct * t3;
        t2 = n2;
        t3 = n3;
    }
    double M[3][3], C[3][3], rhs[3], dd[3];
    inertia_matrix(sp, cp, st, ct, p->Ixx, p->Iyy, p->Izz, M);
    coriolis_matrix(sp, cp, st, ct, dphi, dtheta, dpsi, p->Ixx, p->Iyy, p->Izz, C);
    rhs[0] = t1 - (C[0][1] * dtheta + C[0][2] * dpsi);
    rhs[1] = t2 - (C[1][0] * dphi + C[1][1] * dtheta + C[1][2] * dpsi);
    rhs[2] = t3 - (C[2][0] * dphi + C[2][1] * dtheta + C[2][2] * dpsi);
    solve_symmetric3(M, rhs, dd);
    ds[0] = vx; ds[1] = vy; ds[2] = vz;
    ds[3] = ax; ds[4] = ay; ds[5] = az;
    ds[6] = dphi; ds[7] = dtheta; ds[8] = dpsi;
    ds[9] = dd[0]; ds[10] = dd[1]; ds[11] = dd[2];
}

/* models.plant.generalised_to_body */
static void generalised_to_body(double phi, double theta, const double tau[3], double b[3]) {
    double sp = sin(phi), cp = cos(phi), st = sin(theta), ct = cos(theta);
    double t1 = tau[0], t2 = tau[1], t3 = tau[2];
    double b1 = t1;
    double r3 = (t3 + st * b1) / ct;
    b[0] = b1;
    b[1] = cp * t2 + sp * r3;
    b[2] = -sp * t2 + cp * r3;
}

/* min(max(f, lo), hi) as Python evaluates it: max returns its first argument unless the
 * second is greater, min unless the second is smaller. */
static double clip(double f, double lo, double hi) {
    double m = lo > f ? lo : f;
    return hi < m ? hi : m;
}

/* RotorMixer.allocate: the applied thrusts, U1 and body moment into p->thrusts & co. */
static void allocate(qc_plant *p, double U1, double tx, double ty, double tz) {
    double l = p->l, k = p->yaw_coefficient, lo = p->thrust_min, hi = p->thrust_max;
    double wanted[4] = {0.25 * U1 - 0.5 * ty / l + 0.25 * tz / k,
                        0.25 * U1 + 0.5 * tx / l - 0.25 * tz / k,
                        0.25 * U1 + 0.5 * ty / l + 0.25 * tz / k,
                        0.25 * U1 - 0.5 * tx / l - 0.25 * tz / k};
    int saturated = 0;
    for (int i = 0; i < 4; i++) {
        if (wanted[i] < lo || wanted[i] > hi) saturated = 1;
        p->thrusts[i] = clip(wanted[i], lo, hi) * p->efficiency[i];
    }
    double f1 = p->thrusts[0], f2 = p->thrusts[1], f3 = p->thrusts[2], f4 = p->thrusts[3];
    p->saturated = saturated;
    p->applied_U1 = f1 + f2 + f3 + f4;
    p->body_torque[0] = l * (f2 - f4);
    p->body_torque[1] = l * (f3 - f1);
    p->body_torque[2] = k * (f1 - f2 + f3 - f4);
}

/* QuadrotorPlant.step: integrate over [t, t + h] with the inputs held.
 * inputs: U1, tau_eta (3), disturbance force (3), disturbance moment (3).
 * Returns 0, or -1 (nothing changed) when ceil(h / internal_step) is not a usable number of
 * sub-steps: the caller then runs the Python step, which raises what it raises. */
int qc_plant_step(qc_plant *p, double h, const double inputs[10]) {
    double U1 = inputs[0], torque[3];
    const double *tau = inputs + 1, *force = inputs + 4, *dist_torque = inputs + 7;
    double steps = ceil(h / p->internal_step - 1e-9);
    if (!(steps <= 1e15)) return -1; /* NaN, or beyond what a Python loop would ever run */
    if (steps < 1.0) steps = 1.0;
    int body = 0;
    if (!p->rotor_mode) {
        torque[0] = tau[0] + dist_torque[0];
        torque[1] = tau[1] + dist_torque[1];
        torque[2] = tau[2] + dist_torque[2];
    } else {
        /* the rotors hold their thrusts over the step, allocated at the start attitude */
        double phi = p->state[6], theta = p->state[7], body_tau[3], d[3];
        generalised_to_body(phi, theta, tau, body_tau);
        allocate(p, U1, body_tau[0], body_tau[1], body_tau[2]);
        U1 = p->applied_U1;
        generalised_to_body(phi, theta, dist_torque, d);
        torque[0] = p->body_torque[0] + d[0];
        torque[1] = p->body_torque[1] + d[1];
        torque[2] = p->body_torque[2] + d[2];
        body = 1;
    }
    double dt = h / steps;
    double *s = p->state, k1[12], k2[12], k3[12], k4[12], tmp[12];
    for (double n = 0.0; n < steps; n += 1.0) {
        derivatives(p, s, U1, torque, force, body, k1);
        for (int i = 0; i < 12; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(p, tmp, U1, torque, force, body, k2);
        for (int i = 0; i < 12; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(p, tmp, U1, torque, force, body, k3);
        for (int i = 0; i < 12; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(p, tmp, U1, torque, force, body, k4);
        for (int i = 0; i < 12; i++)
            s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    p->time += h;
    return 0;
}

static int is_finite(double v) { return v - v == 0.0; }

/* The plant FMU's step (fmus/plant_fmu.py): inputs read from `in`, the 12 states written to
 * `out` and, in rotor mode, the 4 applied thrusts to `thrusts_out`. Returns 0; 1 when the
 * state became non-finite (nothing written); -1 as qc_plant_step. */
int qc_plant_step_io(qc_plant *p, double h, const double in[10], double out[12],
                     double thrusts_out[4]) {
    int status = qc_plant_step(p, h, in);
    if (status) return status;
    for (int i = 0; i < 12; i++)
        if (!is_finite(p->state[i])) return 1;
    memcpy(out, p->state, sizeof p->state);
    if (p->rotor_mode) memcpy(thrusts_out, p->thrusts, sizeof p->thrusts);
    return 0;
}

/* ------------------------------------------------------------------------ H-infinity (eq. 40) */

/* HinfAttitudeController.compute: tau from in = (ref (3), eta (3), deta (3)); advances the
 * state. */
void qc_hinf_compute(qc_hinf *c, const double in[9], double tau[3]) {
    const double *ref = in, *eta = in + 3, *deta = in + 6;
    if (!c->initialised) {
        for (int i = 0; i < 3; i++) {
            c->eta_d[i] = eta[i];
            c->deta_d[i] = 0.0;
        }
        c->initialised = 1;
    }
    double dd[3], e[3], de[3], ie[3];
    for (int i = 0; i < 3; i++) /* ReferenceFilter.acceleration */
        dd[i] = c->omega2 * (ref[i] - c->eta_d[i]) - c->damping * c->deta_d[i];
    for (int i = 0; i < 3; i++) {
        e[i] = c->eta_d[i] - eta[i];
        de[i] = c->deta_d[i] - deta[i];
        ie[i] = c->integral[i];
    }
    /* control_torque */
    double sp = sin(eta[0]), cp = cos(eta[0]), st = sin(eta[1]), ct = cos(eta[1]);
    double M[3][3], C[3][3], w[3], v[3], a[3], b[3], cv[3];
    inertia_matrix(sp, cp, st, ct, c->Ixx, c->Iyy, c->Izz, M);
    coriolis_matrix(sp, cp, st, ct, deta[0], deta[1], deta[2], c->Ixx, c->Iyy, c->Izz, C);
    for (int i = 0; i < 3; i++) w[i] = dd[i] + c->kd * de[i] + c->ki * e[i];
    mat_vec(M, w, a);
    for (int i = 0; i < 3; i++) v[i] = de[i] + c->kd * e[i] + c->ki * ie[i];
    mat_vec(C, v, b);
    mat_vec(C, deta, cv);
    for (int i = 0; i < 3; i++) tau[i] = a[i] + b[i] + c->r_inv * v[i] + cv[i];
    for (int i = 0; i < 3; i++) {
        c->last_eta_d[i] = c->eta_d[i];
        c->last_deta_d[i] = c->deta_d[i];
        c->last_dd[i] = dd[i];
    }
    double h = c->step;
    for (int i = 0; i < 3; i++) {
        int integrate = 1;
        if (c->torque_limits) { /* saturate_with_anti_windup */
            double clipped = clip(tau[i], -c->tau_max[i], c->tau_max[i]);
            if (c->anti_windup) integrate = clipped == tau[i] || e[i] * tau[i] <= 0.0;
            tau[i] = clipped;
        }
        c->integral[i] = integrate ? ie[i] + h * e[i] : ie[i];
    }
    for (int i = 0; i < 3; i++) { /* ReferenceFilter.advance */
        double position = c->eta_d[i], velocity = c->deta_d[i], r = ref[i];
        c->eta_d[i] = c->phi[0] * position + c->phi[1] * velocity + c->gamma[0] * r;
        c->deta_d[i] = c->phi[2] * position + c->phi[3] * velocity + c->gamma[1] * r;
    }
}

/* The H-infinity FMU's sample (fmus/hinf_fmu.py): from in = (ref, eta, deta) write
 * out = (tau, eta_d, integral of the error up to now). Returns 1 (nothing written) for a
 * non-finite moment, else 0. */
int qc_hinf_compute_io(qc_hinf *c, const double in[9], double out[9]) {
    double tau[3], integral[3];
    memcpy(integral, c->integral, sizeof integral);
    qc_hinf_compute(c, in, tau);
    for (int i = 0; i < 3; i++)
        if (!is_finite(tau[i])) return 1;
    for (int i = 0; i < 3; i++) {
        out[i] = tau[i];
        out[3 + i] = c->last_eta_d[i];
        out[6 + i] = integral[i];
    }
    return 0;
}

/* ----------------------------------------------------------------- in-process loop segment */

/* Row width of models.closed_loop without wind: t, 12 states, 7 E-SSPC outputs, 3 moments,
 * 3 filtered references, 6 disturbances. */
#define ROW 32

/* Base steps k0 .. k0 + n - 1 of models.closed_loop.simulate with the E-SSPC's outputs
 * mpc = (U1, phi_ref, theta_ref, psi_ref, x_ref, y_ref, z_ref) and the disturbances
 * dist = (forces (3), moments (3)) held: at each step the H-infinity law, the recorded row
 * (rows, n x ROW), the plant step. tau receives the last moments. Returns 0, or the plant
 * step's -1 (the caller then runs that step in Python). */
int qc_closed_loop_run(qc_plant *p, qc_hinf *c, const double mpc[7], const double dist[6],
                       long k0, long n, double h, double *rows, double tau[3]) {
    double inputs[10], in[9];
    inputs[0] = mpc[0];
    memcpy(in, mpc + 1, 3 * sizeof(double));
    memcpy(inputs + 4, dist, 6 * sizeof(double));
    for (long j = 0; j < n; j++) {
        double *row = rows + j * ROW, *s = p->state;
        memcpy(in + 3, s + 6, 6 * sizeof(double));
        qc_hinf_compute(c, in, tau);
        row[0] = (double)(k0 + j) * h;
        memcpy(row + 1, s, 12 * sizeof(double));
        memcpy(row + 13, mpc, 7 * sizeof(double));
        memcpy(row + 20, tau, 3 * sizeof(double));
        memcpy(row + 23, c->last_eta_d, 3 * sizeof(double));
        memcpy(row + 26, dist, 6 * sizeof(double));
        memcpy(inputs + 1, tau, 3 * sizeof(double));
        int status = qc_plant_step(p, h, inputs);
        if (status) return status;
    }
    return 0;
}
