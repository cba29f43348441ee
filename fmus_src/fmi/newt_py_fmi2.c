/* FMI 2.0 co-simulation layer of the Python FMUs: the binary of every FMU in build/fmus.
 *
 * Each FMU's Python class (a pythonfmu Fmi2Slave, named in resources/slavemodule.txt) is the
 * model; this file forwards the FMI 2.0 calls to its methods, with the same Python interface
 * as pythonfmu 0.7's own export library (set_real(vrs, values), do_step(t, h), the log queue,
 * _get_fmu_state, ...), so that the same classes run under either. What it does differently:
 *
 * - the hot calls (get/set, doStep) go to bound methods looked up once per instance, through
 *   vectorcall; value-reference tuples are kept per call site; the log queue is read only when
 *   it holds a message;
 * - the interpreter it starts in a host without Python (a C host with libpython preloaded) is
 *   never finalised: the process ends with it, and no library destructor touches it;
 * - a Python exception that leaves a method is an fmi2Error naming the model, the call and the
 *   exception, and the instance stays usable; NULL arguments are refused with a message.
 *
 * - fmi2Instantiate refuses (NULL, with a message whatever loggingOn says) a NULL name or
 *   resource location, a Model Exchange request and a host running another Python version.
 *
 * Semantics kept from pythonfmu 0.7 (docs/fmus.md, the call table): the other messages reach
 * the logger only while debug logging is on (optionally filtered by category); doStep returns
 * fmi2Discard when do_step returns false, and fmi2Terminated is then true (FMPy's
 * simulate_fmu stops instead of repeating the step); fmi2Reset makes a fresh Python instance;
 * fmi2LastSuccessfulTime (NaN before the first step).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define N_KEYS 8 /* value-reference tuples kept per instance (one per call site) */

typedef struct {
    size_t n;
    fmi2ValueReference *vr;
    PyObject *tuple;
} VrKey;

enum { M_SET_REAL, M_GET_REAL, M_DO_STEP, M_SET_INTEGER, M_GET_INTEGER, M_SET_BOOLEAN,
       M_GET_BOOLEAN, M_SET_STRING, M_GET_STRING, M_SETUP, M_ENTER_INIT, M_EXIT_INIT,
       M_TERMINATE, M_GET_STATE, M_SET_STATE, N_METHODS };

static const char *const METHOD_NAMES[N_METHODS] = {
    "set_real", "get_real", "do_step", "set_integer", "get_integer", "set_boolean",
    "get_boolean", "set_string", "get_string", "setup_experiment",
    "enter_initialization_mode", "exit_initialization_mode", "terminate", "_get_fmu_state",
    "_set_fmu_state"};

typedef struct {
    char *name;           /* instanceName */
    char *resources;      /* the resources folder as a path */
    int visible;
    fmi2CallbackFunctions cb;
    int logging;          /* fmi2SetDebugLogging / loggingOn */
    char **categories;    /* NULL: every category */
    size_t n_categories;
    PyObject *cls;        /* the slave class */
    PyObject *slave;      /* its instance */
    PyObject *queue;      /* its log queue (a list of LogMsg) */
    PyObject *method[N_METHODS];
    PyObject *strings;    /* the last get_string result: its char* live until the next call */
    VrKey keys[N_KEYS];
    unsigned next_key;
    double last_ok;       /* fmi2LastSuccessfulTime */
    int discarded;        /* fmi2Terminated: the last doStep was discarded */
} Instance;

