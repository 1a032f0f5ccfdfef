/*
 * The E-SSPC of models/esspc.py (paper section 3, eqs. 18-27) with the enhanced mode's
 * feed-forward lead and disturbance observer (docs/tracking.md): the horizon problems built
 * once (prediction_matrices, HorizonProblem), and per sample the virtual vehicle's inputs,
 * the normal equations G = b^2 M + diag(r), f = b F x(k), the fixed-order Cholesky solve of
 * the unconstrained law or the bounded QP of the constrained mode, and the inversion of eq. 19.
 *
 * The Python is the reference; this is its arithmetic in its order: every sum of
 * models/fixed_order.py (matmul and matvec: s = 0.0, s += a * b in k order; the Cholesky
 * factor, forward and back substitution in the orders of cholesky_solve), every Python line
 * term for term (T / m * cos(theta) * cos(phi) is ((T / m) * cos theta) * cos phi in both),
 * Python's max as the comparison it makes. Compiled with -O2 -ffp-contract=off
 * -fno-fast-math -fno-builtin-sin -fno-builtin-cos and libm, it gives the same bits
 * (tests/models/test_esspc_kernel.py, over whole runs of every E-SSPC scenario).
 *
 * The constrained mode's QP goes to the solver in qc_esspc.qp: in-process and in the
 * pythonfmu FMUs models/kernels.py sets it to the Python model's own bounded_qp (the daqp
 * package's DAQP), so that the bits are those of the reference. Compiled with -DQC_WITH_DAQP
 * and DAQP's C sources (csrc/ of the daqp source distribution, MIT), the kernel calls
 * daqp_quadprog itself when no solver is set: what a host without Python links.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "quadcosim_kernels.h"

#ifdef QC_WITH_DAQP
#include "api.h"
#endif

int qc_esspc_abi_version(void) { return QC_ESSPC_ABI_VERSION; }
size_t qc_esspc_size(void) { return sizeof(qc_esspc); }
size_t qc_horizon_size(void) { return sizeof(qc_horizon); }

int qc_esspc_has_daqp(void) {
#ifdef QC_WITH_DAQP
    return 1;
#else
    return 0;
#endif
}

/* ------------------------------------------------------- fixed-order algebra (fixed_order) */

/* matmul: out (r x c) = A (r x k) B (k x c), each element ((0 + a_i0 b_0j) + a_i1 b_1j) + ... */
static void matmul(int r, int k, int c, const double *A, const double *B, double *out) {
    for (int i = 0; i < r; i++)
        for (int j = 0; j < c; j++) {
            double s = 0.0;
            for (int l = 0; l < k; l++) s += A[i * k + l] * B[l * c + j];
            out[i * c + j] = s;
        }
}

/* cholesky_solve: x with G x = b (G n x n, lower triangle read) by G = L L',
 * l_jj = sqrt(g_jj - l_j0^2 - ...), l_rj = (g_rj - l_r0 l_j0 - ...) / l_jj, then
 * y_r = (b_r - l_r0 y_0 - ...) / l_rr and x_r = (y_r - l_n-1,r x_n-1 - ... ) / l_rr.
 * L overwrites G's lower triangle; x holds b on entry. Returns 0, or
 * QC_ESSPC_NOT_POSITIVE_DEFINITE for a finite pivot <= 0 (a NaN pivot gives NaN, as the
 * Python does, for the caller's divergence check). */
static int cholesky_solve(int n, double *L, double *x) {
    for (int j = 0; j < n; j++) {
        double pivot = L[j * n + j];
        for (int i = 0; i < j; i++) pivot -= L[j * n + i] * L[j * n + i];
        if (pivot <= 0.0 && isfinite(pivot)) return QC_ESSPC_NOT_POSITIVE_DEFINITE;
        double l = pivot > 0.0 ? sqrt(pivot) : NAN;
        L[j * n + j] = l;
        for (int r = j + 1; r < n; r++) {
            double s = L[r * n + j];
            for (int i = 0; i < j; i++) s -= L[r * n + i] * L[j * n + i];
            L[r * n + j] = s / l;
        }
    }
    for (int r = 0; r < n; r++) {
        double s = x[r];
        for (int i = 0; i < r; i++) s -= L[r * n + i] * x[i];
        x[r] = s / L[r * n + r];
    }
    for (int r = n - 1; r >= 0; r--) {
        double s = x[r];
        for (int i = n - 1; i > r; i--) s -= L[i * n + r] * x[i];
        x[r] = s / L[r * n + r];
    }
    return 0;
}

