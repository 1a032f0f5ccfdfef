/*
 * The native FMUs' model interface: what each FMU's model.c implements, and what the FMI
 * layers (src/instance.c, shared by src/fmi2Functions.c and src/fmi3Functions.c) give it.
 *
 * An FMU is its generated config.h (fmus/native/generate.py, from the tables of
 * fmus/variables.py: value references, names, types, causalities, start values), one model.c
 * and the layers. The layers own every value (one store per type, indexed by value
 * reference), the FMI state machine, the checks of every call, the life cycle, the
 * sampled-data rule and the FMU state; a model.c only maps value references to its kernels:
 *
 *   qc_model_setup     build the model from the parameter values, after the layers checked
 *                      that every Real parameter is finite (and, for a sampled-data FMU, its
 *                      sample period): check the ranges, compute the calculated parameters,
 *                      and for a continuous model write its initial outputs. Called at
 *                      fmi2ExitInitializationMode / fmi3ExitInitializationMode and whenever
 *                      a host reads a calculated value in initialization mode.
 *   qc_model_step      (continuous model) advance over [t, t + h] with the inputs held.
 *   qc_model_sample    (sampled-data model) compute one sample at the instant t from the
 *                      inputs and write the outputs (held by the layers until the next).
 *   qc_model_tunable_changed  a tunable parameter was set after initialisation.
 *   qc_model_release   free what the model allocated (inst->model_heap), if anything: called
 *                      before each qc_model_setup, at reset and when the instance is freed.
 *   qc_model_restored  an FMU state was restored into the instance (values and the model's
 *                      bytes): rebuild what lives outside the bytes (inst->model_heap) from
 *                      the restored parameters. Called only for an initialised state.
 *
 * Each hook returns 0, or reports the problem with qc_fail (which logs it with status Error
 * and puts the instance into the error state) and returns nonzero. A hook never exits,
 * aborts or prints.
 *
 * Errors. A call that is refused changes nothing (qc_refuse: a call not allowed in the
 * instance's state, a function the FMU does not provide, a NULL or wrong argument, a value
 * reference of another type, a value that may not be set, a bad step, a bad or foreign FMU
 * state): it returns Error with a logged message and the instance stays as it was. A
 * failure of the model (qc_fail: a parameter out of range at the end of initialization, a
 * step that fails, a rejected tunable parameter) returns Error and puts the instance into
 * the error state QC_FAILED, where every later step is refused with the first message, until
 * a reset or the restore of an earlier FMU state. In initialization mode a calculated value
 * read before fmi2ExitInitializationMode is computed on demand, and a failure there is only
 * a refusal: the host may still correct the parameter.
 *
 * The model's own data (its kernel structures) lives in qc_data.model, qc_model_size bytes,
 * and is part of every FMU state, copied as bytes: it must be plain numbers, with no
 * pointers and no index that is used without a check, so that any FMU state a host restores
 * (even a crafted one that passes the checks of the serialized form) can give wrong
 * numbers, never a crash. A model whose kernel allocates (the E-SSPC's horizon problems)
 * keeps that in inst->model_heap, derived from the parameters, and only its state (the
 * disturbance observer's memory) in the bytes.
 */
#ifndef QC_MODEL_H
#define QC_MODEL_H

#include <stddef.h>

#include "config.h"

/* The models' floats must be those of the Python models bit for bit: no contraction into
 * fused multiply-adds, whatever flags a tool compiles sources/ with (a model.c includes this
 * header before its kernels). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

typedef enum { QC_REAL, QC_INTEGER, QC_BOOLEAN, QC_STRING } qc_type;
typedef enum { QC_INPUT, QC_OUTPUT, QC_PARAMETER, QC_CALCULATED_PARAMETER } qc_causality;
typedef enum { QC_CONTINUOUS, QC_DISCRETE, QC_FIXED, QC_TUNABLE } qc_variability;

/* One variable of the generated table (config.h). */
typedef struct {
    const char *name;
    qc_type type;
    qc_causality causality;
    qc_variability variability;
    double start;             /* Real, Integer (an integral value) and Boolean (0 or 1) */
    const char *string_start; /* String */
} qc_variable;

