/* Compiled plant step: Eq. 2 (split as theta_ddot = alpha + F gamma), Butcher's RK6 with the
 * substep rule, and the piston state / rod load of the pin — the same arithmetic, term by term
 * and in the same order, as the readable Python reference in integrator.py (_make_split,
 * _make_rk6, substeps_for, make_reference_stepper) and rod_load.py (make_pin_state).
 *
 * Bit-for-bit equal to that reference (tests/core/test_fastcore.py): IEEE double arithmetic,
 * no fused multiply-add (built with -ffp-contract=off, never -ffast-math), and sin, cos, pow,
 * sqrt from the same libm that Python's math module calls. Every expression below keeps the
 * Python reference's association (a * b * c is (a * b) * c in both languages).
 *
 * One object per plant: Stepper(constants, exception) with
 *   step(th, w, F)      -> (th_new, w_new, theta_ddot_new)        as make_stepper's step
 *   advance(th, w, F)   -> (th_new, w_new, x_p, v_p, R_x, R_y)     step + pin state, one call
 *   split(th, w)        -> (alpha, gamma)                           Eq. 2
 *   pin_state(th, w, wd, F) -> (x_p, v_p, R_x, R_y)                 rod_load.make_pin_state
 *   advance_sample(th, w, F, t) -> Sample(t, th_new, w_new, x_p, v_p, R_x, R_y, F)
 *   sample(t, th, w, x_p, v_p, R_x, R_y, F) -> Sample(...)
 * and one module function, for the analysis of a run:
 *   sample_columns(samples, sample_type) -> bytes of len(samples) x 8 doubles (row = one
 *       sample, SAMPLE_FIELDS order), or None if an item is not exactly sample_type
 * The Sample (a frozen slotted dataclass without __post_init__) is built directly in its slots:
 * its generated __init__ (one object.__setattr__ per field) costs more than the physics. The
 * object is the same as Sample(...)'s (same type, same slot values; equality and hash read them).
 * The last end-of-step evaluation (alpha, gamma) is cached and reused when the next step starts
 * at that state, as in the reference.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>
#include <math.h>

#if defined(__FAST_MATH__)
#error "build without -ffast-math and with -ffp-contract=off (bit-for-bit identity, see setup.py)"
#endif

/* Butcher (1964) 7-stage 6th-order tableau; c = (0, 1/3, 2/3, 1/3, 1/2, 1/2, 1). */
#define A21 (1.0 / 3.0)
#define A32 (2.0 / 3.0)
#define A41 (1.0 / 12.0)
#define A42 (1.0 / 3.0)
#define A43 (-1.0 / 12.0)
#define A51 (-1.0 / 16.0)
#define A52 (9.0 / 8.0)
#define A53 (-3.0 / 16.0)
#define A54 (-3.0 / 8.0)
#define A62 (9.0 / 8.0)
#define A63 (-3.0 / 8.0)
#define A64 (-3.0 / 4.0)
#define A65 (1.0 / 2.0)
#define A71 (9.0 / 44.0)
#define A72 (-9.0 / 11.0)
#define A73 (63.0 / 44.0)
#define A74 (18.0 / 11.0)
#define A76 (-16.0 / 11.0)
#define B1 (11.0 / 120.0)
#define B3 (27.0 / 40.0)
#define B4 (27.0 / 40.0)
#define B5 (-4.0 / 15.0)
#define B7 (11.0 / 120.0)

#define MAX_SUBSTEPS_LIMIT 4096

typedef struct {
    /* The mechanism (Table 1), as integrator._make_split computes them in Python. */
    double r, l, l2, I_r, I_t, m_p, m_l, q_l, grav, k, C;
    /* Pin state constants (rod_load.make_pin_state). */
    double r2, half_mlg;
} Mechanism;

typedef struct {
    double a21, a32, a41, a42, a43, a51, a52, a53, a54, a62, a63, a64, a65;
    double a71, a72, a73, a74, a76, b1, b3, b4, b5, b7;
} Tableau;