/* ------------------------------------------------------------------ logging */
static int category_on(const Instance *in, const char *category) {
    if (!in->logging) return 0;
    if (!in->categories) return 1;
    for (size_t i = 0; i < in->n_categories; i++)
        if (category && strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

/* The FMI 2.0 logger takes a printf format: pass the text with '%' doubled (as the native
 * twins do), so that a '%' in a message (a file name, say) is never read as a conversion. */
static void emit(const Instance *in, fmi2Status status, const char *category,
                 const char *text) {
    size_t n = 0;
    for (const char *p = text; *p; p++) n += *p == '%' ? 2 : 1;
    char *esc = malloc(n + 1), *o = esc;
    if (!esc) return;
    for (const char *p = text; *p; p++) {
        if (*p == '%') *o++ = '%';
        *o++ = *p;
    }
    *o = '\0';
    in->cb.logger(in->cb.componentEnvironment, in->name, status, category, esc);
    free(esc);
}

static void log_msg(const Instance *in, fmi2Status status, const char *category,
                    const char *fmt, ...) {
    if (!in->cb.logger || !category_on(in, category)) return;
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(in, status, category, buf);
}

static const char *status_category(fmi2Status s) {
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    default: return "logAll";
    }
}

/* Hand the messages the Python side queued to the logger, then empty the queue. */
static void drain(Instance *in) {
    Py_ssize_t n = in->queue ? PyList_GET_SIZE(in->queue) : 0;
    if (n == 0) return;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *m = PyList_GET_ITEM(in->queue, i);
        PyObject *msg = PyObject_GetAttrString(m, "msg");
        PyObject *cat = PyObject_GetAttrString(m, "category");
        PyObject *st = PyObject_GetAttrString(m, "status");
        long status = st ? PyLong_AsLong(st) : fmi2OK;
        const char *text = msg && PyUnicode_Check(msg) ? PyUnicode_AsUTF8(msg) : NULL;
        const char *category = cat && PyUnicode_Check(cat) ? PyUnicode_AsUTF8(cat) : NULL;
        PyErr_Clear();
        if (status < fmi2OK || status > fmi2Pending) status = fmi2OK;
        if (text && in->cb.logger && category_on(in, category ? category : ""))
            emit(in, (fmi2Status)status, category, text);
        Py_XDECREF(msg);
        Py_XDECREF(cat);
        Py_XDECREF(st);
    }
    PyList_SetSlice(in->queue, 0, n, NULL);
    PyErr_Clear();
}

/* The pending Python exception as an fmi2Error message naming the model and the call. */
static fmi2Status py_error(Instance *in, const char *call) {
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    PyObject *text = value ? PyObject_Str(value) : NULL;
    const char *what = text ? PyUnicode_AsUTF8(text) : NULL;
    const char *tname = type ? ((PyTypeObject *)type)->tp_name : "exception";
    PyErr_Clear();
    drain(in);
    log_msg(in, fmi2Error, "logStatusError", "%s (%s): %s raised %s: %s", in->name,
            in->cls ? ((PyTypeObject *)in->cls)->tp_name : "?", call, tname,
            what ? what : "(no message)");
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
    return fmi2Error;
}

/* ------------------------------------------------------------------ the interpreter */
static pthread_once_t python_once = PTHREAD_ONCE_INIT;

static void start_python(void) {
    if (!Py_IsInitialized()) { /* a host without Python: ours for the rest of the process */
        Py_InitializeEx(0);
        PyEval_SaveThread();
    }
}

/* ------------------------------------------------------------------ the slave instance */
/* The class in `module` deriving from a class named Fmi2Slave with the longest MRO. */
static PyObject *find_class(PyObject *module) {
    PyObject *dict = PyModule_GetDict(module), *key, *value, *best = NULL;
    Py_ssize_t pos = 0, depth = 0;
    while (PyDict_Next(dict, &pos, &key, &value)) {
        if (!PyType_Check(value)) continue;
        PyObject *mro = ((PyTypeObject *)value)->tp_mro;
        Py_ssize_t n = mro ? PyTuple_GET_SIZE(mro) : 0;
        for (Py_ssize_t i = 1; i < n; i++) {
            PyTypeObject *base = (PyTypeObject *)PyTuple_GET_ITEM(mro, i);
            const char *dot = strrchr(base->tp_name, '.');
            if (strcmp(dot ? dot + 1 : base->tp_name, "Fmi2Slave") == 0 && i > depth) {
                depth = i;
                best = value;
            }
        }
    }
    Py_XINCREF(best);
    return best;
}

static void drop_slave(Instance *in) {
    for (int i = 0; i < N_METHODS; i++) Py_CLEAR(in->method[i]);
    Py_CLEAR(in->queue);
    Py_CLEAR(in->slave);
    Py_CLEAR(in->strings);
}

