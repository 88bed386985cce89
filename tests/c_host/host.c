/*
 * Minimal C co-simulation host for the ShellTire FMI layer tests.
 *
 *   host LIBRARY RESOURCE_URI GUID N_STEPS STEP_SIZE SETS OUTPUTS [INSTANCES [STEP_SETS]]
 *
 * dlopens the FMU binary, instantiates INSTANCES (default 1) co-simulation
 * instances, sets the Real inputs/parameters SETS ("vr=value,vr=value", may be
 * "-") in initialization mode, steps N_STEPS times from t=0, and prints a CSV
 * "time,i<instance>_vr<vr>,..." of the Real OUTPUTS ("vr,vr,...") after each step.
 * A SETS entry "i<vr>=value" sets an Integer variable instead (the same value for
 * every instance).  STEP_SETS (optional, "-" for none) names a text file whose
 * line k ("vr=value,..." Real variables, may be empty) is set on every instance,
 * unscaled, before step k; steps beyond the last line set nothing.
 * Exit code 0 on success, 2 on a failed FMI call, 1 on a usage or load error.
 */
#include "fmi2_abi.h"

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef fmi2Component (*instantiate_t)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                       fmi2Boolean, fmi2Boolean);
typedef void (*free_instance_t)(fmi2Component);
typedef fmi2Status (*setup_t)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*simple_t)(fmi2Component);
typedef fmi2Status (*get_real_t)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*set_real_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]);
typedef fmi2Status (*set_integer_t)(fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]);
typedef fmi2Status (*do_step_t)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef const char *(*version_t)(void);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s|%d|%s] ", name, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *need(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "host: missing symbol %s\n", name);
        exit(1);
    }
    return f;
}

#define CHECK(call, what)                                                   \
    do {                                                                    \
        fmi2Status s_ = (call);                                             \
        if (s_ > fmi2Warning) {                                             \
            fprintf(stderr, "host: %s failed with status %d\n", what, (int)s_); \
            return 2;                                                       \
        }                                                                   \
    } while (0)

#define MAX_VARS 64
#define MAX_INST 8
#define MAX_LINE 4096

/* parses "vr=value,vr=value" (Real) into vr/val; returns the count, or -1 on a syntax error */
static int parse_reals(char *text, fmi2ValueReference vr[], fmi2Real val[])
{
    int n = 0;
    for (char *tok = strtok(text, ",\r\n"); tok && n < MAX_VARS; tok = strtok(NULL, ",\r\n")) {
        char *eq = strchr(tok, '=');
        if (!eq) return -1;
        *eq = '\0';
        vr[n] = (fmi2ValueReference)strtoul(tok, NULL, 10);
        val[n++] = strtod(eq + 1, NULL);
    }
    return n;
}

