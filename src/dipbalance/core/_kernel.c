/*
 * dipbalance.core._kernel: the two loops of the study that Python cannot run fast, each behind one
 * Python function with no other implementation in the package:
 *
 *   step  -> dipbalance.core.simulate.step_loop   (the semi-implicit Euler loop of a trial)
 *   band_cov -> dipbalance.core.ip.band_covariances (zero-phase band-pass + covariances)
 *
 * Every physical constant comes from dipbalance/core/model.py; nothing here is specific to a body.
 * The tests check step against an Euler loop over model.forward_dynamics and band_cov against
 * scipy.signal.sosfiltfilt. Both release the GIL, so that jobs run in Snakemake's own process
 * (--force-use-threads) run side by side.
 *
 * step(consts[5], K[2*4], w[n*2], dt, bound, delay, sensory[n*4] or b"", x_out[n*4], ddq_out[n*2],
 *      tau_out[n*2]) -> int
 *   Semi-implicit Euler loop of eqs. (1)-(3), (6) from x0 = 0. The dynamics are fully determined by
 *   five constants (BodyParams.kernel_constants):
 *     theta1, theta2, theta3  mass matrix M11 = t1 + 2 t2 cos q2, M12 = t3 + t2 cos q2, M22 = t3
 *     a1, a2                  gravity G = -[a1 sin q1 + a2 sin(q1+q2), a2 sin(q1+q2)]
 *   and the Coriolis term C(q, dq) dq = t2 sin q2 [-2 dq1 dq2 - dq2^2, dq1^2] (App. 2).
 *   The fed-back state is x_{k-delay} (+ sensory_{k-delay} when sensory is given), with the
 *   upright rest state (and no sensory noise) before the record starts; delay = 0 and no sensory
 *   noise is the paper's u = -K x_k. Returns -1 on success, else the index k of the first sample
 *   whose state is non-finite or has |q_i| > bound.
 *
 * band_cov(sos[nb*ns*6], zi[nb*ns*2], ns, padlen[nb] (int64), x[m*n], n_pairs, out[nb*3*n_pairs])
 *   For each band b, every signal j of x (m = 2 n_pairs rows of n samples, signal-major) is filtered
 *   forward and backward with the band's ns second-order sections, as
 *   scipy.signal.sosfiltfilt(sos_b, x_j, padtype="odd", padlen=padlen[b]) does (odd extension by
 *   padlen samples at both ends, initial state zi times the first sample of each pass, the same
 *   arithmetic per section); then for each pair (j, j + n_pairs) the covariances of the filtered,
 *   mean-removed signals are written to out[b][0][j], out[b][1][j], out[b][2][j] (var of j, var of
 *   j + n_pairs, their covariance; divided by n), accumulated during the backward pass. Four pairs
 *   are filtered side by side in 4-lane vectors (an AVX2 and a baseline clone on x86-64, chosen at
 *   load time, which agree bit for bit), and a strip of four pairs goes through all bands while its
 *   record is in the caches.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static PyObject *step(PyObject *self, PyObject *args) {
    Py_buffer bc, bk, bw, bs, bx, bd, bt;
    double dt, bound;
    Py_ssize_t delay;
    if (!PyArg_ParseTuple(args, "y*y*y*ddny*w*w*w*", &bc, &bk, &bw, &dt, &bound, &delay, &bs, &bx, &bd, &bt))
        return NULL;
    const Py_ssize_t d = (Py_ssize_t)sizeof(double);
    Py_ssize_t n = bw.len / (2 * d);
    long fail = -1;
    PyObject *ret = NULL;
    if (bc.len != 5 * d || bk.len != 8 * d || bw.len != 2 * n * d || bx.len != 4 * n * d ||
        bd.len != 2 * n * d || bt.len != 2 * n * d || (bs.len != 0 && bs.len != 4 * n * d) || delay < 0) {
        PyErr_SetString(PyExc_ValueError, "step: buffer sizes do not match the number of samples, or delay < 0");
        goto done;
    }
    {
        const double *c = (const double *)bc.buf, *K = (const double *)bk.buf, *w = (const double *)bw.buf;
        const double *sn = bs.len ? (const double *)bs.buf : NULL;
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
            double f1 = 0.0, f2 = 0.0, f3 = 0.0, f4 = 0.0;  /* fed-back state: rest before the record */
            if (k >= delay) {
                const double *xf = xo + 4 * (k - delay);
                f1 = xf[0]; f2 = xf[1]; f3 = xf[2]; f4 = xf[3];
                if (sn) {
                    const double *nf = sn + 4 * (k - delay);
                    f1 += nf[0]; f2 += nf[1]; f3 += nf[2]; f4 += nf[3];
                }
            }
            double u1 = -(K[0] * f1 + K[1] * f2 + K[2] * f3 + K[3] * f4);
            double u2 = -(K[4] * f1 + K[5] * f2 + K[6] * f3 + K[7] * f4);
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
    ret = PyLong_FromLong(fail);