/* A new Python instance of the class (fmi2Instantiate, fmi2Reset); GIL held. */
static int make_slave(Instance *in) {
    drop_slave(in);
    PyObject *kw = Py_BuildValue("{s:s,s:s,s:O}", "instance_name", in->name, "resources",
                                 in->resources, "visible", in->visible ? Py_True : Py_False);
    PyObject *none = PyTuple_New(0);
    in->slave = kw && none ? PyObject_Call(in->cls, none, kw) : NULL;
    Py_XDECREF(kw);
    Py_XDECREF(none);
    if (!in->slave) return -1;
    in->queue = PyObject_CallMethod(in->slave, "_get_log_queue", NULL);
    if (!in->queue) return -1;
    if (!PyList_Check(in->queue)) {
        PyErr_SetString(PyExc_TypeError, "_get_log_queue() must return a list");
        return -1;
    }
    for (int i = 0; i < N_METHODS; i++)
        if (!(in->method[i] = PyObject_GetAttrString(in->slave, METHOD_NAMES[i]))) return -1;
    drain(in);
    return 0;
}

/* The resources folder of a file: URI (percent-decoded), or the string as given. */
static char *uri_path(const char *uri) {
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    char *out = malloc(strlen(p) + 1), *o = out;
    if (!out) return NULL;
    for (; *p; p++) {
        unsigned hex;
        if (p[0] == '%' && p[1] && p[2] && sscanf(p + 1, "%2x", &hex) == 1) {
            *o++ = (char)hex;
            p += 2;
        } else {
            *o++ = *p;
        }
    }
    for (*o = '\0'; o > out + 1 && o[-1] == '/'; o--) o[-1] = '\0';
    return out;
}

static void free_instance(Instance *in) {
    if (!in) return;
    for (int i = 0; i < N_KEYS; i++) {
        Py_XDECREF(in->keys[i].tuple);
        free(in->keys[i].vr);
    }
    drop_slave(in);
    Py_XDECREF(in->cls);
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    free(in->resources);
    free(in);
}

/* The slave module named in resources/slavemodule.txt, with resources first on sys.path. */
static PyObject *load_class(Instance *in) {
    char file[4096], name[512] = "";
    snprintf(file, sizeof file, "%s/slavemodule.txt", in->resources);
    FILE *fh = fopen(file, "r");
    if (!fh || !fgets(name, sizeof name, fh)) {
        if (fh) fclose(fh);
        PyErr_Format(PyExc_FileNotFoundError, "cannot read %s", file);
        return NULL;
    }
    fclose(fh);
    name[strcspn(name, "\r\n \t")] = '\0';
    PyObject *path = PySys_GetObject("path"); /* borrowed */
    PyObject *dir = PyUnicode_FromString(in->resources);
    if (!path || !dir) {
        Py_XDECREF(dir);
        return NULL;
    }
    int present = PySequence_Contains(path, dir);
    if (present == 0) present = PyList_Insert(path, 0, dir) == 0 ? 1 : -1;
    Py_DECREF(dir);
    if (present < 0) return NULL;
    PyObject *module = PyImport_ImportModule(name);
    if (!module) return NULL;
    PyObject *cls = find_class(module);
    Py_DECREF(module);
    if (!cls) PyErr_Format(PyExc_LookupError, "module %s has no Fmi2Slave class", name);
    return cls;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuGUID;
    if (!functions) return NULL;
    Instance *in = calloc(1, sizeof *in);
    if (!in) return NULL;
    in->cb = *functions;
    in->logging = loggingOn != fmi2False;
    in->visible = visible != fmi2False;
    in->last_ok = Py_NAN;
    in->name = strdup(instanceName ? instanceName : "");
    if (!instanceName || !fmuResourceLocation) {
        in->logging = 1;
        log_msg(in, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: %s is NULL",
                instanceName ? "fmuResourceLocation" : "instanceName");
        free_instance(in);
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        in->logging = 1;
        log_msg(in, fmi2Error, "logStatusError", "fmi2Instantiate: %s is a co-simulation FMU "
                "(fmuType %d requested)", in->name, (int)fmuType);
        free_instance(in);
        return NULL;
    }
#if PY_VERSION_HEX >= 0x030B0000
    if ((Py_Version >> 16) != (PY_VERSION_HEX >> 16)) { /* another C API: refuse, not crash */
        in->logging = 1;
        log_msg(in, fmi2Error, "logStatusError", "fmi2Instantiate: %s was built for Python "
                "%d.%d, the host process runs Python %lu.%lu", in->name, PY_MAJOR_VERSION,
                PY_MINOR_VERSION, Py_Version >> 24, (Py_Version >> 16) & 0xff);
        free_instance(in);
        return NULL;
    }
#endif
    in->resources = uri_path(fmuResourceLocation);
    if (!in->name || !in->resources) {
        free_instance(in);
        return NULL;
    }
    pthread_once(&python_once, start_python);
    PyGILState_STATE g = PyGILState_Ensure();
    int ok = (in->cls = load_class(in)) != NULL && make_slave(in) == 0;
    if (!ok) {
        /* whatever loggingOn says: without an instance there is no later call to fail */
        in->logging = 1;
        py_error(in, "fmi2Instantiate");
        free_instance(in);
        in = NULL;
    }
    PyGILState_Release(g);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c || !Py_IsInitialized()) return;
    PyGILState_STATE g = PyGILState_Ensure();
    free_instance(c);
    PyGILState_Release(g);
}

