/* fmi_harness: a plain C host for the phri-cosim closed loop (FMI 2.0 co-simulation).
 *
 * No Python anywhere in this program: it loads the plant and the controller FMU by
 * path (an .fmu file, unpacked with the system's `unzip`, or an unpacked directory),
 * connects them as the default system table_transport does (docs/interfaces.md)
 *
 *     controller.F_r_cmd -> plant.F_r
 *     plant.v_meas       -> controller.v_meas
 *     plant.F_r_meas     -> controller.F_r_meas
 *
 * and steps them with the same algorithm as phri-cosim's master
 * (orchestrator/engine/master.py): start values, fmi2SetupExperiment, initialisation rounds
 * that propagate outputs to inputs until nothing changes, then fixed steps at the
 * drift-free times t_k = t0 + k h (a stop time off that grid: a last, shorter step to
 * it, as the master takes it), Gauss-Seidel in a given component order (each
 * component reads its inputs from the latest outputs, steps, and publishes) or
 * Jacobi (everyone steps on the values at t_k, then all publish). It writes every
 * Real output of both FMUs at every communication point to a CSV file with the
 * master's column names (time, plant.x, ..., controller.F_r_cmd, ...), 17
 * significant digits, and prints one line of timing on stdout.
 *
 * On win64 (built with mingw-w64, run under wine in tests/test_interop_win64.py) the
 * FMUs must be unpacked directories; binaries/win64/<id>.dll is loaded.
 *
 * Build (tests/test_interop_harness.py does this):
 *     gcc -O2 -std=c11 -I$(python -c 'import fmpy,os;print(os.path.dirname(fmpy.__file__))')/c-code \
 *         tests/host_harness/fmi_harness.c -o fmi_harness -ldl
 *
 * Usage:
 *     fmi_harness --plant PATH --controller PATH --stop T [--start T0] [--step H]
 *                 [--algorithm gauss-seidel|jacobi] [--order controller,plant]
 *                 [--set COMPONENT.VARIABLE=VALUE ...] [--repeat N] --out FILE.csv [--quiet]
 *
 * --set takes the variable's type from modelDescription.xml (Real, Integer,
 * Boolean true/false/1/0, String). Exit status: 0 on success, 1 on an FMU error
 * (the rows recorded before it are written), 2 on a usage or loading problem.
 * --repeat N runs the whole experiment N times in this process (instantiate ...
 * free each time) and writes the last run's rows. Timing: one line per run
 * ("run=K steps=..."), then the summary "steps=N init_s=... loop_s=... us_per_step=...
 * plant_us_per_step=... controller_us_per_step=... runs=N identical=1|0" with the
 * fastest run's times (loop_s: the stepping loop alone -- fmi2DoStep, get, set and
 * recording; the per-FMU figures: the time inside that FMU's set/step/get calls) and
 * whether all runs gave the same rows.
 */
#define _GNU_SOURCE
#include <ctype.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#ifdef _WIN32
/* win64 (mingw-w64): the FMUs are given as unpacked directories, their
 * binaries/win64/<id>.dll loaded with LoadLibrary */
#include <windows.h>
#define PLATFORM_DIR "win64"
#define LIBRARY_SUFFIX ".dll"
#else
#include <dlfcn.h>
#include <sys/wait.h>
#include <unistd.h>
#define PLATFORM_DIR "linux64"
#define LIBRARY_SUFFIX ".so"
#endif

#include "fmi2Functions.h"

#define MAX_VARS 256
#define MAX_SETS 64

static int quiet = 0;
static char unpacked_dirs[2][4096]; /* removed at exit, also after die() */
static int n_unpacked = 0;

static void die(const char *format, ...)
{
    va_list args;
    va_start(args, format);
    fputs("fmi_harness: ", stderr);
    vfprintf(stderr, format, args);
    fputc('\n', stderr);
    va_end(args);
    exit(2);
}