done:
    PyBuffer_Release(&bc); PyBuffer_Release(&bk); PyBuffer_Release(&bw); PyBuffer_Release(&bs);
    PyBuffer_Release(&bx); PyBuffer_Release(&bd); PyBuffer_Release(&bt);
    return ret;
}

/* ---------------------------------------------------------------- band covariances */
/* Signals are filtered in strips of four pairs: a strip is two 4-lane vectors per sample, the CoP-like
 * signals j of its pairs and their partners j + n_pairs. A strip's input is gathered once into a
 * buffer of its own (n rows of 8 values), then every band filters it forward into e and backward in
 * place, so the 2 x 8 values of a row and the filter states stay in registers and the record a band
 * works on stays in the caches. Each lane sees exactly the arithmetic of scipy's sosfilt, in the same
 * order (-ffp-contract=off: no fused multiply-add), so the result does not depend on the vector width:
 * the AVX2 clone and the baseline one agree bit for bit. Missing pairs of the last strip are zero. */
typedef double v4 __attribute__((vector_size(32)));
#define LANES 4
#define MAX_SECTIONS 8 /* analysis.filter_order <= 8 (the schema) */

static inline __attribute__((always_inline)) v4 load4(const double *p) {
    v4 v;
    memcpy(&v, p, sizeof v);
    return v;
}
static inline __attribute__((always_inline)) void store4(double *p, v4 v) { memcpy(p, &v, sizeof v); }
static inline __attribute__((always_inline)) v4 splat(double a) { return (v4){a, a, a, a}; }

/* One pass of NS sections over the strip's padded record (N = n + 2 padlen rows of 8 values in e).
 * Forward: rows of the record itself come from xs (n rows of 8), the padding rows from e; every row is
 * written to e. Backward: in place, from the last row; the record's own rows are summed into sums
 * (sum[8], sum of squares[8], sum of pair products[4]). */
static inline __attribute__((always_inline)) void pass_ns(const int NS, const double *sos, const double *zi,
                                                           double *e, const double *xs, Py_ssize_t N,
                                                           Py_ssize_t padlen, Py_ssize_t n, int backward,
                                                           double *sums) {
    v4 z0[MAX_SECTIONS][2], z1[MAX_SECTIONS][2], b0[MAX_SECTIONS], b1[MAX_SECTIONS], b2[MAX_SECTIONS];
    v4 a1[MAX_SECTIONS], a2[MAX_SECTIONS], s1[2] = {0}, s2[2] = {0}, sp = {0};
    const double *first = backward ? e + (N - 1) * 2 * LANES : e;
    for (int s = 0; s < NS; s++) {
        b0[s] = splat(sos[6 * s]); b1[s] = splat(sos[6 * s + 1]); b2[s] = splat(sos[6 * s + 2]);
        a1[s] = splat(sos[6 * s + 4]); a2[s] = splat(sos[6 * s + 5]);
        for (int v = 0; v < 2; v++) {
            const v4 f = load4(first + LANES * v);
            z0[s][v] = splat(zi[2 * s]) * f;
            z1[s][v] = splat(zi[2 * s + 1]) * f;
        }
    }
    for (Py_ssize_t kk = 0; kk < N; kk++) {
        const Py_ssize_t r = backward ? N - 1 - kk : kk;
        const int body = r >= padlen && r < padlen + n;
        double *row = e + r * 2 * LANES;
        const double *src = (!backward && body) ? xs + (r - padlen) * 2 * LANES : row;
        v4 y[2] = {load4(src), load4(src + LANES)};
        for (int s = 0; s < NS; s++)
            for (int v = 0; v < 2; v++) {
                const v4 xc = y[v], xn = b0[s] * xc + z0[s][v];
                z0[s][v] = b1[s] * xc - a1[s] * xn + z1[s][v];
                z1[s][v] = b2[s] * xc - a2[s] * xn;
                y[v] = xn;
            }
        store4(row, y[0]);
        store4(row + LANES, y[1]);
        if (backward && body) {
            for (int v = 0; v < 2; v++) {
                s1[v] += y[v];
                s2[v] += y[v] * y[v];
            }
            sp += y[0] * y[1];
        }
    }
    if (backward) {
        for (int v = 0; v < 2; v++) {
            store4(sums + LANES * v, s1[v]);
            store4(sums + 2 * LANES + LANES * v, s2[v]);
        }
        store4(sums + 4 * LANES, sp);
    }
}