typedef struct {
    PyObject_HEAD
    Mechanism m;
    double h, max_angle, limit, substep_speed;
    int max_substeps;
    Tableau full;       /* scaled by h */
    Tableau *sub;       /* sub[n] scaled by h / n, filled on first use (n = 2 .. max_substeps) */
    char *sub_ready;
    double cache[4];    /* theta, theta_dot, alpha, gamma of the last end-of-step evaluation */
    PyObject *error;    /* the exception class raised for a non-finite state */
    PyTypeObject *sample_type;       /* Sample, or NULL */
    Py_ssize_t sample_offsets[8];    /* its slots t, theta, theta_dot, x_p, v_p, R_x, R_y, force */
} Stepper;

static const char *const SAMPLE_FIELDS[8] = {"t", "theta", "theta_dot", "x_p", "v_p",
                                             "rod_load_x", "rod_load_y", "force"};

/* A new Sample with the given field values (in SAMPLE_FIELDS order), built in its slots. */
static PyObject *new_sample(Stepper *s, const double v[8]) {
    if (s->sample_type == NULL) {
        PyErr_SetString(PyExc_TypeError, "this Stepper was made without a sample type");
        return NULL;
    }
    PyObject *obj = s->sample_type->tp_alloc(s->sample_type, 0);
    if (obj == NULL) return NULL;
    for (int i = 0; i < 8; i++) {
        PyObject *f = PyFloat_FromDouble(v[i]);
        if (f == NULL) {
            Py_DECREF(obj);
            return NULL;
        }
        *(PyObject **)((char *)obj + s->sample_offsets[i]) = f;
    }
    return obj;
}

/* The slot offsets of the sample type's fields; -1 (exception set) unless every field is a
 * plain object slot of exactly that type. */
static int find_slots(PyTypeObject *type, Py_ssize_t offsets[8]) {
    for (int i = 0; i < 8; i++) {
        PyObject *d = PyDict_GetItemString(type->tp_dict, SAMPLE_FIELDS[i]); /* borrowed */
        if (d == NULL || !PyObject_TypeCheck(d, &PyMemberDescr_Type)) {
            PyErr_Format(PyExc_TypeError, "%s.%s is not a slot", type->tp_name, SAMPLE_FIELDS[i]);
            return -1;
        }
        PyMemberDef *m = ((PyMemberDescrObject *)d)->d_member;
        if (m->type != T_OBJECT_EX || ((PyMemberDescrObject *)d)->d_common.d_type != type) {
            PyErr_Format(PyExc_TypeError, "%s.%s is not an object slot of %s", type->tp_name,
                         SAMPLE_FIELDS[i], type->tp_name);
            return -1;
        }
        offsets[i] = m->offset;
    }
    return 0;
}

static void scale_tableau(Tableau *t, double h) {
    t->a21 = h * A21; t->a32 = h * A32;
    t->a41 = h * A41; t->a42 = h * A42; t->a43 = h * A43;
    t->a51 = h * A51; t->a52 = h * A52; t->a53 = h * A53; t->a54 = h * A54;
    t->a62 = h * A62; t->a63 = h * A63; t->a64 = h * A64; t->a65 = h * A65;
    t->a71 = h * A71; t->a72 = h * A72; t->a73 = h * A73; t->a74 = h * A74; t->a76 = h * A76;
    t->b1 = h * B1; t->b3 = h * B3; t->b4 = h * B4; t->b5 = h * B5; t->b7 = h * B7;
}