/* ------------------------------------------------------------ horizon problem (eqs. 24-27) */

/* prediction_matrices and HorizonProblem.__init__: with the powers A^0 = I, A^(j+1) =
 * A A^j, P's block j is A^j and H0's block (j, min(i, Nu - 1)) accumulates A^(j-1-i) B0 over
 * i = 0 .. j - 1 in that order (eq. 25); then with q and r the weights tiled over the
 * horizons, M = (H0' diag q) H0 and F = (H0' diag q) P (the product h_ki q_k rounded first). */
static int horizon_init(qc_horizon *h, int n, int p, const double *A, const double *B0,
                        const double *q_diag, const double *r_diag, int N2, int Nu) {
    int k = Nu * p, rows = N2 * n;
    h->n = n, h->p = p, h->N2 = N2, h->Nu = Nu, h->k = k;
    h->M = malloc(sizeof(double) * k * k);
    h->F = malloc(sizeof(double) * k * n);
    h->r = malloc(sizeof(double) * k);
    double *powers = malloc(sizeof(double) * (N2 + 1) * n * n);
    double *P = malloc(sizeof(double) * rows * n);
    double *H0 = calloc((size_t)rows * k, sizeof(double));
    double *H0tQ = calloc((size_t)k * rows, sizeof(double));
    double *block = malloc(sizeof(double) * n * p);
    int status = 0;
    if (!h->M || !h->F || !h->r || !powers || !P || !H0 || !H0tQ || !block) {
        status = QC_ESSPC_NO_MEMORY;
        goto done;
    }
    for (int i = 0; i < n * n; i++) powers[i] = i % (n + 1) == 0 ? 1.0 : 0.0;
    for (int j = 0; j < N2; j++) matmul(n, n, n, A, powers + j * n * n, powers + (j + 1) * n * n);
    for (int j = 1; j <= N2; j++) {
        memcpy(P + (j - 1) * n * n, powers + j * n * n, sizeof(double) * n * n);
        for (int i = 0; i < j; i++) {
            int column = i < Nu - 1 ? i : Nu - 1;
            matmul(n, n, p, powers + (j - 1 - i) * n * n, B0, block);
            for (int a = 0; a < n; a++)
                for (int b = 0; b < p; b++)
                    H0[((j - 1) * n + a) * k + column * p + b] += block[a * p + b];
        }
    }
    for (int i = 0; i < k; i++)
        for (int l = 0; l < rows; l++) H0tQ[i * rows + l] = H0[l * k + i] * q_diag[l % n];
    matmul(k, rows, k, H0tQ, H0, h->M);
    matmul(k, rows, n, H0tQ, P, h->F);
    for (int i = 0; i < k; i++) h->r[i] = r_diag[i % p];
done:
    free(powers), free(P), free(H0), free(H0tQ), free(block);
    return status;
}

static void horizon_free(qc_horizon *h) {
    free(h->M), free(h->F), free(h->r);
    h->M = h->F = h->r = NULL;
}

/* HorizonProblem.normal_equations: G = (b b) M with r added to its diagonal, f = b (F x0). */
static void normal_equations(const qc_horizon *h, double b, const double *x0, double *G,
                             double *f) {
    int k = h->k, n = h->n;
    double bb = b * b;
    for (int i = 0; i < k * k; i++) G[i] = bb * h->M[i];
    for (int i = 0; i < k; i++) G[i * k + i] += h->r[i];
    for (int i = 0; i < k; i++) {
        double s = 0.0;
        for (int l = 0; l < n; l++) s += h->F[i * n + l] * x0[l];
        f[i] = b * s;
    }
}

