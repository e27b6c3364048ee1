/* nhmf.native: the CPython buffer helpers every compiled nhmf module starts with.
   Concatenated by nhmf.native._module_source after the #defines of the module being built
   (NQ, NCH, NOUT, ... for the tick); not compiled on its own. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* a 1-D float64 C-contiguous buffer with at least lo and at most hi entries:
   1 on success; 0 (no exception) when o is anything else */
static int take1(PyObject *o, Py_buffer *b, Py_ssize_t lo, Py_ssize_t hi, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) { PyErr_Clear(); return 0; }
    Py_ssize_t n = b->len / 8;
    if (b->ndim != 1 || b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0
        || n < lo || n > hi) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

/* any C-contiguous float64 buffer (of any shape) with exactly n entries */
static int takeN(PyObject *o, Py_buffer *b, Py_ssize_t n, int writable)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, b, flags) < 0) { PyErr_Clear(); return 0; }
    if (b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0 || b->len / 8 != n) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

/* a 2-D float64 buffer of shape (rows, cols) with contiguous rows (any row stride) */
static int take2(PyObject *o, Py_buffer *b, Py_ssize_t rows, Py_ssize_t cols)
{
    if (PyObject_GetBuffer(o, b, PyBUF_RECORDS_RO) < 0) { PyErr_Clear(); return 0; }
    if (b->ndim != 2 || b->itemsize != 8 || b->format == NULL || strcmp(b->format, "d") != 0
        || b->shape[0] != rows || b->shape[1] != cols || (cols > 1 && b->strides[1] != 8)) {
        PyBuffer_Release(b);
        return 0;
    }
    return 1;
}

#define ROW(b, i) ((const double *)((const char *)(b).buf + (i) * (b).strides[0]))
