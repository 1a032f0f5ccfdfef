/*
 * The core of the native FMUs, shared by the FMI 2.0 and FMI 3.0 layers (fmi2Functions.c,
 * fmi3Functions.c): the value store, the checks of every get and set, the life cycle, the
 * sampled-data rule, the FMU state and its serialized form, logging. The semantics are those
 * of the pythonfmu flavour (fmus/base.py), written once in C; model.h describes the hooks
 * and the error rules.
 *
 * Plain C99 and libc only; no global state (any number of instances in a process).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#define QC_VARIABLE_TABLE
#include "config.h"

#define QC_INSTANCE_MAGIC 0x71634649u

/* Log categories, in the order of the model description (fmus/variables.py). */
enum { QC_LOG_WARNING = 1, QC_LOG_ERROR = 2, QC_LOG_FATAL = 4, QC_LOG_EVENTS = 8,
       QC_LOG_ALL = 16 };
static const char *const CATEGORY_NAMES[] = {"logStatusWarning", "logStatusError",
                                             "logStatusFatal", "logEvents", "logAll"};
#define QC_NUMBER_OF_CATEGORIES 5

/* ----------------------------------------------------------------------------- numbers */

int qc_is_finite(double value) { return value - value == 0.0; }

/* Python's repr of a float: the shortest digits that read back as the same double, in fixed
 * notation for decimal exponents -4 .. 15 (with ".0" when integral), else as 1e-05, 1.5e+16. */
static void repr(double value, char text[32]) {
    char digits[32], *p, *e;
    int precision, exponent, n, negative, i, j = 0;
    if (value != value) { strcpy(text, "nan"); return; }
    if (!qc_is_finite(value)) { strcpy(text, value < 0 ? "-inf" : "inf"); return; }
    for (precision = 1; precision <= 17; precision++) {
        snprintf(digits, sizeof digits, "%.*e", precision - 1, value);
        for (p = digits; *p; p++)
            if (*p == ',') *p = '.';  /* a host's locale */
        if (strtod(digits, NULL) == value) break;
    }
    if (precision > 17) precision = 17;
    /* digits is [-]d[.ddd]e[+-]XX: gather the significant digits and the exponent */
    negative = digits[0] == '-';
    e = strchr(digits, 'e');
    exponent = e ? atoi(e + 1) : 0;
    {
        char significant[20];
        n = 0;
        for (p = digits + negative; *p && p != e; p++)
            if (*p >= '0' && *p <= '9') significant[n++] = *p;
        while (n > 1 && significant[n - 1] == '0') n--;  /* 1.50e+00 -> 1.5 */
        significant[n] = '\0';
        if (negative) text[j++] = '-';
        if (exponent >= -4 && exponent < 16) {
            if (exponent < 0) {
                text[j++] = '0';
                text[j++] = '.';
                for (i = 0; i < -exponent - 1; i++) text[j++] = '0';
                for (i = 0; i < n; i++) text[j++] = significant[i];
            } else {
                for (i = 0; i <= exponent; i++) text[j++] = i < n ? significant[i] : '0';
                text[j++] = '.';
                if (n > exponent + 1)
                    for (i = exponent + 1; i < n; i++) text[j++] = significant[i];
                else
                    text[j++] = '0';
            }
            text[j] = '\0';
        } else {
            text[j++] = significant[0];
            if (n > 1) {
                text[j++] = '.';
                for (i = 1; i < n; i++) text[j++] = significant[i];
            }
            snprintf(text + j, 32 - (size_t)j, "e%c%02d", exponent < 0 ? '-' : '+',
                     exponent < 0 ? -exponent : exponent);
        }
    }
}

const char *qc_repr(qc_instance *inst, double value) {
    char *text = inst->numbers[inst->next_number++ % 8];
    repr(value, text);
    return text;
}

#define R(v) qc_repr(inst, (v))

/* ----------------------------------------------------------------------------- logging */

static unsigned category_bit(const char *category) {
    for (int i = 0; i < QC_NUMBER_OF_CATEGORIES; i++)
        if (strcmp(CATEGORY_NAMES[i], category) == 0) return 1u << i;
    return 0;
}

static void vlog(qc_instance *inst, qc_status status, const char *category, const char *format,
                 va_list args) {
    char message[1024];
    if (!inst->emit) return;
    /* warnings and worse always reach the host; the rest with debug logging on */
    if (status < QC_WARNING
        && !(inst->logging_on && (inst->categories & (category_bit(category) | QC_LOG_ALL))))
        return;
    vsnprintf(message, sizeof message, format, args);
    inst->emit(inst, status, category, message);
}

