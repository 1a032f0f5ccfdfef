/*
 * ESSPCController, native: the value references of config.h (fmus/variables.py) mapped to the
 * E-SSPC and trajectory kernels of models/native/ (esspc_kernel.c, trajectory_kernel.c), with
 * the way-point file read and parsed as the Python model reads it (fmus/esspc_fmu.py,
 * models/trajectories.py), the checks of ESSPCParameters.validate in their order and the
 * messages of the pythonfmu adapter. The constrained mode's QP is DAQP compiled from its
 * sources (csrc/ of the daqp package's source distribution) when the build bundled them
 * (QC_WITH_DAQP in config.h).
 *
 * The kernel allocates its horizon problems: they live in inst->model_heap, rebuilt from the
 * parameters at every setup and after an FMU state is restored; the FMU state's bytes hold
 * only the disturbance observer's memory, copied into the kernel around each sample.
 */
#include <errno.h>
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "libm_calls.h"
#include "trajectory_kernel.inc"  /* models/native/trajectory_kernel.c, as it is */
#include "esspc_kernel.inc"       /* models/native/esspc_kernel.c, as it is */

/* The kernel reads the 12 measured states and writes the 10 outputs in place. */
#if VR_dpsi != VR_x + 11 || VR_uy != VR_U1 + 9
#error "the E-SSPC's inputs or outputs are not contiguous"
#endif

/* The FMU-state part: DisturbanceObserver's memory (qc_esspc's estimate and last sample). */
typedef struct {
    double estimate[3], last_t, last_v[3], last_U1, last_a[3];
    int has_last, held;
} esspc_memory;

const size_t qc_model_size = sizeof(esspc_memory);

/* What the kernel allocates, and the way-points it points to. */
typedef struct {
    qc_esspc c;
    int initialised;
    double *times, *positions, *yaw, *second_derivatives, *work;
} esspc_heap;

static void to_kernel(const esspc_memory *m, qc_esspc *c) {
    memcpy(c->estimate, m->estimate, sizeof c->estimate);
    c->last_t = m->last_t;
    memcpy(c->last_v, m->last_v, sizeof c->last_v);
    c->last_U1 = m->last_U1;
    memcpy(c->last_a, m->last_a, sizeof c->last_a);
    c->has_last = m->has_last;
    c->held = m->held;
}

static void from_kernel(const qc_esspc *c, esspc_memory *m) {
    memcpy(m->estimate, c->estimate, sizeof m->estimate);
    m->last_t = c->last_t;
    memcpy(m->last_v, c->last_v, sizeof m->last_v);
    m->last_U1 = c->last_U1;
    memcpy(m->last_a, c->last_a, sizeof m->last_a);
    m->has_last = c->has_last != 0;
    m->held = c->held != 0;
}

void qc_model_release(qc_instance *inst) {
    esspc_heap *heap = (esspc_heap *)inst->model_heap;
    if (!heap) return;
    if (heap->initialised) qc_esspc_free(&heap->c);
    free(heap->times);
    free(heap->positions);
    free(heap->yaw);
    free(heap->second_derivatives);
    free(heap->work);
    free(heap);
    inst->model_heap = NULL;
}

/* ------------------------------------------------------------------ the way-point file */

/* Python's str.strip(): the ASCII whitespace, and \x1c-\x1f. */
static int is_space(char ch) {
    return ch == ' ' || (ch >= '\t' && ch <= '\r') || (ch >= '\x1c' && ch <= '\x1f');
}

static char *strip(char *text) {
    char *end = text + strlen(text);
    while (*text && is_space(*text)) text++;
    while (end > text && is_space(end[-1])) *--end = '\0';
    return text;
}

static int same_letters(const char *text, const char *lower) {
    for (; *text && *lower; text++, lower++)
        if ((*text >= 'A' && *text <= 'Z' ? *text + 32 : *text) != *lower) return 0;
    return *text == *lower;
}

/* Python's float(text) for a stripped field: [sign] (digits [. digits] | . digits)
 * [e [sign] digits] with single underscores between digits, or inf, infinity, nan in any
 * case. 1 and *value, or 0. */