/* value reference -> variable: defined by config.h where QC_DEFINE_VARIABLES is defined */
extern const qc_variable qc_variables[QC_NUMBER_OF_VARIABLES];

/* The status of a layer function, numbered as fmi2Status and fmi3Status. */
typedef enum {
    QC_OK = 0, QC_WARNING = 1, QC_DISCARD = 2, QC_ERROR = 3, QC_FATAL = 4
} qc_status;

/* The FMI co-simulation state machine, the states FMI 2.0 and FMI 3.0 share here (no event
 * mode, no asynchronous steps). QC_FAILED is the state after a call returned Error: only the
 * getters (to diagnose), the FMU-state functions (to restore an earlier state), reset, free
 * and debug logging are allowed in it. */
typedef enum {
    QC_INSTANTIATED = 1 << 0,
    QC_INITIALIZATION_MODE = 1 << 1,
    QC_STEP_MODE = 1 << 2,   /* FMI 2.0 stepComplete, FMI 3.0 Step Mode */
    QC_TERMINATED = 1 << 3,
    QC_FAILED = 1 << 4
} qc_machine_state;

#define QC_ANY_STATE (QC_INSTANTIATED | QC_INITIALIZATION_MODE | QC_STEP_MODE | QC_TERMINATED \
                      | QC_FAILED)
#define QC_FAILURE_SIZE 512

/* What an FMU state holds besides the String values: plain data, copied as bytes. */
typedef struct {
    int machine_state;           /* a qc_machine_state */
    int initialised;             /* initialisation completed (fixed parameters are fixed) */
    double start_time, time;     /* t0 and the FMU's time (s) */
    double next_sample;          /* index k of the next sample instant t0 + kT */
    double dividing_step;        /* the last communication step found to divide T (s) */
    int has_dividing_step;
    int unused;
    double real[QC_NUMBER_OF_VARIABLES];   /* Real values by value reference */
    int integer[QC_NUMBER_OF_VARIABLES];   /* Integer and Boolean (0, 1) values */
    char failure[QC_FAILURE_SIZE];         /* the first error's message, "" if none */
    double model[];                        /* qc_model_size bytes: the model's data */
} qc_data;

typedef struct qc_instance qc_instance;

/* How a layer hands a message to its host's logger. */
typedef void (*qc_emit)(qc_instance *inst, qc_status status, const char *category,
                        const char *message);

struct qc_instance {
    unsigned magic;               /* QC_INSTANCE_MAGIC while the instance lives */
    char *name;
    const char *fmi;              /* "fmi2" or "fmi3": the prefix of function names */
    qc_emit emit;
    void (*logger)(void);         /* the host's logger (the layer knows its type) */
    void *environment;            /* and the environment to pass it */
    int logging_on;               /* debug logging on */
    unsigned categories;          /* enabled log categories (bits, QC_LOG_*) */
    int failures;                 /* errors so far (a call failed if it grew) */
    int previewing;               /* computing initial values on demand: failures refuse */
    qc_data *data;
    size_t data_size;             /* sizeof(qc_data) + qc_model_size, rounded */
    char *strings[QC_NUMBER_OF_VARIABLES];  /* String values (NULL for other types) */
    void *scratch;                /* qc_model_size bytes: the model saved around a preview */
    void *model_heap;             /* what the model allocated (qc_model_release frees it) */
    char numbers[8][32];          /* qc_repr's texts */
    unsigned next_number;
};

/* ---------------------------------------------------------------- implemented by model.c */
extern const size_t qc_model_size;
int qc_model_setup(qc_instance *inst, void *model);
int qc_model_step(qc_instance *inst, void *model, double t, double h);
int qc_model_sample(qc_instance *inst, void *model, double t);
int qc_model_tunable_changed(qc_instance *inst, void *model, unsigned vr);
void qc_model_release(qc_instance *inst);
int qc_model_restored(qc_instance *inst, void *model);