int main(int argc, char **argv)
{
    if (argc < 8) {
        fprintf(stderr, "usage: %s LIBRARY RESOURCE_URI GUID N_STEPS STEP_SIZE SETS OUTPUTS [INSTANCES [STEP_SETS]]\n",
                argv[0]);
        return 1;
    }
    const char *libpath = argv[1], *uri = argv[2], *guid = argv[3];
    int n_steps = atoi(argv[4]);
    double h = atof(argv[5]);
    int n_inst = argc > 8 ? atoi(argv[8]) : 1;
    if (n_inst < 1 || n_inst > MAX_INST) return 1;

    fmi2ValueReference set_vr[MAX_VARS], out_vr[MAX_VARS], int_vr[MAX_VARS];
    fmi2Real set_val[MAX_VARS];
    fmi2Integer int_val[MAX_VARS];
    size_t n_set = 0, n_out = 0, n_int = 0;
    if (strcmp(argv[6], "-") != 0) {
        char *sets = strdup(argv[6]);
        for (char *tok = strtok(sets, ","); tok && n_set < MAX_VARS && n_int < MAX_VARS; tok = strtok(NULL, ",")) {
            char *eq = strchr(tok, '=');
            if (!eq) return 1;
            *eq = '\0';
            if (tok[0] == 'i') {
                int_vr[n_int] = (fmi2ValueReference)strtoul(tok + 1, NULL, 10);
                int_val[n_int++] = (fmi2Integer)strtol(eq + 1, NULL, 10);
            } else {
                set_vr[n_set] = (fmi2ValueReference)strtoul(tok, NULL, 10);
                set_val[n_set++] = strtod(eq + 1, NULL);
            }
        }
        free(sets);
    }
    FILE *step_sets = NULL;
    if (argc > 9 && strcmp(argv[9], "-") != 0) {
        step_sets = fopen(argv[9], "r");
        if (step_sets == NULL) {
            fprintf(stderr, "host: cannot open STEP_SETS file %s\n", argv[9]);
            return 1;
        }
    }
    char *outs = strdup(argv[7]);
    for (char *tok = strtok(outs, ","); tok && n_out < MAX_VARS; tok = strtok(NULL, ","))
        out_vr[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    free(outs);

    void *lib = dlopen(libpath, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "host: dlopen failed: %s\n", dlerror());
        return 1;
    }
    version_t get_version = (version_t)need(lib, "fmi2GetVersion");
    version_t get_platform = (version_t)need(lib, "fmi2GetTypesPlatform");
    instantiate_t instantiate = (instantiate_t)need(lib, "fmi2Instantiate");
    free_instance_t free_instance = (free_instance_t)need(lib, "fmi2FreeInstance");
    setup_t setup = (setup_t)need(lib, "fmi2SetupExperiment");
    simple_t enter_init = (simple_t)need(lib, "fmi2EnterInitializationMode");
    simple_t exit_init = (simple_t)need(lib, "fmi2ExitInitializationMode");
    simple_t terminate = (simple_t)need(lib, "fmi2Terminate");
    get_real_t get_real = (get_real_t)need(lib, "fmi2GetReal");
    set_real_t set_real = (set_real_t)need(lib, "fmi2SetReal");
    set_integer_t set_integer = n_int ? (set_integer_t)need(lib, "fmi2SetInteger") : NULL;
    do_step_t do_step = (do_step_t)need(lib, "fmi2DoStep");
    if (strcmp(get_version(), "2.0") != 0 || strcmp(get_platform(), "default") != 0) {
        fprintf(stderr, "host: unexpected version/platform %s/%s\n", get_version(), get_platform());
        return 1;
    }

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component inst[MAX_INST];
    for (int k = 0; k < n_inst; ++k) {
        char name[32];
        snprintf(name, sizeof name, "host%d", k);
        inst[k] = instantiate(name, fmi2CoSimulation, guid, uri, &cb, 0, 0);
        if (inst[k] == NULL) {
            fprintf(stderr, "host: fmi2Instantiate returned NULL\n");
            return 2;
        }
        CHECK(setup(inst[k], 0, 0.0, 0.0, 1, n_steps * h), "fmi2SetupExperiment");
        CHECK(enter_init(inst[k]), "fmi2EnterInitializationMode");
        if (n_int) CHECK(set_integer(inst[k], int_vr, n_int, int_val), "fmi2SetInteger");
        if (n_set) {
            /* instance k gets the inputs scaled by (k+1), so instances must differ */
            fmi2Real scaled[MAX_VARS];
            for (size_t i = 0; i < n_set; ++i) scaled[i] = set_val[i] * (k == 0 ? 1.0 : (double)(k + 1));
            CHECK(set_real(inst[k], set_vr, n_set, k == 0 ? set_val : scaled), "fmi2SetReal");
        }
        CHECK(exit_init(inst[k]), "fmi2ExitInitializationMode");
    }

    printf("time");
    for (int k = 0; k < n_inst; ++k)
        for (size_t i = 0; i < n_out; ++i) printf(",i%d_vr%u", k, out_vr[i]);
    printf("\n");
    fmi2Real values[MAX_VARS];
    for (int step = 0; step < n_steps; ++step) {
        double t = step * h;
        char line[MAX_LINE];
        if (step_sets && fgets(line, sizeof line, step_sets)) {
            fmi2ValueReference svr[MAX_VARS];
            fmi2Real sval[MAX_VARS];
            int ns = parse_reals(line, svr, sval);
            if (ns < 0) {
                fprintf(stderr, "host: bad STEP_SETS line %d\n", step + 1);
                return 1;
            }
            for (int k = 0; k < n_inst && ns > 0; ++k) CHECK(set_real(inst[k], svr, (size_t)ns, sval), "fmi2SetReal");
        }
        for (int k = 0; k < n_inst; ++k) CHECK(do_step(inst[k], t, h, 1), "fmi2DoStep");
        printf("%.17g", t + h);
        for (int k = 0; k < n_inst; ++k) {
            CHECK(get_real(inst[k], out_vr, n_out, values), "fmi2GetReal");
            for (size_t i = 0; i < n_out; ++i) printf(",%.17g", values[i]);
        }
        printf("\n");
    }
    for (int k = 0; k < n_inst; ++k) {
        CHECK(terminate(inst[k]), "fmi2Terminate");
        free_instance(inst[k]);
    }
    if (step_sets) fclose(step_sets);
    /* the library stays loaded: the embedded interpreter is never finalized */
    return 0;
}
