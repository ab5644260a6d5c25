/* A minimal FMI 2.0 co-simulation host in C, as Simulink, Dymola or GT-SUITE load an FMU:
 * dlopen binaries/linux64/<modelIdentifier>.so, resolve the fmi2 functions, instantiate with a
 * logger callback, set parameters, initialize, then set inputs / do a step / get outputs per
 * line of a script, and terminate and free the instance. Used by tests/test_c_host.py.
 *
 *   fmu_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID SCRIPT
 *
 * SCRIPT (plain text, one command per line):
 *   real VR VALUE           fmi2SetReal before initialization (parameters); VALUE may be "nan"
 *   boolean VR 0|1          fmi2SetBoolean before initialization
 *   inputs N VR...          the value references of the inputs given on each "step" line
 *   outputs N VR...         the value references printed after initialization and every step
 *   h STEP                  communication step size [s]
 *   init                    fmi2SetupExperiment(0) / EnterInitializationMode / ExitInitializationMode
 *   step V1 ... VN          fmi2SetReal(inputs), fmi2DoStep(t, h), fmi2GetReal(outputs)
 *
 * Output (stdout): "log <status> <category> <message>" from the logger, "status <call> <code>" for
 * every call that does not return fmi2OK, "out <k> <t> <values...>" (%.17g) after initialization
 * (k = 0) and after each step. A step that does not return fmi2OK ends the script: the instance
 * is still terminated and freed. Exit code 0 if every call returned fmi2OK (or fmi2Warning),
 * 3 if an FMU call failed, 2 for a usage or loading error. Environment: FMU_HOST_FREE=null calls
 * fmi2FreeInstance(NULL) after the free, FMU_HOST_FREE=twice frees the instance a second time.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

/* The FMI 2.0 types this host needs (fmi2TypesPlatform.h / fmi2FunctionTypes.h). */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                       const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Component_t)(fmi2Component);
typedef fmi2Status (*SetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetReal_t)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetBoolean_t)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
typedef fmi2Status (*DoStep_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FreeInstance_t)(fmi2Component);

#define MAXV 64

static const char *STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

/* pythonfmu formats the message itself; a real host would expand printf-style arguments. */
static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)instance;
    printf("log %s %s %s\n", (status >= 0 && status <= 5) ? STATUS[status] : "?",
           category ? category : "-", message ? message : "");
    fflush(stdout);
}