/* --------------------------------------------------------- given to model.c by the layers */
/* The values by value reference. */
#define QC_REAL_VALUES(inst) ((inst)->data->real)
#define QC_INTEGER_VALUES(inst) ((inst)->data->integer)
/* Log with status Error, remember the first such message (refused steps repeat it), enter
 * the error state. printf-style format. */
void qc_fail(qc_instance *inst, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Log with status Error and change nothing else: the call is refused. */
void qc_refuse(qc_instance *inst, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Log a message of status OK in the category logEvents (shown with debug logging on). */
void qc_event(qc_instance *inst, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* A double as Python's repr writes it (shortest exact digits: 0.0084, 1e-06, inf), for
 * messages that read like those of the pythonfmu flavour; the text lives in the instance
 * until eight more numbers were written. */
const char *qc_repr(qc_instance *inst, double value);
int qc_is_finite(double value);

/* ------------------------------------------------------ the layers' core, for the FMI layers */
qc_instance *qc_instantiate(const char *fmi, qc_emit emit, void (*logger)(void),
                            void *environment,
                            const char *name, const char *token, int logging_on);
void qc_free_instance(qc_instance *inst);
int qc_is_instance(const qc_instance *inst);
int qc_allowed(qc_instance *inst, const char *function, int states);
void qc_log(qc_instance *inst, qc_status status, const char *category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
qc_status qc_status_of(qc_instance *inst, int failures_before);
int qc_failures(const qc_instance *inst);
qc_status qc_set_debug_logging(qc_instance *inst, const char *function, int logging_on,
                               size_t n, const char *const categories[]);
qc_status qc_setup_experiment(qc_instance *inst, const char *function, double start_time);
qc_status qc_enter_initialization_mode(qc_instance *inst);
qc_status qc_exit_initialization_mode(qc_instance *inst, const char *function);
qc_status qc_do_step(qc_instance *inst, const char *function, double t, double h);
qc_status qc_terminate(qc_instance *inst);
qc_status qc_reset(qc_instance *inst);
qc_status qc_get_real(qc_instance *inst, const char *function, const unsigned vr[], size_t n,
                      double values[]);
qc_status qc_set_real(qc_instance *inst, const char *function, const unsigned vr[], size_t n,
                      const double values[]);
/* Integer and Boolean values (Boolean: 0 or 1) through ints. */
qc_status qc_get_int(qc_instance *inst, const char *function, qc_type type,
                     const unsigned vr[], size_t n, int values[]);
qc_status qc_set_int(qc_instance *inst, const char *function, qc_type type,
                     const unsigned vr[], size_t n, const int values[]);
qc_status qc_get_string(qc_instance *inst, const char *function, const unsigned vr[],
                        size_t n, const char *values[]);
qc_status qc_set_string(qc_instance *inst, const char *function, const unsigned vr[],
                        size_t n, const char *const values[]);
/* A value reference the FMI 3.0 layer gives the independent variable `time` (not stored). */
#define QC_TIME_VR ((unsigned)QC_NUMBER_OF_VARIABLES)
/* A call of a type the FMU has no variable of (FMI 3.0 Float32, Int8, …): Error naming it,
 * OK for no value references. */
qc_status qc_no_such_type(qc_instance *inst, const char *function, const unsigned vr[],
                          size_t n, const char *type);
qc_status qc_unsupported(qc_instance *inst, const char *function, const char *why);

/* FMU states: a state is its serialized form, checked whenever it comes back. */
qc_status qc_get_fmu_state(qc_instance *inst, const char *function, void **state);
qc_status qc_set_fmu_state(qc_instance *inst, const char *function, const void *state);
qc_status qc_free_fmu_state(qc_instance *inst, const char *function, void **state);
qc_status qc_serialized_size(qc_instance *inst, const char *function, const void *state,
                             size_t *size);
qc_status qc_serialize(qc_instance *inst, const char *function, const void *state,
                       unsigned char buffer[], size_t size);
qc_status qc_deserialize(qc_instance *inst, const char *function, const unsigned char buffer[],
                         size_t size, void **state);

#endif /* QC_MODEL_H */
