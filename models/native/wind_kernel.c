/*
 * The wind model of models/wind.py (WindModel) in C: numpy's SeedSequence and PCG64 stream
 * with the Box-Muller transform of _BoxMuller, the Dryden filters' construction
 * (dryden_filter; discretise.expm, discrete_noise, stationary_covariance; _psd_square_root
 * with fixed_order.symmetric_eigen, matmul, matvec, norm1, solve), the per-sample update,
 * the 1-cosine gust and the drag force.
 *
 * As in quadrotor_kernels.c, the Python is the reference and this is the same arithmetic in
 * the same order, so that it gives the same bits (tests/models/test_wind_kernel.py): every
 * sum of models/fixed_order.py starts at 0.0 and adds its products in the order stated
 * there; numpy's elementwise operations are the IEEE operations written out; compiled with
 * -O2 -ffp-contract=off, never -ffast-math; log, log2, sin, cos and pow are libm's, as
 * Python's math module and float ** call them (pow through a pointer the compiler cannot
 * see through, so that it is never turned into x * x). Python's math.hypot (CPython's own
 * algorithm, not libm's) is reproduced in qc_hypot. Where the Python construction would
 * raise (a zero pivot, a float division by zero, an overflowing power) or build a value
 * that is not finite, qc_wind_build refuses, and the caller (models/kernels.py) runs the
 * Python, which raises or builds what it builds.
 *
 * No Python API: loaded with ctypes by models/kernels.py, linked by the native FMUs.
 */
#include "wind_kernel.h"

#include <float.h>
#include <math.h>
#include <string.h>

int qc_wind_abi_version(void) { return QC_WIND_ABI_VERSION; }
size_t qc_wind_size(void) { return sizeof(qc_wind); }

static const double PI = 3.141592653589793;  /* math.pi */
/* pow as Python's float ** calls it: libm's, never folded into x * x */
static double (*volatile libm_pow)(double, double) = pow;

static int is_finite(double v) { return v - v == 0.0; }

/* ------------------------------------------------------------------------- parameters */

static const char *const VECTOR_NAMES[6][3] = {
    {"mean_wind_x", "mean_wind_y", "mean_wind_z"},
    {"sigma_u", "sigma_v", "sigma_w"},
    {"scale_length_u", "scale_length_v", "scale_length_w"},
    {"gust_x", "gust_y", "gust_z"},
    {"drag_area_x", "drag_area_y", "drag_area_z"},
    {"linear_drag_x", "linear_drag_y", "linear_drag_z"}};

const char *qc_wind_check(const qc_wind *w, const char **expected) {
    /* WindParameters.validate: mean, sigma, scale_length, gust_amplitude, drag_area,
     * linear_drag, then the scalars; WindModel checks the step after them */
    const double *vectors[6] = {w->mean, w->sigma, w->scale_length, w->gust_amplitude,
                                w->drag_area, w->linear_drag};
    static const char FINITE[] = "finite", NON_NEGATIVE[] = "a finite number >= 0",
                      POSITIVE[] = "a finite number > 0";
    for (int f = 0; f < 6; f++)
        for (int i = 0; i < 3; i++) {
            double v = vectors[f][i];
            const char *bad = NULL;
            if (!is_finite(v))
                bad = FINITE;
            else if ((f == 1 || f == 4 || f == 5) && !(v >= 0.0))
                bad = NON_NEGATIVE;
            else if (f == 2 && !(v > 0.0))
                bad = POSITIVE;
            if (bad) {
                *expected = bad;
                return VECTOR_NAMES[f][i];
            }
        }
    struct { const char *name, *what; double value; int positive; } scalars[] = {
        {"turbulence_airspeed", POSITIVE, w->airspeed, 1},
        {"gust_start", FINITE, w->gust_start, 0},
        {"gust_duration", POSITIVE, w->gust_duration, 1},
        {"air_density", POSITIVE, w->air_density, 1},
        {"sample_time", POSITIVE, w->step, 1}};
    for (size_t i = 0; i < sizeof scalars / sizeof scalars[0]; i++) {
        double v = scalars[i].value;
        if (!is_finite(v) || (scalars[i].positive && !(v > 0.0))) {
            *expected = scalars[i].what;
            return scalars[i].name;
        }
    }
    return NULL;
}