static double now(void)
{
#ifdef _WIN32
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

/* -- modelDescription.xml: just what a host needs --------------------------- */

typedef struct {
    char name[128];
    char type[16]; /* Real, Integer, Boolean, String, Enumeration */
    char causality[16];
    fmi2ValueReference vr;
} Variable;

typedef struct {
    char role[32];
    char dir[4096];
    char guid[128];
    char identifier[128];
    Variable vars[MAX_VARS];
    int nvars;
    void *lib;
    fmi2Component c;
    /* resolved functions */
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2SetStringTYPE *set_string;
    double busy; /* wall time inside this FMU's calls in the stepping loop (s) */
    /* Real outputs (recorded) */
    fmi2ValueReference out_vr[MAX_VARS];
    int out_index[MAX_VARS]; /* column in the value table */
    int nout;
} Fmu;

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        die("cannot open %s: %s", path, strerror(errno));
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *text = malloc((size_t)n + 1);
    if (!text || fread(text, 1, (size_t)n, f) != (size_t)n)
        die("cannot read %s", path);
    text[n] = '\0';
    fclose(f);
    return text;
}

/* value of attribute `name` inside the tag [tag, end); 0 if absent */
static int attribute(const char *tag, const char *end, const char *name, char *out, size_t size)
{
    size_t len = strlen(name);
    for (const char *p = tag; p && p < end; p++) {
        p = strstr(p, name);
        if (!p || p >= end)
            return 0;
        if ((p == tag || isspace((unsigned char)p[-1])) && p[len] == '=' && p[len + 1] == '"') {
            const char *v = p + len + 2;
            const char *q = strchr(v, '"');
            if (!q || q >= end)
                return 0;
            size_t n = (size_t)(q - v);
            if (n >= size)
                n = size - 1;
            memcpy(out, v, n);
            out[n] = '\0';
            return 1;
        }
    }
    return 0;
}

static void parse_model_description(Fmu *fmu)
{
    char path[4200];
    snprintf(path, sizeof path, "%s/modelDescription.xml", fmu->dir);
    char *xml = read_file(path);
    const char *root = strstr(xml, "<fmiModelDescription");
    if (!root)
        die("%s: no <fmiModelDescription>", path);
    const char *root_end = strchr(root, '>');
    if (!attribute(root, root_end, "guid", fmu->guid, sizeof fmu->guid))
        die("%s: no guid", path);
    const char *cs = strstr(xml, "<CoSimulation");
    if (!cs)
        die("%s: not a co-simulation FMU", path);
    if (!attribute(cs, strchr(cs, '>'), "modelIdentifier", fmu->identifier,
                   sizeof fmu->identifier))
        die("%s: no modelIdentifier", path);
    fmu->nvars = 0;
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        const char *tag_end = strchr(p, '>');
        const char *close = strstr(p, "</ScalarVariable>");
        if (!tag_end)
            break;
        if (fmu->nvars == MAX_VARS)
            die("%s: more than %d variables", path, MAX_VARS);
        Variable *v = &fmu->vars[fmu->nvars];
        char vr[32] = "";
        if (!attribute(p, tag_end, "name", v->name, sizeof v->name) ||
            !attribute(p, tag_end, "valueReference", vr, sizeof vr))
            die("%s: a ScalarVariable without name or valueReference", path);
        v->vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
        if (!attribute(p, tag_end, "causality", v->causality, sizeof v->causality))
            strcpy(v->causality, "local");
        strcpy(v->type, "?");
        const char *types[] = {"Real", "Integer", "Boolean", "String", "Enumeration"};
        const char *body = tag_end[-1] == '/' ? NULL : tag_end + 1;
        for (size_t i = 0; body && close && i < sizeof types / sizeof *types; i++) {
            char open[32];
            snprintf(open, sizeof open, "<%s", types[i]);
            const char *t = strstr(body, open);
            if (t && t < close && !isalpha((unsigned char)t[strlen(open)])) {
                strcpy(v->type, types[i]);
                break;
            }
        }
        fmu->nvars++;
    }
    free(xml);
}

static Variable *variable(Fmu *fmu, const char *name)
{
    for (int i = 0; i < fmu->nvars; i++)
        if (strcmp(fmu->vars[i].name, name) == 0)
            return &fmu->vars[i];
    return NULL;
}

/* -- loading ---------------------------------------------------------------- */

