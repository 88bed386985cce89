/*
 * ShellTire's FMI 2.0 co-simulation layer: embeds CPython and drives a
 * pythonfmu Fmi2Slave through the adapter module fmi2_capi.py (shipped in
 * the FMU's resources/).  See README.md beside this file for the protocol.
 *
 * The library is not linked against libpython, and it does not use Python.h
 * either: every Python C-API function it needs is looked up at run time with
 * dlsym, first in the process's global scope (a Python host, or a C host that
 * preloaded libpython), otherwise in the libpython whose path was recorded at
 * build time (or $SHELLTIRE_LIBPYTHON), opened with RTLD_GLOBAL so that
 * extension modules (numpy, ...) find the interpreter's symbols.  Only the
 * functions' documented signatures are relied upon, no object layout.
 */
#define _GNU_SOURCE
#include "fmi2_abi.h"

#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#ifndef SHELLTIRE_LIBPYTHON
#define SHELLTIRE_LIBPYTHON ""
#endif

/* ------------------------------------------------------------------------ */
/* The part of the Python C API used here, resolved at run time.            */

typedef struct PyObjectOpaque PyObject; /* never dereferenced */
typedef ssize_t Py_ssize;

static struct {
    int (*Py_IsInitialized)(void);
    void (*Py_InitializeEx)(int);
    void *(*PyEval_SaveThread)(void);
    int (*PyGILState_Ensure)(void);
    void (*PyGILState_Release)(int);
    PyObject *(*PyImport_ImportModule)(const char *);
    PyObject *(*PyObject_GetAttrString)(PyObject *, const char *);
    PyObject *(*PyObject_CallObject)(PyObject *, PyObject *);
    PyObject *(*PyObject_Str)(PyObject *);
    void (*Py_IncRef)(PyObject *);
    void (*Py_DecRef)(PyObject *);
    PyObject *(*PyTuple_New)(Py_ssize);
    int (*PyTuple_SetItem)(PyObject *, Py_ssize, PyObject *);
    PyObject *(*PyTuple_GetItem)(PyObject *, Py_ssize);
    Py_ssize (*PyTuple_Size)(PyObject *);
    PyObject *(*PyList_New)(Py_ssize);
    int (*PyList_SetItem)(PyObject *, Py_ssize, PyObject *);
    int (*PyList_Insert)(PyObject *, Py_ssize, PyObject *);
    Py_ssize (*PySequence_Size)(PyObject *);
    PyObject *(*PySequence_GetItem)(PyObject *, Py_ssize);
    int (*PySequence_Contains)(PyObject *, PyObject *);
    PyObject *(*PyLong_FromLong)(long);
    PyObject *(*PyLong_FromUnsignedLong)(unsigned long);
    long (*PyLong_AsLong)(PyObject *);
    PyObject *(*PyFloat_FromDouble)(double);
    double (*PyFloat_AsDouble)(PyObject *);
    PyObject *(*PyBool_FromLong)(long);
    PyObject *(*PyUnicode_DecodeUTF8)(const char *, Py_ssize, const char *);
    const char *(*PyUnicode_AsUTF8)(PyObject *);
    PyObject *(*PyBytes_FromStringAndSize)(const char *, Py_ssize);
    int (*PyBytes_AsStringAndSize)(PyObject *, char **, Py_ssize *);
    PyObject *(*PyErr_Occurred)(void);
    void (*PyErr_Fetch)(PyObject **, PyObject **, PyObject **);
    void (*PyErr_NormalizeException)(PyObject **, PyObject **, PyObject **);
    void (*PyErr_Clear)(void);
    PyObject *(*PySys_GetObject)(const char *);
} P;

#define API_ENTRY(name) {#name, (void **)&P.name}
static const struct {
    const char *name;
    void **slot;
} api_table[] = {
    API_ENTRY(Py_IsInitialized), API_ENTRY(Py_InitializeEx), API_ENTRY(PyEval_SaveThread),
    API_ENTRY(PyGILState_Ensure), API_ENTRY(PyGILState_Release), API_ENTRY(PyImport_ImportModule),
    API_ENTRY(PyObject_GetAttrString), API_ENTRY(PyObject_CallObject), API_ENTRY(PyObject_Str),
    API_ENTRY(Py_IncRef), API_ENTRY(Py_DecRef), API_ENTRY(PyTuple_New), API_ENTRY(PyTuple_SetItem),
    API_ENTRY(PyTuple_GetItem), API_ENTRY(PyTuple_Size), API_ENTRY(PyList_New), API_ENTRY(PyList_SetItem),
    API_ENTRY(PyList_Insert), API_ENTRY(PySequence_Size), API_ENTRY(PySequence_GetItem),
    API_ENTRY(PySequence_Contains), API_ENTRY(PyLong_FromLong), API_ENTRY(PyLong_FromUnsignedLong),
    API_ENTRY(PyLong_AsLong), API_ENTRY(PyFloat_FromDouble), API_ENTRY(PyFloat_AsDouble),
    API_ENTRY(PyBool_FromLong), API_ENTRY(PyUnicode_DecodeUTF8), API_ENTRY(PyUnicode_AsUTF8),
    API_ENTRY(PyBytes_FromStringAndSize), API_ENTRY(PyBytes_AsStringAndSize), API_ENTRY(PyErr_Occurred),
    API_ENTRY(PyErr_Fetch), API_ENTRY(PyErr_NormalizeException), API_ENTRY(PyErr_Clear),
    API_ENTRY(PySys_GetObject),
};
#undef API_ENTRY