#ifdef QC_WITH_DAQP
/* bounded_qp by DAQP's C API, as the daqp package's solve() calls it: no general
 * constraints, the bounds as simple bounds, default settings; exit flag < 1 is a failure. */
int qc_daqp_bounded_qp(void *context, int n, const double *G, const double *f,
                       const double *lower, const double *upper, double *x) {
    (void)context;
    int *sense = calloc((size_t)n, sizeof(int));
    double *lam = malloc(sizeof(double) * n);
    if (!sense || !lam) {
        free(sense), free(lam);
        return -1;
    }
    DAQPProblem qp = {n, n, n, (c_float *)G, (c_float *)f, NULL, (c_float *)upper,
                      (c_float *)lower, sense, NULL, 0, 0};
    DAQPSettings settings;
    daqp_default_settings(&settings);
    DAQPResult result = {x, lam, 0, 0, 0, 0, 0, 0, 0};
    daqp_quadprog(&result, &qp, &settings);
    free(sense), free(lam);
    return result.exitflag < 1 ? (result.exitflag == 0 ? -100 : result.exitflag) : 0;
}
#endif

/* HorizonProblem.moves (eq. 26/27 with zero error references: U = -G^-1 f) or, constrained,
 * bounded_moves between lower and upper (set in the workspace by the caller). Returns the
 * moves in w->x. */
static int solve_moves(qc_esspc *c, const qc_horizon *h, double b, const double *x0) {
    int k = h->k;
    double *G = c->work, *f = G + k * k, *x = f + k, *lower = x + k, *upper = lower + k;
    normal_equations(h, b, x0, G, f);
    if (!c->constrained) {
        for (int i = 0; i < k; i++) x[i] = -f[i];
        return cholesky_solve(k, G, x);
    }
    if (c->qp == NULL) return QC_ESSPC_NO_SOLVER;
    int status = c->qp(c->qp_context, k, G, f, lower, upper, x);
    if (status) {
        c->qp_status = status;
        return QC_ESSPC_QP_FAILED;
    }
    return 0;
}

/* ------------------------------------------------------------------------------- E-SSPC */

/* Where solve_moves reads the bounds of a problem of k unknowns (lower, then upper). */
static double *bounds(qc_esspc *c, int k) { return c->work + k * k + 2 * k; }

/* Allocate and build both horizon problems from the parameters (ESSPCController.__init__:
 * the error models' A of eqs. 22 and 23 at sample time T, B0 the input pattern for b = 1). */
int qc_esspc_init(qc_esspc *c) {
    double T = c->T;
    double Az[4] = {1.0, T, 0.0, 1.0}, Bz[2] = {0.0, 1.0};
    double Axy[16] = {1.0, T, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                      0.0, 0.0, 1.0, T, 0.0, 0.0, 0.0, 1.0};
    double Bxy[8] = {0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0};
    double Rz[1] = {c->Rz};
    c->height.M = c->height.F = c->height.r = NULL;
    c->xy.M = c->xy.F = c->xy.r = NULL;
    c->work = NULL;
    int status = horizon_init(&c->height, 2, 1, Az, Bz, c->Qz, Rz, c->N2_z, c->Nu_z);
    if (!status) status = horizon_init(&c->xy, 4, 2, Axy, Bxy, c->Qxy, c->Rxy, c->N2_xy,
                                       c->Nu_xy);
    int k = c->height.k > c->xy.k ? c->height.k : c->xy.k;
    if (!status) {
        c->work = malloc(sizeof(double) * (k * k + 5 * k));
        if (!c->work) status = QC_ESSPC_NO_MEMORY;
    }
#ifdef QC_WITH_DAQP
    if (c->qp == NULL) c->qp = qc_daqp_bounded_qp;
#endif
    if (status) qc_esspc_free(c);
    return status;
}