static int is_directory(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

#ifdef _WIN32
static void unpack(const char *fmu_path, char *dir, size_t size)
{
    (void)dir;
    (void)size;
    die("cannot unpack %s on Windows: pass an unpacked directory instead", fmu_path);
}

static void remove_unpacked(void) {}

static void *symbol(Fmu *fmu, const char *name)
{
    void *f = (void *)GetProcAddress((HMODULE)fmu->lib, name);
    if (!f)
        die("%s: %s lacks %s", fmu->role, fmu->identifier, name);
    return f;
}

static void *open_library(const char *path)
{
    return (void *)LoadLibraryA(path);
}

static const char *library_error(void)
{
    static char text[64];
    snprintf(text, sizeof text, "LoadLibrary error %lu", (unsigned long)GetLastError());
    return text;
}
#else

static void unpack(const char *fmu_path, char *dir, size_t size)
{
    char tmpl[] = "/tmp/fmi_harness_XXXXXX";
    if (!mkdtemp(tmpl))
        die("mkdtemp: %s", strerror(errno));
    snprintf(dir, size, "%s", tmpl);
    pid_t pid = fork();
    if (pid == 0) {
        execlp("unzip", "unzip", "-q", "-o", fmu_path, "-d", dir, (char *)NULL);
        _exit(127);
    }
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status))
        die("cannot unpack %s with `unzip` (exit status %d); pass an unpacked directory instead",
            fmu_path, WIFEXITED(status) ? WEXITSTATUS(status) : -1);
}

static void remove_tree(const char *dir)
{
    pid_t pid = fork();
    if (pid == 0) {
        execlp("rm", "rm", "-rf", dir, (char *)NULL);
        _exit(127);
    }
    if (pid > 0)
        waitpid(pid, NULL, 0);
}

static void remove_unpacked(void)
{
    for (int k = 0; k < n_unpacked; k++)
        remove_tree(unpacked_dirs[k]);
}

static void *symbol(Fmu *fmu, const char *name)
{
    void *f = dlsym(fmu->lib, name);
    if (!f)
        die("%s: %s lacks %s", fmu->role, fmu->identifier, name);
    return f;
}

static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }

static const char *library_error(void) { return dlerror(); }
#endif

