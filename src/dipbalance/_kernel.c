/*
 * Semi-implicit Euler step loop for the double inverted pendulum (eqs. 1-3, 6).
 *
 * The dynamics are fully determined by five constants computed in
 * dipbalance/model.py (BodyParams.kernel_constants):
 *   theta1, theta2, theta3  mass matrix M11 = t1 + 2 t2 cos q2, M12 = t3 + t2 cos q2, M22 = t3
 *   a1, a2                  gravity G = -[a1 sin q1 + a2 sin(q1+q2), a2 sin(q1+q2)]
 * and the Coriolis term C(q, dq) dq = t2 sin q2 [-2 dq1 dq2 - dq2^2, dq1^2] (App. 2).
 * dipbalance/simulate.py holds the same loop in Python (the reference the tests
 * compare this kernel with, and the fallback where no compiler was available).
 *
 * step(consts[5], K[2*4], w[n*2], dt, bound, x_out[n*4], ddq_out[n*2], tau_out[n*2]) -> int
 * returns -1 on success, else the index k of the first sample whose state is
 * non-finite or has |q_i| > bound.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

static PyObject *step(PyObject *self, PyObject *args) {
    Py_buffer bc, bk, bw, bx, bd, bt;
    double dt, bound;
    if (!PyArg_ParseTuple(args, "y*y*y*ddw*w*w*", &bc, &bk, &bw, &dt, &bound, &bx, &bd, &bt))
        return NULL;
    Py_ssize_t n = bw.len / (2 * (Py_ssize_t)sizeof(double));
    long fail = -1;
    if (bc.len < 5 * (Py_ssize_t)sizeof(double) || bk.len < 8 * (Py_ssize_t)sizeof(double) ||
        bx.len < 4 * n * (Py_ssize_t)sizeof(double) || bd.len < 2 * n * (Py_ssize_t)sizeof(double) ||
        bt.len < 2 * n * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "buffer sizes do not match the number of samples");
        goto done_err;
    }
    {
        const double *c = (const double *)bc.buf, *K = (const double *)bk.buf, *w = (const double *)bw.buf;
        double *xo = (double *)bx.buf, *dd = (double *)bd.buf, *to = (double *)bt.buf;
        const double t1 = c[0], t2 = c[1], t3 = c[2], a1 = c[3], a2 = c[4];
        double q1 = 0.0, q2 = 0.0, v1 = 0.0, v2 = 0.0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t k = 0; k < n; k++) {
            if (!(isfinite(q1) && isfinite(q2) && isfinite(v1) && isfinite(v2)) || fabs(q1) > bound ||
                fabs(q2) > bound) {
                fail = (long)k;
                break;
            }
            xo[4 * k] = q1; xo[4 * k + 1] = q2; xo[4 * k + 2] = v1; xo[4 * k + 3] = v2;
            double u1 = -(K[0] * q1 + K[1] * q2 + K[2] * v1 + K[3] * v2);
            double u2 = -(K[4] * q1 + K[5] * q2 + K[6] * v1 + K[7] * v2);
            to[2 * k] = u1; to[2 * k + 1] = u2;
            double cq2 = cos(q2), sq2 = sin(q2), s1 = sin(q1), s12 = sin(q1 + q2);
            double m11 = t1 + 2.0 * t2 * cq2, m12 = t3 + t2 * cq2, m22 = t3;
            double h = t2 * sq2;
            double r1 = u1 + w[2 * k] - h * (-2.0 * v1 * v2 - v2 * v2) + (a1 * s1 + a2 * s12);
            double r2 = u2 + w[2 * k + 1] - h * (v1 * v1) + a2 * s12;
            double det = m11 * m22 - m12 * m12;
            double d1 = (m22 * r1 - m12 * r2) / det, d2 = (m11 * r2 - m12 * r1) / det;
            dd[2 * k] = d1; dd[2 * k + 1] = d2;
            v1 += dt * d1; v2 += dt * d2;
            q1 += dt * v1; q2 += dt * v2;
        }
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&bc); PyBuffer_Release(&bk); PyBuffer_Release(&bw);
    PyBuffer_Release(&bx); PyBuffer_Release(&bd); PyBuffer_Release(&bt);
    return PyLong_FromLong(fail);
done_err:
    PyBuffer_Release(&bc); PyBuffer_Release(&bk); PyBuffer_Release(&bw);
    PyBuffer_Release(&bx); PyBuffer_Release(&bd); PyBuffer_Release(&bt);
    return NULL;
}

static PyMethodDef methods[] = {
    {"step", step, METH_VARARGS, "Semi-implicit Euler loop of the double inverted pendulum."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_kernel", NULL, -1, methods};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&moddef); }