/* ------------------------------------------------------------- SeedSequence and PCG64 */

/* numpy.random.SeedSequence's hashing (pool of 4 words, no spawn key) */
#define SS_INIT_A 0x43b0d7e5u
#define SS_MULT_A 0x931e8875u
#define SS_INIT_B 0x8b51f9ddu
#define SS_MULT_B 0x58f38dedu
#define SS_MIX_MULT_L 0xca01f9ddu
#define SS_MIX_MULT_R 0x4973f715u
#define SS_XSHIFT 16
#define SS_POOL 4

static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= SS_MULT_A;
    value *= *hash_const;
    value ^= value >> SS_XSHIFT;
    return value;
}

static uint32_t ss_mix(uint32_t x, uint32_t y) {
    uint32_t result = SS_MIX_MULT_L * x - SS_MIX_MULT_R * y;
    result ^= result >> SS_XSHIFT;
    return result;
}

/* 128-bit arithmetic on (high, low) pairs, so that any C compiler builds it */
typedef struct { uint64_t hi, lo; } u128;

static u128 mul128(u128 a, u128 b) {
    /* the low 128 bits of a * b: a.lo * b.lo in full, the cross terms' low halves */
    uint64_t a0 = a.lo & 0xffffffffu, a1 = a.lo >> 32, b0 = b.lo & 0xffffffffu,
             b1 = b.lo >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t middle = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    u128 r;
    r.lo = (middle << 32) | (p00 & 0xffffffffu);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32) + a.hi * b.lo + a.lo * b.hi;
    return r;
}

static u128 add128(u128 a, u128 b) {
    u128 r;
    r.lo = a.lo + b.lo;
    r.hi = a.hi + b.hi + (r.lo < a.lo);
    return r;
}

static const u128 PCG_MULTIPLIER = {2549297995355413924ULL, 4865540595714422341ULL};

static u128 pcg_step(u128 state, u128 inc) { return add128(mul128(state, PCG_MULTIPLIER), inc); }

void qc_pcg64_seed(const uint32_t *words, size_t n, uint64_t state[2], uint64_t inc[2]) {
    static const uint32_t zero = 0;
    if (n == 0) { /* as the integer 0: one word 0 */
        words = &zero;
        n = 1;
    }
    /* SeedSequence.mix_entropy */
    uint32_t pool[SS_POOL], hash_const = SS_INIT_A;
    for (size_t i = 0; i < SS_POOL; i++)
        pool[i] = ss_hashmix(i < n ? words[i] : 0u, &hash_const);
    for (size_t src = 0; src < SS_POOL; src++)
        for (size_t dst = 0; dst < SS_POOL; dst++)
            if (src != dst) pool[dst] = ss_mix(pool[dst], ss_hashmix(pool[src], &hash_const));
    for (size_t src = SS_POOL; src < n; src++)
        for (size_t dst = 0; dst < SS_POOL; dst++)
            pool[dst] = ss_mix(pool[dst], ss_hashmix(words[src], &hash_const));
    /* generate_state(4, uint64): 8 words cycling over the pool, paired little-endian */
    uint32_t out[8];
    hash_const = SS_INIT_B;
    for (size_t i = 0; i < 8; i++) {
        uint32_t value = pool[i % SS_POOL];
        value ^= hash_const;
        hash_const *= SS_MULT_B;
        value *= hash_const;
        value ^= value >> SS_XSHIFT;
        out[i] = value;
    }
    uint64_t seed[4];
    for (size_t i = 0; i < 4; i++) seed[i] = (uint64_t)out[2 * i] | (uint64_t)out[2 * i + 1] << 32;
    /* pcg64_set_seed: initstate (seed[0], seed[1]), initseq (seed[2], seed[3]), then
     * pcg_setseq_128_srandom_r */
    u128 initstate = {seed[0], seed[1]};
    u128 s = {0, 0}, c = {(seed[2] << 1) | (seed[3] >> 63), (seed[3] << 1) | 1u};
    s = pcg_step(s, c);
    s = add128(s, initstate);
    s = pcg_step(s, c);
    state[0] = s.hi;
    state[1] = s.lo;
    inc[0] = c.hi;
    inc[1] = c.lo;
}