/* ------------------------------------------------------------------ calls */
#define ENTER(c)                                                                            \
    Instance *in = (Instance *)(c);                                                         \
    if (!in) return fmi2Error;                                                              \
    PyGILState_STATE gil_ = PyGILState_Ensure();                                            \
    fmi2Status st_ = fmi2OK
#define LEAVE()                                                                             \
    do {                                                                                    \
        drain(in);                                                                          \
        PyGILState_Release(gil_);                                                           \
        return st_;                                                                         \
    } while (0)

/* Call a bound method; a new reference or NULL (then st_ says why). */
static PyObject *call(Instance *in, int m, PyObject *const *args, size_t n, fmi2Status *st,
                      const char *name) {
    if (!in->method[m]) { /* fmi2Reset could not make a new instance */
        log_msg(in, fmi2Error, "logStatusError", "%s: no model instance (fmi2Reset failed)",
                name);
        *st = fmi2Error;
        return NULL;
    }
    PyObject *r = PyObject_Vectorcall(in->method[m], args, n, NULL);
    if (!r) *st = py_error(in, name);
    return r;
}

static fmi2Status plain(fmi2Component c, int m, const char *name) {
    ENTER(c);
    PyObject *r = call(in, m, NULL, 0, &st_, name);
    Py_XDECREF(r);
    LEAVE();
}

/* The value references as a tuple of ints, kept per instance for the next call alike. */
static PyObject *vr_tuple(Instance *in, const fmi2ValueReference vr[], size_t n) {
    for (int i = 0; i < N_KEYS; i++) {
        VrKey *k = &in->keys[i];
        if (k->tuple && k->n == n && memcmp(k->vr, vr, n * sizeof *vr) == 0) {
            Py_INCREF(k->tuple);
            return k->tuple;
        }
    }
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    if (!t) return NULL;
    for (size_t i = 0; i < n; i++) {
        PyObject *v = PyLong_FromUnsignedLong(vr[i]);
        if (!v) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, (Py_ssize_t)i, v);
    }
    fmi2ValueReference *copy = n ? malloc(n * sizeof *vr) : NULL;
    if (n && !copy) return t; /* not kept */
    VrKey *k = &in->keys[in->next_key++ % N_KEYS];
    Py_XDECREF(k->tuple);
    free(k->vr);
    if (n) memcpy(copy, vr, n * sizeof *vr);
    k->vr = copy;
    k->n = n;
    k->tuple = t;
    Py_INCREF(t);
    return t;
}

static int check_args(Instance *in, const char *name, const void *vr, size_t nvr,
                      const void *value) {
    if (nvr && (!vr || !value)) {
        log_msg(in, fmi2Error, "logStatusError", "%s: %s is NULL for %zu values", name,
                vr ? "the value array" : "the value-reference array", nvr);
        return 0;
    }
    return 1;
}

