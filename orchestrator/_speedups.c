/*
 * quadcosim.orchestrator._speedups: the byte-level part of writing results.csv.
 *
 * csv_from_json(b) turns orjson's text of a 2-D float64 array, b"[[a,b],[c,d]]", into CSV
 * lines, b"a,b\nc,d\n", each number spelled as Python's repr spells it. orjson already
 * writes every float with the shortest digits that round-trip, as repr does; the two
 * spell those digits differently in only two cases, rewritten here in one pass:
 *
 *   - a one-digit negative exponent: orjson 1.5e-7, repr 1.5e-07;
 *   - exponent -5: orjson writes 0.000015 (positional), repr 1.5e-05.
 *
 * (Checked on 1.6 million floats of every magnitude by tests/orchestrator/test_tables.py.)
 *
 * Stepper: FixedStepAlgorithm.do_step for instances that are FMUs, without the Python
 * interpreter between the FMI calls. prepare(ports, bus) takes, per instance, its FMI version
 * (2 or 3) and the addresses of its fmi2SetReal, fmi2DoStep and fmi2GetReal, or of its
 * fmi3SetFloat64, fmi3DoStep and fmi3GetFloat64 (FMPy has loaded them), its component, step
 * ratio and step size, whether it publishes at once, and its buffers; do_step(stepper, k, t)
 * then does for every instance due at t_k exactly what the Python loop does: gather its
 * inputs from the bus, set, step, get, publish (orchestrator/algorithm.py documents it).
 * A failing FMI call stops the step and is reported back (port, status, function) for the
 * Python side to raise the same error it would have raised; so is an FMI 3.0 step that asks
 * to terminate the simulation or returns early (orchestrator/slave.py, Fmi3Slave).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <string.h>

static int is_digit(char c) { return c >= '0' && c <= '9'; }

static PyObject *csv_from_json(PyObject *self, PyObject *arg) {
    (void)self;
    char *in;
    Py_ssize_t n;
    if (PyBytes_AsStringAndSize(arg, &in, &n) < 0) return NULL;
    if (n < 4 || in[0] != '[' || in[1] != '[' || in[n - 1] != ']' || in[n - 2] != ']') {
        PyErr_SetString(PyExc_ValueError, "expected orjson's text of a 2-D array");
        return NULL;
    }
    /* each one-digit exponent grows by one byte; a token has at least 4 ("1e-7") */
    PyObject *result = PyBytes_FromStringAndSize(NULL, n + n / 4 + 16);
    if (result == NULL) return NULL;
    char *out = PyBytes_AS_STRING(result), *o = out;
    Py_ssize_t i = 2, end = n - 2;  /* inside the outer "[[" ... "]]" */
    while (i < end) {
        /* one number token: up to ',' or ']' */
        Py_ssize_t start = i;
        while (i < end && in[i] != ',' && in[i] != ']') i++;
        const char *t = in + start;
        Py_ssize_t len = i - start;
        Py_ssize_t sign = (len > 0 && t[0] == '-') ? 1 : 0;
        if (len - sign >= 7 && memcmp(t + sign, "0.0000", 6) == 0 && t[sign + 6] >= '1' &&
            t[sign + 6] <= '9') {
            /* 0.0000DRRR -> D.RRRe-05 (D.e-05 without R) */
            if (sign) *o++ = '-';
            *o++ = t[sign + 6];
            Py_ssize_t rest = len - sign - 7;
            if (rest > 0) {
                *o++ = '.';
                memcpy(o, t + sign + 7, (size_t)rest);
                o += rest;
            }
            memcpy(o, "e-05", 4);
            o += 4;
        } else if (len >= 4 && t[len - 3] == 'e' && t[len - 2] == '-' && is_digit(t[len - 1])) {
            /* ...e-D -> ...e-0D */
            memcpy(o, t, (size_t)(len - 1));
            o += len - 1;
            *o++ = '0';
            *o++ = t[len - 1];
        } else {
            memcpy(o, t, (size_t)len);
            o += len;
        }
        if (i >= end) break;
        if (in[i] == ',') {
            *o++ = ',';
            i += 1;
        } else {  /* "],[" between rows */
            *o++ = '\n';
            i += 3;
        }
    }
    *o++ = '\n';
    if (_PyBytes_Resize(&result, o - out) < 0) return NULL;
    return result;
}

