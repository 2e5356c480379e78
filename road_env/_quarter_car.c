/* Fixed-step classical Runge-Kutta (RK4) integration of the nonlinear quarter car.
 *
 * State y = [zs, zu, zs', zu'] about static equilibrium; with d = zu - zs, v = zu' - zs':
 *
 *     force = d (ks + cubic d^2) + (v > 0 ? c_comp : c_reb) v + bump max(0, d - gap)
 *     tyre  = max(kt (zr - zu), floor)
 *     y'    = [zs', zu', force / ms, (tyre - force) / mu]
 *
 * The road zr is linear between its samples, and every step lies inside one sample
 * interval (``substeps`` steps per interval), so the road a stage sees is exact.
 *
 * road_env.plants.nonlinear_quarter_car wraps it and runs the same arithmetic in Python
 * where this module was not built (road_env.plants.nonlinear_quarter_car.rk4_states).
 *
 * Also here: the two-regime (asymmetric damper) predictor of the switched fixed-lag
 * smoother, wrapped by road_env.switched (same arithmetic in Python there).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

typedef struct {
    double ks, cubic, bump, gap, c_comp, c_reb, kt, floor, inv_ms, inv_mu;
} constants_t;

static inline void rhs(const constants_t *c, const double *y, double zr, double *out)
{
    const double d = y[1] - y[0], v = y[3] - y[2];
    double force = d * (c->ks + c->cubic * d * d) + (v > 0 ? c->c_comp : c->c_reb) * v;
    if (c->bump != 0.0 && d > c->gap) force += c->bump * (d - c->gap);
    double tyre = c->kt * (zr - y[1]);
    if (tyre < c->floor) tyre = c->floor;
    out[0] = y[2];
    out[1] = y[3];
    out[2] = force * c->inv_ms;
    out[3] = (tyre - force) * c->inv_mu;
}

/* One drive: road (n_samples,), states out (4, n_samples), from rest. */
static void integrate(const constants_t *c, const double *road, Py_ssize_t n_samples,
                      double fs, int substeps, double *states)
{
    double y[4] = {0.0, 0.0, 0.0, 0.0}, k1[4], k2[4], k3[4], k4[4], t[4];
    const double h = 1.0 / (fs * substeps), fraction = 1.0 / substeps;
    for (int i = 0; i < 4; ++i) states[i * n_samples] = 0.0;
    for (Py_ssize_t k = 0; k + 1 < n_samples; ++k) {
        const double start = road[k], rise = road[k + 1] - road[k];
        for (int j = 0; j < substeps; ++j) {
            const double a = j * fraction;  /* of the interval, at the step's start */
            const double z0 = start + a * rise, z_half = start + (a + 0.5 * fraction) * rise,
                         z1 = start + (a + fraction) * rise;
            rhs(c, y, z0, k1);
            for (int i = 0; i < 4; ++i) t[i] = y[i] + 0.5 * h * k1[i];
            rhs(c, t, z_half, k2);
            for (int i = 0; i < 4; ++i) t[i] = y[i] + 0.5 * h * k2[i];
            rhs(c, t, z_half, k3);
            for (int i = 0; i < 4; ++i) t[i] = y[i] + h * k3[i];
            rhs(c, t, z1, k4);
            for (int i = 0; i < 4; ++i)
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        for (int i = 0; i < 4; ++i) states[i * n_samples + k + 1] = y[i];
    }
}

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->itemsize != sizeof(double) || view->format == NULL ||
        strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s must be a C-contiguous float64 array", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(rk4_doc,
"rk4(road, fs, substeps, constants, states)\n\n"
"Integrate drives from rest: road (n_roads, n_samples) float64, constants the ten\n"
"force-law numbers (ks, cubic, bump, gap, c_comp, c_reb, kt, floor, 1/ms, 1/mu),\n"
"states (n_roads, 4, n_samples) float64, written.");

static PyObject *rk4(PyObject *self, PyObject *args)
{
    PyObject *oroad, *oconstants, *ostates;
    double fs;
    int substeps;
    if (!PyArg_ParseTuple(args, "OdiOO", &oroad, &fs, &substeps, &oconstants, &ostates))
        return NULL;
    if (!(fs > 0) || substeps < 1) {
        PyErr_SetString(PyExc_ValueError, "fs must be positive and substeps at least 1");
        return NULL;
    }
    Py_buffer road, constants, states;
    if (get_buffer(oroad, &road, 0, "road") < 0) return NULL;
    if (get_buffer(oconstants, &constants, 0, "constants") < 0) {
        PyBuffer_Release(&road);
        return NULL;
    }
    if (get_buffer(ostates, &states, 1, "states") < 0) {
        PyBuffer_Release(&road);
        PyBuffer_Release(&constants);
        return NULL;
    }
    PyObject *result = NULL;
    if (road.ndim != 2 || constants.len != 10 * (Py_ssize_t)sizeof(double) ||
        states.len != 4 * road.len || road.shape[1] < 2) {
        PyErr_SetString(PyExc_ValueError, "road must be (n_roads, n_samples >= 2), "
                        "constants 10 numbers and states (n_roads, 4, n_samples)");
        goto done;
    }
    const Py_ssize_t n_roads = road.shape[0], n_samples = road.shape[1];
    const double *k = constants.buf;
    constants_t c = {k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9]};
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t r = 0; r < n_roads; ++r)
        integrate(&c, (const double *)road.buf + r * n_samples, n_samples, fs, substeps,
                  (double *)states.buf + r * 4 * n_samples);
    Py_END_ALLOW_THREADS
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyBuffer_Release(&road);
    PyBuffer_Release(&constants);
    PyBuffer_Release(&states);
    return result;
}