void qc_esspc_free(qc_esspc *c) {
    horizon_free(&c->height);
    horizon_free(&c->xy);
    free(c->work);
    c->work = NULL;
}

/* thrust_acceleration: (U1/m) R_I e3 of eq. 15, gravity excluded. */
static void thrust_acceleration(double U1, double m, double phi, double theta, double psi,
                                double a_out[3]) {
    double sp = sin(phi), cp = cos(phi), st = sin(theta), ct = cos(theta);
    double ss = sin(psi), cs = cos(psi);
    double a = U1 / m;
    a_out[0] = a * (cs * st * cp + ss * sp);
    a_out[1] = a * (ss * st * cp - cs * sp);
    a_out[2] = a * ct * cp;
}

/* min(max(f, lo), hi) as Python evaluates it (see quadrotor_kernels.c). */
static double clip(double f, double lo, double hi) {
    double m = lo > f ? lo : f;
    return hi < m ? hi : m;
}

static int infinite_angle(double phi, double theta, double psi) {
    return isinf(phi) || isinf(theta) || isinf(psi);
}

/* ESSPCController.compute at sample time t (s) from the state (x, y, z, vx, vy, vz, phi,
 * theta, psi): out = (U1, phi_ref, theta_ref, psi_ref, x_ref, y_ref, z_ref, U1_ref, ux_ref,
 * uy_ref, ux, uy). Returns 0, or a QC_ESSPC_* code where the Python raises (the observer's
 * memory then changed as far as the Python's had when it raised). */