/* --------------------------------------------------------------------------- stepper */

#include <time.h>

/* FMI 2.0: fmi2SetReal, fmi2DoStep, fmi2GetReal (fmi2Boolean is an int) */
typedef int (*SetRealFn)(void *, const unsigned int *, size_t, const double *);
typedef int (*DoStepFn)(void *, double, double, int);
typedef int (*GetRealFn)(void *, const unsigned int *, size_t, double *);
/* FMI 3.0: fmi3SetFloat64, fmi3DoStep, fmi3GetFloat64 (nValues after the values; fmi3Boolean
 * is a C bool; fmi3DoStep's out-arguments eventHandlingNeeded, terminateSimulation,
 * earlyReturn, lastSuccessfulTime) */
typedef int (*SetFloat64Fn)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*DoStep3Fn)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*GetFloat64Fn)(void *, const unsigned int *, size_t, double *, size_t);

typedef struct {
    int fmi;  /* 2 or 3 */
    SetRealFn set_real;
    DoStepFn do_step;
    GetRealFn get_real;
    SetFloat64Fn set_float64;
    DoStep3Fn do_step3;
    GetFloat64Fn get_float64;
    void *component;
    long ratio;
    double step;
    int publish_now;
    int sampled_data; /* publishes at once (publish_now) or at the end (deferred) */
    Py_ssize_t n_in, n_out, out_offset;
    Py_buffer in_vr, in_src, in_buf, out_vr, out_buf;
    double fmu_time;
    long calls;
} Port;

typedef struct {
    Py_ssize_t n;
    Port *ports;
    Py_buffer bus;
    Py_ssize_t n_deferred;  /* Jacobi: sampled-data ports that publish at the end */
    Py_ssize_t *deferred;
} Stepper;

static void stepper_free(PyObject *capsule) {
    Stepper *s = (Stepper *)PyCapsule_GetPointer(capsule, "quadcosim.stepper");
    if (s == NULL) return;
    for (Py_ssize_t i = 0; i < s->n; i++) {
        Port *p = &s->ports[i];
        Py_buffer *buffers[] = {&p->in_vr, &p->in_src, &p->in_buf, &p->out_vr, &p->out_buf};
        for (int b = 0; b < 5; b++)
            if (buffers[b]->obj) PyBuffer_Release(buffers[b]);
    }
    if (s->bus.obj) PyBuffer_Release(&s->bus);
    PyMem_Free(s->ports);
    PyMem_Free(s->deferred);
    PyMem_Free(s);
}

static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE | PyBUF_FORMAT) < 0)
        return -1;
    if (view->itemsize != itemsize) {
        PyErr_Format(PyExc_TypeError, "buffer of %zd-byte items expected", itemsize);
        return -1;
    }
    return 0;
}

/* prepare(ports, bus): ports is a list of tuples
 * (fmi, set_real, do_step, get_real, component, ratio, step, publish_now, deferred,
 *  in_vr: uint32[], in_src: intp[], in_buf: float64[], out_vr: uint32[], out_buf: float64[],
 *  out_offset), fmi 2 or 3 choosing the signatures of the three functions */