void qc_log(qc_instance *inst, qc_status status, const char *category, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(inst, status, category, format, args);
    va_end(args);
}

void qc_event(qc_instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(inst, QC_OK, "logEvents", format, args);
    va_end(args);
}

void qc_refuse(qc_instance *inst, const char *format, ...) {
    va_list args;
    inst->failures++;
    va_start(args, format);
    vlog(inst, QC_ERROR, "logStatusError", format, args);
    va_end(args);
}

void qc_fail(qc_instance *inst, const char *format, ...) {
    va_list args;
    inst->failures++;
    if (!inst->previewing) {
        qc_data *d = inst->data;
        if (!d->failure[0]) {
            va_start(args, format);
            vsnprintf(d->failure, sizeof d->failure, format, args);
            va_end(args);
        }
        d->machine_state = QC_FAILED;
    }
    va_start(args, format);
    vlog(inst, QC_ERROR, "logStatusError", format, args);
    va_end(args);
}

int qc_failures(const qc_instance *inst) { return inst->failures; }

qc_status qc_status_of(qc_instance *inst, int failures_before) {
    return inst->failures > failures_before ? QC_ERROR : QC_OK;
}

qc_status qc_set_debug_logging(qc_instance *inst, const char *function, int logging_on,
                               size_t n, const char *const categories[]) {
    unsigned bits = 0;
    if (n > 0 && !categories) {
        qc_refuse(inst, "%s: categories must not be NULL", function);
        return QC_ERROR;
    }
    for (size_t i = 0; i < n; i++) {
        unsigned bit = categories[i] ? category_bit(categories[i]) : 0;
        if (!bit) {
            qc_refuse(inst, "%s: unknown log category '%s' (this FMU's are logStatusWarning, "
                      "logStatusError, logStatusFatal, logEvents, logAll)", function,
                      categories[i] ? categories[i] : "(NULL)");
            return QC_ERROR;
        }
        bits |= bit;
    }
    inst->logging_on = logging_on != 0;
    inst->categories = n == 0 ? ~0u : bits;
    return QC_OK;
}

/* ------------------------------------------------------------------- instances, states */

static char *copy_text(const char *text) {
    size_t n = strlen(text) + 1;
    char *copy = (char *)malloc(n);
    if (copy) memcpy(copy, text, n);
    return copy;
}

static void free_strings(char *strings[]) {
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++) {
        free(strings[vr]);
        strings[vr] = NULL;
    }
}

/* The start values of every variable (what instantiation and reset give); 0 on success. */
static int start_values(qc_instance *inst) {
    qc_data *d = inst->data;
    qc_model_release(inst);
    memset(d, 0, inst->data_size);
    free_strings(inst->strings);
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++) {
        const qc_variable *v = &qc_variables[vr];
        if (v->type == QC_REAL) d->real[vr] = v->start;
        else if (v->type == QC_STRING) {
            inst->strings[vr] = copy_text(v->string_start ? v->string_start : "");
            if (!inst->strings[vr]) return -1;
        } else d->integer[vr] = (int)v->start;
    }
    d->machine_state = QC_INSTANTIATED;
    return 0;
}