static pthread_mutex_t g_init_lock = PTHREAD_MUTEX_INITIALIZER;
static int g_ready = 0;

static int resolve_api(void *handle, char *err, size_t errlen)
{
    for (size_t i = 0; i < sizeof api_table / sizeof api_table[0]; ++i) {
        void *sym = dlsym(handle, api_table[i].name);
        if (sym == NULL) {
            snprintf(err, errlen, "Python C-API symbol %s not found", api_table[i].name);
            return -1;
        }
        *api_table[i].slot = sym;
    }
    return 0;
}

/* Make sure the Python API is resolved and an interpreter runs; 0 on success. */
static int ensure_interpreter(char *err, size_t errlen)
{
    int rc = 0;
    pthread_mutex_lock(&g_init_lock);
    if (!g_ready) {
        void *handle = RTLD_DEFAULT;
        if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
            const char *candidates[3];
            int n = 0;
            const char *env = getenv("SHELLTIRE_LIBPYTHON");
            if (env != NULL && env[0] != '\0') candidates[n++] = env;
            if (SHELLTIRE_LIBPYTHON[0] != '\0') candidates[n++] = SHELLTIRE_LIBPYTHON;
            handle = NULL;
            char tried[1024] = "";
            for (int i = 0; i < n && handle == NULL; ++i) {
                handle = dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL);
                if (handle == NULL) {
                    size_t used = strlen(tried);
                    snprintf(tried + used, sizeof tried - used, "%s%s", used ? "; " : "", dlerror());
                }
            }
            if (handle == NULL) {
                snprintf(err, errlen,
                         "no Python interpreter in the process and none could be loaded (%s); "
                         "preload libpython (LD_PRELOAD) or set SHELLTIRE_LIBPYTHON",
                         n ? tried : "no libpython path recorded");
                rc = -1;
                goto done;
            }
        }
        if (resolve_api(handle, err, errlen) != 0) {
            rc = -1;
            goto done;
        }
        if (!P.Py_IsInitialized()) {
            /* A C host: start the interpreter once, never finalize it, and give
             * the GIL away so that every call (from any thread) takes it with
             * PyGILState_Ensure like in a Python host. */
            P.Py_InitializeEx(0);
            if (!P.Py_IsInitialized()) {
                snprintf(err, errlen, "Py_InitializeEx failed");
                rc = -1;
                goto done;
            }
            (void)P.PyEval_SaveThread();
        }
        g_ready = 1;
    }
done:
    pthread_mutex_unlock(&g_init_lock);
    return rc;
}

/* ------------------------------------------------------------------------ */
/* Instances                                                                */

#define INSTANCE_MAGIC 0x53544952u /* "STIR" */

typedef struct {
    uint32_t magic;
    char *name;
    fmi2CallbackFunctions cb;
    PyObject *adapter;
    PyObject *strings;       /* keeps fmi2GetString results alive until the next call */
    PyObject *status_string; /* same for fmi2GetStringStatus */
    PyObject *ser_bytes;     /* serialization cached between SerializedFMUstateSize and SerializeFMUstate */
    fmi2FMUstate ser_state;
    PyObject **states;       /* FMU states handed out and not yet freed */
    size_t n_states, cap_states;
} Instance;

static void log_text(const Instance *inst, fmi2Status status, const char *category, const char *text)
{
    if (inst != NULL && inst->cb.logger != NULL) {
        /* The message is passed as the format itself, with every '%' doubled, and no
         * variadic arguments: a host that formats it (as FMI 2.0 says) prints the text,
         * and a host that cannot format variadic calls (a ctypes callback without
         * fmpy's process-wide logger proxy) still receives the whole text. */
        size_t n = strlen(text), k = 0;
        char *esc = (char *)malloc(2 * n + 1);
        if (esc == NULL) {
            inst->cb.logger(inst->cb.componentEnvironment, inst->name ? inst->name : "", status,
                            category ? category : "logAll", "(out of memory formatting a log message)");
            return;
        }
        for (size_t i = 0; i < n; i++) {
            if (text[i] == '%')
                esc[k++] = '%';
            esc[k++] = text[i];
        }
        esc[k] = '\0';
        inst->cb.logger(inst->cb.componentEnvironment, inst->name ? inst->name : "", status,
                        category ? category : "logAll", esc);
        free(esc);
    } else {
        fprintf(stderr, "[%s] %s: %s\n", inst && inst->name ? inst->name : "shelltire-fmi2",
                category ? category : "logAll", text);
    }
}

