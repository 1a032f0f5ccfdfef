/*
 * The structures and entry points of the E-SSPC and trajectory kernels
 * (models/native/esspc_kernel.c, models/native/trajectory_kernel.c), shared by the C sources,
 * by the ctypes mirror in models/kernels.py (whose fields tests/models/test_esspc_kernel.py
 * reads from this file and compares, and whose sizes models/kernels.py checks at load
 * against qc_esspc_size() & co.) and by any C host that links the kernels (a native FMU).
 *
 * Plain C99, no Python API. Every double is an SI value (m, s, rad, N, kg); the units are
 * those of the Python models (models/esspc.py, models/trajectories.py), which stay the
 * reference: the kernels give their bits (docs/performance.md).
 */
#ifndef QUADCOSIM_KERNELS_H
#define QUADCOSIM_KERNELS_H

#include <stddef.h>

/* Bumped whenever a structure below changes (models/kernels.py's ESSPC_ABI_VERSION must
 * equal it; the E-SSPC kernel's own version, bumped independently of quadrotor_kernels.c's
 * QC_ABI_VERSION and wind_kernel.h's). */
#define QC_ESSPC_ABI_VERSION 1

/* ------------------------------------------------------------------------- trajectories */

/* Trajectory kinds (models/trajectories.py; a circle is a helix with climb_rate 0). */
#define QC_TRAJ_HELIX 0
#define QC_TRAJ_HOVER 1
#define QC_TRAJ_FIGURE_EIGHT 2
#define QC_TRAJ_WAYPOINTS 3

/* What an evaluation can run into that Python's would raise for (qc_trajectory.error). */
#define QC_TRAJ_DOMAIN 1   /* sin or cos of an infinite angle: math's ValueError */
#define QC_TRAJ_BAD_TIME 2 /* a NaN time on a way-point spline: numpy's IndexError */

/* One reference trajectory. Helix (and circle): radius, omega, z0, climb_rate, yaw,
 * center_x, center_y. Hover: the set-point (center_x, center_y, z0) and yaw. Figure-eight:
 * amplitude = radius, omega, height z0, yaw, center. Way-points: n knots of times (s),
 * positions (n x 3, row-major, m), yaw_values (rad) and the spline's second derivatives
 * (n x 3, m/s^2, qc_spline_second_derivatives); the arrays belong to the caller. */
typedef struct {
    int kind;
    int n;
    double radius, omega, z0, climb_rate, yaw, center_x, center_y;
    const double *times;
    const double *positions;
    const double *yaw_values;
    const double *second_derivatives;
    int error; /* QC_TRAJ_DOMAIN / QC_TRAJ_BAD_TIME of an evaluation since reset to 0 */
    int unused;
} qc_trajectory;

/* Trajectory.evaluate's TrajectoryPoint. */
typedef struct {
    double position[3], velocity[3], acceleration[3], yaw;
} qc_trajectory_point;

void qc_trajectory_evaluate(qc_trajectory *tr, double t, qc_trajectory_point *out);
/* The positions of qc_trajectory_evaluate at n instants t: xyz (n x 3, row-major, m). */
void qc_trajectory_positions(qc_trajectory *tr, size_t n, const double *t, double *xyz);
void qc_spline_second_derivatives(int n, const double *times, const double *positions,
                                  double *work, double *second_derivatives);

/* --------------------------------------------------------------------------------- E-SSPC */

/* A bounded QP: argmin 1/2 x'Gx + f'x subject to lower <= x <= upper, G (n x n, row-major).
 * Returns 0 with x written, else nonzero (nothing promised about x). */
typedef int (*qc_bounded_qp)(void *context, int n, const double *G, const double *f,
                             const double *lower, const double *upper, double *x);

/* HorizonProblem (eqs. 24-27 with B = b B0): M = H0' diag(q) H0 (k x k) and
 * F = H0' diag(q) P (k x n), k = Nu p unknowns, r the stacked input weights (k);
 * allocated by qc_esspc_init. */
typedef struct {
    int n, p, N2, Nu, k, unused;
    double *M;
    double *F;
    double *r;
} qc_horizon;

/* ESSPCController: parameters (ESSPCParameters), the trajectory, both horizon problems, the
 * disturbance observer's memory and the per-sample workspace. Fill the parameters and the
 * trajectory, then qc_esspc_init; qc_esspc_free releases what init allocated. */
typedef struct {
    double T, m, g, max_tilt, U1_min, U1_max, lead, tau;
    double Qz[2], Rz, Qxy[4], Rxy[2];
    int N2_z, Nu_z, N2_xy, Nu_xy;
    int constrained, observer;
    /* DisturbanceObserver: estimate (m/s^2) and the last sample (t, velocity, held U1 and
     * its thrust acceleration); has_last: a sample was recorded; held: hold() followed it */
    double estimate[3];
    double last_t, last_v[3], last_U1, last_a[3];
    int has_last, held;
    qc_trajectory trajectory;
    qc_horizon height, xy;
    double *work;     /* G, f, x, lower, upper of the larger problem */
    qc_bounded_qp qp; /* the constrained mode's solver (NULL: DAQP if linked, else none) */
    void *qp_context;
    int qp_status;    /* the solver's last nonzero return */
    int unused;
} qc_esspc;

/* Return codes of qc_esspc_compute (0: done). */
#define QC_ESSPC_NOT_POSITIVE_DEFINITE 2 /* cholesky_solve's LinAlgError */
#define QC_ESSPC_QP_FAILED 3             /* bounded_qp's failure; qp_status says why */
#define QC_ESSPC_DOMAIN 4                /* math's ValueError (sin/cos of an infinity) */
#define QC_ESSPC_BAD_TIME 5              /* a NaN time on a way-point spline */
#define QC_ESSPC_NOT_HELD 6              /* the observer's last sample has no held thrust */
#define QC_ESSPC_NO_SOLVER 7             /* constrained, but no QP solver */
#define QC_ESSPC_NO_MEMORY 8             /* qc_esspc_init could not allocate */

int qc_esspc_init(qc_esspc *c);
void qc_esspc_free(qc_esspc *c);
int qc_esspc_compute(qc_esspc *c, double t, const double state[9], double out[12]);
int qc_esspc_compute_io(qc_esspc *c, double t, const double in[12], double out[10]);
int qc_esspc_has_daqp(void);
#ifdef QC_WITH_DAQP
/* bounded_qp by DAQP's daqp_quadprog (linked from DAQP's C sources): a qc_bounded_qp. */
int qc_daqp_bounded_qp(void *context, int n, const double *G, const double *f,
                       const double *lower, const double *upper, double *x);
#endif
int qc_esspc_abi_version(void);

size_t qc_esspc_size(void);
size_t qc_trajectory_size(void);
size_t qc_horizon_size(void);

#endif /* QUADCOSIM_KERNELS_H */