qc_instance *qc_instantiate(const char *fmi, qc_emit emit, void (*logger)(void),
                            void *environment,
                            const char *name, const char *token, int logging_on) {
    qc_instance *inst = (qc_instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->fmi = fmi;
    inst->emit = emit;
    inst->logger = logger;
    inst->environment = environment;
    inst->logging_on = logging_on != 0;
    inst->categories = ~0u;
    inst->data_size = (sizeof(qc_data) + qc_model_size + 7) / 8 * 8;
    inst->name = copy_text(name ? name : "");
    inst->data = (qc_data *)calloc(1, inst->data_size);
    inst->scratch = calloc(1, qc_model_size ? qc_model_size : 1);
    inst->magic = QC_INSTANCE_MAGIC;
    if (!inst->name || !inst->data || !inst->scratch || start_values(inst)) {
        if (inst->name) qc_log(inst, QC_ERROR, "logStatusError",
                               "%sInstantiate: out of memory", fmi);
        qc_free_instance(inst);
        return NULL;
    }
    if (!name) {
        qc_log(inst, QC_ERROR, "logStatusError", "%sInstantiate: the instance name must not "
               "be NULL", fmi);
        qc_free_instance(inst);
        return NULL;
    }
    if (!token || strcmp(token, QC_INSTANTIATION_TOKEN) != 0) {
        qc_log(inst, QC_ERROR, "logStatusError", "%sInstantiate: %s %s is not the one of this "
               "FMU's binary (%s %s): the model description and the binary are from different "
               "builds", fmi, fmi[3] == '2' ? "GUID" : "instantiation token",
               token ? token : "(NULL)", QC_MODEL_IDENTIFIER, QC_INSTANTIATION_TOKEN);
        qc_free_instance(inst);
        return NULL;
    }
    return inst;
}

void qc_free_instance(qc_instance *inst) {
    if (!inst) return;
    if (inst->data) qc_model_release(inst);
    free_strings(inst->strings);
    free(inst->data);
    free(inst->scratch);
    free(inst->name);
    inst->magic = 0;
    free(inst);
}

int qc_is_instance(const qc_instance *inst) {
    return inst != NULL && inst->magic == QC_INSTANCE_MAGIC;
}

static const char *state_name(int state) {
    switch (state) {
    case QC_INSTANTIATED: return "Instantiated (not initialized yet)";
    case QC_INITIALIZATION_MODE: return "Initialization Mode";
    case QC_STEP_MODE: return "Step Mode (initialized)";
    case QC_TERMINATED: return "Terminated";
    default: return "error";
    }
}

int qc_allowed(qc_instance *inst, const char *function, int states) {
    int state = inst->data->machine_state;
    if (state & states) return 1;
    if (state == QC_FAILED)
        qc_refuse(inst, "%s is not allowed after an error (%s); reset the instance or restore "
                  "an earlier FMU state", function, inst->data->failure);
    else
        qc_refuse(inst, "%s is not allowed in state %s", function, state_name(state));
    return 0;
}

qc_status qc_unsupported(qc_instance *inst, const char *function, const char *why) {
    qc_refuse(inst, "%s is not supported: %s", function, why);
    return QC_ERROR;
}

/* ---------------------------------------------------------------------- initial values */

static const char *causality_name(qc_causality causality) {
    switch (causality) {
    case QC_INPUT: return "input";
    case QC_OUTPUT: return "output";
    case QC_PARAMETER: return "parameter";
    default: return "calculatedParameter";
    }
}

/* Check the parameters, build the model, compute the calculated parameters and the initial
 * outputs (for a sampled-data model: the sample at t0, previewed without advancing the
 * model's state, which the first step takes again). 0 on success. */
static int compute_initial_values(qc_instance *inst) {
    qc_data *d = inst->data;
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++) {
        const qc_variable *v = &qc_variables[vr];
        if (v->type == QC_REAL && v->causality == QC_PARAMETER && !qc_is_finite(d->real[vr])) {
            qc_fail(inst, "parameter '%s' must be finite, got %s", v->name, R(d->real[vr]));
            return -1;
        }
    }
#if QC_SAMPLE_PERIOD_VR >= 0
    {
        double period = d->real[QC_SAMPLE_PERIOD_VR];
        if (!(qc_is_finite(period) && period > 0)) {
            qc_fail(inst, "parameter '%s' must be a finite number > 0, got %s",
                    qc_variables[QC_SAMPLE_PERIOD_VR].name, R(period));
            return -1;
        }
        d->next_sample = 0.0;
        d->has_dividing_step = 0;
    }
#endif
    qc_model_release(inst);
    if (qc_model_setup(inst, d->model)) return -1;
#if QC_SAMPLE_PERIOD_VR >= 0
    {
        int failed;
        memcpy(inst->scratch, d->model, qc_model_size);
        failed = qc_model_sample(inst, d->model, d->start_time);
        memcpy(d->model, inst->scratch, qc_model_size);
        if (failed) return -1;
    }
#endif
    return 0;
}

/* ----------------------------------------------------------------------------- values */

static const char *type_name(const qc_instance *inst, qc_type type) {
    int fmi3 = inst->fmi[3] == '3';
    switch (type) {
    case QC_REAL: return fmi3 ? "Float64" : "Real";
    case QC_INTEGER: return fmi3 ? "Int32" : "Integer";
    case QC_BOOLEAN: return "Boolean";
    default: return "String";
    }
}

/* Whether every value reference names a variable of `type` (the independent variable time
 * counts as a Real where allow_time); else a refusal listing the others. */