/* pcg64_next64: advance, then the XSL-RR output of the new state */
static uint64_t pcg64_next(uint64_t state[2], const uint64_t inc[2]) {
    u128 s = {state[0], state[1]}, c = {inc[0], inc[1]};
    s = pcg_step(s, c);
    state[0] = s.hi;
    state[1] = s.lo;
    uint64_t value = s.hi ^ s.lo;
    unsigned rot = (unsigned)(s.hi >> 58);
    return (value >> rot) | (value << ((64u - rot) & 63u));
}

void qc_pcg64_raw(uint64_t state[2], const uint64_t inc[2], uint64_t *out, size_t n) {
    for (size_t i = 0; i < n; i++) out[i] = pcg64_next(state, inc);
}

/* _BoxMuller.normals(5): six raw draws, three pairs, the last sine not used */
static void normals5(qc_wind *w, double z[5]) {
    uint64_t raw[6];
    qc_pcg64_raw(w->rng_state, w->rng_inc, raw, 6);
    for (int i = 0; i < 3; i++) {
        double u1 = 1.0 - (double)(raw[2 * i] >> 11) * 0x1p-53;
        double u2 = (double)(raw[2 * i + 1] >> 11) * 0x1p-53;
        double radius = sqrt(-2.0 * log(u1));
        z[2 * i] = radius * cos(2.0 * PI * u2);
        if (2 * i + 1 < 5) z[2 * i + 1] = radius * sin(2.0 * PI * u2);
    }
}

/* ----------------------------------------------------------------------- math.hypot */

/* csum += x, the rounding error of the addition added to *frac (|csum| >= |x| throughout:
 * csum starts at 1.0 and every x is a square of a value below 1.0, or minus one of them) */
static double add_compensated(double csum, double x, double *frac) {
    double sum = csum + x;
    *frac += (csum - sum) + x;
    return sum;
}

/* CPython 3.11's vector_norm (Modules/mathmodule.c, behind math.hypot) for two values a, b
 * >= 0 with their maximum: each scaled by the power of two that brings the maximum into
 * [0.5, 1), split into Veltkamp halves hi + lo, its square hi^2 + 2 hi lo + lo^2 added to a
 * sum that starts at 1.0, the rounding errors of the three parts in three accumulators;
 * the square root of the sum less the 1.0, then one correction by the residual computed
 * the same way. Below the normal range it divides by the maximum instead. (Python 3.12
 * changed this algorithm; the FMUs' and the project's Python is 3.11.) */
static double norm2(double a, double b, double max) {
    const double veltkamp = 134217729.0; /* 2^27 + 1 */
    double values[2] = {a, b}, csum = 1.0, frac1 = 0.0, frac2 = 0.0, frac3 = 0.0;
    int e;
    if (isinf(max)) return max;
    if (isnan(a) || isnan(b)) return NAN;
    if (max == 0.0) return max;
    frexp(max, &e);
    if (e < -1023) {
        for (int i = 0; i < 2; i++) {
            double x = values[i] / max;
            csum = add_compensated(csum, x * x, &frac1);
        }
        return max * sqrt(csum - 1.0 + frac1);
    }
    double scale = ldexp(1.0, -e);
    for (int i = 0; i < 2; i++) {
        double x = values[i] * scale;
        double t = x * veltkamp, hi = t - (t - x), lo = x - hi;
        csum = add_compensated(csum, hi * hi, &frac1);
        csum = add_compensated(csum, 2.0 * hi * lo, &frac2);
        frac3 += lo * lo;
    }
    double h = sqrt(csum - 1.0 + (frac1 + frac2 + frac3));
    double t = h * veltkamp, hi = t - (t - h), lo = h - hi;
    csum = add_compensated(csum, -hi * hi, &frac1);
    csum = add_compensated(csum, -2.0 * hi * lo, &frac2);
    csum = add_compensated(csum, -lo * lo, &frac3);
    double x = csum - 1.0 + (frac1 + frac2 + frac3);
    return (h + x / (2.0 * h)) / scale;
}