/* Eq. 2 split: theta_ddot = alpha + F gamma (integrator._make_split). */
static inline void split(const Mechanism *p, double th, double w, double *al, double *ga) {
    double rs = p->r * sin(th);
    double rc = p->r * cos(th);
    double a = sqrt(p->l2 - rs * rs);               /* Eq. 3 */
    double ia = 1.0 / a;
    double a1 = -rs * rc * ia;                      /* da/dθ, Eq. 3 */
    double a2 = -(rc * rc - rs * rs + a1 * a1) * ia; /* d²a/dθ² */
    double x1 = a1 - rs;                            /* dx_p/dθ */
    double x2 = a2 - rc;                            /* d²x_p/dθ² */
    double f1 = rc * ia;                            /* dφ/dθ */
    double f2 = -(rs + f1 * a1) * ia;               /* d²φ/dθ² */
    double u1 = rs - 0.5 * a1;                      /* −dx_G/dθ (rod COM; dy_G/dθ = rc/2) */
    double u2 = rc - 0.5 * a2;                      /* −d²x_G/dθ² (d²y_G/dθ² = −rs/2) */
    /* M and ½M′ of Eq. 2, terms in the paper's order: crank, rod tilt, piston, rod COM. */
    double M = p->I_r + p->I_t * f1 * f1 + p->m_p * x1 * x1 + p->m_l * u1 * u1 + p->q_l * rc * rc;
    double hM1 = p->I_t * f1 * f2 + p->m_p * x1 * x2 + p->m_l * u1 * u2 - p->q_l * rc * rs;
    double iM = 1.0 / M;
    /* α = (Q_C − ½M′θ̇² − V′)/M, Q_C = −C x1² θ̇ (A.9), V′ = grav r cos θ + k x_p x1; γ = x1/M. */
    *al = -(p->C * x1 * x1 * w + hM1 * w * w + p->grav * rc + p->k * (rc + a - p->l) * x1) * iM;
    *ga = x1 * iM;
}

/* One RK6 step from (th, w) with known (al, ga) at the start (integrator._make_rk6). */
static inline void rk6(const Mechanism *p, const Tableau *t, double *th_io, double *w_io,
                       double *al_io, double *ga_io, double force) {
    double th = *th_io, w = *w_io, al = *al_io, ga = *ga_io;
    double k1 = al + force * ga;
    double w1 = w;
    double w2 = w + t->a21 * k1;
    split(p, th + t->a21 * w1, w2, &al, &ga);
    double k2 = al + force * ga;
    double w3 = w + t->a32 * k2;
    split(p, th + t->a32 * w2, w3, &al, &ga);
    double k3 = al + force * ga;
    double w4 = w + (t->a41 * k1 + t->a42 * k2 + t->a43 * k3);
    split(p, th + (t->a41 * w1 + t->a42 * w2 + t->a43 * w3), w4, &al, &ga);
    double k4 = al + force * ga;
    double w5 = w + (t->a51 * k1 + t->a52 * k2 + t->a53 * k3 + t->a54 * k4);
    split(p, th + (t->a51 * w1 + t->a52 * w2 + t->a53 * w3 + t->a54 * w4), w5, &al, &ga);
    double k5 = al + force * ga;
    double w6 = w + (t->a62 * k2 + t->a63 * k3 + t->a64 * k4 + t->a65 * k5);
    split(p, th + (t->a62 * w2 + t->a63 * w3 + t->a64 * w4 + t->a65 * w5), w6, &al, &ga);
    double k6 = al + force * ga;
    double w7 = w + (t->a71 * k1 + t->a72 * k2 + t->a73 * k3 + t->a74 * k4 + t->a76 * k6);
    split(p, th + (t->a71 * w1 + t->a72 * w2 + t->a73 * w3 + t->a74 * w4 + t->a76 * w6), w7,
          &al, &ga);
    double k7 = al + force * ga;
    double thn = th + (t->b1 * w1 + t->b3 * w3 + t->b4 * w4 + t->b5 * (w5 + w6) + t->b7 * w7);
    double wn = w + (t->b1 * k1 + t->b3 * k3 + t->b4 * k4 + t->b5 * (k5 + k6) + t->b7 * k7);
    split(p, thn, wn, &al, &ga);
    *th_io = thn; *w_io = wn; *al_io = al; *ga_io = ga;
}