static int check_references(qc_instance *inst, const char *function, const unsigned vr[],
                            size_t n, const void *values, qc_type type, int allow_time) {
    char list[256];
    size_t used = 0, wrong = 0;
    if (n == 0) return 1;
    if (!vr || !values) {
        qc_refuse(inst, "%s: %s must not be NULL", function, !vr ? "the value references"
                  : "the values");
        return 0;
    }
    list[0] = '\0';
    for (size_t i = 0; i < n; i++) {
        unsigned v = vr[i];
        int ok = v < QC_NUMBER_OF_VARIABLES ? qc_variables[v].type == type
                 : (allow_time && type == QC_REAL && v == QC_TIME_VR);
        if (ok) continue;
        if (wrong++ < 16 && used + 16 < sizeof list)
            used += (size_t)snprintf(list + used, sizeof list - used, "%s%u",
                                     wrong > 1 ? ", " : "", v);
    }
    if (!wrong) return 1;
    qc_refuse(inst, "%s: value references [%s%s] are not %s variables", function, list,
              wrong > 16 ? ", ..." : "", type_name(inst, type));
    return 0;
}

/* In initialization mode, a calculated value is computed from what was set so far. */
static void compute_if_calculated(qc_instance *inst, const unsigned vr[], size_t n) {
    if (inst->data->machine_state != QC_INITIALIZATION_MODE) return;
    for (size_t i = 0; i < n; i++) {
        qc_causality c = vr[i] < QC_NUMBER_OF_VARIABLES ? qc_variables[vr[i]].causality
                         : QC_INPUT;
        if (c == QC_OUTPUT || c == QC_CALCULATED_PARAMETER) {
            inst->previewing = 1;
            compute_initial_values(inst);
            inst->previewing = 0;
            return;
        }
    }
}

qc_status qc_get_real(qc_instance *inst, const char *function, const unsigned vr[], size_t n,
                      double values[]) {
    int before = inst->failures;
    if (!check_references(inst, function, vr, n, values, QC_REAL, 1)) return QC_ERROR;
    compute_if_calculated(inst, vr, n);
    for (size_t i = 0; i < n; i++)
        values[i] = vr[i] == QC_TIME_VR ? inst->data->time : inst->data->real[vr[i]];
    return qc_status_of(inst, before);
}

qc_status qc_get_int(qc_instance *inst, const char *function, qc_type type,
                     const unsigned vr[], size_t n, int values[]) {
    int before = inst->failures;
    if (!check_references(inst, function, vr, n, values, type, 0)) return QC_ERROR;
    compute_if_calculated(inst, vr, n);
    for (size_t i = 0; i < n; i++) values[i] = inst->data->integer[vr[i]];
    return qc_status_of(inst, before);
}

qc_status qc_get_string(qc_instance *inst, const char *function, const unsigned vr[],
                        size_t n, const char *values[]) {
    int before = inst->failures;
    if (!check_references(inst, function, vr, n, values, QC_STRING, 0)) return QC_ERROR;
    compute_if_calculated(inst, vr, n);
    for (size_t i = 0; i < n; i++) values[i] = inst->strings[vr[i]];
    return qc_status_of(inst, before);
}

/* Whether variable vr may take a value now (real: the Real value given, NULL for the other
 * types). The value is formatted only for a refusal: this runs on every fmi2SetReal. */
static int settable(qc_instance *inst, const char *function, unsigned vr, const double *real) {
    const qc_variable *v = &qc_variables[vr];
    if (real && !qc_is_finite(*real)) {
        qc_refuse(inst, "%s: %s '%s' must be finite, got %s", function,
                  causality_name(v->causality), v->name, R(*real));
        return 0;
    }
    if (inst->data->initialised && v->variability == QC_FIXED) {
        qc_refuse(inst, "%s: parameter '%s' is fixed and cannot be changed after "
                  "initialisation", function, v->name);
        return 0;
    }
    if (v->causality == QC_OUTPUT || v->causality == QC_CALCULATED_PARAMETER) {
        qc_refuse(inst, "%s: %s '%s' cannot be set", function, causality_name(v->causality),
                  v->name);
        return 0;
    }
    return 1;
}

/* After the values were stored: the tunable parameters among them go to the model. */
static void tunables_changed(qc_instance *inst, const unsigned vr[], size_t n) {
    if (!inst->data->initialised) return;
    for (size_t i = 0; i < n; i++)
        if (qc_variables[vr[i]].variability == QC_TUNABLE
            && qc_model_tunable_changed(inst, inst->data->model, vr[i]))
            return;
}

qc_status qc_set_real(qc_instance *inst, const char *function, const unsigned vr[], size_t n,
                      const double values[]) {
    int before = inst->failures;
    if (!check_references(inst, function, vr, n, values, QC_REAL, 0)) return QC_ERROR;
    for (size_t i = 0; i < n; i++)  /* all checked first: a refused call sets nothing */
        if (!settable(inst, function, vr[i], &values[i]))
            return QC_ERROR;
    for (size_t i = 0; i < n; i++) inst->data->real[vr[i]] = values[i];
    tunables_changed(inst, vr, n);
    return qc_status_of(inst, before);
}