static void log_fmt(const Instance *inst, fmi2Status status, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void log_fmt(const Instance *inst, fmi2Status status, const char *fmt, ...)
{
    char buf[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    const char *cat = status == fmi2OK        ? "logAll"
                      : status == fmi2Warning ? "logStatusWarning"
                      : status == fmi2Discard ? "logStatusDiscard"
                      : status == fmi2Error   ? "logStatusError"
                                              : "logStatusFatal";
    log_text(inst, status, cat, buf);
}

static void xdecref(PyObject **o)
{
    if (*o != NULL) {
        P.Py_DecRef(*o);
        *o = NULL;
    }
}

/* The pending Python exception as "Type: message", then cleared. GIL held. */
static void fetch_error(char *buf, size_t len)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    if (P.PyErr_Occurred() == NULL) {
        snprintf(buf, len, "unknown error (no Python exception set)");
        return;
    }
    P.PyErr_Fetch(&type, &value, &tb);
    P.PyErr_NormalizeException(&type, &value, &tb);
    const char *tname = "Exception";
    PyObject *tn = type ? P.PyObject_GetAttrString(type, "__name__") : NULL;
    if (tn != NULL) {
        const char *s = P.PyUnicode_AsUTF8(tn);
        if (s) tname = s;
    }
    PyObject *msg = value ? P.PyObject_Str(value) : NULL;
    const char *m = msg ? P.PyUnicode_AsUTF8(msg) : NULL;
    snprintf(buf, len, "%s: %s", tname, m ? m : "(no message)");
    P.PyErr_Clear();
    xdecref(&msg);
    xdecref(&tn);
    xdecref(&type);
    xdecref(&value);
    xdecref(&tb);
}

static void log_python_error(const Instance *inst, const char *fname)
{
    char err[1536];
    fetch_error(err, sizeof err);
    log_fmt(inst, fmi2Error, "%s: %s", fname, err);
}

/* Forward the adapter's pending log records. GIL held. */
static void drain_logs(Instance *inst, PyObject *source)
{
    if (source == NULL) return;
    PyObject *meth = P.PyObject_GetAttrString(source, "drain_logs");
    PyObject *records = meth ? P.PyObject_CallObject(meth, NULL) : NULL;
    xdecref(&meth);
    if (records == NULL) {
        log_python_error(inst, "drain_logs");
        return;
    }
    Py_ssize n = P.PySequence_Size(records);
    for (Py_ssize i = 0; i < n; ++i) {
        PyObject *rec = P.PySequence_GetItem(records, i);
        PyObject *st = rec ? P.PySequence_GetItem(rec, 0) : NULL;
        PyObject *cat = rec ? P.PySequence_GetItem(rec, 1) : NULL;
        PyObject *msg = rec ? P.PySequence_GetItem(rec, 2) : NULL;
        if (st && cat && msg) {
            long status = P.PyLong_AsLong(st);
            const char *c = P.PyUnicode_AsUTF8(cat);
            const char *m = P.PyUnicode_AsUTF8(msg);
            if (status < fmi2OK || status > fmi2Fatal) status = fmi2Error;
            if (c && m) log_text(inst, (fmi2Status)status, c, m);
        }
        if (P.PyErr_Occurred()) log_python_error(inst, "drain_logs");
        xdecref(&msg);
        xdecref(&cat);
        xdecref(&st);
        xdecref(&rec);
    }
    if (n < 0) log_python_error(inst, "drain_logs");
    xdecref(&records);
}

/* A tuple from n new references (stolen); NULL, with everything released, if one is NULL. */
static PyObject *make_args(int n, ...)
{
    PyObject *items[8];
    va_list ap;
    int bad = 0;
    va_start(ap, n);
    for (int i = 0; i < n; ++i) {
        items[i] = va_arg(ap, PyObject *);
        if (items[i] == NULL) bad = 1;
    }
    va_end(ap);
    PyObject *t = bad ? NULL : P.PyTuple_New(n);
    if (t == NULL) {
        for (int i = 0; i < n; ++i) xdecref(&items[i]);
        return NULL;
    }
    for (int i = 0; i < n; ++i) P.PyTuple_SetItem(t, i, items[i]);
    return t;
}

/*
 * One adapter method call: args is a new reference (stolen; NULL with
 * have_args means building the arguments failed).  The result is an int
 * status or (status, payload); *payload (if asked for) receives a new
 * reference or NULL.  GIL held.
 */
static fmi2Status call_adapter(Instance *inst, const char *fname, const char *method, int have_args,
                               PyObject *args, PyObject **payload)
{
    if (payload) *payload = NULL;
    if (have_args && args == NULL) {
        log_python_error(inst, fname);
        return fmi2Error;
    }
    PyObject *meth = P.PyObject_GetAttrString(inst->adapter, method);
    PyObject *res = meth ? P.PyObject_CallObject(meth, args) : NULL;
    xdecref(&meth);
    xdecref(&args);
    if (res == NULL) {
        log_python_error(inst, fname);
        return fmi2Error;
    }
    long status;
    Py_ssize n = P.PyTuple_Size(res);
    if (n < 0) { /* not a tuple: a bare status */
        P.PyErr_Clear();
        status = P.PyLong_AsLong(res);
    } else {
        PyObject *st = n >= 1 ? P.PyTuple_GetItem(res, 0) : NULL; /* borrowed */
        status = st ? P.PyLong_AsLong(st) : -1;
        if (payload && n >= 2) {
            *payload = P.PyTuple_GetItem(res, 1);
            if (*payload) P.Py_IncRef(*payload);
        }
    }
    if (P.PyErr_Occurred() || status < fmi2OK || status > fmi2Fatal) {
        if (P.PyErr_Occurred()) P.PyErr_Clear();
        log_fmt(inst, fmi2Error, "%s: adapter method %s returned an invalid status", fname, method);
        xdecref(&res);
        if (payload) xdecref(payload);
        return fmi2Error;
    }
    xdecref(&res);
    return (fmi2Status)status;
}

static int check_instance(Instance *inst, const char *fname)
{
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) {
        fprintf(stderr, "shelltire-fmi2: %s called with an invalid fmi2Component\n", fname);
        return 0;
    }
    if (!g_ready || !P.Py_IsInitialized()) {
        log_fmt(inst, fmi2Error, "%s: the Python interpreter is not running (any more)", fname);
        return 0;
    }
    return 1;
}