/* integrator.substeps_for: 1 while |θ̇| dt ≤ max_angle, else the crank turns at most
 * max_angle · min(1, (SUBSTEP_SPEED/|θ̇|)^¾) per substep, at most max_substeps. */
static int substeps_for(const Stepper *s, double theta_dot) {
    double speed = fabs(theta_dot);
    if (speed * s->h <= s->max_angle) return 1;
    double q = pow(s->substep_speed / speed, 0.75);
    double angle = s->max_angle * (q < 1.0 ? q : 1.0); /* Python's min(1.0, q) */
    double n = ceil(speed * s->h / angle);
    return n < (double)s->max_substeps ? (int)n : s->max_substeps;
}

/* The zero-order-hold step of make_reference_stepper; 0 on success, -1 (exception set) if the
 * state is or would become non-finite (then neither the state nor the cache changes). */
static int do_step(Stepper *s, double th, double w, double force, double out[3]) {
    double al, ga, thn = th, wn = w;
    if (!(isfinite(th) && isfinite(w))) goto bad;
    if (th == s->cache[0] && w == s->cache[1]) {
        al = s->cache[2]; ga = s->cache[3];
    } else {
        split(&s->m, th, w, &al, &ga);
    }
    if (-s->limit <= w && w <= s->limit) {
        rk6(&s->m, &s->full, &thn, &wn, &al, &ga, force);
    } else {
        int n = substeps_for(s, w);
        if (!s->sub_ready[n]) {
            scale_tableau(&s->sub[n], s->h / (double)n);
            s->sub_ready[n] = 1;
        }
        for (int i = 0; i < n; i++) rk6(&s->m, &s->sub[n], &thn, &wn, &al, &ga, force);
    }
    if (!(isfinite(thn) && isfinite(wn))) goto bad;
    s->cache[0] = thn; s->cache[1] = wn; s->cache[2] = al; s->cache[3] = ga;
    out[0] = thn; out[1] = wn; out[2] = al + force * ga;
    return 0;
bad: {
        PyObject *a = PyFloat_FromDouble(th), *b = PyFloat_FromDouble(w);
        PyObject *c = PyFloat_FromDouble(force), *d = PyFloat_FromDouble(s->h);
        if (a && b && c && d)
            PyErr_Format(s->error,
                         "state became non-finite (non-finite result) stepping from theta=%R rad, "
                         "theta_dot=%R rad/s with force=%R N, dt=%R s", a, b, c, d);
        Py_XDECREF(a); Py_XDECREF(b); Py_XDECREF(c); Py_XDECREF(d);
        return -1;
    }
}

/* Piston state and rod load at the pin (rod_load.make_pin_state, Newton–Euler). */
static void pin_state(const Mechanism *p, double th, double w, double wd, double force,
                      double out[4]) {
    double r = p->r, r2 = p->r2;
    double s = sin(th);
    double c = cos(th);
    double a = sqrt(p->l2 - r2 * s * s);
    double ia = 1.0 / a;
    double a1 = -r2 * s * c * ia;                         /* da/dθ */
    double a2 = -(r2 * (c * c - s * s) + a1 * a1) * ia;   /* d²a/dθ² */
    double ww = w * w;
    double xp = r * c + a - p->l;
    double x1 = -r * s + a1;                              /* dx_p/dθ */
    double vp = x1 * w;
    /* R_x = m_p ẍ_p − F_act + k x_p + C v_p */
    double r_x = p->m_p * ((-r * c + a2) * ww + x1 * wd) - force + p->k * xp + p->C * vp;
    double f1 = r * c * ia;                               /* dφ/dθ */
    double f2 = (-r * s - f1 * a1) * ia;                  /* d²φ/dθ² */
    double a_gx = (-r * c + 0.5 * a2) * ww + (-r * s + 0.5 * a1) * wd;
    double a_gy = 0.5 * r * (c * wd - s * ww);
    double omega_dot = -(f2 * ww + f1 * wd);
    double r_y = -(r * s * r_x + p->half_mlg * a + p->I_t * omega_dot
                   + 0.5 * p->m_l * (a * a_gy + r * s * a_gx));
    out[0] = xp; out[1] = vp; out[2] = r_x; out[3] = r_y * ia;
}

