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
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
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

static PyMethodDef methods[] = {
    {"csv_from_json", csv_from_json, METH_O,
     "CSV lines (bytes) from orjson's text of a 2-D float64 array, floats spelled as repr."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_speedups",
    "Byte-level helpers of quadcosim.orchestrator (see the C source's header).", -1, methods,
};

PyMODINIT_FUNC PyInit__speedups(void) { return PyModule_Create(&module); }