static void load(Fmu *fmu)
{
    parse_model_description(fmu);
    char path[4400];
    snprintf(path, sizeof path, "%s/binaries/" PLATFORM_DIR "/%s" LIBRARY_SUFFIX, fmu->dir,
             fmu->identifier);
    fmu->lib = open_library(path);
    if (!fmu->lib)
        die("%s: cannot load %s: %s", fmu->role, path, library_error());
    fmu->instantiate = symbol(fmu, "fmi2Instantiate");
    fmu->free_instance = symbol(fmu, "fmi2FreeInstance");
    fmu->setup_experiment = symbol(fmu, "fmi2SetupExperiment");
    fmu->enter_init = symbol(fmu, "fmi2EnterInitializationMode");
    fmu->exit_init = symbol(fmu, "fmi2ExitInitializationMode");
    fmu->terminate = symbol(fmu, "fmi2Terminate");
    fmu->do_step = symbol(fmu, "fmi2DoStep");
    fmu->get_real = symbol(fmu, "fmi2GetReal");
    fmu->set_real = symbol(fmu, "fmi2SetReal");
    fmu->set_integer = symbol(fmu, "fmi2SetInteger");
    fmu->set_boolean = symbol(fmu, "fmi2SetBoolean");
    fmu->set_string = symbol(fmu, "fmi2SetString");
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    if (quiet && status < fmi2Warning)
        return;
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    fprintf(stderr, "[%s] %s%s%s: ", (unsigned)status < 6 ? names[status] : "?",
            instance ? instance : "", category && *category ? " " : "",
            category ? category : "");
    va_list args;
    va_start(args, message);
    vfprintf(stderr, message ? message : "", args);
    va_end(args);
    fputc('\n', stderr);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static const char *STATUS_NAMES[] = {"fmi2OK", "fmi2Warning", "fmi2Discard", "fmi2Error",
                                     "fmi2Fatal", "fmi2Pending"};

static int failed(Fmu *fmu, const char *call, fmi2Status status, double t)
{
    if (status <= fmi2Warning)
        return 0;
    fprintf(stderr, "fmi_harness: %s returned %s from %s at t = %.9g s\n", fmu->role,
            (unsigned)status < 6 ? STATUS_NAMES[status] : "?", call, t);
    return 1;
}

/* -- start values ------------------------------------------------------------ */

typedef struct {
    char component[32];
    char variable[128];
    char value[4096];
} Setting;

static int set_value(Fmu *fmu, const Setting *s)
{
    Variable *v = variable(fmu, s->variable);
    if (!v)
        die("--set %s.%s: %s has no variable %s", s->component, s->variable, fmu->identifier,
            s->variable);
    fmi2Status st;
    if (strcmp(v->type, "Real") == 0) {
        char *end;
        fmi2Real x = strtod(s->value, &end);
        if (*end)
            die("--set %s.%s: %s is not a number", s->component, s->variable, s->value);
        st = fmu->set_real(fmu->c, &v->vr, 1, &x);
    } else if (strcmp(v->type, "Integer") == 0 || strcmp(v->type, "Enumeration") == 0) {
        char *end;
        long x = strtol(s->value, &end, 10);
        if (*end)
            die("--set %s.%s: %s is not an integer", s->component, s->variable, s->value);
        fmi2Integer i = (fmi2Integer)x;
        st = fmu->set_integer(fmu->c, &v->vr, 1, &i);
    } else if (strcmp(v->type, "Boolean") == 0) {
        fmi2Boolean b;
        if (!strcmp(s->value, "true") || !strcmp(s->value, "1"))
            b = fmi2True;
        else if (!strcmp(s->value, "false") || !strcmp(s->value, "0"))
            b = fmi2False;
        else
            die("--set %s.%s: %s is not true/false", s->component, s->variable, s->value);
        st = fmu->set_boolean(fmu->c, &v->vr, 1, &b);
    } else if (strcmp(v->type, "String") == 0) {
        fmi2String text = s->value;
        st = fmu->set_string(fmu->c, &v->vr, 1, &text);
    } else {
        die("--set %s.%s: variables of type %s are not supported", s->component, s->variable,
            v->type);
    }
    return failed(fmu, "fmi2Set (start value)", st, 0.0);
}

/* -- the loop ---------------------------------------------------------------- */

typedef struct {
    Fmu *to;
    fmi2ValueReference to_vr;
    int from_index; /* column in the value table */
} Connection;

int main(int argc, char **argv)
{
    const char *plant_path = NULL, *controller_path = NULL, *out_path = NULL;
    const char *order_arg = "controller,plant";
    double t0 = 0.0, t1 = -1.0, h = 0.01;
    int jacobi = 0;
    long repeat = 1;
    static Setting sets[MAX_SETS];
    int nsets = 0;

    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--quiet")) {
            quiet = 1;
            continue;
        }
        if (!v)
            die("%s needs a value (see the usage in fmi_harness.c)", a);
        i++;
        if (!strcmp(a, "--plant"))
            plant_path = v;
        else if (!strcmp(a, "--controller"))
            controller_path = v;
        else if (!strcmp(a, "--out"))
            out_path = v;
        else if (!strcmp(a, "--start"))
            t0 = strtod(v, NULL);
        else if (!strcmp(a, "--stop"))
            t1 = strtod(v, NULL);
        else if (!strcmp(a, "--step"))
            h = strtod(v, NULL);
        else if (!strcmp(a, "--order"))
            order_arg = v;
        else if (!strcmp(a, "--repeat")) {
            repeat = strtol(v, NULL, 10);
            if (repeat < 1)
                die("--repeat must be >= 1, got %s", v);
        }
        else if (!strcmp(a, "--algorithm")) {
            if (!strcmp(v, "jacobi"))
                jacobi = 1;
            else if (strcmp(v, "gauss-seidel"))
                die("--algorithm must be gauss-seidel or jacobi, got %s", v);
        } else if (!strcmp(a, "--set")) {
            if (nsets == MAX_SETS)
                die("more than %d --set options", MAX_SETS);
            const char *dot = strchr(v, '.'), *eq = strchr(v, '=');
            if (!dot || !eq || dot > eq)
                die("--set wants COMPONENT.VARIABLE=VALUE, got %s", v);
            Setting *s = &sets[nsets++];
            snprintf(s->component, sizeof s->component, "%.*s", (int)(dot - v), v);
            snprintf(s->variable, sizeof s->variable, "%.*s", (int)(eq - dot - 1), dot + 1);
            snprintf(s->value, sizeof s->value, "%s", eq + 1);
        } else
            die("unknown option %s", a);
    }
    if (!plant_path || !controller_path || !out_path || t1 < 0.0)
        die("usage: fmi_harness --plant PATH --controller PATH --stop T [--start T0] "
            "[--step H] [--algorithm gauss-seidel|jacobi] [--order controller,plant] "
            "[--set C.V=VALUE ...] --out FILE.csv [--quiet]");
    if (!(h > 0.0))
        die("--step must be > 0");
    /* the master's steps (grid.step_grid): n whole steps when (t1 - t0) / h is within
       1e-9 (relative) of an integer n, else floor((t1 - t0) / h) whole steps and a last,
       shorter one of t1 - (t0 + n h) to the stop time */
    double ratio = (t1 - t0) / h;
    long n = (long)(ratio + 0.5);
    double last = 0.0;
    if ((ratio - (double)n) > 1e-9 * (ratio > 1 ? ratio : 1) ||
        ((double)n - ratio) > 1e-9 * (ratio > 1 ? ratio : 1)) {
        n = (long)ratio; /* floor: ratio > 0 */
        last = t1 - (t0 + (double)n * h);
    }
    if (!(t1 > t0))  /* shorter than one step: n = 0 and that one step of t1 - t0 */
        die("the run from %.17g s to %.17g s: the stop time must be after the start time",
            t0, t1);
    long n_all = n + (last > 0.0 ? 1 : 0);

    static Fmu plant, controller;
    Fmu *fmus[2] = {&plant, &controller};
    const char *paths[2] = {plant_path, controller_path};
    strcpy(plant.role, "plant");
    strcpy(controller.role, "controller");
    atexit(remove_unpacked);
    for (int k = 0; k < 2; k++) {
        if (is_directory(paths[k])) {
            snprintf(fmus[k]->dir, sizeof fmus[k]->dir, "%s", paths[k]);
        } else {
            unpack(paths[k], fmus[k]->dir, sizeof fmus[k]->dir);
            snprintf(unpacked_dirs[n_unpacked++], sizeof unpacked_dirs[0], "%s", fmus[k]->dir);
        }
        load(fmus[k]);
    }

    /* the value table: every Real output of plant, then of controller */
    int ncols = 0;
    for (int k = 0; k < 2; k++) {
        Fmu *f = fmus[k];
        f->nout = 0;
        for (int i = 0; i < f->nvars; i++)
            if (!strcmp(f->vars[i].causality, "output") && !strcmp(f->vars[i].type, "Real")) {
                f->out_vr[f->nout] = f->vars[i].vr;
                f->out_index[f->nout] = ncols++;
                f->nout++;
            }
    }
    double *table = calloc((size_t)ncols, sizeof *table);
    double *prev = calloc((size_t)ncols, sizeof *prev);

    /* connections of table_transport */
    const char *links[3][4] = {{"controller", "F_r_cmd", "plant", "F_r"},
                               {"plant", "v_meas", "controller", "v_meas"},
                               {"plant", "F_r_meas", "controller", "F_r_meas"}};
    Connection conns[3];
    for (int j = 0; j < 3; j++) {
        Fmu *from = !strcmp(links[j][0], "plant") ? &plant : &controller;
        Fmu *to = !strcmp(links[j][2], "plant") ? &plant : &controller;
        Variable *src = variable(from, links[j][1]), *dst = variable(to, links[j][3]);
        if (!src || strcmp(src->causality, "output") || strcmp(src->type, "Real"))
            die("%s FMU has no Real output %s", links[j][0], links[j][1]);
        if (!dst || strcmp(dst->causality, "input") || strcmp(dst->type, "Real"))
            die("%s FMU has no Real input %s", links[j][2], links[j][3]);
        conns[j].to = to;
        conns[j].to_vr = dst->vr;
        conns[j].from_index = -1;
        for (int i = 0; i < from->nout; i++)
            if (from->out_vr[i] == src->vr)
                conns[j].from_index = from->out_index[i];
    }

    /* Gauss-Seidel order */
    Fmu *order[2];
    if (!strcmp(order_arg, "controller,plant")) {
        order[0] = &controller;
        order[1] = &plant;
    } else if (!strcmp(order_arg, "plant,controller")) {
        order[0] = &plant;
        order[1] = &controller;
    } else
        die("--order must be controller,plant or plant,controller, got %s", order_arg);

    FILE *out = fopen(out_path, "w");
    if (!out)
        die("cannot write %s: %s", out_path, strerror(errno));
    fputs("time", out);
    for (int k = 0; k < 2; k++)
        for (int i = 0; i < fmus[k]->nvars; i++) {
            Variable *v = &fmus[k]->vars[i];
            if (!strcmp(v->causality, "output") && !strcmp(v->type, "Real"))
                fprintf(out, ",%s.%s", fmus[k]->role, v->name);
        }
    fputc('\n', out);
    size_t row_bytes = sizeof(double) * (size_t)(n_all + 1) * (size_t)(ncols + 1);
    double *rows = malloc(row_bytes), *first_rows = repeat > 1 ? malloc(row_bytes) : NULL;
    long nrows = 0, first_nrows = 0;
    for (int j = 0; j < nsets; j++)
        if (strcmp(sets[j].component, "plant") && strcmp(sets[j].component, "controller"))
            die("--set %s.%s: no component %s (plant, controller)", sets[j].component,
                sets[j].variable, sets[j].component);

    int error = 0, identical = 1;
    long steps_done = 0;
    double best_loop = -1.0, best_init = -1.0, best_plant = 0.0, best_controller = 0.0;
    for (long rep = 0; rep < repeat && !error; rep++) {
    nrows = 0;
    steps_done = 0;
    double t_init = now();
    /* instantiate and set the start values, in the system's component order */
    for (int k = 0; k < 2 && !error; k++) {
        Fmu *f = fmus[k];
        char uri[4200];
        snprintf(uri, sizeof uri, "file://%s/resources", f->dir);
        f->c = f->instantiate(f->role, fmi2CoSimulation, f->guid, uri, &callbacks, fmi2False,
                              quiet ? fmi2False : fmi2True);
        if (!f->c) {
            fprintf(stderr, "fmi_harness: %s: fmi2Instantiate returned NULL\n", f->role);
            error = 1;
            break;
        }
        for (int j = 0; j < nsets && !error; j++)
            if (!strcmp(sets[j].component, f->role))
                error = set_value(f, &sets[j]);
    }

#define GET_OUTPUTS(f, t) \
    do { \
        double buf_[MAX_VARS]; \
        fmi2Status st_ = (f)->get_real((f)->c, (f)->out_vr, (size_t)(f)->nout, buf_); \
        if (failed((f), "fmi2GetReal", st_, (t))) { error = 1; break; } \
        for (int i_ = 0; i_ < (f)->nout; i_++) table[(f)->out_index[i_]] = buf_[i_]; \
    } while (0)
#define SET_INPUTS(f, t) \
    do { \
        for (int j_ = 0; j_ < 3 && !error; j_++) \
            if (conns[j_].to == (f)) { \
                fmi2Status st_ = (f)->set_real((f)->c, &conns[j_].to_vr, 1, \
                                               &table[conns[j_].from_index]); \
                if (failed((f), "fmi2SetReal", st_, (t))) error = 1; \
            } \
    } while (0)
#define RECORD(t) \
    do { \
        double *row_ = rows + (size_t)nrows * (size_t)(ncols + 1); \
        row_[0] = (t); \
        memcpy(row_ + 1, table, sizeof(double) * (size_t)ncols); \
        nrows++; \
    } while (0)

    double t_stop = last > 0.0 ? t1 : t0 + (double)n * h;
    for (int k = 0; k < 2 && !error; k++)
        error = failed(fmus[k], "fmi2SetupExperiment",
                       fmus[k]->setup_experiment(fmus[k]->c, fmi2False, 0.0, t0, fmi2True,
                                                 t_stop), t0);
    for (int k = 0; k < 2 && !error; k++)
        error = failed(fmus[k], "fmi2EnterInitializationMode", fmus[k]->enter_init(fmus[k]->c),
                       t0);
    /* initialisation rounds, at most number of components + 1 (the master's default) */
    for (int round = 0; round < 3 && !error; round++) {
        for (int k = 0; k < 2 && !error; k++)
            GET_OUTPUTS(fmus[k], t0);
        if (error || (round > 0 && memcmp(prev, table, sizeof(double) * (size_t)ncols) == 0))
            break;
        memcpy(prev, table, sizeof(double) * (size_t)ncols);
        for (int k = 0; k < 2 && !error; k++)
            SET_INPUTS(fmus[k], t0);
    }
    for (int k = 0; k < 2 && !error; k++)
        error = failed(fmus[k], "fmi2ExitInitializationMode", fmus[k]->exit_init(fmus[k]->c),
                       t0);
    for (int k = 0; k < 2 && !error; k++)
        GET_OUTPUTS(fmus[k], t0);
    if (!error)
        RECORD(t0);
    double t_loop = now();
    t_init = t_loop - t_init;
    plant.busy = controller.busy = 0.0;

    for (long k = 0; k < n_all && !error; k++) {
        double t = t0 + (double)k * h;
        double t_next = t0 + (double)(k + 1) * h;
        double hs = h;
        if (k == n) { /* the last, shorter step: to exactly the stop time */
            t_next = t1;
            hs = last;
        }
        if (!jacobi) {
            for (int m = 0; m < 2 && !error; m++) {
                Fmu *f = order[m];
                double t_call = now();
                SET_INPUTS(f, t);
                if (error || failed(f, "fmi2DoStep", f->do_step(f->c, t, hs, fmi2True), t)) {
                    error = 1;
                    break;
                }
                GET_OUTPUTS(f, t_next);
                f->busy += now() - t_call;
            }
        } else {
            for (int m = 0; m < 2 && !error; m++) {
                Fmu *f = order[m];
                double t_call = now();
                SET_INPUTS(f, t);
                if (error || failed(f, "fmi2DoStep", f->do_step(f->c, t, hs, fmi2True), t))
                    error = 1;
                f->busy += now() - t_call;
            }
            for (int m = 0; m < 2 && !error; m++) {
                double t_call = now();
                GET_OUTPUTS(order[m], t_next);
                order[m]->busy += now() - t_call;
            }
        }
        if (error)
            break;
        RECORD(t_next);
        steps_done++;
    }
    t_loop = now() - t_loop;

    for (int k = 0; k < 2; k++)
        if (fmus[k]->c) {
            if (!error)
                fmus[k]->terminate(fmus[k]->c);
            fmus[k]->free_instance(fmus[k]->c);
            fmus[k]->c = NULL;
        }
    if (repeat > 1)
        printf("run=%ld steps=%ld init_s=%.6f loop_s=%.6f us_per_step=%.3f\n", rep + 1,
               steps_done, t_init, t_loop, steps_done ? 1e6 * t_loop / (double)steps_done : 0.0);
    if (best_loop < 0.0 || t_loop < best_loop) {
        best_loop = t_loop;
        best_plant = plant.busy;
        best_controller = controller.busy;
    }
    if (best_init < 0.0 || t_init < best_init)
        best_init = t_init;
    if (first_rows && rep == 0) {
        memcpy(first_rows, rows, row_bytes);
        first_nrows = nrows;
    } else if (first_rows && (nrows != first_nrows ||
               memcmp(first_rows, rows, sizeof(double) * (size_t)nrows * (size_t)(ncols + 1)))) {
        identical = 0;
    }
    } /* repeat */

    for (long r = 0; r < nrows; r++) {
        double *row = rows + (size_t)r * (size_t)(ncols + 1);
        fprintf(out, "%.17g", row[0]);
        for (int i = 0; i < ncols; i++)
            fprintf(out, ",%.17g", row[1 + i]);
        fputc('\n', out);
    }
    fclose(out);

    /* the summary: the fastest of the runs, and whether every run gave the same rows */
    double per = steps_done ? 1e6 / (double)steps_done : 0.0;
    printf("steps=%ld init_s=%.6f loop_s=%.6f us_per_step=%.3f plant_us_per_step=%.3f "
           "controller_us_per_step=%.3f runs=%ld identical=%d\n", steps_done, best_init,
           best_loop, per * best_loop, per * best_plant, per * best_controller, repeat,
           identical);
    free(first_rows);
    free(rows);
    free(table);
    free(prev);
    return error ? 1 : 0;
}