static int get_doubles(Stepper *self, PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want,
                       double *out, const char *name) {
    if (self->error == NULL) { /* __new__ without __init__ */
        PyErr_SetString(PyExc_RuntimeError, "Stepper is not initialised");
        return -1;
    }
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd arguments (%zd given)", name, want, nargs);
        return -1;
    }
    for (Py_ssize_t i = 0; i < want; i++) {
        out[i] = PyFloat_AsDouble(args[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) return -1;
    }
    return 0;
}

static PyObject *Stepper_step(Stepper *self, PyObject *const *args, Py_ssize_t nargs) {
    double in[3], out[3];
    if (get_doubles(self, args, nargs, 3, in, "step") < 0) return NULL;
    if (do_step(self, in[0], in[1], in[2], out) < 0) return NULL;
    PyObject *t = PyTuple_New(3);
    if (t == NULL) return NULL;
    for (int i = 0; i < 3; i++) PyTuple_SET_ITEM(t, i, PyFloat_FromDouble(out[i]));
    return t;
}

static PyObject *Stepper_advance(Stepper *self, PyObject *const *args, Py_ssize_t nargs) {
    double in[3], st[3], pin[4];
    if (get_doubles(self, args, nargs, 3, in, "advance") < 0) return NULL;
    if (do_step(self, in[0], in[1], in[2], st) < 0) return NULL;
    pin_state(&self->m, st[0], st[1], st[2], in[2], pin);
    PyObject *t = PyTuple_New(6);
    if (t == NULL) return NULL;
    PyTuple_SET_ITEM(t, 0, PyFloat_FromDouble(st[0]));
    PyTuple_SET_ITEM(t, 1, PyFloat_FromDouble(st[1]));
    for (int i = 0; i < 4; i++) PyTuple_SET_ITEM(t, i + 2, PyFloat_FromDouble(pin[i]));
    return t;
}

static PyObject *Stepper_advance_sample(Stepper *self, PyObject *const *args,
                                        Py_ssize_t nargs) {
    double in[4], st[3], pin[4];
    if (get_doubles(self, args, nargs, 4, in, "advance_sample") < 0) return NULL;
    if (do_step(self, in[0], in[1], in[2], st) < 0) return NULL;
    pin_state(&self->m, st[0], st[1], st[2], in[2], pin);
    double v[8] = {in[3], st[0], st[1], pin[0], pin[1], pin[2], pin[3], in[2]};
    return new_sample(self, v);
}

static PyObject *Stepper_sample(Stepper *self, PyObject *const *args, Py_ssize_t nargs) {
    double v[8];
    if (get_doubles(self, args, nargs, 8, v, "sample") < 0) return NULL;
    return new_sample(self, v);
}

static PyObject *Stepper_split(Stepper *self, PyObject *const *args, Py_ssize_t nargs) {
    double in[2], al, ga;
    if (get_doubles(self, args, nargs, 2, in, "split") < 0) return NULL;
    split(&self->m, in[0], in[1], &al, &ga);
    return Py_BuildValue("(dd)", al, ga);
}

static PyObject *Stepper_pin_state(Stepper *self, PyObject *const *args, Py_ssize_t nargs) {
    double in[4], out[4];
    if (get_doubles(self, args, nargs, 4, in, "pin_state") < 0) return NULL;
    pin_state(&self->m, in[0], in[1], in[2], in[3], out);
    return Py_BuildValue("(dddd)", out[0], out[1], out[2], out[3]);
}