double qc_hypot(double x, double y) {
    double a = fabs(x), b = fabs(y), max = 0.0;
    if (a > max) max = a;
    if (b > max) max = b;
    if (isinf(a) || isinf(b)) max = INFINITY;
    return norm2(a, b, max);
}

/* ------------------------------------------------------ fixed-order linear algebra (n <= 4) */

/* (passed without const: a pointer to const arrays is not compatible before C23) */
typedef double mat[4][4];

/* fixed_order.matmul: out_ij = ((0 + a_i0 b_0j) + a_i1 b_1j) + ... */
static void matmul(int n, int k, int m, mat A, mat B, mat out) {
    mat r;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < m; j++) {
            double s = 0.0;
            for (int l = 0; l < k; l++) s += A[i][l] * B[l][j];
            r[i][j] = s;
        }
    memcpy(out, r, sizeof r);
}

/* fixed_order.norm1 with numpy's max (a NaN column sum is the maximum) */
static double norm1(int n, mat A) {
    double best = 0.0;
    for (int j = 0; j < n; j++) {
        double s = 0.0;
        for (int i = 0; i < n; i++) s += fabs(A[i][j]);
        if (j == 0 || s > best || isnan(s)) best = s;
        if (isnan(s)) break;
    }
    return best;
}

/* discretise.expm; -1 where Python raises (math.ceil of an infinite log2, 2.0 ** s out of
 * range) */
static int expm(int n, mat A, mat out) {
    double norm = norm1(n, A);
    int squarings = 0;
    if (norm > 0.25) {
        double c = ceil(log2(norm / 0.25));
        if (!is_finite(c)) return -1;
        squarings = c > 0.0 ? (int)c : 0;
        if (squarings > 1023) return -1;
    }
    double divisor = ldexp(1.0, squarings);
    mat S, result, term;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            S[i][j] = A[i][j] / divisor;
            result[i][j] = term[i][j] = i == j ? 1.0 : 0.0;
        }
    for (int k = 1; k < 20; k++) {
        matmul(n, n, n, term, S, term);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                term[i][j] = term[i][j] / (double)k;
                result[i][j] = result[i][j] + term[i][j];
            }
    }
    for (int s = 0; s < squarings; s++) matmul(n, n, n, result, result, result);
    memcpy(out, result, sizeof result);
    return 0;
}