qc_status qc_set_int(qc_instance *inst, const char *function, qc_type type,
                     const unsigned vr[], size_t n, const int values[]) {
    int before = inst->failures;
    if (!check_references(inst, function, vr, n, values, type, 0)) return QC_ERROR;
    for (size_t i = 0; i < n; i++)
        if (!settable(inst, function, vr[i], NULL)) return QC_ERROR;
    for (size_t i = 0; i < n; i++)
        inst->data->integer[vr[i]] = type == QC_BOOLEAN ? values[i] != 0 : values[i];
    tunables_changed(inst, vr, n);
    return qc_status_of(inst, before);
}

qc_status qc_set_string(qc_instance *inst, const char *function, const unsigned vr[],
                        size_t n, const char *const values[]) {
    int before = inst->failures;
    char *copies[QC_NUMBER_OF_VARIABLES > 0 ? QC_NUMBER_OF_VARIABLES : 1];
    size_t i;
    if (!check_references(inst, function, vr, n, values, QC_STRING, 0)) return QC_ERROR;
    for (i = 0; i < n; i++) {
        if (!values[i]) {
            qc_refuse(inst, "%s: the value of '%s' must not be NULL", function,
                      qc_variables[vr[i]].name);
            return QC_ERROR;
        }
        if (!settable(inst, function, vr[i], NULL)) return QC_ERROR;
    }
    /* copies of every value first (a value reference may repeat: the last value wins) */
    memset(copies, 0, sizeof copies);
    for (i = 0; i < n; i++) {
        free(copies[vr[i]]);
        copies[vr[i]] = copy_text(values[i]);
        if (!copies[vr[i]]) {
            for (unsigned k = 0; k < QC_NUMBER_OF_VARIABLES; k++) free(copies[k]);
            qc_refuse(inst, "%s: out of memory", function);
            return QC_ERROR;
        }
    }
    for (unsigned k = 0; k < QC_NUMBER_OF_VARIABLES; k++)
        if (copies[k]) {
            free(inst->strings[k]);
            inst->strings[k] = copies[k];
        }
    tunables_changed(inst, vr, n);
    return qc_status_of(inst, before);
}

qc_status qc_no_such_type(qc_instance *inst, const char *function, const unsigned vr[],
                          size_t n, const char *type) {
    if (n == 0) return QC_OK;
    if (!vr) {
        qc_refuse(inst, "%s: the value references must not be NULL", function);
        return QC_ERROR;
    }
    qc_refuse(inst, "%s: value reference %u is not a %s variable (this FMU has none)",
              function, vr[0], type);
    return QC_ERROR;
}

/* ------------------------------------------------------------------------- life cycle */

qc_status qc_setup_experiment(qc_instance *inst, const char *function, double start_time) {
    if (!qc_is_finite(start_time)) {
        qc_refuse(inst, "%s: the start time must be finite, got %s", function, R(start_time));
        return QC_ERROR;
    }
    inst->data->start_time = inst->data->time = start_time;
    return QC_OK;
}

qc_status qc_enter_initialization_mode(qc_instance *inst) {
    inst->data->machine_state = QC_INITIALIZATION_MODE;
    return QC_OK;
}

qc_status qc_exit_initialization_mode(qc_instance *inst, const char *function) {
    int before = inst->failures;
    (void)function;
    if (compute_initial_values(inst) == 0 && inst->failures == before) {
        inst->data->initialised = 1;
        inst->data->machine_state = QC_STEP_MODE;
        qc_event(inst, "initialised at t = %s s", R(inst->data->start_time));
    } else if (inst->data->machine_state != QC_FAILED) {
        qc_fail(inst, "cannot initialise");
    }
    return qc_status_of(inst, before);
}

#if QC_SAMPLE_PERIOD_VR >= 0
/* The sampled-data rule (fmus/base.py, SampledDataSlave): any step h that divides the sample
 * period T; the model samples at the instants t0 + kT and its outputs hold in between. */