static PyObject *prepare(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *list, *bus;
    if (!PyArg_ParseTuple(args, "O!O", &PyList_Type, &list, &bus)) return NULL;
    Stepper *s = PyMem_Calloc(1, sizeof(Stepper));
    if (s == NULL) return PyErr_NoMemory();
    PyObject *capsule = PyCapsule_New(s, "quadcosim.stepper", stepper_free);
    if (capsule == NULL) {
        PyMem_Free(s);
        return NULL;
    }
    s->n = PyList_GET_SIZE(list);
    s->ports = PyMem_Calloc((size_t)s->n + 1, sizeof(Port));
    s->deferred = PyMem_Calloc((size_t)s->n + 1, sizeof(Py_ssize_t));
    if (s->ports == NULL || s->deferred == NULL) {
        Py_DECREF(capsule);
        return PyErr_NoMemory();
    }
    if (get_buffer(bus, &s->bus, sizeof(double)) < 0) goto fail;
    for (Py_ssize_t i = 0; i < s->n; i++) {
        Port *p = &s->ports[i];
        unsigned long long set_real, do_step, get_real, component;
        int deferred;
        PyObject *in_vr, *in_src, *in_buf, *out_vr, *out_buf;
        if (!PyArg_ParseTuple(PyList_GET_ITEM(list, i), "iKKKKldppOOOOOn", &p->fmi, &set_real,
                              &do_step, &get_real, &component, &p->ratio, &p->step,
                              &p->publish_now, &deferred, &in_vr, &in_src, &in_buf, &out_vr,
                              &out_buf, &p->out_offset))
            goto fail;
        if (p->fmi != 2 && p->fmi != 3) {
            PyErr_SetString(PyExc_ValueError, "FMI version 2 or 3 expected");
            goto fail;
        }
        if (p->fmi == 2) {
            p->set_real = (SetRealFn)(uintptr_t)set_real;
            p->do_step = (DoStepFn)(uintptr_t)do_step;
            p->get_real = (GetRealFn)(uintptr_t)get_real;
        } else {
            p->set_float64 = (SetFloat64Fn)(uintptr_t)set_real;
            p->do_step3 = (DoStep3Fn)(uintptr_t)do_step;
            p->get_float64 = (GetFloat64Fn)(uintptr_t)get_real;
        }
        p->component = (void *)(uintptr_t)component;
        if (get_buffer(in_vr, &p->in_vr, sizeof(unsigned int)) < 0 ||
            get_buffer(in_src, &p->in_src, sizeof(Py_ssize_t)) < 0 ||
            get_buffer(in_buf, &p->in_buf, sizeof(double)) < 0 ||
            get_buffer(out_vr, &p->out_vr, sizeof(unsigned int)) < 0 ||
            get_buffer(out_buf, &p->out_buf, sizeof(double)) < 0)
            goto fail;
        p->n_in = p->in_buf.len / (Py_ssize_t)sizeof(double);
        p->n_out = p->out_buf.len / (Py_ssize_t)sizeof(double);
        if (p->ratio < 1 || p->out_offset < 0 ||
            p->out_offset + p->n_out > s->bus.len / (Py_ssize_t)sizeof(double)) {
            PyErr_SetString(PyExc_ValueError, "port outside the bus");
            goto fail;
        }
        const Py_ssize_t *src = p->in_src.buf;
        for (Py_ssize_t j = 0; j < p->n_in; j++)
            if (src[j] < 0 || src[j] >= s->bus.len / (Py_ssize_t)sizeof(double)) {
                PyErr_SetString(PyExc_ValueError, "input slot outside the bus");
                goto fail;
            }
        p->sampled_data = p->publish_now || deferred;
        if (deferred) s->deferred[s->n_deferred++] = i;
    }
    return capsule;
fail:
    Py_DECREF(capsule);
    return NULL;
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* A failure's code: function (1 to 5) + 8 * status (a status above 255 is reported as 255). */
#define FAILURE(function, status) ((function) + 8 * ((status) > 255 ? 255 : (status)))
#define PORT_FACTOR 2048

/* The FMI calls of one port at (t, h): 0, or the failure's FAILURE code. */
static int exchange2(Port *p, double t, double *in, double *out) {
    size_t n_in = (size_t)p->n_in, n_out = (size_t)p->n_out;
    int status;
    if (n_in && (status = p->set_real(p->component, p->in_vr.buf, n_in, in)) > 1)
        return FAILURE(1, status);
    if ((status = p->do_step(p->component, t, p->step, 1)) > 1) return FAILURE(2, status);
    if (n_out && (status = p->get_real(p->component, p->out_vr.buf, n_out, out)) > 1)
        return FAILURE(3, status);
    return 0;
}

static int exchange3(Port *p, double t, double *in, double *out) {
    size_t n_in = (size_t)p->n_in, n_out = (size_t)p->n_out;
    bool event = false, terminate = false, early = false;
    double last = t;
    int status;
    if (n_in && (status = p->set_float64(p->component, p->in_vr.buf, n_in, in, n_in)) > 1)
        return FAILURE(1, status);
    status = p->do_step3(p->component, t, p->step, true, &event, &terminate, &early, &last);
    if (status > 1) return FAILURE(2, status);
    if (terminate) return FAILURE(4, status);
    if (early) return FAILURE(5, status);
    if (n_out && (status = p->get_float64(p->component, p->out_vr.buf, n_out, out, n_out)) > 1)
        return FAILURE(3, status);
    return 0;
}

static long step_once(Stepper *s, long k, double t);

/* do_step(stepper, k, t) -> -1, or FAILURE(function, status) + PORT_FACTOR * port:
 * function 1 set, 2 step, 3 get (which returned a status above fmi2Warning / fmi3Warning),
 * 4 an FMI 3.0 step that asked to terminate the simulation, 5 one that returned early
 * (status: what that step returned) */
static PyObject *do_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "do_step(stepper, k, t)");
        return NULL;
    }
    Stepper *s = (Stepper *)PyCapsule_GetPointer(args[0], "quadcosim.stepper");
    if (s == NULL) return NULL;
    long k = PyLong_AsLong(args[1]);
    double t = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return NULL;
    return PyLong_FromLong(step_once(s, k, t));
}