/* fixed_order.solve for one right-hand side; -1 at a zero pivot (Python raises) */
static int solve(int n, mat A_in, const double b[4], double x[4]) {
    mat A;
    memcpy(A, A_in, sizeof A);
    memcpy(x, b, 4 * sizeof(double));
    for (int j = 0; j < n; j++) {
        int pivot = j; /* numpy's argmax: the first largest, or the first NaN */
        double best = fabs(A[j][j]);
        for (int r = j; r < n; r++) {
            double v = fabs(A[r][j]);
            if (isnan(v)) {
                pivot = r;
                break;
            }
            if (v > best) {
                best = v;
                pivot = r;
            }
        }
        if (A[pivot][j] == 0.0) return -1;
        if (pivot != j) {
            for (int c = 0; c < n; c++) {
                double t = A[j][c];
                A[j][c] = A[pivot][c];
                A[pivot][c] = t;
            }
            double t = x[j];
            x[j] = x[pivot];
            x[pivot] = t;
        }
        double factors[4];
        for (int r = j + 1; r < n; r++) factors[r] = A[r][j] / A[j][j];
        for (int r = j + 1; r < n; r++) {
            for (int c = j; c < n; c++) A[r][c] = A[r][c] - factors[r] * A[j][c];
            x[r] = x[r] - factors[r] * x[j];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        x[r] = x[r] / A[r][r];
        for (int i = 0; i < r; i++) x[i] = x[i] - A[i][r] * x[r];
    }
    return 0;
}

/* numpy's sort order of floats: NaN last */
static int sorts_before(double a, double b) { return a < b || (b != b && a == a); }

/* fixed_order.symmetric_eigen (n <= 2 here, written for any n <= 4): cyclic Jacobi,
 * eigenvalues ascending, each vector's largest entry positive */
static void symmetric_eigen(int n, mat S, double values[4], mat vectors) {
    mat A, V;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            /* np.tril(S) + np.tril(np.tril(S), -1).T */
            A[i][j] = (i >= j ? S[i][j] : 0.0) + (j > i ? S[j][i] : 0.0);
            V[i][j] = i == j ? 1.0 : 0.0;
        }
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = 0.0, scale = 0.0;
        for (int p = 0; p < n; p++)
            for (int q = p + 1; q < n; q++) off += A[p][q] * A[p][q];
        for (int p = 0; p < n; p++) scale += A[p][p] * A[p][p];
        if (off <= 1e-36 * scale || off == 0.0) break;
        for (int p = 0; p < n; p++)
            for (int q = p + 1; q < n; q++) {
                double apq = A[p][q];
                if (apq == 0.0) continue;
                double theta = (A[q][q] - A[p][p]) / (2.0 * apq);
                double t = copysign(1.0, theta) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0);
                double s = t * c;
                for (int i = 0; i < n; i++) {
                    double colp = A[i][p], colq = A[i][q];
                    A[i][p] = c * colp - s * colq;
                    A[i][q] = s * colp + c * colq;
                }
                for (int i = 0; i < n; i++) {
                    double rowp = A[p][i], rowq = A[q][i];
                    A[p][i] = c * rowp - s * rowq;
                    A[q][i] = s * rowp + c * rowq;
                }
                A[p][q] = A[q][p] = 0.0;
                for (int i = 0; i < n; i++) {
                    double vp = V[i][p], vq = V[i][q];
                    V[i][p] = c * vp - s * vq;
                    V[i][q] = s * vp + c * vq;
                }
            }
    }
    /* np.argsort(kind="stable"): an insertion sort is stable */
    int order[4];
    double diag[4];
    for (int k = 0; k < n; k++) {
        diag[k] = A[k][k];
        order[k] = k;
    }
    for (int k = 1; k < n; k++)
        for (int m = k; m > 0 && sorts_before(diag[order[m]], diag[order[m - 1]]); m--) {
            int t = order[m];
            order[m] = order[m - 1];
            order[m - 1] = t;
        }
    for (int k = 0; k < n; k++) {
        values[k] = diag[order[k]];
        int largest = 0; /* numpy's argmax of |v|: the first largest, or the first NaN */
        double best = fabs(V[0][order[k]]);
        for (int i = 0; i < n; i++) {
            double v = fabs(V[i][order[k]]);
            if (isnan(v)) {
                largest = i;
                break;
            }
            if (v > best) {
                best = v;
                largest = i;
            }
        }
        int flip = V[largest][order[k]] < 0.0;
        for (int i = 0; i < n; i++)
            vectors[i][k] = flip ? -V[i][order[k]] : V[i][order[k]];
    }
}

/* wind._psd_square_root: V diag(sqrt(max(lambda, 0))) as numpy's clip takes the maximum */
static void psd_square_root(int n, mat S, mat R) {
    double values[4];
    mat V;
    symmetric_eigen(n, S, values, V);
    for (int k = 0; k < n; k++) {
        double v = values[k];
        double root = sqrt(isnan(v) ? v : (v > 0.0 ? v : 0.0));
        for (int i = 0; i < n; i++) R[i][k] = V[i][k] * root;
    }
}

/* ---------------------------------------------------------------- the Dryden filters */

/* wind.dryden_filter (A, G, C); -1 where Python raises (a float division by zero, an
 * overflowing tau ** 2) */