static void sampled_step(qc_instance *inst, const char *function, double t, double h) {
    qc_data *d = inst->data;
    double period = d->real[QC_SAMPLE_PERIOD_VR];
    if (!d->has_dividing_step || h != d->dividing_step) {
        double ratio = period / h, nearest = nearbyint(ratio);
        if (fabs(ratio - nearest) > 1e-6 * ratio || nearest < 1) {
            qc_refuse(inst, "%s: communication step %s s does not divide %s = %s s", function,
                      R(h), qc_variables[QC_SAMPLE_PERIOD_VR].name, R(period));
            return;
        }
        d->dividing_step = h;
        d->has_dividing_step = 1;
    }
    {
        double k = (t - d->start_time) / period, nearest = nearbyint(k);
        if (fabs(k - nearest) * period < 1e-6 * h && nearest == d->next_sample) {
            /* the sample instant t0 + kT, whatever the communication step that reached it */
            if (qc_model_sample(inst, d->model, d->start_time + d->next_sample * period) == 0)
                d->next_sample += 1.0;
        }
    }
}
#endif

qc_status qc_do_step(qc_instance *inst, const char *function, double t, double h) {
    int before = inst->failures;
    qc_data *d = inst->data;
    if (!(qc_is_finite(h) && h > 0)) {
        qc_refuse(inst, "%s: communication step must be a finite number > 0, got %s", function,
                  R(h));
        return QC_ERROR;
    }
    if (!qc_is_finite(t) || fabs(t - d->time) > 1e-9 * fmax(1.0, fabs(d->time))) {
        qc_refuse(inst, "%s at t = %s s, but the FMU is at t = %s s", function, R(t),
                  R(d->time));
        return QC_ERROR;
    }
#if QC_SAMPLE_PERIOD_VR >= 0
    sampled_step(inst, function, t, h);
#else
    qc_model_step(inst, d->model, t, h);
#endif
    if (inst->failures == before) d->time = t + h;
    return qc_status_of(inst, before);
}

qc_status qc_terminate(qc_instance *inst) {
    inst->data->machine_state = QC_TERMINATED;
    return QC_OK;
}

qc_status qc_reset(qc_instance *inst) {
    if (start_values(inst)) {
        qc_fail(inst, "reset: out of memory");
        return QC_ERROR;
    }
    return QC_OK;
}

/* ------------------------------------------------------------------------- FMU states */

/* An FMU state is its serialized form: this header, the instance's data (qc_data with the
 * model's bytes) and the String values (a 4-byte length and the bytes, by value reference).
 * Every state that comes back from a host is checked in full before anything is restored: a
 * bad, truncated, corrupt or foreign state is refused with a message, never a crash. */
#define QC_STATE_MAGIC "QCFMUST"
#define QC_STATE_FORMAT 1u
#define QC_BYTE_ORDER 0x01020304u

typedef struct {
    char magic[8];
    uint32_t format, byte_order;
    char token[64];
    uint64_t data_size, strings_size, total_size, checksum;
} qc_state_header;

static uint64_t checksum(const unsigned char *bytes, size_t size) {
    uint64_t hash = 1469598103934665603ull;  /* FNV-1a, 64 bits */
    size_t skip = offsetof(qc_state_header, checksum);
    for (size_t i = 0; i < size; i++) {
        unsigned char byte = (i >= skip && i < skip + 8) ? 0 : bytes[i];
        hash = (hash ^ byte) * 1099511628211ull;
    }
    return hash;
}

static unsigned char *make_state(qc_instance *inst) {
    size_t strings = 0, offset;
    qc_state_header header;
    unsigned char *state;
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++)
        if (qc_variables[vr].type == QC_STRING) strings += 4 + strlen(inst->strings[vr]);
    memset(&header, 0, sizeof header);
    memcpy(header.magic, QC_STATE_MAGIC, sizeof header.magic);
    header.format = QC_STATE_FORMAT;
    header.byte_order = QC_BYTE_ORDER;
    strncpy(header.token, QC_INSTANTIATION_TOKEN, sizeof header.token - 1);
    header.data_size = inst->data_size;
    header.strings_size = strings;
    header.total_size = sizeof header + inst->data_size + strings;
    state = (unsigned char *)malloc((size_t)header.total_size);
    if (!state) return NULL;
    memcpy(state, &header, sizeof header);
    memcpy(state + sizeof header, inst->data, inst->data_size);
    offset = sizeof header + inst->data_size;
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++)
        if (qc_variables[vr].type == QC_STRING) {
            uint32_t length = (uint32_t)strlen(inst->strings[vr]);
            memcpy(state + offset, &length, 4);
            memcpy(state + offset + 4, inst->strings[vr], length);
            offset += 4 + length;
        }
    header.checksum = checksum(state, (size_t)header.total_size);
    memcpy(state + offsetof(qc_state_header, checksum), &header.checksum, 8);
    return state;
}

