/*
 * fmi2_shim.c -- FMI 2.0 co-simulation status shim in front of PythonFMU 0.7.
 *
 * Built by bopcrane_fmu.build into binaries/linux64/<modelIdentifier>.so; the
 * library PythonFMU wrote goes next to it as SHIM_TARGET
 * ("libpythonfmu-export.so", its own name). Every fmi2 function is forwarded
 * unchanged, with three differences, all about statuses and logging:
 *
 * 1. Status of a call = the worse of what PythonFMU returned and the worst
 *    status of the messages the slave logged *during that call*. PythonFMU
 *    ignores the Python return value of exit_initialization_mode (always
 *    fmi2OK) and maps a False do_step to fmi2Discard; the slave logs its
 *    failures with Fmi2Status.error, so a bad parameter makes
 *    fmi2ExitInitializationMode return fmi2Error and a failed step makes
 *    fmi2DoStep return fmi2Error. No variable, no resource file, nothing
 *    model specific: "the status of a message is the status of the call".
 *
 * 2. Logging. PythonFMU only passes messages on when debug logging is on,
 *    so the shim instantiates it with loggingOn = fmi2True, keeps
 *    fmi2SetDebugLogging to itself and filters: messages of status
 *    fmi2Warning .. fmi2Fatal always reach the host's logger (an error
 *    nobody sees is no error report); fmi2OK / fmi2Pending messages only
 *    with debug logging on and, when categories were given, a category of
 *    the list. Messages are forwarded as the same strings, no extra
 *    arguments (PythonFMU's own practice).
 *
 * 3. Crash guards. After a call returned fmi2Fatal PythonFMU has released
 *    its Python objects (cleanPyObject) without forgetting them: any later
 *    call, fmi2FreeInstance included, would touch freed memory. The shim
 *    answers every later call with fmi2Fatal and, at fmi2FreeInstance,
 *    frees only its own record (the PythonFMU instance is leaked, a few
 *    hundred bytes, rather than double-freed). A NULL component gives
 *    fmi2Error. If the PythonFMU library cannot be loaded (typically: no
 *    libpython in a non-Python host), fmi2Instantiate logs the loader's
 *    message with fmi2Fatal and returns NULL instead of crashing.
 *
 * The PythonFMU library is found next to this library (dladdr of the shim
 * itself), loaded once with RTLD_NOW | RTLD_LOCAL and never unloaded:
 * PythonFMU finalizes an interpreter it started when it is unloaded, and
 * CPython (numpy in particular) cannot be initialised a second time in one
 * process, so keeping it resident makes unload/reload in one process safe.
 *
 * Exit order. PythonFMU 0.7's library (pythonfmu/PySlaveInstance.cpp)
 * holds its interpreter guard in a namespace-scope std::shared_ptr<PyState>
 * and resets it in an __attribute__((destructor)) (finalizePythonInterpreter:
 * "pyState = nullptr"). That order is right at dlclose (the destructor runs
 * before __cxa_finalize) but wrong at process exit, which is when a resident
 * library goes: exit() first runs the __cxa_atexit handlers, among them the
 * shared_ptr's own destructor (the PyState block is freed, the pointer left
 * as it was), and only then _dl_fini, whose destructor call resets the
 * destroyed shared_ptr and so decrements the use count inside the freed
 * 128-byte block. One such write per copy of the library (one copy per
 * extracted FMU), after the heap has been handed back: in a process that used
 * the FMUs in-process it aborts at exit, now and then, with "corrupted
 * double-linked list" (valgrind: invalid read/write in
 * finalizePythonInterpreter, block freed in __run_exit_handlers). The shim
 * therefore calls finalizePythonInterpreter itself from an atexit handler
 * registered right after loading the library, so it runs before that
 * destructor (atexit handlers run last registered, first run): the reset then
 * happens while the shared_ptr is alive, its destructor and the later
 * destructor call both see an empty pointer. It is the very call
 * PythonFMU makes on unload, done once, at exit only (the interpreter a
 * non-Python host's PyState started is finalized then, as before). For the
 * handler to be there at exit the shim pins itself (RTLD_NODELETE): a host's
 * dlclose no longer unmaps it, so neither the handler nor the logger
 * PythonFMU's instances were given can be unmapped under them.
 *
 * Thread safety: per instance, as FMI 2.0 requires of the host (one call at
 * a time per instance); the "worst status of this call" lives in the
 * instance record, and PythonFMU delivers a call's messages before it returns.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef SHIM_TARGET
#define SHIM_TARGET "libpythonfmu-export.so"
#endif

/* Every function PythonFMU 0.7 exports (and FMI 2.0 co-simulation needs). */
#define SHIM_FUNCTIONS(X)                                                      \
    X(GetTypesPlatform) X(GetVersion) X(SetDebugLogging) X(Instantiate)       \
    X(FreeInstance) X(SetupExperiment) X(EnterInitializationMode)             \
    X(ExitInitializationMode) X(Terminate) X(Reset) X(GetReal) X(GetInteger)  \
    X(GetBoolean) X(GetString) X(SetReal) X(SetInteger) X(SetBoolean)         \
    X(SetString) X(GetFMUstate) X(SetFMUstate) X(FreeFMUstate)                \
    X(SerializedFMUstateSize) X(SerializeFMUstate) X(DeSerializeFMUstate)     \
    X(GetDirectionalDerivative) X(SetRealInputDerivatives)                    \
    X(GetRealOutputDerivatives) X(DoStep) X(CancelStep) X(GetStatus)          \
    X(GetRealStatus) X(GetIntegerStatus) X(GetBooleanStatus)                  \
    X(GetStringStatus)