int qc_esspc_compute(qc_esspc *c, double t, const double s[9], double out[12]) {
    double x = s[0], y = s[1], z = s[2], vx = s[3], vy = s[4], vz = s[5];
    double phi = s[6], theta = s[7], psi = s[8];
    double T = c->T, m = c->m;
    qc_trajectory *tr = &c->trajectory;
    qc_trajectory_point ref, next, from, to;
    tr->error = 0;
    /* the virtual vehicle's input over [t, t + T): the mean reference acceleration (eq. 21) */
    qc_trajectory_evaluate(tr, t, &ref);
    qc_trajectory_evaluate(tr, t + T, &next);
    double axd = (next.velocity[0] - ref.velocity[0]) / T;
    double ayd = (next.velocity[1] - ref.velocity[1]) / T;
    double azd = (next.velocity[2] - ref.velocity[2]) / T;
    double lead = c->lead;
    if (lead != 0.0) { /* the horizontal feed-forward taken `lead` ahead (docs/tracking.md) */
        qc_trajectory_evaluate(tr, t + lead, &from);
        qc_trajectory_evaluate(tr, t + T + lead, &to);
        axd = (to.velocity[0] - from.velocity[0]) / T;
        ayd = (to.velocity[1] - from.velocity[1]) / T;
    }
    if (tr->error) return tr->error == QC_TRAJ_DOMAIN ? QC_ESSPC_DOMAIN : QC_ESSPC_BAD_TIME;
    if (c->observer) { /* DisturbanceObserver.update */
        if (c->has_last && t > c->last_t) {
            if (infinite_angle(phi, theta, psi)) return QC_ESSPC_DOMAIN;
            if (!c->held) return QC_ESSPC_NOT_HELD;
            double v[3] = {vx, vy, vz}, a1[3], gravity[3] = {0.0, 0.0, c->g};
            double dt = t - c->last_t;
            thrust_acceleration(c->last_U1, m, phi, theta, psi, a1);
            double alpha = 1.0 - exp(-dt / c->tau);
            for (int i = 0; i < 3; i++)
                c->estimate[i] = c->estimate[i]
                    + alpha * ((v[i] - c->last_v[i]) / dt - 0.5 * (c->last_a[i] + a1[i])
                               + gravity[i] - c->estimate[i]);
        }
        c->has_last = 1, c->held = 0;
        c->last_t = t;
        c->last_v[0] = vx, c->last_v[1] = vy, c->last_v[2] = vz;
        axd = axd - c->estimate[0], ayd = ayd - c->estimate[1], azd = azd - c->estimate[2];
    }
    if (infinite_angle(phi, theta, psi)) return QC_ESSPC_DOMAIN;
    /* height loop (eqs. 22, 26) */
    double tilt = cos(theta) * cos(phi);
    double U1_ref = m * (c->g + azd) / tilt;
    double b = T / m * cos(theta) * cos(phi); /* height_input_gain */
    double error_z[2] = {z - ref.position[2], vz - ref.velocity[2]};
    int k = c->height.k, status;
    if (c->constrained) {
        double *lower = bounds(c, k), *upper = lower + k;
        for (int i = 0; i < k; i++) {
            lower[i] = (c->U1_min - U1_ref) * 1.0;
            upper[i] = (c->U1_max - U1_ref) * 1.0;
        }
    }
    if ((status = solve_moves(c, &c->height, b, error_z))) return status;
    double U1 = c->work[k * k + k] + U1_ref;
    if (c->observer) { /* DisturbanceObserver.hold */
        c->last_U1 = U1;
        thrust_acceleration(U1, m, phi, theta, psi, c->last_a);
        c->held = 1;
    }
    /* x-y loop (eqs. 23, 27), U1 the time-varying parameter, floored at a tenth of hover */
    double floor = 0.1 * m * c->g;
    double thrust = floor > U1 ? floor : U1;
    b = T / m * thrust; /* xy_input_gain */
    double ux_ref = m * axd / thrust, uy_ref = m * ayd / thrust;
    double error_xy[4] = {x - ref.position[0], vx - ref.velocity[0], y - ref.position[1],
                          vy - ref.velocity[1]};
    k = c->xy.k;
    if (c->constrained) {
        double bound = sin(c->max_tilt), *lower = bounds(c, k), *upper = lower + k;
        for (int i = 0; i < k; i += 2) {
            lower[i] = -bound - ux_ref, lower[i + 1] = -bound - uy_ref;
            upper[i] = bound - ux_ref, upper[i + 1] = bound - uy_ref;
        }
    }
    if ((status = solve_moves(c, &c->xy, b, error_xy))) return status;
    const double *moves = c->work + k * k + k;
    double ux = moves[0] + ux_ref, uy = moves[1] + uy_ref;
    /* tilt_from_virtual_inputs: eq. 19 inverted, both angles within +-max_tilt */
    double sphi = sin(psi) * ux - cos(psi) * uy;
    double smax = sin(c->max_tilt);
    double phi_ref = asin(clip(sphi, -smax, smax));
    double stheta = (cos(psi) * ux + sin(psi) * uy) / cos(phi_ref);
    double theta_ref = asin(clip(stheta, -smax, smax));
    out[0] = U1, out[1] = phi_ref, out[2] = theta_ref, out[3] = ref.yaw;
    out[4] = ref.position[0], out[5] = ref.position[1], out[6] = ref.position[2];
    out[7] = U1_ref, out[8] = ux_ref, out[9] = uy_ref, out[10] = ux, out[11] = uy;
    return 0;
}

static int is_finite(double v) { return v - v == 0.0; }

/* The E-SSPC FMU's sample (fmus/esspc_fmu.py): from the 12 measured states in `in` write
 * (U1, phi_ref, theta_ref, psi_ref, x_ref, y_ref, z_ref, U1_ref, ux, uy) to `out`. Returns
 * qc_esspc_compute's code, or 1 (nothing written) for a non-finite command. */
int qc_esspc_compute_io(qc_esspc *c, double t, const double in[12], double out[10]) {
    double o[12];
    int status = qc_esspc_compute(c, t, in, o);
    if (status) return status;
    double values[10] = {o[0], o[1], o[2], o[3], o[4], o[5], o[6], o[7], o[10], o[11]};
    for (int i = 0; i < 10; i++)
        if (!is_finite(values[i])) return 1;
    memcpy(out, values, sizeof values);
    return 0;
}
