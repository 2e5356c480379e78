/* Compiled sample-by-sample recursion of a single-output discrete system, eight signals
 * at a time.
 *
 *     q[k]     = sum_j w[j] u[k, j]                 (inputs mixed by weights)
 *     y[k]     = C x[k] + D q[k] - s[k] - p[k] c    (optional subtractions)
 *     x[k + 1] = A x[k] + B q[k]
 *
 * and, optionally, the sum of y[k]^2 over a window of samples: what a penalty needs,
 * without further passes over the signals.
 *
 * Signals come in groups of LANES (8) interleaved sample by sample, so that one step of
 * the recursion is a handful of vector operations on eight signals at once: the state
 * update is a dependency chain from sample to sample, and only this width keeps the
 * arithmetic units busy. The state dimension is a compile-time constant (one function
 * per size, 1 to MAX_STATES), so the state lives in registers.
 *
 * road_env.lti wraps it (road_env.lti.InterleavedRecursion) and falls back to its numpy
 * block recursion where this module was not built.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

#define LANES 8
#define MAX_STATES 12
#define MAX_INPUTS 8

typedef double lanes_t __attribute__((vector_size(LANES * sizeof(double))));

/* One build runs well on every x86-64: the loader picks the widest instruction set the
 * processor has (ifunc). Elsewhere, the compiler's default target. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define MULTIVERSION __attribute__((target_clones("avx512f", "avx2,fma", "default")))
#else
#define MULTIVERSION
#endif

typedef struct {
    Py_ssize_t n_samples;
    int n_inputs;
    const double *A, *B, *C, *w;
    double D;
    int reverse;
    const double *profile;      /* p: (n_samples,), or NULL */
    Py_ssize_t start, stop;     /* window of the sum of squares */
} recursion_t;

/* Per group: the subtracted signal s (n_samples, LANES) or NULL, the profile's scale c
 * (LANES) (read only with a profile), and the sums of squares (LANES) or NULL. */
typedef struct {
    const double *subtract, *scale;
    double *squares;
} extras_t;

#define LOAD(dst, src) memcpy(&(dst), (src), sizeof(lanes_t))
#define STORE(dst, src) memcpy((dst), &(src), sizeof(lanes_t))

#define DEFINE_RUN(NS)                                                                     \
    MULTIVERSION static void run_##NS(const recursion_t *r, double *state,                \
                                      const double *u, double *y, const extras_t *e)      \
    {                                                                                      \
        const Py_ssize_t n_samples = r->n_samples;                                         \
        const int m = r->n_inputs;                                                         \
        lanes_t x[NS], scale = {0}, squares = {0};                                         \
        for (int i = 0; i < NS; ++i) LOAD(x[i], state + i * LANES);                        \
        if (r->profile) LOAD(scale, e->scale);                                             \
        Py_ssize_t k = r->reverse ? n_samples - 1 : 0;                                     \
        const Py_ssize_t dk = r->reverse ? -1 : 1;                                         \
        for (Py_ssize_t step = 0; step < n_samples; ++step, k += dk) {                     \
            const double *uk = u + k * m * LANES;                                          \
            lanes_t q, part;                                                               \
            LOAD(q, uk);                                                                   \
            q *= r->w[0];                                                                  \
            for (int j = 1; j < m; ++j) {                                                  \
                LOAD(part, uk + j * LANES);                                                \
                q += r->w[j] * part;                                                       \
            }                                                                              \
            lanes_t out = r->D * q;                                                        \
            for (int i = 0; i < NS; ++i) out += r->C[i] * x[i];                            \
            if (e->subtract) {                                                             \
                LOAD(part, e->subtract + k * LANES);                                       \
                out -= part;                                                               \
            }                                                                              \
            if (r->profile) out -= r->profile[k] * scale;                                  \
            if (e->squares && k >= r->start && k < r->stop) squares += out * out;          \
            STORE(y + k * LANES, out);                                                     \
            lanes_t next[NS];                                                              \
            for (int i = 0; i < NS; ++i) {                                                 \
                /* Two partial sums: half the length of the chain of additions. */         \
                const double *a = r->A + i * NS;                                           \
                lanes_t even = r->B[i] * q, odd = a[0] * x[0];                             \
                for (int j = 1; j < NS; j += 2) {                                          \
                    even += a[j] * x[j];                                                   \
                    if (j + 1 < NS) odd += a[j + 1] * x[j + 1];                            \
                }                                                                          \
                next[i] = even + odd;                                                      \
            }                                                                              \
            for (int i = 0; i < NS; ++i) x[i] = next[i];                                   \
        }                                                                                  \
        for (int i = 0; i < NS; ++i) STORE(state + i * LANES, x[i]);                       \
        if (e->squares) STORE(e->squares, squares);                                        \
    }