static int python_float(const char *text, double *value) {
    char clean[512], *point;
    const char *p = text;
    size_t j = 0;
    int digits = 0, negative = *p == '-';
    if (*p == '+' || *p == '-') clean[j++] = *p++;
    if (same_letters(p, "inf") || same_letters(p, "infinity")) {
        *value = negative ? -HUGE_VAL : HUGE_VAL;
        return 1;
    }
    if (same_letters(p, "nan")) {
        *value = NAN;
        return 1;
    }
#define DIGITS(counter)                                                       \
    while (*p >= '0' && *p <= '9') {                                          \
        if (j + 2 >= sizeof clean) return 0;                                  \
        clean[j++] = *p++;                                                    \
        counter++;                                                            \
        if (*p == '_' && p[1] >= '0' && p[1] <= '9') p++;                     \
    }
    DIGITS(digits)
    if (*p == '.') {
        clean[j++] = '.';
        p++;
        DIGITS(digits)
    }
    if (!digits) return 0;
    if (*p == 'e' || *p == 'E') {
        int exponent = 0;
        clean[j++] = 'e';
        p++;
        if (*p == '+' || *p == '-') clean[j++] = *p++;
        DIGITS(exponent)
        if (!exponent) return 0;
    }
#undef DIGITS
    if (*p) return 0;
    clean[j] = '\0';
    /* strtod reads the C locale's decimal point: the host's may be another */
    point = strchr(clean, '.');
    if (point) *point = localeconv()->decimal_point[0];
    *value = strtod(clean, NULL);
    return 1;
}

/* line.split(",") with each field stripped: the number of fields; the first `room` of them
 * in fields[] (copy is cut in place). */
static int split_fields(char *copy, char *fields[], int room) {
    int n = 0;
    for (char *field = copy;; n++) {
        char *comma = strchr(field, ',');
        if (comma) *comma = '\0';
        if (n < room) fields[n] = strip(field);
        if (!comma) return n + 1;
        field = comma + 1;
    }
}