static struct {
#define X(name) fmi2##name##TYPE *name;
    SHIM_FUNCTIONS(X)
#undef X
} inner;

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static int loaded = 0;
static char load_error[8192];

/* PythonFMU's "pyState = nullptr" (see the header, "Exit order"), NULL if absent. */
typedef void finalize_fn(void);
static finalize_fn *inner_finalize;

static void finalize_inner_at_exit(void)
{
    finalize_fn *f = inner_finalize;
    inner_finalize = NULL;
    if (f != NULL)
        f();
}

static void load_inner(void)
{
    Dl_info info;
    char path[2048];
    void *lib;
    const char *slash;

    if (!dladdr((void *)&load_inner, &info) || info.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "fmi2 shim: cannot find its own file (dladdr failed)");
        return;
    }
    slash = strrchr(info.dli_fname, '/');
    if (slash == NULL)
        snprintf(path, sizeof path, "%s", SHIM_TARGET);
    else
        snprintf(path, sizeof path, "%.*s/%s", (int)(slash - info.dli_fname), info.dli_fname, SHIM_TARGET);
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        const char *why = dlerror();
        snprintf(load_error, sizeof load_error,
                 "fmi2 shim: cannot load the PythonFMU library %s: %s. PythonFMU FMUs need libpython in the "
                 "process: in a program that does not embed Python, LD_PRELOAD the libpython3.x.so of an "
                 "interpreter that can import numpy and scipy",
                 path, why ? why : "unknown error");
        return;
    }
#define X(name)                                                                                            \
    inner.name = (fmi2##name##TYPE *)dlsym(lib, "fmi2" #name);                                             \
    if (inner.name == NULL) {                                                                              \
        snprintf(load_error, sizeof load_error, "fmi2 shim: %s has no symbol fmi2" #name, path);           \
        return;                                                                                            \
    }
    SHIM_FUNCTIONS(X)
#undef X
    /* Exit order (header): pin the shim, then register the reset after the library's own
     * static destructors were registered by its load, so that it runs before them. */
    if (dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE) != NULL) {
        inner_finalize = (finalize_fn *)dlsym(lib, "finalizePythonInterpreter");
        if (inner_finalize != NULL && atexit(finalize_inner_at_exit) != 0)
            inner_finalize = NULL;
    }
    dlerror(); /* a missing finalizePythonInterpreter (another PythonFMU) is no error */
    loaded = 1; /* the handle is kept for the life of the process, see the header */
}

/* ------------------------------------------------------------------ instance */

typedef struct {
    fmi2Component c;             /* PythonFMU's component */
    fmi2CallbackFunctions host;  /* the host's callbacks */
    fmi2CallbackFunctions mine;  /* given to PythonFMU: our logger, this record as environment */
    fmi2Status worst;            /* worst status logged during the current call */
    int fatal;                   /* a call returned fmi2Fatal: refuse every later call */
    int dead;                    /* PythonFMU itself returned fmi2Fatal: its instance is released */
    int logging_on;
    size_t ncategories;
    char **categories;
} Shim;

static void drop_categories(Shim *s)
{
    size_t i;
    for (i = 0; i < s->ncategories; i++)
        free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->ncategories = 0;
}

static int category_enabled(const Shim *s, fmi2String category)
{
    size_t i;
    if (s->ncategories == 0)
        return 1;
    if (category == NULL)
        return 0;
    for (i = 0; i < s->ncategories; i++)
        if (strcmp(s->categories[i], category) == 0)
            return 1;
    return 0;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Shim *s = (Shim *)env;
    int important = status >= fmi2Warning && status <= fmi2Fatal;
    if (status <= fmi2Fatal && status > s->worst)
        s->worst = status;
    if (s->host.logger == NULL)
        return;
    if (important || (s->logging_on && category_enabled(s, category)))
        s->host.logger(s->host.componentEnvironment, instanceName, status, category, message);
}

/* A message of the shim itself; '%' replaced so that hosts that format cannot misread it. */
static void shim_log(const fmi2CallbackFunctions *f, fmi2String instanceName, fmi2Status status, const char *msg)
{
    char buf[sizeof load_error];
    char *p;
    if (f == NULL || f->logger == NULL)
        return;
    snprintf(buf, sizeof buf, "%s", msg);
    for (p = buf; *p; p++)
        if (*p == '%')
            *p = '?';
    f->logger(f->componentEnvironment, instanceName, status, "logStatusFatal", buf);
}