/* Entry/exit of every call that reaches Python. */
#define ENTER(fname)                                  \
    Instance *inst = (Instance *)c;                   \
    if (!check_instance(inst, fname)) return fmi2Error; \
    int gil_ = P.PyGILState_Ensure();                 \
    xdecref(&inst->strings);                          \
    xdecref(&inst->status_string)
#define LEAVE(status)                     \
    do {                                  \
        drain_logs(inst, inst->adapter);  \
        P.PyGILState_Release(gil_);       \
        return (status);                  \
    } while (0)

#define REQUIRE(cond, fname, what)                                      \
    do {                                                                \
        if (!(cond)) {                                                  \
            log_fmt(inst, fmi2Error, "%s: %s", fname, what);            \
            LEAVE(fmi2Error);                                           \
        }                                                               \
    } while (0)

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject *list = P.PyList_New((Py_ssize)nvr);
    if (list == NULL) return NULL;
    for (size_t i = 0; i < nvr; ++i) {
        PyObject *v = P.PyLong_FromUnsignedLong(vr[i]);
        if (v == NULL) {
            xdecref(&list);
            return NULL;
        }
        P.PyList_SetItem(list, (Py_ssize)i, v);
    }
    return list;
}

/* ------------------------------------------------------------------------ */
/* Resource location                                                         */

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* file:///p, file://localhost/p, file:/p (percent-decoded) or a plain path -> malloc'd path. */
static char *resource_dir_from_location(const char *loc)
{
    const char *p;
    int is_uri = 1;
    if (strncmp(loc, "file://", 7) == 0) {
        p = loc + 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
        if (p[0] != '/') return NULL; /* a remote host */
    } else if (strncmp(loc, "file:", 5) == 0) {
        p = loc + 5;
        if (p[0] != '/') return NULL;
    } else if (strstr(loc, "://") != NULL) {
        return NULL; /* another URI scheme */
    } else {
        p = loc;
        is_uri = 0;
    }
    size_t n = strlen(p);
    char *out = malloc(n + 1);
    if (out == NULL) return NULL;
    size_t j = 0;
    for (size_t i = 0; i < n; ++i) {
        if (is_uri && p[i] == '%' && i + 2 < n && hexval(p[i + 1]) >= 0 && hexval(p[i + 2]) >= 0) {
            out[j++] = (char)(hexval(p[i + 1]) * 16 + hexval(p[i + 2]));
            i += 2;
        } else if (is_uri && (p[i] == '?' || p[i] == '#')) {
            break;
        } else {
            out[j++] = p[i];
        }
    }
    out[j] = '\0';
    while (j > 1 && out[j - 1] == '/') out[--j] = '\0';
    if (j == 0 || memchr(out, '\0', j) != NULL) {
        free(out);
        return NULL;
    }
    return out;
}