/* Whether `bytes` (size bytes) is a sound FMU state of this FMU; else a refusal naming why. */
static int check_state(qc_instance *inst, const char *function, const unsigned char *bytes,
                       size_t size) {
    qc_state_header header;
    qc_data *data;
    size_t offset;
    if (size < sizeof header) {
        qc_refuse(inst, "%s: not an FMU state of %s: %lu bytes, fewer than its header's %lu",
                  function, QC_MODEL_IDENTIFIER, (unsigned long)size,
                  (unsigned long)sizeof header);
        return 0;
    }
    memcpy(&header, bytes, sizeof header);
    if (memcmp(header.magic, QC_STATE_MAGIC, sizeof header.magic) != 0) {
        qc_refuse(inst, "%s: not an FMU state of %s (a quadcosim native FMU)", function,
                  QC_MODEL_IDENTIFIER);
        return 0;
    }
    if (header.format != QC_STATE_FORMAT || header.byte_order != QC_BYTE_ORDER) {
        qc_refuse(inst, "%s: an FMU state of another format or byte order (format %u)",
                  function, (unsigned)header.format);
        return 0;
    }
    header.token[sizeof header.token - 1] = '\0';
    if (strcmp(header.token, QC_INSTANTIATION_TOKEN) != 0) {
        qc_refuse(inst, "%s: the FMU state is of another FMU (token %s), not of %s (%s)",
                  function, header.token, QC_MODEL_IDENTIFIER, QC_INSTANTIATION_TOKEN);
        return 0;
    }
    if (header.data_size != inst->data_size || header.strings_size > size
        || header.total_size != sizeof header + header.data_size + header.strings_size
        || header.total_size != size) {
        qc_refuse(inst, "%s: the FMU state is truncated or of another build (%lu bytes, its "
                  "header says %lu)", function, (unsigned long)size,
                  (unsigned long)header.total_size);
        return 0;
    }
    if (checksum(bytes, size) != header.checksum) {
        qc_refuse(inst, "%s: the FMU state is corrupt (checksum)", function);
        return 0;
    }
    offset = sizeof header + inst->data_size;
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++)
        if (qc_variables[vr].type == QC_STRING) {
            uint32_t length;
            if (size - offset < 4) goto corrupt;
            memcpy(&length, bytes + offset, 4);
            if (size - offset - 4 < length || memchr(bytes + offset + 4, 0, length)) goto corrupt;
            offset += 4 + length;
        }
    if (offset != size) goto corrupt;
    data = (qc_data *)malloc(inst->data_size);  /* aligned copy for the checks */
    if (!data) {
        qc_refuse(inst, "%s: out of memory", function);
        return 0;
    }
    memcpy(data, bytes + sizeof header, inst->data_size);
    {
        int sound = (data->machine_state == QC_INSTANTIATED
                     || data->machine_state == QC_INITIALIZATION_MODE
                     || data->machine_state == QC_STEP_MODE
                     || data->machine_state == QC_TERMINATED
                     || data->machine_state == QC_FAILED)
                    && (data->initialised == 0 || data->initialised == 1)
                    && (data->has_dividing_step == 0 || data->has_dividing_step == 1)
                    && memchr(data->failure, 0, sizeof data->failure) != NULL;
        for (unsigned vr = 0; sound && vr < QC_NUMBER_OF_VARIABLES; vr++)
            if (qc_variables[vr].type == QC_BOOLEAN)
                sound = data->integer[vr] == 0 || data->integer[vr] == 1;
        free(data);
        if (!sound) goto corrupt;
    }
    return 1;
corrupt:
    qc_refuse(inst, "%s: the FMU state is corrupt", function);
    return 0;
}

/* The total size of a state that starts with our header, 0 for anything else. */
static size_t state_size(const void *state) {
    qc_state_header header;
    if (!state) return 0;
    memcpy(&header, state, sizeof header);
    if (memcmp(header.magic, QC_STATE_MAGIC, sizeof header.magic) != 0) return 0;
    if (header.total_size < sizeof header || header.total_size > ((size_t)1 << 30)) return 0;
    return (size_t)header.total_size;
}

static int check_held_state(qc_instance *inst, const char *function, const void *state) {
    size_t size = state_size(state);
    if (!state) {
        qc_refuse(inst, "%s: the FMU state must not be NULL", function);
        return 0;
    }
    if (!size) {
        qc_refuse(inst, "%s: not an FMU state of %s (freed, or not made by fmi%cGetFMU%s)",
                  function, QC_MODEL_IDENTIFIER, inst->fmi[3], inst->fmi[3] == '2' ? "state"
                  : "State");
        return 0;
    }
    return check_state(inst, function, (const unsigned char *)state, size);
}