typedef enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING } VType;

static PyObject *to_python(VType t, const void *values, size_t i) {
    switch (t) {
    case T_REAL: return PyFloat_FromDouble(((const fmi2Real *)values)[i]);
    case T_INTEGER: return PyLong_FromLong(((const fmi2Integer *)values)[i]);
    case T_BOOLEAN: return PyBool_FromLong(((const fmi2Boolean *)values)[i] != fmi2False);
    default: {
        const char *s = ((const fmi2String *)values)[i];
        if (!s) Py_RETURN_NONE;
        return PyUnicode_DecodeUTF8(s, (Py_ssize_t)strlen(s), "replace");
    }
    }
}

static fmi2Status set_values(fmi2Component c, int m, VType t, const fmi2ValueReference vr[],
                             size_t nvr, const void *values, const char *name) {
    ENTER(c);
    if (!check_args(in, name, vr, nvr, values)) {
        st_ = fmi2Error;
        LEAVE();
    }
    PyObject *keys = vr_tuple(in, vr, nvr), *list = PyList_New((Py_ssize_t)nvr);
    int ok = keys && list;
    for (size_t i = 0; ok && i < nvr; i++) {
        PyObject *v = to_python(t, values, i);
        if (!v) ok = 0;
        else PyList_SET_ITEM(list, (Py_ssize_t)i, v);
    }
    if (ok) {
        PyObject *args[] = {keys, list};
        Py_XDECREF(call(in, m, args, 2, &st_, name));
    } else {
        st_ = py_error(in, name);
    }
    Py_XDECREF(keys);
    Py_XDECREF(list);
    LEAVE();
}

static int from_python(VType t, PyObject *v, void *values, size_t i) {
    switch (t) {
    case T_REAL:
        ((fmi2Real *)values)[i] = PyFloat_CheckExact(v) ? PyFloat_AS_DOUBLE(v)
                                                        : PyFloat_AsDouble(v);
        break;
    case T_INTEGER: {
        long x = PyLong_AsLong(v);
        if (!PyErr_Occurred() && (x < INT32_MIN || x > INT32_MAX))
            PyErr_Format(PyExc_OverflowError, "%ld is out of the fmi2Integer range", x);
        ((fmi2Integer *)values)[i] = (fmi2Integer)x;
        break;
    }
    case T_BOOLEAN: {
        int b = PyObject_IsTrue(v);
        ((fmi2Boolean *)values)[i] = b > 0 ? fmi2True : fmi2False;
        break;
    }
    default:
        if (v == Py_None) {
            ((fmi2String *)values)[i] = NULL;
        } else if (!PyUnicode_Check(v)) {
            PyErr_Format(PyExc_TypeError, "a String value must be a str, not %s",
                         Py_TYPE(v)->tp_name);
        } else {
            ((fmi2String *)values)[i] = PyUnicode_AsUTF8(v);
        }
    }
    return PyErr_Occurred() ? -1 : 0;
}

static fmi2Status get_values(fmi2Component c, int m, VType t, const fmi2ValueReference vr[],
                             size_t nvr, void *values, const char *name) {
    ENTER(c);
    if (!check_args(in, name, vr, nvr, values)) {
        st_ = fmi2Error;
        LEAVE();
    }
    PyObject *keys = vr_tuple(in, vr, nvr);
    if (!keys) {
        st_ = py_error(in, name);
        LEAVE();
    }
    PyObject *r = call(in, m, &keys, 1, &st_, name);
    Py_DECREF(keys);
    if (!r) LEAVE();
    PyObject *seq = PySequence_Fast(r, "the values must be a sequence");
    if (seq && (size_t)PySequence_Fast_GET_SIZE(seq) != nvr) {
        PyErr_Format(PyExc_ValueError, "%zd values for %zu value references",
                     PySequence_Fast_GET_SIZE(seq), nvr);
        Py_CLEAR(seq);
    }
    PyObject **items = seq ? PySequence_Fast_ITEMS(seq) : NULL;
    for (size_t i = 0; items && i < nvr; i++)
        if (from_python(t, items[i], values, i) < 0) items = NULL;
    if (!items) st_ = py_error(in, name);
    else if (t == T_STRING) Py_XSETREF(in->strings, Py_NewRef(seq)); /* keeps the char* */
    Py_XDECREF(seq);
    Py_DECREF(r);
    LEAVE();
}