static int fail_way_points(qc_instance *inst, char *text, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static int fail_way_points(qc_instance *inst, char *text, const char *format, ...) {
    char message[QC_FAILURE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    free(text);
    qc_fail(inst, "%s", message);
    return -1;
}

/* Read and parse the way-point file as Waypoints.from_csv_text and Waypoints check it; fill
 * heap's arrays and the trajectory. 0, or -1 after qc_fail. */
static int way_points(qc_instance *inst, esspc_heap *heap, const char *source) {
    FILE *file;
    char *text, *line, *next;
    size_t size = 0, capacity = 4096, rows = 0, room = 16;
    int number = 0, columns = 0;
    double *data;
    if (!source[0]) {
        qc_fail(inst, "parameter 'waypoints_file' must name a CSV file when trajectory = "
                "waypoints");
        return -1;
    }
    file = fopen(source, "rb");
    if (!file) {
        qc_fail(inst, "parameter 'waypoints_file': cannot read %s: %s", source, strerror(errno));
        return -1;
    }
    text = (char *)malloc(capacity);
    while (text) {
        size_t got = fread(text + size, 1, capacity - size - 1, file);
        size += got;
        if (size + 1 < capacity) break;
        capacity *= 2;
        {
            char *bigger = (char *)realloc(text, capacity);
            if (!bigger) free(text);
            text = bigger;
        }
    }
    if (!text || ferror(file)) {
        int error = errno;
        fclose(file);
        free(text);
        qc_fail(inst, "parameter 'waypoints_file': cannot read %s: %s", source,
                text ? strerror(error) : "out of memory");
        return -1;
    }
    fclose(file);
    text[size] = '\0';
    data = (double *)malloc(sizeof(double) * 5 * room);
    if (!data) return fail_way_points(inst, text, "out of memory");
    /* lines as Python's splitlines: \n, \r\n and \r end a line */
    for (line = text; line && *line; line = next) {
        char *end = line + strcspn(line, "\r\n"), *stripped, *copy, *fields[6];
        double row[5];
        int n;
        next = *end ? end + 1 + (end[0] == '\r' && end[1] == '\n') : NULL;
        *end = '\0';
        number++;
        stripped = strip(line);
        if (!*stripped || *stripped == '#') continue;
        copy = (char *)malloc(strlen(stripped) + 1);
        if (!copy) {
            free(data);
            return fail_way_points(inst, text, "out of memory");
        }
        strcpy(copy, stripped);
        n = split_fields(copy, fields, 6);
        if (!columns) { /* the header: t,x,y,z or t,x,y,z,yaw, in any case */
            const char *want[5] = {"t", "x", "y", "z", "yaw"};
            int ok = n == 4 || n == 5;
            for (int i = 0; ok && i < n; i++) ok = same_letters(fields[i], want[i]);
            free(copy);
            if (!ok) {
                free(data);
                return fail_way_points(inst, text, "%s:%d: expected the header 't,x,y,z' or "
                                       "'t,x,y,z,yaw', got '%s'", source, number, stripped);
            }
            columns = n;
            continue;
        }
        if (n != columns) {
            free(copy);
            free(data);
            return fail_way_points(inst, text, "%s:%d: expected %d numbers, got %d", source,
                                   number, columns, n);
        }
        for (int i = 0; i < n; i++)
            if (!python_float(fields[i], &row[i])) {
                free(copy);
                free(data);
                return fail_way_points(inst, text, "%s:%d: not a number in '%s'", source,
                                       number, stripped);
            }
        free(copy);
        if (rows == room) {
            double *bigger = (double *)realloc(data, sizeof(double) * 5 * room * 2);
            if (!bigger) {
                free(data);
                return fail_way_points(inst, text, "out of memory");
            }
            data = bigger;
            room *= 2;
        }
        memcpy(data + 5 * rows, row, sizeof(double) * (size_t)columns);
        if (columns == 4) data[5 * rows + 4] = 0.0;
        rows++;
    }
    if (!columns || rows < 2) {
        free(data);
        return fail_way_points(inst, text, "%s: need a header and at least 2 way-points", source);
    }
    /* Waypoints.__init__ */
    for (size_t r = 0; r < rows; r++)
        for (int c = 0; c < 4; c++)
            if (!qc_is_finite(data[5 * r + c])) {
                free(data);
                return fail_way_points(inst, text, "%s: way-point times and positions must be "
                                       "finite", source);
            }
    for (size_t r = 1; r < rows; r++)
        if (!(data[5 * r] - data[5 * (r - 1)] > 0)) {
            char message[256];
            snprintf(message, sizeof message, "%s: way-point times must increase strictly "
                     "(row %lu: t = %s after %s)", source, (unsigned long)(r + 1),
                     qc_repr(inst, data[5 * r]), qc_repr(inst, data[5 * (r - 1)]));
            free(data);
            return fail_way_points(inst, text, "%s", message);
        }
    free(text);
    heap->times = (double *)malloc(sizeof(double) * rows);
    heap->positions = (double *)malloc(sizeof(double) * 3 * rows);
    heap->yaw = (double *)malloc(sizeof(double) * rows);
    heap->second_derivatives = (double *)malloc(sizeof(double) * 3 * rows);
    heap->work = (double *)malloc(sizeof(double) * 3 * rows);
    if (!heap->times || !heap->positions || !heap->yaw || !heap->second_derivatives
        || !heap->work) {
        free(data);
        qc_fail(inst, "out of memory");
        return -1;
    }
    for (size_t r = 0; r < rows; r++) {
        heap->times[r] = data[5 * r];
        memcpy(heap->positions + 3 * r, data + 5 * r + 1, 3 * sizeof(double));
        heap->yaw[r] = data[5 * r + 4];
    }
    free(data);
    qc_spline_second_derivatives((int)rows, heap->times, heap->positions, heap->work,
                                 heap->second_derivatives);
    heap->c.trajectory.kind = QC_TRAJ_WAYPOINTS;
    heap->c.trajectory.n = (int)rows;
    heap->c.trajectory.times = heap->times;
    heap->c.trajectory.positions = heap->positions;
    heap->c.trajectory.yaw_values = heap->yaw;
    heap->c.trajectory.second_derivatives = heap->second_derivatives;
    return 0;
}

/* ---------------------------------------------------------------------- parameters */

static int check(qc_instance *inst, int ok, const char *name, const char *expected,
                 const char *value) {
    if (!ok) qc_fail(inst, "parameter '%s' must be %s, got %s", name, expected, value);
    return ok;
}

#define R(v) qc_repr(inst, (v))
#define POSITIVE(name, value) \
    check(inst, qc_is_finite(value) && (value) > 0.0, name, "a finite number > 0", R(value))

/* ESSPCParameters.validate, in its order. */
static int parameters_valid(qc_instance *inst) {
    const double *v = QC_REAL_VALUES(inst);
    const int *iv = QC_INTEGER_VALUES(inst);
    const char *horizons[4] = {"N2_z", "Nu_z", "N2_xy", "Nu_xy"};
    const int horizon_vr[4] = {VR_N2_z, VR_Nu_z, VR_N2_xy, VR_Nu_xy};
    char text[160];
    if (!POSITIVE("sample_time", v[VR_sample_time])) return 0;
    for (int i = 0; i < 4; i++) {
        snprintf(text, sizeof text, "%d", iv[horizon_vr[i]]);
        if (!check(inst, iv[horizon_vr[i]] >= 1 && iv[horizon_vr[i]] <= 200, horizons[i],
                   "an integer in [1, 200]", text))
            return 0;
    }
    snprintf(text, sizeof text, "<= N2_z = %d", iv[VR_N2_z]);
    {
        char value[16];
        snprintf(value, sizeof value, "%d", iv[VR_Nu_z]);
        if (!check(inst, iv[VR_Nu_z] <= iv[VR_N2_z], "Nu_z", text, value)) return 0;
        snprintf(text, sizeof text, "<= N2_xy = %d", iv[VR_N2_xy]);
        snprintf(value, sizeof value, "%d", iv[VR_Nu_xy]);
        if (!check(inst, iv[VR_Nu_xy] <= iv[VR_N2_xy], "Nu_xy", text, value)) return 0;
    }
    {
        struct { const char *name, *expected; int first, size; } weights[3] = {
            {"Qz", "2 finite weights >= 0", VR_Qz_1, 2},
            {"Qxy", "4 finite weights >= 0", VR_Qxy_1, 4},
            {"Rxy", "2 finite weights >= 0", VR_Rxy_1, 2}};
        for (int w = 0; w < 3; w++) {
            int ok = 1;
            size_t used = 0;
            text[used++] = '(';
            for (int i = 0; i < weights[w].size; i++) {
                double value = v[weights[w].first + i];
                ok = ok && qc_is_finite(value) && value >= 0;
                used += (size_t)snprintf(text + used, sizeof text - used, "%s%s",
                                         i ? ", " : "", R(value));
            }
            snprintf(text + used, sizeof text - used, ")");
            if (!check(inst, ok, weights[w].name, weights[w].expected, text)) return 0;
        }
    }
    if (!POSITIVE("Rz", v[VR_Rz]) || !POSITIVE("Rxy[0]", v[VR_Rxy_1])
        || !POSITIVE("Rxy[1]", v[VR_Rxy_2]) || !POSITIVE("m", v[VR_m])
        || !POSITIVE("g", v[VR_g]))
        return 0;
    if (!check(inst, 0.0 < v[VR_max_tilt] && v[VR_max_tilt] < 3.141592653589793 / 2,
               "max_tilt", "in (0, \xcf\x80/2) rad", R(v[VR_max_tilt])))
        return 0;
    if (!check(inst, qc_is_finite(v[VR_U1_min]) && v[VR_U1_min] >= 0.0, "U1_min",
               "a finite number >= 0", R(v[VR_U1_min])))
        return 0;
    snprintf(text, sizeof text, "a finite number > U1_min = %s", R(v[VR_U1_min]));
    if (!check(inst, qc_is_finite(v[VR_U1_max]) && v[VR_U1_max] > v[VR_U1_min], "U1_max", text,
               R(v[VR_U1_max])))
        return 0;
    if (!check(inst, qc_is_finite(v[VR_feedforward_lead]) && v[VR_feedforward_lead] >= 0.0,
               "feedforward_lead", "a finite number >= 0", R(v[VR_feedforward_lead])))
        return 0;
    return POSITIVE("observer_time_constant", v[VR_observer_time_constant]);
}

/* The trajectory of TrajectorySpec.build (the way-points read from their file first, as
 * fmus/esspc_fmu.py does). 0, or -1 after qc_fail. */
static int trajectory(qc_instance *inst, esspc_heap *heap) {
    const double *v = QC_REAL_VALUES(inst);
    const char *kind = inst->strings[VR_trajectory], *source = inst->strings[VR_waypoints_file];
    qc_trajectory *tr = &heap->c.trajectory;
    const char *names[7] = {"center_x", "center_y", "z0", "radius", "omega", "climb_rate",
                            "yaw"};
    const int vrs[7] = {VR_traj_center_x, VR_traj_center_y, VR_traj_z0, VR_traj_radius,
                        VR_traj_omega, VR_traj_climb_rate, VR_traj_yaw};
    if (strcmp(kind, "waypoints") == 0 && !source[0]) {
        qc_fail(inst, "parameter 'waypoints_file' must name a CSV file when trajectory = "
                "waypoints");
        return -1;
    }
    for (int i = 0; i < 7; i++)
        if (!qc_is_finite(v[vrs[i]])) {
            qc_fail(inst, "parameter 'traj_%s' must be finite, got %s", names[i], R(v[vrs[i]]));
            return -1;
        }
    memset(tr, 0, sizeof *tr);
    tr->radius = v[VR_traj_radius];
    tr->omega = v[VR_traj_omega];
    tr->z0 = v[VR_traj_z0];
    tr->yaw = v[VR_traj_yaw];
    tr->center_x = v[VR_traj_center_x];
    tr->center_y = v[VR_traj_center_y];
    if (strcmp(kind, "helix") == 0) {
        tr->kind = QC_TRAJ_HELIX;
        tr->climb_rate = v[VR_traj_climb_rate];
    } else if (strcmp(kind, "circle") == 0) {
        tr->kind = QC_TRAJ_HELIX;  /* a helix that does not climb */
        tr->climb_rate = 0.0;
    } else if (strcmp(kind, "hover") == 0) {
        tr->kind = QC_TRAJ_HOVER;
    } else if (strcmp(kind, "figure_eight") == 0) {
        tr->kind = QC_TRAJ_FIGURE_EIGHT;
    } else if (strcmp(kind, "waypoints") == 0) {
        return way_points(inst, heap, source);
    } else {
        qc_fail(inst, "parameter 'trajectory' must be one of helix, circle, hover, "
                "figure_eight, waypoints, got '%s'", kind);
        return -1;
    }
    return 0;
}

/* The kernel's E-SSPC from the parameters into inst->model_heap (released before). */
static int build(qc_instance *inst) {
    const double *v = QC_REAL_VALUES(inst);
    const int *iv = QC_INTEGER_VALUES(inst);
    esspc_heap *heap = (esspc_heap *)calloc(1, sizeof(esspc_heap));
    qc_esspc *c;
    if (!heap) {
        qc_fail(inst, "out of memory");
        return -1;
    }
    inst->model_heap = heap;
    if (trajectory(inst, heap) || !parameters_valid(inst)) return -1;
    c = &heap->c;
    c->T = v[VR_sample_time];
    c->m = v[VR_m];
    c->g = v[VR_g];
    c->max_tilt = v[VR_max_tilt];
    c->U1_min = v[VR_U1_min];
    c->U1_max = v[VR_U1_max];
    c->lead = v[VR_feedforward_lead];
    c->tau = v[VR_observer_time_constant];
    c->Qz[0] = v[VR_Qz_1];
    c->Qz[1] = v[VR_Qz_2];
    c->Rz = v[VR_Rz];
    for (int i = 0; i < 4; i++) c->Qxy[i] = v[VR_Qxy_1 + i];
    c->Rxy[0] = v[VR_Rxy_1];
    c->Rxy[1] = v[VR_Rxy_2];
    c->N2_z = iv[VR_N2_z];
    c->Nu_z = iv[VR_Nu_z];
    c->N2_xy = iv[VR_N2_xy];
    c->Nu_xy = iv[VR_Nu_xy];
    c->constrained = iv[VR_constrained] != 0;
    c->observer = iv[VR_disturbance_observer] != 0;
    c->qp = NULL;  /* DAQP when the build bundled it (qc_esspc_init) */
    if (c->constrained && !qc_esspc_has_daqp()) {
        qc_fail(inst, "parameter 'constrained' needs DAQP, which this build of the FMU does not "
                "carry (its sources were not available when it was built)");
        return -1;
    }
    if (qc_esspc_init(c)) {
        qc_fail(inst, "MemoryError: the E-SSPC kernel could not allocate its horizon problems");
        return -1;
    }
    heap->initialised = 1;
    return 0;
}

int qc_model_setup(qc_instance *inst, void *model) {
    double *v = QC_REAL_VALUES(inst);
    const int *iv = QC_INTEGER_VALUES(inst);
    memset(model, 0, sizeof(esspc_memory));  /* a new model: the observer has no memory */
    if (build(inst)) return -1;
    /* calculated parameters (fmus/esspc_fmu.py) */
    v[VR_prediction_time_z] = (double)iv[VR_N2_z] * v[VR_sample_time];
    v[VR_prediction_time_xy] = (double)iv[VR_N2_xy] * v[VR_sample_time];
    return 0;
}

int qc_model_restored(qc_instance *inst, void *model) {
    (void)model;  /* the bytes hold the observer's memory: the rest is rebuilt */
    return build(inst);
}

int qc_model_step(qc_instance *inst, void *model, double t, double h) {
    (void)inst; (void)model; (void)t; (void)h;  /* sampled-data: the layers call the sample */
    return 0;
}

int qc_model_sample(qc_instance *inst, void *model, double t) {
    esspc_heap *heap = (esspc_heap *)inst->model_heap;
    double *v = QC_REAL_VALUES(inst);
    int status;
    if (!heap || !heap->initialised) {
        qc_fail(inst, "the E-SSPC has not been built");
        return -1;
    }
    to_kernel((const esspc_memory *)model, &heap->c);
    status = qc_esspc_compute_io(&heap->c, t, &v[VR_x], &v[VR_U1]);
    from_kernel(&heap->c, (esspc_memory *)model);  /* the observer advanced either way */
    switch (status) {
    case 0: return 0;
    case 1: qc_fail(inst, "the E-SSPC produced a non-finite command"); break;
    case QC_ESSPC_NOT_POSITIVE_DEFINITE:
        qc_fail(inst, "LinAlgError: matrix is not positive definite");
        break;
    case QC_ESSPC_QP_FAILED:
        qc_fail(inst, "FloatingPointError: the constrained E-SSPC QP failed (DAQP exit flag %d)",
                heap->c.qp_status);
        break;
    case QC_ESSPC_DOMAIN: qc_fail(inst, "ValueError: math domain error"); break;
    case QC_ESSPC_BAD_TIME:
        qc_fail(inst, "IndexError: the way-point spline has no segment at t = nan");
        break;
    case QC_ESSPC_NOT_HELD:
        qc_fail(inst, "TypeError: the disturbance observer's last sample holds no thrust (that "
                "sample failed)");
        break;
    default: qc_fail(inst, "RuntimeError: qc_esspc_compute returned %d", status);
    }
    return -1;
}

int qc_model_tunable_changed(qc_instance *inst, void *model, unsigned vr) {
    (void)inst; (void)model; (void)vr;  /* no tunable parameters */
    return 0;
}
