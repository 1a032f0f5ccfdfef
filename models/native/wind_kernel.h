/*
 * The wind model of models/wind.py in C (wind_kernel.c): the seeded turbulence generator
 * (numpy's SeedSequence and PCG64, the Box-Muller transform), the Dryden filters' exact
 * discretisation, the per-sample update, the 1-cosine gust and the drag force, giving the
 * same bits as the Python model. Shared by the ctypes bindings (models/kernels.py mirrors
 * qc_wind as WindStruct) and the native FMUs, which need no Python.
 *
 * Use: fill the parameters of a zeroed qc_wind, check them (qc_wind_check), then
 * qc_wind_init with the seed's 32-bit words; qc_wind_sample once per sample, in order.
 */
#ifndef QC_WIND_KERNEL_H
#define QC_WIND_KERNEL_H

#include <stddef.h>
#include <stdint.h>

/* Bumped whenever qc_wind or a signature below changes; models/kernels.py refuses another
 * value (WIND_ABI_VERSION). */
#define QC_WIND_ABI_VERSION 1

typedef struct {
    /* parameters (WindParameters, SI units) and the sample step h (s) */
    double mean[3];            /* m/s, inertial */
    double sigma[3];           /* sigma_u, sigma_v, sigma_w (m/s) */
    double scale_length[3];    /* L_u, L_v, L_w (m) */
    double airspeed;           /* V (m/s) */
    double gust_start, gust_duration;  /* s */
    double gust_amplitude[3];  /* m/s, inertial */
    double air_density;        /* kg/m^3 */
    double drag_area[3];       /* m^2 */
    double linear_drag[3];     /* N s/m */
    double step;               /* s */
    /* built by qc_wind_build: per component u, v, w of order n (1, 2, 2), row-major n x n in
     * the first n * n entries: transition Phi, square roots of the step's noise covariance
     * and of the stationary covariance, output row C; the turbulence axes (rows x, y, z) */
    double phi[3][4], sq[3][4], sp[3][4], c[3][2];
    double axes[3][3];
    /* the PCG64 state numpy.random.PCG64(seed) starts from (qc_wind_seed): high, low */
    uint64_t seed_state[2], seed_inc[2];
    /* state: the filters' states and the PCG64 generator (high, low) */
    double x[3][2];
    uint64_t rng_state[2], rng_inc[2];
    int order[3];
    int unused;
} qc_wind;

int qc_wind_abi_version(void);
size_t qc_wind_size(void);

/* The FMU parameter name of the first parameter out of its range (WindParameters.validate's
 * order and rules, then sample_time), with what it must be in *expected; NULL if all are in
 * range. The seed's range (an integer >= 0) is the caller's. */
const char *qc_wind_check(const qc_wind *w, const char **expected);

/* The state and increment (high, low words) of numpy.random.PCG64(seed), seeded through
 * numpy.random.SeedSequence from the seed's n 32-bit words, least significant first (seed 0
 * is the one word 0). */
void qc_pcg64_seed(const uint32_t *words, size_t n, uint64_t state[2], uint64_t inc[2]);
/* n draws of PCG64's raw 64-bit stream (numpy's random_raw), advancing state. */
void qc_pcg64_raw(uint64_t state[2], const uint64_t inc[2], uint64_t *out, size_t n);
/* Python's math.hypot(x, y). */
double qc_hypot(double x, double y);

/* qc_wind_seed stores the seed's starting state; qc_wind_build the filters and axes from
 * the parameters (0, or -1 when the Python construction would raise or a value would not
 * be finite: nothing usable is built); qc_wind_reset restarts the random stream and draws
 * the stationary initial state. qc_wind_init does the three (the result of the build). */
void qc_wind_seed(qc_wind *w, const uint32_t *words, size_t n);
int qc_wind_build(qc_wind *w);
void qc_wind_reset(qc_wind *w);
int qc_wind_init(qc_wind *w, const uint32_t *words, size_t n);

/* WindModel.turbulence: (u_g, v_g, w_g) of the current state (m/s). */
void qc_wind_turbulence(const qc_wind *w, double out[3]);
/* WindModel.sample at time t (s) for the vehicle velocity (m/s): out = drag force (3, N),
 * wind (3, m/s), turbulence (3, m/s); advances the state. */
void qc_wind_sample(qc_wind *w, double t, const double velocity[3], double out[9]);
/* The wind FMU's sample: out = force (3), wind (3) from the velocity in `in`; 1 (nothing
 * written, the state advanced as the Python model's) when a value is not finite, else 0. */
int qc_wind_sample_io(qc_wind *w, double t, const double in[3], double out[6]);

#endif