DEFINE_RUN(1)
DEFINE_RUN(2)
DEFINE_RUN(3)
DEFINE_RUN(4)
DEFINE_RUN(5)
DEFINE_RUN(6)
DEFINE_RUN(7)
DEFINE_RUN(8)
DEFINE_RUN(9)
DEFINE_RUN(10)
DEFINE_RUN(11)
DEFINE_RUN(12)

typedef void (*run_fn)(const recursion_t *, double *, const double *, double *,
                       const extras_t *);
static const run_fn RUNS[MAX_STATES + 1] = {
    NULL, run_1, run_2, run_3, run_4, run_5, run_6, run_7, run_8, run_9, run_10, run_11,
    run_12};

/* The struct format of a native float64: "d", or with an explicit native byte order (as
 * numpy reports arrays that crossed a pickle: "<d" on a little-endian machine). */
static int is_native_double(const char *format)
{
    const unsigned int one = 1;
    const char native_order = *(const char *)&one ? '<' : '>';
    if (format == NULL) return 0;
    if (format[0] == '@' || format[0] == '=' || format[0] == native_order) ++format;
    return strcmp(format, "d") == 0;
}

/* A C-contiguous float64 buffer of exactly `count` items, or a ValueError naming it. */
static int get_buffer(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t count,
                      const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s float64 array", name,
                     writable ? " writable" : "");
        return -1;
    }
    if (view->itemsize != sizeof(double) || !is_native_double(view->format)) {
        PyErr_Format(PyExc_ValueError, "%s must hold float64 values", name);
        PyBuffer_Release(view);
        return -1;
    }
    if (count >= 0 && view->len != count * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s holds %zd values, expected %zd", name,
                     view->len / (Py_ssize_t)sizeof(double), count);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(run_doc,
"run(A, B, C, D, weights, state, u, y, n_samples, reverse, subtract=None,\n"
"    profile=None, scale=None, squares=None, start=0, stop=n_samples)\n"
"\n"
"Run the recursion over groups of 8 interleaved signals, in place on ``state``/``y``.\n"
"\n"
"A (n, n), B (n,), C (n,): the system, 1 <= n <= 12; D: float; weights (m,): input mix,\n"
"1 <= m <= 8; state (groups, n, 8): start state in, end state out; u (groups,\n"
"n_samples, m, 8) inputs; y (groups, n_samples, 8) outputs (may be ``u`` when m == 1);\n"
"reverse: run from the last sample to the first. Optional: subtract (groups,\n"
"n_samples, 8) and profile (n_samples,) times scale (groups, 8) are taken from the\n"
"outputs; squares (groups, 8) receives the sum of the outputs' squares over samples\n"
"start <= k < stop.");

/* An optional buffer: None gives NULL. */
static int get_optional(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t count,
                        const char *name, int *held)
{
    *held = 0;
    if (obj == NULL || obj == Py_None) return 0;
    if (get_buffer(obj, view, writable, count, name) < 0) return -1;
    *held = 1;
    return 0;
}