/* ------------------------------------------------------------------ FMI 2.0 functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = (Instance *)c;
    if (!in) return fmi2Error;
    for (size_t i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    in->logging = loggingOn != fmi2False;
    if (nCategories && categories) {
        in->categories = calloc(nCategories, sizeof *in->categories);
        if (!in->categories) return fmi2Error;
        for (size_t i = 0; i < nCategories; i++)
            if (categories[i]) in->categories[in->n_categories++] = strdup(categories[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER(c);
    PyObject *start = PyFloat_FromDouble(startTime);
    PyObject *stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : Py_NewRef(Py_None);
    PyObject *tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : Py_NewRef(Py_None);
    if (start && stop && tol) {
        PyObject *args[] = {start, stop, tol};
        Py_XDECREF(call(in, M_SETUP, args, 3, &st_, "fmi2SetupExperiment"));
    } else {
        st_ = py_error(in, "fmi2SetupExperiment");
    }
    Py_XDECREF(start);
    Py_XDECREF(stop);
    Py_XDECREF(tol);
    LEAVE();
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return plain(c, M_ENTER_INIT, "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return plain(c, M_EXIT_INIT, "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) { return plain(c, M_TERMINATE, "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) {
    ENTER(c);
    if (make_slave(in) != 0) {
        st_ = py_error(in, "fmi2Reset");
        drop_slave(in); /* every later call is refused: no instance */
    }
    in->last_ok = Py_NAN;
    in->discarded = 0;
    LEAVE();
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(c);
    PyObject *t = PyFloat_FromDouble(currentCommunicationPoint);
    PyObject *h = PyFloat_FromDouble(communicationStepSize);
    PyObject *r = NULL;
    if (t && h) {
        PyObject *args[] = {t, h};
        r = call(in, M_DO_STEP, args, 2, &st_, "fmi2DoStep");
    } else {
        st_ = py_error(in, "fmi2DoStep");
    }
    if (r) {
        int ok = PyObject_IsTrue(r);
        if (ok < 0) {
            st_ = py_error(in, "fmi2DoStep");
        } else if (ok) {
            in->last_ok = currentCommunicationPoint + communicationStepSize;
            in->discarded = 0;
        } else {
            in->last_ok = currentCommunicationPoint;
            in->discarded = 1;
            st_ = fmi2Discard;
        }
    }
    Py_XDECREF(r);
    Py_XDECREF(t);
    Py_XDECREF(h);
    LEAVE();
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *in = (Instance *)c;
    if (in) log_msg(in, fmi2Error, "logStatusError", "fmi2CancelStep is not supported");
    return fmi2Error;
}

#define SETTER(Name, T, m, ctype)                                                            \
    fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,     \
                             const ctype value[]) {                                          \
        return set_values(c, m, T, vr, nvr, value, "fmi2Set" #Name);                         \
    }
#define GETTER(Name, T, m, ctype)                                                            \
    fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,     \
                             ctype value[]) {                                                \
        return get_values(c, m, T, vr, nvr, value, "fmi2Get" #Name);                         \
    }
SETTER(Real, T_REAL, M_SET_REAL, fmi2Real)
SETTER(Integer, T_INTEGER, M_SET_INTEGER, fmi2Integer)
SETTER(Boolean, T_BOOLEAN, M_SET_BOOLEAN, fmi2Boolean)
SETTER(String, T_STRING, M_SET_STRING, fmi2String)
GETTER(Real, T_REAL, M_GET_REAL, fmi2Real)
GETTER(Integer, T_INTEGER, M_GET_INTEGER, fmi2Integer)
GETTER(Boolean, T_BOOLEAN, M_GET_BOOLEAN, fmi2Boolean)
GETTER(String, T_STRING, M_GET_STRING, fmi2String)

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER(c);
    if (!state) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2GetFMUstate: the FMUstate* is NULL");
        st_ = fmi2Error;
        LEAVE();
    }
    PyObject *s = call(in, M_GET_STATE, NULL, 0, &st_, "fmi2GetFMUstate");
    if (s) {
        PyObject *old = (PyObject *)*state; /* FMI: an existing state is overwritten */
        *state = (fmi2FMUstate)s;
        Py_XDECREF(old);
    }
    LEAVE();
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    ENTER(c);
    if (!state) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2SetFMUstate: the FMU state is NULL");
        st_ = fmi2Error;
        LEAVE();
    }
    PyObject *arg = (PyObject *)state;
    Py_XDECREF(call(in, M_SET_STATE, &arg, 1, &st_, "fmi2SetFMUstate"));
    LEAVE();
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    ENTER(c);
    if (state) Py_CLEAR(*(PyObject **)state);
    LEAVE();
}