static int dryden_filter(int component, double sigma, double length, double airspeed, int *n,
                         mat A, double G[4], double C[2]) {
    double tau = length / airspeed;
    if (tau == 0.0) return -1; /* 1.0 / tau */
    double a = 1.0 / tau;
    if (component == 0) {
        *n = 1;
        A[0][0] = -a;
        G[0] = a * sigma * sqrt(2.0 * tau / PI);
        C[0] = 1.0;
        return 0;
    }
    double gain = sigma * sqrt(tau / PI);
    double tau2 = libm_pow(tau, 2.0);
    if (isinf(tau2) && !isinf(tau)) return -1; /* OverflowError */
    if (tau2 == 0.0) return -1;                /* ZeroDivisionError */
    *n = 2;
    A[0][0] = 0.0;
    A[0][1] = 1.0;
    A[1][0] = -a * a;
    A[1][1] = -2.0 * a;
    G[0] = 0.0;
    G[1] = 1.0;
    C[0] = gain / tau2;
    C[1] = gain * sqrt(3.0) / tau;
    return 0;
}

static int all_finite(int rows, int cols, mat M) {
    for (int i = 0; i < rows; i++)
        for (int j = 0; j < cols; j++)
            if (!is_finite(M[i][j])) return 0;
    return 1;
}

int qc_wind_build(qc_wind *w) {
    const double q = PI; /* NOISE_INTENSITY */
    for (int comp = 0; comp < 3; comp++) {
        int n;
        mat A, GG, F, E, phi, Q, Qs, P, SQ, SP, lhs;
        double G[4], C[2] = {0.0, 0.0}, rhs[4], x[4];
        if (dryden_filter(comp, w->sigma[comp], w->scale_length[comp], w->airspeed, &n, A, G,
                          C))
            return -1;
        /* discrete_noise: F = [[-A, q G G^T], [0, A^T]] h, e^F = [[., F12], [0, F22]] */
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) GG[i][j] = q * (0.0 + G[i] * G[j]);
        for (int i = 0; i < 2 * n; i++)
            for (int j = 0; j < 2 * n; j++) {
                double v = 0.0;
                if (i < n && j < n) v = -A[i][j];
                else if (i < n) v = GG[i][j - n];
                else if (j >= n) v = A[j - n][i - n];
                F[i][j] = v * w->step;
            }
        if (expm(2 * n, F, E)) return -1;
        mat F12;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                phi[i][j] = E[n + j][n + i];
                F12[i][j] = E[i][n + j];
            }
        matmul(n, n, n, phi, F12, Q);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) Qs[i][j] = 0.5 * (Q[i][j] + Q[j][i]);
        /* stationary_covariance: (I kron A + A kron I) vec P = -vec(q G G^T) */
        for (int i = 0; i < n; i++)
            for (int k = 0; k < n; k++)
                for (int j = 0; j < n; j++)
                    for (int l = 0; l < n; l++)
                        lhs[i * n + k][j * n + l] = (i == j ? 1.0 : 0.0) * A[k][l]
                                                    + A[i][j] * (k == l ? 1.0 : 0.0);
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) rhs[i * n + j] = -GG[i][j];
        if (solve(n * n, lhs, rhs, x)) return -1;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) P[i][j] = 0.5 * (x[i * n + j] + x[j * n + i]);
        /* (e^F's upper left block, e^{-Ah}, is not used: it may overflow) */
        if (!all_finite(n, n, phi) || !all_finite(n, n, Qs) || !all_finite(n, n, P))
            return -1;
        psd_square_root(n, Qs, SQ);
        psd_square_root(n, P, SP);
        if (!all_finite(n, n, SQ) || !all_finite(n, n, SP) || !is_finite(C[0])
            || (n == 2 && !is_finite(C[1])))
            return -1;
        w->order[comp] = n;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                w->phi[comp][i * n + j] = phi[i][j];
                w->sq[comp][i * n + j] = SQ[i][j];
                w->sp[comp][i * n + j] = SP[i][j];
            }
        for (int j = 0; j < n; j++) w->c[comp][j] = C[j];
    }
    /* the turbulence axes: u along the horizontal mean wind, v to its left, w up */
    double mx = w->mean[0], my = w->mean[1], norm = qc_hypot(mx, my), cx = 1.0, cy = 0.0;
    if (norm > 0.0) {
        cx = mx / norm;
        cy = my / norm;
    }
    double axes[3][3] = {{cx, -cy, 0.0}, {cy, cx, 0.0}, {0.0, 0.0, 1.0}};
    memcpy(w->axes, axes, sizeof axes);
    return 0;
}