static fmi2Status finish(Shim *s, fmi2Status status)
{
    if (status == fmi2Fatal)
        s->dead = 1;
    if (status <= fmi2Fatal && s->worst > status)
        status = s->worst;
    if (status == fmi2Fatal)
        s->fatal = 1;
    return status;
}

#define ENTER(comp)                \
    Shim *s = (Shim *)(comp);      \
    if (s == NULL)                 \
        return fmi2Error;          \
    if (s->fatal)                  \
        return fmi2Fatal;          \
    s->worst = fmi2OK

/* --------------------------------------------------------------- functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Shim *s;
    pthread_once(&load_once, load_inner);
    if (!loaded) {
        shim_log(functions, instanceName, fmi2Fatal, load_error);
        return NULL;
    }
    if (functions == NULL)
        return NULL;
    s = (Shim *)calloc(1, sizeof *s);
    if (s == NULL) {
        shim_log(functions, instanceName, fmi2Fatal, "fmi2 shim: out of memory");
        return NULL;
    }
    {
        fmi2CallbackFunctions mine = {shim_logger, functions->allocateMemory, functions->freeMemory,
                                      functions->stepFinished, (fmi2ComponentEnvironment)s};
        memcpy(&s->host, functions, sizeof s->host);
        memcpy(&s->mine, &mine, sizeof mine);
    }
    s->logging_on = loggingOn == fmi2True;
    s->worst = fmi2OK;
    s->c = inner.Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->mine, visible, fmi2True);
    if (s->c == NULL) {
        free(s);
        return NULL;
    }
    return (fmi2Component)s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Shim *s = (Shim *)c;
    if (s == NULL)
        return;
    if (!s->dead)
        inner.FreeInstance(s->c);
    drop_categories(s);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    size_t i;
    ENTER(c);
    drop_categories(s);
    s->logging_on = loggingOn == fmi2True;
    if (nCategories > 0 && categories != NULL) {
        s->categories = (char **)calloc(nCategories, sizeof(char *));
        if (s->categories == NULL)
            return fmi2Error;
        for (i = 0; i < nCategories; i++) {
            s->categories[i] = strdup(categories[i] ? categories[i] : "");
            if (s->categories[i] == NULL) {
                s->ncategories = i;
                return fmi2Error;
            }
        }
        s->ncategories = nCategories;
    }
    return fmi2OK; /* PythonFMU keeps logging everything to us; we filter */
}

/* Forwarders: ENTER, call PythonFMU with its component, finish. */
#define FORWARD(name, params, args)                 \
    fmi2Status fmi2##name params                    \
    {                                               \
        ENTER(c);                                   \
        return finish(s, inner.name args);          \
    }

FORWARD(SetupExperiment,
        (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
         fmi2Boolean stopTimeDefined, fmi2Real stopTime),
        (s->c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(EnterInitializationMode, (fmi2Component c), (s->c))
FORWARD(ExitInitializationMode, (fmi2Component c), (s->c))
FORWARD(Terminate, (fmi2Component c), (s->c))
FORWARD(Reset, (fmi2Component c), (s->c))
FORWARD(GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]),
        (s->c, vr, nvr, value))
FORWARD(GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]),
        (s->c, vr, nvr, value))
FORWARD(GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]),
        (s->c, vr, nvr, value))
FORWARD(GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]),
        (s->c, vr, nvr, value))
FORWARD(SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]),
        (s->c, vr, nvr, value))
FORWARD(SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]),
        (s->c, vr, nvr, value))
FORWARD(SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]),
        (s->c, vr, nvr, value))
FORWARD(SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]),
        (s->c, vr, nvr, value))
FORWARD(GetFMUstate, (fmi2Component c, fmi2FMUstate *FMUstate), (s->c, FMUstate))
FORWARD(SetFMUstate, (fmi2Component c, fmi2FMUstate FMUstate), (s->c, FMUstate))
FORWARD(FreeFMUstate, (fmi2Component c, fmi2FMUstate *FMUstate), (s->c, FMUstate))
FORWARD(SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate FMUstate, size_t *size), (s->c, FMUstate, size))
FORWARD(SerializeFMUstate, (fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size),
        (s->c, FMUstate, serializedState, size))
FORWARD(DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate),
        (s->c, serializedState, size, FMUstate))
FORWARD(GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
         const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]),
        (s->c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown))
FORWARD(SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
         const fmi2Real value[]),
        (s->c, vr, nvr, order, value))
FORWARD(GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[]),
        (s->c, vr, nvr, order, value))
FORWARD(DoStep,
        (fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
         fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        (s->c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint))
FORWARD(CancelStep, (fmi2Component c), (s->c))
FORWARD(GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *value), (s->c, k, value))
FORWARD(GetRealStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Real *value), (s->c, k, value))
FORWARD(GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *value), (s->c, k, value))
FORWARD(GetBooleanStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Boolean *value), (s->c, k, value))
FORWARD(GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *value), (s->c, k, value))
