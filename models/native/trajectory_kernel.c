/*
 * The reference trajectories of models/trajectories.py (helix and circle, hover,
 * figure-eight, way-point spline) and the spline's second derivatives, for the E-SSPC kernel
 * (esspc_kernel.c) and any C host.
 *
 * As in quadrotor_kernels.c: the Python is the reference and this is the same arithmetic in
 * the same order (a + b * c * d is a + ((b * c) * d) in both languages; -r * w * s is
 * ((-r) * w) * s), compiled with -O2 -ffp-contract=off -fno-fast-math and libm's sin, cos and
 * pow, so that the bits are Python's (tests/models/test_esspc_kernel.py compares them).
 * numpy's scalar a**3 is libm's pow(a, 3.0), and np.interp is written out as numpy's
 * compiled_base.c computes it.
 */
#include <math.h>
#include <string.h>

#include "quadcosim_kernels.h"

size_t qc_trajectory_size(void) { return sizeof(qc_trajectory); }

/* math.sin / math.cos, which raise ValueError for an infinite argument: noted in tr->error
 * (the E-SSPC then raises as Python does) and computed as libm does. */
static double py_sin(qc_trajectory *tr, double x) {
    if (isinf(x)) tr->error = QC_TRAJ_DOMAIN;
    return sin(x);
}

static double py_cos(qc_trajectory *tr, double x) {
    if (isinf(x)) tr->error = QC_TRAJ_DOMAIN;
    return cos(x);
}

/* Helix.evaluate: x = cx + r cos(w t), y = cy + r sin(w t), z = z0 + c t (the paper's
 * reference, section 5), derivatives analytic. */
static void helix(qc_trajectory *tr, double t, qc_trajectory_point *o) {
    double r = tr->radius, w = tr->omega;
    double c = py_cos(tr, w * t), s = py_sin(tr, w * t);
    o->position[0] = tr->center_x + r * c;
    o->position[1] = tr->center_y + r * s;
    o->position[2] = tr->z0 + tr->climb_rate * t;
    o->velocity[0] = -r * w * s;
    o->velocity[1] = r * w * c;
    o->velocity[2] = tr->climb_rate;
    o->acceleration[0] = -r * w * w * c;
    o->acceleration[1] = -r * w * w * s;
    o->acceleration[2] = 0.0;
    o->yaw = tr->yaw;
}

/* FigureEight.evaluate: x = cx + a sin(w t), y = cy + (a/2) sin(2 w t). */
static void figure_eight(qc_trajectory *tr, double t, qc_trajectory_point *o) {
    double a = tr->radius, w = tr->omega;
    double s1 = py_sin(tr, w * t), c1 = py_cos(tr, w * t);
    double s2 = py_sin(tr, 2 * w * t), c2 = py_cos(tr, 2 * w * t);
    o->position[0] = tr->center_x + a * s1;
    o->position[1] = tr->center_y + 0.5 * a * s2;
    o->position[2] = tr->z0;
    o->velocity[0] = a * w * c1;
    o->velocity[1] = a * w * c2;
    o->velocity[2] = 0.0;
    o->acceleration[0] = -a * w * w * s1;
    o->acceleration[1] = -2.0 * a * w * w * s2;
    o->acceleration[2] = 0.0;
    o->yaw = tr->yaw;
}

/* The index j with xp[j] <= x < xp[j + 1] of strictly increasing xp (n >= 2): -1 below
 * xp[0], n above xp[n - 1], n - 1 at it. Both numpy.interp's binary_search_with_guess and
 * searchsorted(side="right") - 1 return this index. */
static int upper_index(double x, const double *xp, int n) {
    if (x > xp[n - 1]) return n;
    if (x < xp[0]) return -1;
    int lo = 0, hi = n - 1; /* xp[lo] <= x, and x < xp[hi + 1] if hi < n - 1 */
    while (lo < hi) {
        int mid = lo + (hi - lo + 1) / 2;
        if (x >= xp[mid]) lo = mid;
        else hi = mid - 1;
    }
    return lo;
}

/* numpy.interp(x, xp, fp) for a scalar x, n >= 2 (numpy/_core/src/multiarray/
 * compiled_base.c, arr_interp): fp at the ends and beyond, else the slope form, tried from
 * the other side when it gives NaN. */
static double interp(double x, const double *xp, const double *fp, int n) {
    if (isnan(x)) return x;
    int j = upper_index(x, xp, n);
    if (j == -1) return fp[0];
    if (j == n) return fp[n - 1];
    if (j == n - 1) return fp[j];
    if (xp[j] == x) return fp[j];
    double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    double r = slope * (x - xp[j]) + fp[j];
    if (isnan(r)) {
        r = slope * (x - xp[j + 1]) + fp[j + 1];
        if (isnan(r) && fp[j] == fp[j + 1]) r = fp[j];
    }
    return r;
}

/* Waypoints.evaluate: the clamped cubic spline (position, velocity, acceleration) between
 * the knots, the end point at rest outside them; yaw by np.interp. */