static void *resolve(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmu_host: %s not found: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

static int failed = 0;

static int check(const char *call, fmi2Status s) {
    if (s != fmi2OK) {
        printf("status %s %d\n", call, (int)s);
        fflush(stdout);
        if (s > fmi2Warning) {
            failed = 1;
            return 0;
        }
    }
    return 1;
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: fmu_host UNZIPPED_FMU_DIR MODEL_IDENTIFIER GUID SCRIPT\n");
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    char path[4096], uri[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmu_host: cannot load %s: %s\n", path, dlerror());
        return 2;
    }
    Instantiate_t instantiate = (Instantiate_t)resolve(lib, "fmi2Instantiate");
    SetupExperiment_t setup = (SetupExperiment_t)resolve(lib, "fmi2SetupExperiment");
    Component_t enter_init = (Component_t)resolve(lib, "fmi2EnterInitializationMode");
    Component_t exit_init = (Component_t)resolve(lib, "fmi2ExitInitializationMode");
    Component_t terminate = (Component_t)resolve(lib, "fmi2Terminate");
    SetReal_t set_real = (SetReal_t)resolve(lib, "fmi2SetReal");
    GetReal_t get_real = (GetReal_t)resolve(lib, "fmi2GetReal");
    SetBoolean_t set_boolean = (SetBoolean_t)resolve(lib, "fmi2SetBoolean");
    DoStep_t do_step = (DoStep_t)resolve(lib, "fmi2DoStep");
    FreeInstance_t free_instance = (FreeInstance_t)resolve(lib, "fmi2FreeInstance");

    FILE *script = fopen(argv[4], "r");
    if (!script) {
        fprintf(stderr, "fmu_host: cannot open script %s\n", argv[4]);
        return 2;
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("c_host", fmi2CoSimulation, guid, uri, &cb, 0, 1);
    if (!c) {
        fprintf(stderr, "fmu_host: fmi2Instantiate returned NULL\n");
        return 3;
    }
    fmi2ValueReference in_vr[MAXV], out_vr[MAXV];
    fmi2Real in_v[MAXV], out_v[MAXV];
    size_t n_in = 0, n_out = 0;
    double h = 1e-5, t = 0.0;
    long k = 0;
    char line[8192];
    int ok = 1;
    while (ok && fgets(line, sizeof line, script)) {
        char *tok = strtok(line, " \t\r\n");
        if (!tok || tok[0] == '#')
            continue;
        if (!strcmp(tok, "real") || !strcmp(tok, "boolean")) {
            fmi2ValueReference vr = (fmi2ValueReference)strtoul(strtok(NULL, " \t\r\n"), NULL, 10);
            const char *v = strtok(NULL, " \t\r\n");
            if (tok[0] == 'r') {
                fmi2Real x = strtod(v, NULL); /* strtod accepts "nan" and "inf" */
                ok = check("fmi2SetReal", set_real(c, &vr, 1, &x));
            } else {
                fmi2Boolean b = atoi(v) != 0;
                ok = check("fmi2SetBoolean", set_boolean(c, &vr, 1, &b));
            }
        } else if (!strcmp(tok, "inputs") || !strcmp(tok, "outputs")) {
            fmi2ValueReference *vrs = tok[0] == 'i' ? in_vr : out_vr;
            size_t n = strtoul(strtok(NULL, " \t\r\n"), NULL, 10);
            if (n > MAXV) {
                fprintf(stderr, "fmu_host: at most %d %s\n", MAXV, tok);
                return 2;
            }
            for (size_t i = 0; i < n; ++i)
                vrs[i] = (fmi2ValueReference)strtoul(strtok(NULL, " \t\r\n"), NULL, 10);
            if (tok[0] == 'i')
                n_in = n;
            else
                n_out = n;
        } else if (!strcmp(tok, "h")) {
            h = strtod(strtok(NULL, " \t\r\n"), NULL);
        } else if (!strcmp(tok, "init")) {
            ok = check("fmi2SetupExperiment", setup(c, 0, 0.0, 0.0, 0, 0.0)) &&
                 check("fmi2EnterInitializationMode", enter_init(c)) &&
                 check("fmi2ExitInitializationMode", exit_init(c)) &&
                 check("fmi2GetReal", get_real(c, out_vr, n_out, out_v));
            if (ok) {
                printf("out 0 %.17g", t);
                for (size_t i = 0; i < n_out; ++i)
                    printf(" %.17g", out_v[i]);
                printf("\n");
            }
        } else if (!strcmp(tok, "step")) {
            for (size_t i = 0; i < n_in; ++i)
                in_v[i] = strtod(strtok(NULL, " \t\r\n"), NULL);
            double t1 = (double)(k + 1) * h; /* the grid t_k = k h, as fmpy.simulate_fmu */
            ok = check("fmi2SetReal", set_real(c, in_vr, n_in, in_v)) &&
                 check("fmi2DoStep", do_step(c, t, t1 - t, 1)) &&
                 check("fmi2GetReal", get_real(c, out_vr, n_out, out_v));
            if (ok) {
                ++k;
                t = t1;
                printf("out %ld %.17g", k, t);
                for (size_t i = 0; i < n_out; ++i)
                    printf(" %.17g", out_v[i]);
                printf("\n");
            }
        } else {
            fprintf(stderr, "fmu_host: unknown script command %s\n", tok);
            return 2;
        }
        fflush(stdout);
    }
    fclose(script);
    check("fmi2Terminate", terminate(c));
    free_instance(c);
    /* FMU_HOST_FREE=null: then fmi2FreeInstance(NULL), the host-side guard against freeing twice
     * (harmless); FMU_HOST_FREE=twice: fmi2FreeInstance(c) again, the undefined call that some
     * hosts make on error paths (docs/third_party_hosts.md: PythonFMU 0.7.0 aborts on it) */
    const char *again = getenv("FMU_HOST_FREE");
    if (again && !strcmp(again, "null")) {
        free_instance(NULL);
        printf("freed NULL\n");
    } else if (again && !strcmp(again, "twice")) {
        fflush(stdout);
        free_instance(c);
        printf("freed twice\n");
    }
    printf("done %ld steps\n", k);
    fflush(stdout);
    /* Not dlclose'd: unloading the FMU's libpython-using binary at exit is not safe with
     * PythonFMU 0.7.0 (its Python instance is finalized with the process). */
    _exit(failed ? 3 : 0);
}