static PyMethodDef Stepper_methods[] = {
    {"step", (PyCFunction)(void (*)(void))Stepper_step, METH_FASTCALL,
     "step(theta, theta_dot, force) -> (theta, theta_dot, theta_ddot) after one dt"},
    {"advance", (PyCFunction)(void (*)(void))Stepper_advance, METH_FASTCALL,
     "advance(theta, theta_dot, force) -> (theta, theta_dot, x_p, v_p, R_x, R_y) after one dt"},
    {"advance_sample", (PyCFunction)(void (*)(void))Stepper_advance_sample, METH_FASTCALL,
     "advance_sample(theta, theta_dot, force, t) -> the Sample at t after one dt"},
    {"sample", (PyCFunction)(void (*)(void))Stepper_sample, METH_FASTCALL,
     "sample(t, theta, theta_dot, x_p, v_p, rod_load_x, rod_load_y, force) -> Sample"},
    {"split", (PyCFunction)(void (*)(void))Stepper_split, METH_FASTCALL,
     "split(theta, theta_dot) -> (alpha, gamma), theta_ddot = alpha + F gamma (Eq. 2)"},
    {"pin_state", (PyCFunction)(void (*)(void))Stepper_pin_state, METH_FASTCALL,
     "pin_state(theta, theta_dot, theta_ddot, force) -> (x_p, v_p, R_x, R_y)"},
    {NULL, NULL, 0, NULL},
};

static void Stepper_dealloc(Stepper *self) {
    PyMem_Free(self->sub);
    PyMem_Free(self->sub_ready);
    Py_XDECREF(self->error);
    Py_XDECREF(self->sample_type);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* Stepper(mechanism, h, max_angle, substep_speed, max_substeps, error, sample_type=None):
 * mechanism = (r, l, I_r, I_t, m_p, m_l, q_l, grav, k, C, half_mlg) as floats. */
static int Stepper_init(Stepper *self, PyObject *args, PyObject *kwds) {
    PyObject *mech, *error, *sample_type = Py_None;
    double h, max_angle, substep_speed;
    int max_substeps;
    static char *kwlist[] = {"mechanism", "h", "max_angle", "substep_speed", "max_substeps",
                             "error", "sample_type", NULL};
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O!dddiO|O", kwlist, &PyTuple_Type, &mech, &h,
                                     &max_angle, &substep_speed, &max_substeps, &error,
                                     &sample_type))
        return -1;
    if (sample_type != Py_None) {
        if (!PyType_Check(sample_type)) {
            PyErr_SetString(PyExc_TypeError, "sample_type must be a class");
            return -1;
        }
        if (find_slots((PyTypeObject *)sample_type, self->sample_offsets) < 0) return -1;
        Py_INCREF(sample_type);
        Py_XSETREF(self->sample_type, (PyTypeObject *)sample_type);
    }
    double v[11];
    if (PyTuple_GET_SIZE(mech) != 11) {
        PyErr_SetString(PyExc_ValueError, "mechanism must have 11 constants");
        return -1;
    }
    for (int i = 0; i < 11; i++) {
        v[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(mech, i));
        if (v[i] == -1.0 && PyErr_Occurred()) return -1;
    }
    if (max_substeps < 1 || max_substeps > MAX_SUBSTEPS_LIMIT) {
        PyErr_SetString(PyExc_ValueError, "max_substeps out of range");
        return -1;
    }
    if (!PyType_Check(error) || !PyType_IsSubtype((PyTypeObject *)error,
                                                  (PyTypeObject *)PyExc_Exception)) {
        PyErr_SetString(PyExc_TypeError, "error must be an exception class");
        return -1;
    }
    Mechanism *m = &self->m;
    m->r = v[0]; m->l = v[1]; m->I_r = v[2]; m->I_t = v[3]; m->m_p = v[4]; m->m_l = v[5];
    m->q_l = v[6]; m->grav = v[7]; m->k = v[8]; m->C = v[9]; m->half_mlg = v[10];
    m->l2 = m->l * m->l;
    m->r2 = m->r * m->r;
    self->h = h;
    self->max_angle = max_angle;
    self->limit = max_angle / h;
    self->substep_speed = substep_speed;
    self->max_substeps = max_substeps;
    scale_tableau(&self->full, h);
    PyMem_Free(self->sub);
    PyMem_Free(self->sub_ready);
    self->sub = PyMem_Calloc((size_t)max_substeps + 1, sizeof(Tableau));
    self->sub_ready = PyMem_Calloc((size_t)max_substeps + 1, 1);
    if (self->sub == NULL || self->sub_ready == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    self->cache[0] = self->cache[1] = NAN;
    self->cache[2] = self->cache[3] = 0.0;
    Py_INCREF(error);
    Py_XSETREF(self->error, error);
    return 0;
}