#if defined(__GNUC__) && defined(__x86_64__) && defined(__has_attribute) && !defined(DIPBALANCE_BASELINE_ONLY)
#if __has_attribute(target_clones)
__attribute__((target_clones("avx2", "default")))
#endif
#endif
static void strip_pass(Py_ssize_t ns, const double *sos, const double *zi, double *e, const double *xs,
                       Py_ssize_t N, Py_ssize_t padlen, Py_ssize_t n, int backward, double *sums) {
    switch (ns) { /* NS a constant in each case, so the states of the cascade stay in registers */
        case 1: pass_ns(1, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 2: pass_ns(2, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 3: pass_ns(3, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 4: pass_ns(4, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 5: pass_ns(5, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 6: pass_ns(6, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        case 7: pass_ns(7, sos, zi, e, xs, N, padlen, n, backward, sums); break;
        default: pass_ns(8, sos, zi, e, xs, N, padlen, n, backward, sums); break;
    }
}

/* Gathers pairs p0 .. p0 + 3 of x (m = 2 n_pairs signal rows of n samples) into xs (n rows of 8: the
 * four signals p, then their four partners p + n_pairs; zero past the last pair). */
static void gather_strip(const double *x, Py_ssize_t n, Py_ssize_t np_, Py_ssize_t p0, double *xs) {
    for (int v = 0; v < 2; v++)
        for (int l = 0; l < LANES; l++) {
            const Py_ssize_t p = p0 + l, c = LANES * v + l;
            if (p >= np_) {
                for (Py_ssize_t k = 0; k < n; k++) xs[k * 2 * LANES + c] = 0.0;
                continue;
            }
            const double *xr = x + (v ? np_ + p : p) * n;
            for (Py_ssize_t k = 0; k < n; k++) xs[k * 2 * LANES + c] = xr[k];
        }
}

/* The odd extension of the strip by padlen samples at both ends (2 x[0] - x[padlen - i] before,
 * 2 x[n-1] - x[n-2-i] after), written into the padding rows of e (N = n + 2 padlen rows of 8). */
static void pad_strip(const double *xs, Py_ssize_t n, Py_ssize_t padlen, double *e) {
    const Py_ssize_t w = 2 * LANES;
    for (Py_ssize_t i = 0; i < padlen; i++)
        for (int c = 0; c < w; c++) {
            e[i * w + c] = 2.0 * xs[c] - xs[(padlen - i) * w + c];
            e[(padlen + n + i) * w + c] = 2.0 * xs[(n - 1) * w + c] - xs[(n - 2 - i) * w + c];
        }
}

/* The covariances of every band b (sections sos + 6 ns b, initial states zi + 2 ns b, padding
 * padlen[b]) for the strip's pairs, written to out[b][3][n_pairs] (var of p, var of p + n_pairs,
 * their covariance; divided by n). */
static void strip_bands(const double *sos, const double *zi, Py_ssize_t ns, Py_ssize_t nb, const int64_t *padlen,
                        const double *x, Py_ssize_t n, Py_ssize_t np_, Py_ssize_t p0, double *xs, double *e,
                        double *out) {
    const double inv = 1.0 / (double)n;
    double sums[5 * LANES];
    gather_strip(x, n, np_, p0, xs);
    for (Py_ssize_t b = 0; b < nb; b++) {
        const Py_ssize_t pl = (Py_ssize_t)padlen[b], N = n + 2 * pl;
        pad_strip(xs, n, pl, e);
        strip_pass(ns, sos + 6 * ns * b, zi + 2 * ns * b, e, xs, N, pl, n, 0, sums);
        strip_pass(ns, sos + 6 * ns * b, zi + 2 * ns * b, e, xs, N, pl, n, 1, sums);
        /* the band-passed signals have a mean near zero against their SD, so the one-pass form of the
         * covariance loses nothing measurable */
        double *ob = out + 3 * np_ * b;
        for (Py_ssize_t l = 0; l < LANES && p0 + l < np_; l++) {
            const double mc = sums[l] * inv, mt = sums[LANES + l] * inv;
            ob[p0 + l] = sums[2 * LANES + l] * inv - mc * mc;
            ob[np_ + p0 + l] = sums[3 * LANES + l] * inv - mt * mt;
            ob[2 * np_ + p0 + l] = sums[4 * LANES + l] * inv - mc * mt;
        }
    }
}

static PyObject *band_cov(PyObject *self, PyObject *args) {
    Py_buffer bs, bz, bp, bx, bo;
    Py_ssize_t np_, ns;
    if (!PyArg_ParseTuple(args, "y*y*ny*y*nw*", &bs, &bz, &ns, &bp, &bx, &np_, &bo)) return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t d = (Py_ssize_t)sizeof(double);
    const Py_ssize_t nb = ns > 0 ? bs.len / (6 * ns * d) : 0, m = 2 * np_;
    const Py_ssize_t n = m > 0 ? bx.len / (d * m) : 0;
    const int64_t *padlen = (const int64_t *)bp.buf;
    Py_ssize_t maxpad = 0;
    int ok = ns >= 1 && ns <= MAX_SECTIONS && nb >= 1 && bs.len == 6 * ns * nb * d && bz.len == 2 * ns * nb * d &&
             bp.len == nb * (Py_ssize_t)sizeof(int64_t) && np_ >= 1 && bx.len == n * m * d &&
             bo.len == 3 * np_ * nb * d;
    for (Py_ssize_t b = 0; ok && b < nb; b++) {
        ok = padlen[b] >= 0 && padlen[b] < n;
        if (padlen[b] > maxpad) maxpad = (Py_ssize_t)padlen[b];
    }
    if (!ok) {
        PyErr_SetString(PyExc_ValueError,
                        "band_cov: inconsistent buffer sizes, not 1 to 8 sections, or padlen >= number of samples");
        goto done;
    }
    {
        double *e = PyMem_RawMalloc((size_t)((n + 2 * maxpad) * 2 * LANES) * sizeof(double));
        double *xs = PyMem_RawMalloc((size_t)(n * 2 * LANES) * sizeof(double));
        if (!e || !xs) {
            PyMem_RawFree(e); PyMem_RawFree(xs);
            PyErr_NoMemory();
            goto done;
        }
        const double *x = (const double *)bx.buf, *sos = (const double *)bs.buf, *zi = (const double *)bz.buf;
        double *out = (double *)bo.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t p0 = 0; p0 < np_; p0 += LANES) strip_bands(sos, zi, ns, nb, padlen, x, n, np_, p0, xs, e, out);
        Py_END_ALLOW_THREADS
        PyMem_RawFree(e); PyMem_RawFree(xs);
    }
    ret = Py_None;
    Py_INCREF(ret);
done:
    PyBuffer_Release(&bs); PyBuffer_Release(&bz); PyBuffer_Release(&bp); PyBuffer_Release(&bx);
    PyBuffer_Release(&bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"step", step, METH_VARARGS, "Semi-implicit Euler loop of the double inverted pendulum."},
    {"band_cov", band_cov, METH_VARARGS, "Zero-phase band-pass and covariances of signal pairs."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef moddef = {PyModuleDef_HEAD_INIT, "_kernel", NULL, -1, methods};

/* KERNEL_VERSION: bump when the arithmetic of a loop changes; recorded in every trial's metadata. */
#define KERNEL_VERSION "3"

PyMODINIT_FUNC PyInit__kernel(void) {
    PyObject *m = PyModule_Create(&moddef);
    if (m && PyModule_AddStringConstant(m, "__version__", KERNEL_VERSION) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