/* ------------------------------------------------------------------------ the samples */

void qc_wind_seed(qc_wind *w, const uint32_t *words, size_t n) {
    qc_pcg64_seed(words, n, w->seed_state, w->seed_inc);
}

/* y = M x for the n x n matrix m (row-major), fixed_order.matvec */
static void matvec(int n, const double *m, const double *x, double *y) {
    for (int i = 0; i < n; i++) {
        double s = 0.0;
        for (int k = 0; k < n; k++) s += m[i * n + k] * x[k];
        y[i] = s;
    }
}

static const int FIRST_NORMAL[3] = {0, 1, 3}; /* WindModel._NORMALS */

void qc_wind_reset(qc_wind *w) {
    double z[5];
    memcpy(w->rng_state, w->seed_state, sizeof w->rng_state);
    memcpy(w->rng_inc, w->seed_inc, sizeof w->rng_inc);
    normals5(w, z);
    for (int comp = 0; comp < 3; comp++)
        matvec(w->order[comp], w->sp[comp], z + FIRST_NORMAL[comp], w->x[comp]);
}

int qc_wind_init(qc_wind *w, const uint32_t *words, size_t n) {
    qc_wind_seed(w, words, n);
    int status = qc_wind_build(w);
    if (status == 0) qc_wind_reset(w);
    return status;
}

void qc_wind_turbulence(const qc_wind *w, double out[3]) {
    for (int comp = 0; comp < 3; comp++) {
        double s = 0.0;
        for (int k = 0; k < w->order[comp]; k++) s += w->c[comp][k] * w->x[comp][k];
        out[comp] = s;
    }
}

/* wind.one_minus_cosine_gust */
static double gust(double t, double start, double duration, double amplitude) {
    if (start <= t && t <= start + duration)
        return 0.5 * amplitude * (1.0 - cos(2.0 * PI * (t - start) / duration));
    return 0.0;
}

void qc_wind_sample(qc_wind *w, double t, const double velocity[3], double out[9]) {
    double turb[3], wind[3], air[3], z[5];
    qc_wind_turbulence(w, turb);
    for (int i = 0; i < 3; i++) {
        const double *R = w->axes[i];
        wind[i] = w->mean[i] + R[0] * turb[0] + R[1] * turb[1] + R[2] * turb[2]
                  + gust(t, w->gust_start, w->gust_duration, w->gust_amplitude[i]);
    }
    for (int i = 0; i < 3; i++) air[i] = wind[i] - velocity[i];
    /* wind.drag_force */
    double speed = sqrt(air[0] * air[0] + air[1] * air[1] + air[2] * air[2]);
    double half_rho = 0.5 * w->air_density;
    for (int i = 0; i < 3; i++)
        out[i] = (w->linear_drag[i] + half_rho * w->drag_area[i] * speed) * air[i];
    memcpy(out + 3, wind, sizeof wind);
    memcpy(out + 6, turb, sizeof turb);
    /* the filters' advance: Phi x + S_Q n, each product summed on its own */
    normals5(w, z);
    for (int comp = 0; comp < 3; comp++) {
        int n = w->order[comp];
        double a[2], b[2];
        matvec(n, w->phi[comp], w->x[comp], a);
        matvec(n, w->sq[comp], z + FIRST_NORMAL[comp], b);
        for (int i = 0; i < n; i++) w->x[comp][i] = a[i] + b[i];
    }
}

int qc_wind_sample_io(qc_wind *w, double t, const double in[3], double out[6]) {
    double values[9];
    qc_wind_sample(w, t, in, values);
    for (int i = 0; i < 6; i++)
        if (!is_finite(values[i])) return 1;
    memcpy(out, values, 6 * sizeof(double));
    return 0;
}