/* The publish of the continuous instances' outputs that belong to t_k (algorithm.publish). */
static void publish_continuous(Stepper *s, long k) {
    double *bus = s->bus.buf;
    for (Py_ssize_t i = 0; i < s->n; i++) {
        Port *p = &s->ports[i];
        if (!p->sampled_data && k % p->ratio == 0)
            memcpy(bus + p->out_offset, p->out_buf.buf, (size_t)p->n_out * sizeof(double));
    }
}

/* One macro step k at t (do_step's work): -1, or do_step's failure code. */
static long step_once(Stepper *s, long k, double t) {
    double *bus = s->bus.buf;
    for (Py_ssize_t i = 0; i < s->n; i++) {
        Port *p = &s->ports[i];
        if (k % p->ratio) continue;
        const Py_ssize_t *src = p->in_src.buf;
        double *in = p->in_buf.buf, *out = p->out_buf.buf;
        for (Py_ssize_t j = 0; j < p->n_in; j++) in[j] = bus[src[j]];
        double start = now();
        int failure = p->fmi == 3 ? exchange3(p, t, in, out) : exchange2(p, t, in, out);
        p->fmu_time += now() - start;
        p->calls += 1;
        if (failure) return (long)failure + PORT_FACTOR * (long)i;
        if (p->publish_now) memcpy(bus + p->out_offset, out, (size_t)p->n_out * sizeof(double));
    }
    for (Py_ssize_t d = 0; d < s->n_deferred; d++) {
        Port *p = &s->ports[s->deferred[d]];
        if (k % p->ratio == 0)
            memcpy(bus + p->out_offset, p->out_buf.buf, (size_t)p->n_out * sizeof(double));
    }
    return -1;
}

/* run_steps(stepper, k, k_end, block, filled, record_index, every, start_time, base_step,
 *           check_finite) -> (k, filled, code)
 *
 * Macro steps k, k + 1, ... < k_end exactly as Execution.step does them without manipulators
 * (the caller knows none acts before k_end) and with the observers' per-step work done here:
 * step (do_step), record the row of a step with k % every == 0 into block[filled] (t_k, then
 * the bus slots of record_index), check the bus for NaN/inf, publish the continuous outputs
 * for t_k+1. Returns at k_end, after a step that filled the block (the caller flushes it), or
 * at a step k that failed (code: do_step's failure code; the step's row is not recorded) or
 * left a non-finite value on the bus (code NOT_FINITE; its row is recorded, nothing
 * published): k is then that step's index, else the next step's; code -1 otherwise.
 * t_k = start_time + k * base_step, as Scenario.time_at computes it. */