/* The bytes of a state (the class's static _fmu_state_to_bytes); a new reference or NULL. */
static PyObject *state_bytes(Instance *in, fmi2FMUstate state, const char *name,
                             fmi2Status *st) {
    if (!state) {
        log_msg(in, fmi2Error, "logStatusError", "%s: the FMU state is NULL", name);
        *st = fmi2Error;
        return NULL;
    }
    PyObject *b = PyObject_CallMethod(in->cls, "_fmu_state_to_bytes", "(O)", (PyObject *)state);
    if (b && !PyBytes_Check(b)) {
        Py_CLEAR(b);
        PyErr_SetString(PyExc_TypeError, "_fmu_state_to_bytes must return bytes");
    }
    if (!b) *st = py_error(in, name);
    return b;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    ENTER(c);
    PyObject *b = state_bytes(in, state, "fmi2SerializedFMUstateSize", &st_);
    if (b && size) *size = (size_t)PyBytes_GET_SIZE(b);
    Py_XDECREF(b);
    LEAVE();
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[],
                                 size_t size) {
    ENTER(c);
    PyObject *b = state_bytes(in, state, "fmi2SerializeFMUstate", &st_);
    if (b) {
        size_t n = (size_t)PyBytes_GET_SIZE(b);
        if (!serializedState || size < n) {
            log_msg(in, fmi2Error, "logStatusError",
                    "fmi2SerializeFMUstate: the buffer holds %zu bytes, the state needs %zu",
                    serializedState ? size : 0, n);
            st_ = fmi2Error;
        } else {
            memcpy(serializedState, PyBytes_AS_STRING(b), n);
        }
    }
    Py_XDECREF(b);
    LEAVE();
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *state) {
    ENTER(c);
    if (!state || (size && !serializedState)) {
        log_msg(in, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: a NULL argument");
        st_ = fmi2Error;
        LEAVE();
    }
    PyObject *b = PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size);
    PyObject *s = b ? PyObject_CallMethod(in->cls, "_fmu_state_from_bytes", "(O)", b) : NULL;
    Py_XDECREF(b);
    if (!s) {
        st_ = py_error(in, "fmi2DeSerializeFMUstate");
    } else {
        PyObject *old = (PyObject *)*state;
        *state = (fmi2FMUstate)s;
        Py_XDECREF(old);
    }
    LEAVE();
}

/* ------------------------------------------------------------------ not supported */
static fmi2Status unsupported(fmi2Component c, const char *name, fmi2Status st) {
    Instance *in = (Instance *)c;
    if (in) log_msg(in, st, status_category(st), "%s is not supported", name);
    return st;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", fmi2Error);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", fmi2Error);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", fmi2Error);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus", fmi2Error);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *in = (Instance *)c;
    if (in && value && s == fmi2LastSuccessfulTime) {
        *value = in->last_ok;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus for this status kind", fmi2Discard);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", fmi2Discard);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (c && value && s == fmi2Terminated) {
        /* after a discarded step: a host that cannot shorten it (FMPy's simulate_fmu) stops
         * instead of repeating it forever */
        *value = ((Instance *)c)->discarded ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetBooleanStatus for this status kind", fmi2Discard);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus", fmi2Discard);
}