static PyTypeObject StepperType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "slidercrank_model._fastcore.Stepper",
    .tp_basicsize = sizeof(Stepper),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Compiled RK6 plant step of one mechanism (see integrator.make_stepper).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Stepper_init,
    .tp_dealloc = (destructor)Stepper_dealloc,
    .tp_methods = Stepper_methods,
};

/* sample_columns(samples, sample_type): the fields of a list of Samples as one row-major block
 * of doubles, read from the slots (the analysis takes 40 000 samples of a study task into
 * arrays; 8 attribute look-ups per sample from Python cost a sixth of the task). A value that
 * is not a float is converted as float() would; an item of another type gives None (the caller
 * falls back to attribute access). */
static PyObject *sample_columns(PyObject *mod, PyObject *const *args, Py_ssize_t nargs) {
    (void)mod;
    if (nargs != 2 || !PyList_Check(args[0]) || !PyType_Check(args[1])) {
        PyErr_SetString(PyExc_TypeError, "sample_columns(samples: list, sample_type: type)");
        return NULL;
    }
    PyObject *list = args[0];
    PyTypeObject *type = (PyTypeObject *)args[1];
    Py_ssize_t offsets[8];
    if (find_slots(type, offsets) < 0) return NULL;
    Py_ssize_t n = PyList_GET_SIZE(list);
    PyObject *out = PyBytes_FromStringAndSize(NULL, n * 8 * (Py_ssize_t)sizeof(double));
    if (out == NULL) return NULL;
    double *v = (double *)PyBytes_AS_STRING(out);
    for (Py_ssize_t j = 0; j < n; j++) {
        PyObject *item = PyList_GET_ITEM(list, j); /* borrowed */
        if (Py_TYPE(item) != type) {
            Py_DECREF(out);
            Py_RETURN_NONE;
        }
        for (int i = 0; i < 8; i++) {
            PyObject *f = *(PyObject **)((char *)item + offsets[i]);
            if (f == NULL) {
                Py_DECREF(out);
                PyErr_Format(PyExc_AttributeError, "sample %zd has no %s", j, SAMPLE_FIELDS[i]);
                return NULL;
            }
            double x = PyFloat_CheckExact(f) ? PyFloat_AS_DOUBLE(f) : PyFloat_AsDouble(f);
            if (x == -1.0 && PyErr_Occurred()) {
                Py_DECREF(out);
                return NULL;
            }
            v[j * 8 + i] = x;
        }
    }
    return out;
}

static PyMethodDef module_methods[] = {
    {"sample_columns", (PyCFunction)(void (*)(void))sample_columns, METH_FASTCALL,
     "sample_columns(samples, sample_type) -> bytes of len(samples) x 8 doubles, or None"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef fastcore_module = {
    PyModuleDef_HEAD_INIT, "_fastcore",
    "Compiled RK6 plant step, bit-for-bit equal to the Python reference in integrator.py.", -1,
    module_methods,
};

PyMODINIT_FUNC PyInit__fastcore(void) {
    if (PyType_Ready(&StepperType) < 0) return NULL;
    PyObject *mod = PyModule_Create(&fastcore_module);
    if (mod == NULL) return NULL;
    Py_INCREF(&StepperType);
    if (PyModule_AddObject(mod, "Stepper", (PyObject *)&StepperType) < 0) {
        Py_DECREF(&StepperType);
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