/* ------------------------------------------------------------------------ */
/* Common functions                                                          */

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *inst = calloc(1, sizeof *inst);
    if (inst == NULL) return NULL;
    inst->magic = INSTANCE_MAGIC;
    if (functions != NULL) inst->cb = *functions;
    inst->name = strdup(instanceName ? instanceName : "");
    char *resdir = NULL;
    char err[1024];

    if (functions == NULL || functions->logger == NULL) {
        log_fmt(inst, fmi2Error, "fmi2Instantiate: no callback functions / logger given");
        goto fail;
    }
    if (instanceName == NULL || instanceName[0] == '\0') {
        log_fmt(inst, fmi2Error, "fmi2Instantiate: instanceName is empty");
        goto fail;
    }
    if (fmuType != fmi2CoSimulation) {
        log_fmt(inst, fmi2Error, "fmi2Instantiate: fmuType %d is not supported: this FMU is co-simulation only",
                (int)fmuType);
        goto fail;
    }
    if (fmuGUID == NULL) {
        log_fmt(inst, fmi2Error, "fmi2Instantiate: fmuGUID is NULL");
        goto fail;
    }
    if (fmuResourceLocation == NULL ||
        (resdir = resource_dir_from_location(fmuResourceLocation)) == NULL) {
        log_fmt(inst, fmi2Error, "fmi2Instantiate: unusable fmuResourceLocation '%s' (a local file: URI or path)",
                fmuResourceLocation ? fmuResourceLocation : "(null)");
        goto fail;
    }
    if (ensure_interpreter(err, sizeof err) != 0) {
        log_fmt(inst, fmi2Fatal, "fmi2Instantiate: %s", err);
        goto fail;
    }

    int gil = P.PyGILState_Ensure();
    PyObject *status_obj = NULL;
    /* resources dir first on sys.path (once) */
    PyObject *path = P.PySys_GetObject("path"); /* borrowed */
    PyObject *dir = P.PyUnicode_DecodeUTF8(resdir, (Py_ssize)strlen(resdir), "surrogateescape");
    int ok = path != NULL && dir != NULL;
    if (ok) {
        int has = P.PySequence_Contains(path, dir);
        if (has == 0) ok = P.PyList_Insert(path, 0, dir) == 0;
        else if (has < 0) ok = 0;
    }
    xdecref(&dir);
    PyObject *module = ok ? P.PyImport_ImportModule("fmi2_capi") : NULL;
    PyObject *func = module ? P.PyObject_GetAttrString(module, "instantiate") : NULL;
    PyObject *args = func ? make_args(5, P.PyUnicode_DecodeUTF8(instanceName, (Py_ssize)strlen(instanceName), "replace"),
                                      P.PyUnicode_DecodeUTF8(resdir, (Py_ssize)strlen(resdir), "surrogateescape"),
                                      P.PyUnicode_DecodeUTF8(fmuGUID, (Py_ssize)strlen(fmuGUID), "replace"),
                                      P.PyBool_FromLong(visible), P.PyBool_FromLong(loggingOn))
                          : NULL;
    PyObject *res = args ? P.PyObject_CallObject(func, args) : NULL;
    xdecref(&args);
    xdecref(&func);
    xdecref(&module);
    if (res == NULL) {
        log_python_error(inst, "fmi2Instantiate");
        P.PyGILState_Release(gil);
        goto fail;
    }
    status_obj = P.PyTuple_GetItem(res, 0);
    long status = status_obj ? P.PyLong_AsLong(status_obj) : -1;
    PyObject *obj = P.PyTuple_GetItem(res, 1);
    if (P.PyErr_Occurred()) {
        log_python_error(inst, "fmi2Instantiate");
        obj = NULL;
        status = fmi2Error;
    }
    if (obj != NULL) {
        P.Py_IncRef(obj);
        drain_logs(inst, obj);
    }
    xdecref(&res);
    if (status != fmi2OK || obj == NULL) {
        xdecref(&obj);
        P.PyGILState_Release(gil);
        goto fail;
    }
    inst->adapter = obj;
    P.PyGILState_Release(gil);
    free(resdir);
    return inst;

fail:
    free(resdir);
    free(inst->name);
    inst->magic = 0;
    free(inst);
    return NULL;
}

static void forget_state(Instance *inst, PyObject *state)
{
    for (size_t i = 0; i < inst->n_states; ++i) {
        if (inst->states[i] == state) {
            inst->states[i] = inst->states[--inst->n_states];
            break;
        }
    }
    if (inst->ser_state == (fmi2FMUstate)state) {
        xdecref(&inst->ser_bytes);
        inst->ser_state = NULL;
    }
}

static int owns_state(const Instance *inst, fmi2FMUstate state)
{
    for (size_t i = 0; i < inst->n_states; ++i)
        if ((fmi2FMUstate)inst->states[i] == state) return 1;
    return 0;
}

static int remember_state(Instance *inst, PyObject *state)
{
    if (inst->n_states == inst->cap_states) {
        size_t cap = inst->cap_states ? 2 * inst->cap_states : 8;
        PyObject **grown = realloc(inst->states, cap * sizeof *grown);
        if (grown == NULL) return -1;
        inst->states = grown;
        inst->cap_states = cap;
    }
    inst->states[inst->n_states++] = state;
    return 0;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) return;
    if (g_ready && P.Py_IsInitialized()) {
        int gil = P.PyGILState_Ensure();
        PyObject *meth = P.PyObject_GetAttrString(inst->adapter, "free");
        PyObject *res = meth ? P.PyObject_CallObject(meth, NULL) : NULL;
        if (res == NULL) log_python_error(inst, "fmi2FreeInstance");
        xdecref(&res);
        xdecref(&meth);
        drain_logs(inst, inst->adapter);
        for (size_t i = 0; i < inst->n_states; ++i) P.Py_DecRef(inst->states[i]);
        xdecref(&inst->ser_bytes);
        xdecref(&inst->strings);
        xdecref(&inst->status_string);
        xdecref(&inst->adapter);
        P.PyGILState_Release(gil);
    }
    inst->magic = 0;
    free(inst->states);
    free(inst->name);
    free(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging");
    REQUIRE(nCategories == 0 || categories != NULL, "fmi2SetDebugLogging", "categories is NULL");
    PyObject *list = P.PyList_New((Py_ssize)nCategories);
    for (size_t i = 0; list != NULL && i < nCategories; ++i) {
        PyObject *s = categories[i] ? P.PyUnicode_DecodeUTF8(categories[i], (Py_ssize)strlen(categories[i]), "replace")
                                    : P.PyUnicode_DecodeUTF8("", 0, "strict");
        if (s == NULL) xdecref(&list);
        else P.PyList_SetItem(list, (Py_ssize)i, s);
    }
    fmi2Status st = call_adapter(inst, "fmi2SetDebugLogging", "set_debug_logging", 1,
                                 make_args(2, P.PyBool_FromLong(loggingOn), list), NULL);
    LEAVE(st);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    ENTER("fmi2SetupExperiment");
    fmi2Status st = call_adapter(inst, "fmi2SetupExperiment", "setup_experiment", 1,
                                 make_args(5, P.PyBool_FromLong(toleranceDefined), P.PyFloat_FromDouble(tolerance),
                                           P.PyFloat_FromDouble(startTime), P.PyBool_FromLong(stopTimeDefined),
                                           P.PyFloat_FromDouble(stopTime)),
                                 NULL);
    LEAVE(st);
}