static PyObject *run(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *keywords[] = {"A", "B", "C", "D", "weights", "state", "u", "y", "n_samples",
                               "reverse", "subtract", "profile", "scale", "squares",
                               "start", "stop", NULL};
    PyObject *oA, *oB, *oC, *ow, *ostate, *ou, *oy;
    PyObject *osub = NULL, *oprofile = NULL, *oscale = NULL, *osquares = NULL;
    double D;
    Py_ssize_t n_samples, start = 0, stop = -1;
    int reverse;
    (void)self;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOdOOOOnp|OOOOnn", keywords, &oA, &oB,
                                     &oC, &D, &ow, &ostate, &ou, &oy, &n_samples, &reverse,
                                     &osub, &oprofile, &oscale, &osquares, &start, &stop))
        return NULL;
    if (n_samples < 0) {
        PyErr_SetString(PyExc_ValueError, "n_samples must not be negative");
        return NULL;
    }
    if (stop < 0) stop = n_samples;
    if (start < 0 || start > stop || stop > n_samples) {
        PyErr_Format(PyExc_ValueError, "window [%zd, %zd) is not within %zd samples", start,
                     stop, n_samples);
        return NULL;
    }
    if ((oprofile == NULL || oprofile == Py_None) != (oscale == NULL || oscale == Py_None)) {
        PyErr_SetString(PyExc_ValueError, "profile and scale go together");
        return NULL;
    }
    enum { nA, nC, nw, nstate, nu, ny, nsub, nprofile, nscale, nsquares, n_views };
    Py_buffer B, views[n_views];
    int held[n_views] = {0};
    PyObject *result = NULL;
    if (get_buffer(oB, &B, 0, -1, "B") < 0) return NULL;
    const Py_ssize_t n = B.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t m = 0, groups = 0;
    if (n < 1 || n > MAX_STATES) {
        PyErr_Format(PyExc_ValueError, "the system has %zd states; 1 to %d are compiled", n,
                     MAX_STATES);
        goto done;
    }
    if (get_optional(oA, &views[nA], 0, n * n, "A", &held[nA]) < 0 ||
        get_optional(oC, &views[nC], 0, n, "C", &held[nC]) < 0 ||
        get_optional(ow, &views[nw], 0, -1, "weights", &held[nw]) < 0 ||
        get_optional(ostate, &views[nstate], 1, -1, "state", &held[nstate]) < 0)
        goto done;
    if (!held[nA] || !held[nC] || !held[nw] || !held[nstate]) {
        PyErr_SetString(PyExc_ValueError, "A, C, weights and state are required");
        goto done;
    }
    m = views[nw].len / (Py_ssize_t)sizeof(double);
    if (m < 1 || m > MAX_INPUTS) {
        PyErr_Format(PyExc_ValueError, "%zd input weights; 1 to %d are supported", m,
                     MAX_INPUTS);
        goto done;
    }
    const Py_ssize_t per_group = n * LANES;
    groups = views[nstate].len / (Py_ssize_t)sizeof(double) / per_group;
    if (groups * per_group * (Py_ssize_t)sizeof(double) != views[nstate].len) {
        PyErr_Format(PyExc_ValueError, "state must be (groups, %zd, %d)", n, LANES);
        goto done;
    }
    const Py_ssize_t length = groups * n_samples * LANES;
    if (get_optional(ou, &views[nu], 0, length * m, "u", &held[nu]) < 0 ||
        get_optional(oy, &views[ny], 1, length, "y", &held[ny]) < 0 ||
        get_optional(osub, &views[nsub], 0, length, "subtract", &held[nsub]) < 0 ||
        get_optional(oprofile, &views[nprofile], 0, n_samples, "profile",
                     &held[nprofile]) < 0 ||
        get_optional(oscale, &views[nscale], 0, groups * LANES, "scale", &held[nscale]) < 0 ||
        get_optional(osquares, &views[nsquares], 1, groups * LANES, "squares",
                     &held[nsquares]) < 0)
        goto done;
    if (!held[nu] || !held[ny]) {
        PyErr_SetString(PyExc_ValueError, "u and y are required");
        goto done;
    }
    if (m > 1 && views[ny].buf == views[nu].buf) {
        PyErr_SetString(PyExc_ValueError, "y may be u only with one input");
        goto done;
    }
    recursion_t r = {n_samples, (int)m, views[nA].buf, B.buf, views[nC].buf, views[nw].buf,
                     D, reverse, held[nprofile] ? views[nprofile].buf : NULL, start, stop};
    run_fn fn = RUNS[n];
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t g = 0; g < groups; ++g) {
        extras_t e = {
            held[nsub] ? (const double *)views[nsub].buf + g * n_samples * LANES : NULL,
            held[nscale] ? (const double *)views[nscale].buf + g * LANES : NULL,
            held[nsquares] ? (double *)views[nsquares].buf + g * LANES : NULL};
        fn(&r, (double *)views[nstate].buf + g * per_group,
           (const double *)views[nu].buf + g * n_samples * m * LANES,
           (double *)views[ny].buf + g * n_samples * LANES, &e);
    }
    Py_END_ALLOW_THREADS
    Py_INCREF(Py_None);
    result = Py_None;
done:
    for (int i = 0; i < n_views; ++i)
        if (held[i]) PyBuffer_Release(&views[i]);
    PyBuffer_Release(&B);
    return result;
}

static PyMethodDef methods[] = {
    {"run", (PyCFunction)(void (*)(void))run, METH_VARARGS | METH_KEYWORDS, run_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "road_env._recursion",
    "Compiled recursion of single-output discrete systems, 8 signals at a time.", -1,
    methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__recursion(void)
{
    PyObject *mod = PyModule_Create(&module);
    if (mod == NULL) return NULL;
    if (PyModule_AddIntConstant(mod, "LANES", LANES) < 0 ||
        PyModule_AddIntConstant(mod, "MAX_STATES", MAX_STATES) < 0 ||
        PyModule_AddIntConstant(mod, "MAX_INPUTS", MAX_INPUTS) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