/* The switched steady-state predictor of the fixed-lag smoother (road_env.switched):
 * two regimes (0: compression, the relative velocity x[3] - x[2] > 0; 1: rebound), each
 * x <- A_r x + B_r y[k]; writes the innovations e[k] = y[k] - H_r x and the predicted
 * road road[k] = x[n - 1] before the update. */
#define SWITCHED_MAX_STATES 16
#define SWITCHED_MAX_SENSORS 4

static void switched_run(Py_ssize_t n, Py_ssize_t m, Py_ssize_t n_samples, const double *a,
                         const double *b, const double *h, const double *y, double *x,
                         double *e, double *road)
{
    double next[SWITCHED_MAX_STATES];
    for (Py_ssize_t k = 0; k < n_samples; ++k) {
        const double *yk = y + k * m;
        const int regime = (x[3] - x[2] > 0) ? 0 : 1;
        const double *ar = a + regime * n * n, *br = b + regime * n * m,
                     *hr = h + regime * m * n;
        road[k] = x[n - 1];
        for (Py_ssize_t j = 0; j < m; ++j) {
            double p = 0.0;
            for (Py_ssize_t i = 0; i < n; ++i) p += hr[j * n + i] * x[i];
            e[k * m + j] = yk[j] - p;
        }
        for (Py_ssize_t i = 0; i < n; ++i) {
            double s = 0.0;
            for (Py_ssize_t j = 0; j < n; ++j) s += ar[i * n + j] * x[j];
            for (Py_ssize_t j = 0; j < m; ++j) s += br[i * m + j] * yk[j];
            next[i] = s;
        }
        for (Py_ssize_t i = 0; i < n; ++i) x[i] = next[i];
    }
}

PyDoc_STRVAR(switched_doc,
"switched(a, b, h, y, state, e, road)\n\n"
"Run the two-regime predictor: a (2, n, n), b (2, n, m), h (2, m, n), y (n_samples, m),\n"
"state (n,) updated in place, e (n_samples, m) and road (n_samples,) written; all\n"
"C-contiguous float64, 4 <= n <= 16, 1 <= m <= 4.");

static PyObject *switched(PyObject *self, PyObject *args)
{
    PyObject *objects[7];
    if (!PyArg_ParseTuple(args, "OOOOOOO", &objects[0], &objects[1], &objects[2],
                          &objects[3], &objects[4], &objects[5], &objects[6]))
        return NULL;
    static const char *names[7] = {"a", "b", "h", "y", "state", "e", "road"};
    Py_buffer views[7];
    int held = 0;
    PyObject *result = NULL;
    for (; held < 7; ++held)
        if (get_buffer(objects[held], &views[held], held >= 4, names[held]) < 0) goto done;
    {
        const Py_ssize_t d = (Py_ssize_t)sizeof(double);
        const Py_ssize_t n = views[4].len / d;
        const Py_ssize_t m = n > 0 ? views[2].len / d / n / 2 : 0;
        const Py_ssize_t n_samples = m > 0 ? views[3].len / d / m : 0;
        if (n < 4 || n > SWITCHED_MAX_STATES || m < 1 || m > SWITCHED_MAX_SENSORS ||
            views[0].len != 2 * n * n * d || views[1].len != 2 * n * m * d ||
            views[2].len != 2 * m * n * d || views[3].len != n_samples * m * d ||
            views[5].len != n_samples * m * d || views[6].len != n_samples * d) {
            PyErr_SetString(PyExc_ValueError, "switched: a (2, n, n), b (2, n, m), h (2, m, n), "
                            "y and e (n_samples, m), state (n,), road (n_samples,); "
                            "4 <= n <= 16, 1 <= m <= 4");
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
        switched_run(n, m, n_samples, views[0].buf, views[1].buf, views[2].buf, views[3].buf,
                     views[4].buf, views[5].buf, views[6].buf);
        Py_END_ALLOW_THREADS
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    for (int i = 0; i < held; ++i) PyBuffer_Release(&views[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"rk4", rk4, METH_VARARGS, rk4_doc},
    {"switched", switched, METH_VARARGS, switched_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "road_env._quarter_car",
    "Fixed-step RK4 integration of the nonlinear quarter car; the switched predictor.", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__quarter_car(void) { return PyModule_Create(&module); }