static void waypoints(qc_trajectory *tr, double t, qc_trajectory_point *o) {
    const double *ts = tr->times, *p = tr->positions, *m2 = tr->second_derivatives;
    int n = tr->n;
    o->yaw = interp(t, ts, tr->yaw_values, n);
    if (t <= ts[0] || t >= ts[n - 1]) {
        const double *end = t <= ts[0] ? p : p + 3 * (n - 1);
        for (int c = 0; c < 3; c++) {
            o->position[c] = end[c];
            o->velocity[c] = 0.0;
            o->acceleration[c] = 0.0;
        }
        return;
    }
    if (isnan(t)) { /* searchsorted puts NaN last: Python indexes past the end */
        tr->error = QC_TRAJ_BAD_TIME;
        for (int c = 0; c < 3; c++)
            o->position[c] = o->velocity[c] = o->acceleration[c] = NAN;
        return;
    }
    int i = upper_index(t, ts, n);
    double h = ts[i + 1] - ts[i];
    double a = (ts[i + 1] - t) / h, b = (t - ts[i]) / h;
    double a3 = pow(a, 3.0) - a, b3 = pow(b, 3.0) - b; /* numpy's a**3 is pow(a, 3) */
    double va = (3 * a * a - 1) * h / 6, vb = (3 * b * b - 1) * h / 6;
    const double *p0 = p + 3 * i, *p1 = p0 + 3, *m0 = m2 + 3 * i, *m1 = m0 + 3;
    for (int c = 0; c < 3; c++) {
        o->position[c] = a * p0[c] + b * p1[c] + (a3 * m0[c] + b3 * m1[c]) * h * h / 6;
        o->velocity[c] = (p1[c] - p0[c]) / h - va * m0[c] + vb * m1[c];
        o->acceleration[c] = a * m0[c] + b * m1[c];
    }
}

/* Trajectory.evaluate of every kind: the reference at t (s). Sets tr->error (never clears
 * it) where the Python would raise. */
void qc_trajectory_evaluate(qc_trajectory *tr, double t, qc_trajectory_point *out) {
    switch (tr->kind) {
    case QC_TRAJ_HELIX:
        helix(tr, t, out);
        break;
    case QC_TRAJ_FIGURE_EIGHT:
        figure_eight(tr, t, out);
        break;
    case QC_TRAJ_WAYPOINTS:
        waypoints(tr, t, out);
        break;
    default: /* QC_TRAJ_HOVER */
        out->position[0] = tr->center_x;
        out->position[1] = tr->center_y;
        out->position[2] = tr->z0;
        for (int c = 0; c < 3; c++) out->velocity[c] = out->acceleration[c] = 0.0;
        out->yaw = tr->yaw;
    }
}

void qc_trajectory_positions(qc_trajectory *tr, size_t n, const double *t, double *xyz) {
    qc_trajectory_point point;
    for (size_t i = 0; i < n; i++) {
        qc_trajectory_evaluate(tr, t[i], &point);
        memcpy(xyz + 3 * i, point.position, sizeof point.position);
    }
}

/* _clamped_spline_second_derivatives: the knots' equations of the cubic spline with zero end
 * slopes, solved by fixed_order.tridiagonal_solve (Thomas algorithm, in its order).
 * times (n), positions (n x 3); work holds 3 n doubles; second_derivatives (n x 3) out. */
void qc_spline_second_derivatives(int n, const double *times, const double *positions,
                                  double *work, double *second_derivatives) {
    double *lower = work, *d = work + n, *upper = work + 2 * n, *x = second_derivatives;
    for (int i = 0; i < n; i++) lower[i] = d[i] = upper[i] = 0.0;
    /* rhs: slope[i] = (p[i+1] - p[i]) / h[i], rhs[0] = slope[0], rhs[n-1] = -slope[n-2],
     * rhs[i] = slope[i] - slope[i-1] */
    double h0 = times[1] - times[0], hl = times[n - 1] - times[n - 2];
    d[0] = h0 / 3;
    upper[0] = h0 / 6;
    for (int c = 0; c < 3; c++) x[c] = (positions[3 + c] - positions[c]) / h0;
    lower[n - 1] = hl / 6;
    d[n - 1] = hl / 3;
    for (int c = 0; c < 3; c++)
        x[3 * (n - 1) + c] = -((positions[3 * (n - 1) + c] - positions[3 * (n - 2) + c]) / hl);
    for (int i = 1; i < n - 1; i++) {
        double hp = times[i] - times[i - 1], h = times[i + 1] - times[i];
        lower[i] = hp / 6;
        d[i] = (hp + h) / 3;
        upper[i] = h / 6;
        for (int c = 0; c < 3; c++) {
            double slope = (positions[3 * (i + 1) + c] - positions[3 * i + c]) / h;
            double previous = (positions[3 * i + c] - positions[3 * (i - 1) + c]) / hp;
            x[3 * i + c] = slope - previous;
        }
    }
    /* tridiagonal_solve: forward elimination, then back substitution */
    for (int i = 1; i < n; i++) {
        double w = lower[i] / d[i - 1];
        d[i] = d[i] - w * upper[i - 1];
        for (int c = 0; c < 3; c++) x[3 * i + c] = x[3 * i + c] - w * x[3 * (i - 1) + c];
    }
    for (int c = 0; c < 3; c++) x[3 * (n - 1) + c] = x[3 * (n - 1) + c] / d[n - 1];
    for (int i = n - 2; i >= 0; i--)
        for (int c = 0; c < 3; c++)
            x[3 * i + c] = (x[3 * i + c] - upper[i] * x[3 * (i + 1) + c]) / d[i];
}