#define SIMPLE_CALL(fmi_name, method)                                             \
    fmi2Status fmi_name(fmi2Component c)                                          \
    {                                                                             \
        ENTER(#fmi_name);                                                         \
        fmi2Status st = call_adapter(inst, #fmi_name, method, 0, NULL, NULL);     \
        LEAVE(st);                                                                \
    }

SIMPLE_CALL(fmi2EnterInitializationMode, "enter_initialization_mode")
SIMPLE_CALL(fmi2ExitInitializationMode, "exit_initialization_mode")
SIMPLE_CALL(fmi2Terminate, "terminate")

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset");
    xdecref(&inst->ser_bytes);
    inst->ser_state = NULL;
    fmi2Status st = call_adapter(inst, "fmi2Reset", "reset", 0, NULL, NULL);
    LEAVE(st);
}

/* ------------------------------------------------------------------------ */
/* Getting and setting values                                               */

enum value_kind { K_REAL, K_INTEGER, K_BOOLEAN, K_STRING };

static fmi2Status get_values(fmi2Component c, const char *fname, const char *method, enum value_kind kind,
                             const fmi2ValueReference vr[], size_t nvr, void *out)
{
    ENTER(fname);
    if (nvr == 0) LEAVE(fmi2OK);
    REQUIRE(vr != NULL, fname, "value reference array is NULL");
    REQUIRE(out != NULL, fname, "value array is NULL");
    PyObject *values = NULL;
    fmi2Status st = call_adapter(inst, fname, method, 1, make_args(1, vr_list(vr, nvr)), &values);
    if (st >= fmi2Discard) {
        xdecref(&values);
        LEAVE(st);
    }
    if (values == NULL || P.PySequence_Size(values) != (Py_ssize)nvr) {
        if (P.PyErr_Occurred()) P.PyErr_Clear();
        log_fmt(inst, fmi2Error, "%s: adapter returned a wrong number of values", fname);
        xdecref(&values);
        LEAVE(fmi2Error);
    }
    for (size_t i = 0; i < nvr; ++i) {
        PyObject *item = P.PySequence_GetItem(values, (Py_ssize)i);
        if (item == NULL) break;
        switch (kind) {
        case K_REAL: ((fmi2Real *)out)[i] = P.PyFloat_AsDouble(item); break;
        case K_INTEGER: ((fmi2Integer *)out)[i] = (fmi2Integer)P.PyLong_AsLong(item); break;
        case K_BOOLEAN: ((fmi2Boolean *)out)[i] = P.PyLong_AsLong(item) ? 1 : 0; break;
        case K_STRING: {
            char *s = NULL;
            Py_ssize len = 0;
            /* the list (kept in inst->strings) keeps the bytes object alive */
            if (P.PyBytes_AsStringAndSize(item, &s, &len) == 0) ((fmi2String *)out)[i] = s;
            break;
        }
        }
        P.Py_DecRef(item);
        if (P.PyErr_Occurred()) break;
    }
    if (P.PyErr_Occurred()) {
        log_python_error(inst, fname);
        xdecref(&values);
        LEAVE(fmi2Error);
    }
    if (kind == K_STRING) inst->strings = values;
    else xdecref(&values);
    LEAVE(st);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values(c, "fmi2GetReal", "get_real", K_REAL, vr, nvr, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values(c, "fmi2GetInteger", "get_integer", K_INTEGER, vr, nvr, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values(c, "fmi2GetBoolean", "get_boolean", K_BOOLEAN, vr, nvr, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return get_values(c, "fmi2GetString", "get_string", K_STRING, vr, nvr, (void *)value);
}

static fmi2Status set_values(fmi2Component c, const char *fname, const char *method, enum value_kind kind,
                             const fmi2ValueReference vr[], size_t nvr, const void *in)
{
    ENTER(fname);
    if (nvr == 0) LEAVE(fmi2OK);
    REQUIRE(vr != NULL, fname, "value reference array is NULL");
    REQUIRE(in != NULL, fname, "value array is NULL");
    PyObject *list = P.PyList_New((Py_ssize)nvr);
    for (size_t i = 0; list != NULL && i < nvr; ++i) {
        PyObject *v = NULL;
        switch (kind) {
        case K_REAL: v = P.PyFloat_FromDouble(((const fmi2Real *)in)[i]); break;
        case K_INTEGER: v = P.PyLong_FromLong(((const fmi2Integer *)in)[i]); break;
        case K_BOOLEAN: v = P.PyBool_FromLong(((const fmi2Boolean *)in)[i]); break;
        case K_STRING: {
            const char *s = ((const fmi2String *)in)[i];
            if (s == NULL) {
                xdecref(&list);
                log_fmt(inst, fmi2Error, "%s: string value %zu is NULL", fname, i);
                LEAVE(fmi2Error);
            }
            v = P.PyUnicode_DecodeUTF8(s, (Py_ssize)strlen(s), "strict");
            break;
        }
        }
        if (v == NULL) xdecref(&list);
        else P.PyList_SetItem(list, (Py_ssize)i, v);
    }
    fmi2Status st = call_adapter(inst, fname, method, 1, make_args(2, vr_list(vr, nvr), list), NULL);
    LEAVE(st);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values(c, "fmi2SetReal", "set_real", K_REAL, vr, nvr, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values(c, "fmi2SetInteger", "set_integer", K_INTEGER, vr, nvr, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values(c, "fmi2SetBoolean", "set_boolean", K_BOOLEAN, vr, nvr, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values(c, "fmi2SetString", "set_string", K_STRING, vr, nvr, (const void *)value);
}

/* ------------------------------------------------------------------------ */
/* FMU state                                                                 */

/* The end of fmi2GetFMUstate and fmi2DeSerializeFMUstate: the adapter's call returned
 * status st and the new state object (a new reference, or NULL); record it as a state of
 * this instance and put it into *FMUstate, releasing the state that *FMUstate held
 * before (the caller has checked that it is NULL or one of this instance's).  Returns
 * the status for the host; on failure the new state is released and *FMUstate left. */
static fmi2Status hand_over_state(Instance *inst, const char *fname, fmi2Status st, PyObject *state,
                                  fmi2FMUstate *FMUstate)
{
    if (st >= fmi2Discard || state == NULL) {
        xdecref(&state);
        return st >= fmi2Discard ? st : fmi2Error;
    }
    if (remember_state(inst, state) != 0) {
        xdecref(&state);
        log_fmt(inst, fmi2Error, "%s: out of memory", fname);
        return fmi2Error;
    }
    if (*FMUstate != NULL) { /* overwrite the previous state */
        PyObject *old = (PyObject *)*FMUstate;
        forget_state(inst, old);
        P.Py_DecRef(old);
    }
    *FMUstate = (fmi2FMUstate)state;
    return st;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate");
    REQUIRE(FMUstate != NULL, "fmi2GetFMUstate", "FMUstate pointer is NULL");
    REQUIRE(*FMUstate == NULL || owns_state(inst, *FMUstate), "fmi2GetFMUstate",
            "*FMUstate is neither NULL nor a state of this instance");
    PyObject *state = NULL;
    fmi2Status st = call_adapter(inst, "fmi2GetFMUstate", "get_fmu_state", 0, NULL, &state);
    st = hand_over_state(inst, "fmi2GetFMUstate", st, state, FMUstate);   /* (with the GIL held) */
    LEAVE(st);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    ENTER("fmi2SetFMUstate");
    REQUIRE(FMUstate != NULL, "fmi2SetFMUstate", "FMUstate is NULL");
    REQUIRE(owns_state(inst, FMUstate), "fmi2SetFMUstate", "FMUstate is not a (live) state of this instance");
    PyObject *state = (PyObject *)FMUstate;
    P.Py_IncRef(state);
    fmi2Status st = call_adapter(inst, "fmi2SetFMUstate", "set_fmu_state", 1, make_args(1, state), NULL);
    LEAVE(st);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2FreeFMUstate");
    if (FMUstate == NULL || *FMUstate == NULL) LEAVE(fmi2OK);
    REQUIRE(owns_state(inst, *FMUstate), "fmi2FreeFMUstate", "FMUstate is not a (live) state of this instance");
    PyObject *state = (PyObject *)*FMUstate;
    forget_state(inst, state);
    P.Py_DecRef(state);
    *FMUstate = NULL;
    LEAVE(fmi2OK);
}

/* The serialization of state as a new bytes reference, from the cache if it is for this state. */
/* The serialized state as a new reference to a bytes object (*bytes) and its buffer
 * (*buf, *len): the cached one if the size was asked for this state just before, else
 * from the adapter.  On failure nothing is held and the status says so. */
static fmi2Status serialize(Instance *inst, const char *fname, fmi2FMUstate FMUstate, PyObject **bytes,
                            char **buf, Py_ssize *len)
{
    *bytes = NULL;
    fmi2Status st = fmi2OK;
    if (inst->ser_bytes != NULL && inst->ser_state == FMUstate) {
        *bytes = inst->ser_bytes;
        P.Py_IncRef(*bytes);
    } else {
        PyObject *state = (PyObject *)FMUstate;
        P.Py_IncRef(state);
        st = call_adapter(inst, fname, "serialize_fmu_state", 1, make_args(1, state), bytes);
        if (st >= fmi2Discard || *bytes == NULL) {
            xdecref(bytes);
            return st >= fmi2Discard ? st : fmi2Error;
        }
    }
    *buf = NULL;
    *len = 0;
    if (P.PyBytes_AsStringAndSize(*bytes, buf, len) != 0) {
        log_python_error(inst, fname);
        xdecref(bytes);
        return fmi2Error;
    }
    return st;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize");
    REQUIRE(size != NULL, "fmi2SerializedFMUstateSize", "size pointer is NULL");
    REQUIRE(FMUstate != NULL && owns_state(inst, FMUstate), "fmi2SerializedFMUstateSize",
            "FMUstate is not a (live) state of this instance");
    PyObject *bytes = NULL;
    char *buf = NULL;
    Py_ssize len = 0;
    fmi2Status st = serialize(inst, "fmi2SerializedFMUstateSize", FMUstate, &bytes, &buf, &len);
    if (st >= fmi2Discard) LEAVE(st);
    *size = (size_t)len;
    xdecref(&inst->ser_bytes);
    inst->ser_bytes = bytes; /* reference moves into the cache */
    inst->ser_state = FMUstate;
    LEAVE(st);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    ENTER("fmi2SerializeFMUstate");
    REQUIRE(FMUstate != NULL && owns_state(inst, FMUstate), "fmi2SerializeFMUstate",
            "FMUstate is not a (live) state of this instance");
    REQUIRE(serializedState != NULL || size == 0, "fmi2SerializeFMUstate", "buffer is NULL");
    PyObject *bytes = NULL;
    char *buf = NULL;
    Py_ssize len = 0;
    fmi2Status st = serialize(inst, "fmi2SerializeFMUstate", FMUstate, &bytes, &buf, &len);
    if (st >= fmi2Discard) LEAVE(st);
    if ((size_t)len > size) {
        log_fmt(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, the state needs %zu", size,
                (size_t)len);
        xdecref(&bytes);
        LEAVE(fmi2Error);
    }
    if (len > 0) memcpy(serializedState, buf, (size_t)len);
    xdecref(&bytes);
    if (inst->ser_state == FMUstate) { /* done with the cache */
        xdecref(&inst->ser_bytes);
        inst->ser_state = NULL;
    }
    LEAVE(st);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate");
    REQUIRE(FMUstate != NULL, "fmi2DeSerializeFMUstate", "FMUstate pointer is NULL");
    REQUIRE(serializedState != NULL || size == 0, "fmi2DeSerializeFMUstate", "serializedState is NULL");
    REQUIRE(*FMUstate == NULL || owns_state(inst, *FMUstate), "fmi2DeSerializeFMUstate",
            "*FMUstate is neither NULL nor a state of this instance");
    REQUIRE(size <= (size_t)SSIZE_MAX, "fmi2DeSerializeFMUstate", "size too large");
    PyObject *state = NULL;
    fmi2Status st = call_adapter(inst, "fmi2DeSerializeFMUstate", "deserialize_fmu_state", 1,
                                 make_args(1, P.PyBytes_FromStringAndSize(size ? serializedState : "", (Py_ssize)size)),
                                 &state);
    st = hand_over_state(inst, "fmi2DeSerializeFMUstate", st, state, FMUstate);   /* (with the GIL held) */
    LEAVE(st);
}

/* ------------------------------------------------------------------------ */
/* Not provided (the modelDescription.xml does not claim them)              */

static fmi2Status unsupported(fmi2Component c, const char *fname, const char *why)
{
    Instance *inst = (Instance *)c;
    if (inst == NULL || inst->magic != INSTANCE_MAGIC) return fmi2Error;
    log_fmt(inst, fmi2Error, "%s: not supported by this FMU (%s)", fname, why);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

/* ------------------------------------------------------------------------ */
/* Stepping and status                                                       */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    ENTER("fmi2DoStep");
    fmi2Status st = call_adapter(inst, "fmi2DoStep", "do_step", 1,
                                 make_args(3, P.PyFloat_FromDouble(currentCommunicationPoint),
                                           P.PyFloat_FromDouble(communicationStepSize),
                                           P.PyBool_FromLong(noSetFMUStatePriorToCurrentPoint)),
                                 NULL);
    LEAVE(st);
}

static fmi2Status get_status_value(fmi2Component c, const char *fname, const char *method, fmi2StatusKind s,
                                   enum value_kind kind, void *out)
{
    ENTER(fname);
    REQUIRE(out != NULL, fname, "value pointer is NULL");
    PyObject *value = NULL;
    fmi2Status st = call_adapter(inst, fname, method, 1, make_args(1, P.PyLong_FromLong((long)s)), &value);
    if (st == fmi2OK && value != NULL) {
        switch (kind) {
        case K_REAL: *(fmi2Real *)out = P.PyFloat_AsDouble(value); break;
        case K_INTEGER: *(fmi2Integer *)out = (fmi2Integer)P.PyLong_AsLong(value); break;
        case K_BOOLEAN: *(fmi2Boolean *)out = P.PyLong_AsLong(value) ? 1 : 0; break;
        case K_STRING: {
            char *buf = NULL;
            Py_ssize len = 0;
            if (P.PyBytes_AsStringAndSize(value, &buf, &len) == 0) {
                *(fmi2String *)out = buf;
                inst->status_string = value;
                value = NULL;
            }
            break;
        }
        }
        if (P.PyErr_Occurred()) {
            log_python_error(inst, fname);
            st = fmi2Error;
        }
    }
    xdecref(&value);
    LEAVE(st);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    fmi2Integer v = 0;
    fmi2Status st = get_status_value(c, "fmi2GetStatus", "get_status", s, K_INTEGER, value ? (void *)&v : NULL);
    if (st == fmi2OK && value) *value = (fmi2Status)v;
    return st;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    return get_status_value(c, "fmi2GetRealStatus", "get_real_status", s, K_REAL, value);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    return get_status_value(c, "fmi2GetIntegerStatus", "get_integer_status", s, K_INTEGER, value);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    return get_status_value(c, "fmi2GetBooleanStatus", "get_boolean_status", s, K_BOOLEAN, value);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    return get_status_value(c, "fmi2GetStringStatus", "get_string_status", s, K_STRING, value);
}
