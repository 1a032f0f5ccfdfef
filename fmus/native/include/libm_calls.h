/*
 * libm's sin, cos, pow and log2 called through pointers, as Python's math module and float
 * power call them: a compiler then never merges a sin and a cos of one angle into sincos,
 * turns pow(x, 2) into x * x or folds them otherwise, whatever flags a tool compiles sources/
 * with, so that the native FMUs round as the Python models do (models/kernels.py compiles
 * the kernels with -fno-builtin-sin -fno-builtin-cos for the same reason). A model.c
 * includes this header before its kernels.
 */
#ifndef QC_LIBM_CALLS_H
#define QC_LIBM_CALLS_H

#include <math.h>

#if defined(__GNUC__)
#define QC_MAYBE_UNUSED __attribute__((unused))
#else
#define QC_MAYBE_UNUSED
#endif

static double (*const volatile qc_libm_sin)(double) QC_MAYBE_UNUSED = sin;
static double (*const volatile qc_libm_cos)(double) QC_MAYBE_UNUSED = cos;
static double (*const volatile qc_libm_pow)(double, double) QC_MAYBE_UNUSED = pow;
static double (*const volatile qc_libm_log2)(double) QC_MAYBE_UNUSED = log2;

#define sin(x) qc_libm_sin(x)
#define cos(x) qc_libm_cos(x)
#define pow(x, y) qc_libm_pow(x, y)

#endif /* QC_LIBM_CALLS_H */