#define NOT_FINITE (-2)
static PyObject *run_steps(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "run_steps(stepper, k, k_end, block, filled, "
                                         "record_index, every, start_time, base_step, "
                                         "check_finite)");
        return NULL;
    }
    Stepper *s = (Stepper *)PyCapsule_GetPointer(args[0], "quadcosim.stepper");
    if (s == NULL) return NULL;
    long k = PyLong_AsLong(args[1]), k_end = PyLong_AsLong(args[2]);
    Py_ssize_t filled = PyLong_AsSsize_t(args[4]);
    long every = PyLong_AsLong(args[6]);
    double start_time = PyFloat_AsDouble(args[7]), base_step = PyFloat_AsDouble(args[8]);
    int check_finite = PyObject_IsTrue(args[9]);
    if (PyErr_Occurred() || check_finite < 0) return NULL;
    Py_buffer block, index;
    if (get_buffer(args[3], &block, sizeof(double)) < 0) return NULL;
    if (PyObject_GetBuffer(args[5], &index, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        PyBuffer_Release(&block);
        return NULL;
    }
    Py_ssize_t n_bus = s->bus.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t n_rec = index.len / (Py_ssize_t)sizeof(Py_ssize_t);
    Py_ssize_t width = n_rec + 1;
    Py_ssize_t rows = block.len / ((Py_ssize_t)sizeof(double) * width);
    const Py_ssize_t *rec = index.buf;
    int bad = index.itemsize != (Py_ssize_t)sizeof(Py_ssize_t) || every < 1 || filled < 0 ||
              filled >= rows || block.ndim != 2 || block.shape[1] != width;
    for (Py_ssize_t j = 0; !bad && j < n_rec; j++) bad = rec[j] < 0 || rec[j] >= n_bus;
    if (bad) {
        PyBuffer_Release(&block);
        PyBuffer_Release(&index);
        PyErr_SetString(PyExc_ValueError, "run_steps: block, row or record index out of range");
        return NULL;
    }
    double *bus = s->bus.buf, *rows_buf = block.buf;
    long code = -1;
    while (k < k_end) {
        double t = start_time + (double)k * base_step;
        code = step_once(s, k, t);
        if (code >= 0) break;
        if (k % every == 0) {
            double *row = rows_buf + filled * width;
            row[0] = t;
            for (Py_ssize_t j = 0; j < n_rec; j++) row[j + 1] = bus[rec[j]];
            filled += 1;
        }
        if (check_finite) {
            /* 0·x is 0 for every finite x, NaN for NaN and ±inf (NonFiniteGuard's test) */
            double sum = 0.0;
            for (Py_ssize_t j = 0; j < n_bus; j++) sum += 0.0 * bus[j];
            if (sum != 0.0 || sum != sum) {
                code = NOT_FINITE;
                break;
            }
        }
        publish_continuous(s, k + 1);
        k += 1;
        if (filled == rows) break;
    }
    PyBuffer_Release(&block);
    PyBuffer_Release(&index);
    return Py_BuildValue("(lnl)", k, filled, code);
}

/* stats(stepper) -> [(fmu_time_s, calls), ...] in port order */
static PyObject *stats(PyObject *self, PyObject *capsule) {
    (void)self;
    Stepper *s = (Stepper *)PyCapsule_GetPointer(capsule, "quadcosim.stepper");
    if (s == NULL) return NULL;
    PyObject *list = PyList_New(s->n);
    if (list == NULL) return NULL;
    for (Py_ssize_t i = 0; i < s->n; i++)
        PyList_SET_ITEM(list, i, Py_BuildValue("(dl)", s->ports[i].fmu_time, s->ports[i].calls));
    return list;
}

static PyMethodDef methods[] = {
    {"prepare", prepare, METH_VARARGS, "prepare(ports, bus) -> stepper (see the C source)."},
    {"do_step", (PyCFunction)(void (*)(void))do_step, METH_FASTCALL,
     "do_step(stepper, k, t) -> -1, or the failure (see the C source)."},
    {"run_steps", (PyCFunction)(void (*)(void))run_steps, METH_FASTCALL,
     "run_steps(stepper, k, k_end, block, filled, record_index, every, start_time, base_step,"
     " check_finite) -> (k, filled, code) (see the C source)."},
    {"stats", stats, METH_O, "stats(stepper) -> [(fmu_time_s, calls)] per port."},
    {"csv_from_json", csv_from_json, METH_O,
     "CSV lines (bytes) from orjson's text of a 2-D float64 array, floats spelled as repr."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_speedups",
    "Byte-level helpers of quadcosim.orchestrator (see the C source's header).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__speedups(void) { return PyModule_Create(&module); }