static void discard_state(void *state) {
    memset(state, 0, sizeof(qc_state_header));  /* a freed state is never taken again */
    free(state);
}

qc_status qc_get_fmu_state(qc_instance *inst, const char *function, void **state) {
    unsigned char *made;
    if (!state) {
        qc_refuse(inst, "%s: FMUstate must not be NULL", function);
        return QC_ERROR;
    }
    if (*state && !check_held_state(inst, function, *state)) return QC_ERROR;
    made = make_state(inst);
    if (!made) {
        qc_refuse(inst, "%s: out of memory", function);
        return QC_ERROR;
    }
    if (*state) discard_state(*state);
    *state = made;
    return QC_OK;
}

qc_status qc_set_fmu_state(qc_instance *inst, const char *function, const void *state) {
    const unsigned char *bytes = (const unsigned char *)state;
    char *strings[QC_NUMBER_OF_VARIABLES > 0 ? QC_NUMBER_OF_VARIABLES : 1];
    size_t offset;
    if (!check_held_state(inst, function, state)) return QC_ERROR;
    memset(strings, 0, sizeof strings);
    offset = sizeof(qc_state_header) + inst->data_size;
    for (unsigned vr = 0; vr < QC_NUMBER_OF_VARIABLES; vr++)
        if (qc_variables[vr].type == QC_STRING) {
            uint32_t length;
            memcpy(&length, bytes + offset, 4);
            strings[vr] = (char *)malloc((size_t)length + 1);
            if (!strings[vr]) {
                free_strings(strings);
                qc_refuse(inst, "%s: out of memory", function);
                return QC_ERROR;
            }
            memcpy(strings[vr], bytes + offset + 4, length);
            strings[vr][length] = '\0';
            offset += 4 + length;
        }
    memcpy(inst->data, bytes + sizeof(qc_state_header), inst->data_size);
    free_strings(inst->strings);
    memcpy(inst->strings, strings, sizeof inst->strings);
    qc_model_release(inst);
    if (inst->data->initialised) {
        int before = inst->failures;
        if (qc_model_restored(inst, inst->data->model) && inst->failures == before)
            qc_fail(inst, "%s: the model cannot be rebuilt from the restored parameters",
                    function);
        return qc_status_of(inst, before);
    }
    return QC_OK;
}

qc_status qc_free_fmu_state(qc_instance *inst, const char *function, void **state) {
    if (!state) {
        qc_refuse(inst, "%s: FMUstate must not be NULL", function);
        return QC_ERROR;
    }
    if (!*state) return QC_OK;
    if (!state_size(*state)) {
        qc_refuse(inst, "%s: not an FMU state of %s (freed already?)", function,
                  QC_MODEL_IDENTIFIER);
        return QC_ERROR;
    }
    discard_state(*state);
    *state = NULL;
    return QC_OK;
}

qc_status qc_serialized_size(qc_instance *inst, const char *function, const void *state,
                             size_t *size) {
    if (!size) {
        qc_refuse(inst, "%s: size must not be NULL", function);
        return QC_ERROR;
    }
    if (!check_held_state(inst, function, state)) return QC_ERROR;
    *size = state_size(state);
    return QC_OK;
}

qc_status qc_serialize(qc_instance *inst, const char *function, const void *state,
                       unsigned char buffer[], size_t size) {
    size_t needed;
    if (!check_held_state(inst, function, state)) return QC_ERROR;
    needed = state_size(state);
    if (!buffer || size < needed) {
        qc_refuse(inst, "%s: the buffer has %lu bytes, the FMU state needs %lu", function,
                  (unsigned long)(buffer ? size : 0), (unsigned long)needed);
        return QC_ERROR;
    }
    memcpy(buffer, state, needed);
    return QC_OK;
}

qc_status qc_deserialize(qc_instance *inst, const char *function, const unsigned char buffer[],
                         size_t size, void **state) {
    unsigned char *copy;
    if (!buffer || !state) {
        qc_refuse(inst, "%s: %s must not be NULL", function, !buffer ? "serializedState"
                  : "FMUstate");
        return QC_ERROR;
    }
    if (!check_state(inst, function, buffer, size)) return QC_ERROR;
    if (*state && !check_held_state(inst, function, *state)) return QC_ERROR;
    copy = (unsigned char *)malloc(size);
    if (!copy) {
        qc_refuse(inst, "%s: out of memory", function);
        return QC_ERROR;
    }
    memcpy(copy, buffer, size);
    if (*state) discard_state(*state);
    *state = copy;
    return QC_OK;
}
