/* A plain C FMI 3.0 co-simulation host: two FMUs, Gauss-Seidel, no Python.
 *
 *   fmi3_host A.so A_ID A_TOKEN B.so B_ID B_TOKEN STOP H OUT.csv SPEC...
 *
 * A is stepped first, then B (Gauss-Seidel). Each SPEC is one of
 *   A>B:SRC:DST   connect Float64 output SRC of A to input DST of B (B>A the other way)
 *   A.s:VR=TEXT   set String parameter VR of A before initialisation (B.s for B)
 *   A.i:VR=N      Int32 parameter;  A.b:VR=0|1  Boolean parameter
 *   A.o:VR        record Float64 VR of A after every step (B.o for B)
 * Initialisation: fmi3EnterInitializationMode(startTime 0, stopTime STOP), then three
 * rounds of getting the connected outputs and setting the inputs, then
 * fmi3ExitInitializationMode. Row k of OUT.csv is t_k = k H and the recorded values, in
 * C99 hexadecimal floating point (%a), so a reader compares bits.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

typedef struct {
    void *lib;
    fmi3Instance inst;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3GetFloat64TYPE *get;
    fmi3SetFloat64TYPE *set;
    fmi3SetInt32TYPE *set_int;
    fmi3SetBooleanTYPE *set_bool;
    fmi3SetStringTYPE *set_string;
    fmi3DoStepTYPE *do_step;
    fmi3TerminateTYPE *terminate;
    fmi3FreeInstanceTYPE *free_instance;
} Fmu;

#define MAX 64
typedef struct { int to; fmi3ValueReference src, dst; } Link; /* to: 0 A, 1 B */
typedef struct { int who; fmi3ValueReference vr; } Rec;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message)
{
    fprintf(stderr, "[%s %d %s] %s\n", (const char *)env, (int)status, category, message);
}

static void *sym(void *lib, const char *name)
{
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(3);
    }
    return f;
}

static void load(Fmu *f, const char *path, const char *name, const char *token)
{
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
        exit(3);
    }
    f->instantiate = sym(f->lib, "fmi3InstantiateCoSimulation");
    f->enter_init = sym(f->lib, "fmi3EnterInitializationMode");
    f->exit_init = sym(f->lib, "fmi3ExitInitializationMode");
    f->get = sym(f->lib, "fmi3GetFloat64");
    f->set = sym(f->lib, "fmi3SetFloat64");
    f->set_int = sym(f->lib, "fmi3SetInt32");
    f->set_bool = sym(f->lib, "fmi3SetBoolean");
    f->set_string = sym(f->lib, "fmi3SetString");
    f->do_step = sym(f->lib, "fmi3DoStep");
    f->terminate = sym(f->lib, "fmi3Terminate");
    f->free_instance = sym(f->lib, "fmi3FreeInstance");
    f->inst = f->instantiate(name, token, NULL, fmi3False, fmi3False, fmi3False, fmi3False,
                             NULL, 0, (fmi3InstanceEnvironment)name, log_message, NULL);
    if (!f->inst) {
        fprintf(stderr, "%s: fmi3InstantiateCoSimulation failed\n", name);
        exit(3);
    }
}

static void check(fmi3Status s, const char *what)
{
    if (s > fmi3Warning) {
        fprintf(stderr, "%s returned %d\n", what, (int)s);
        exit(4);
    }
}

/* set the inputs of fmu `to` from the outputs of the other */
static void exchange(Fmu *fmus, const Link *links, int n, int to)
{
    for (int i = 0; i < n; i++) {
        if (links[i].to != to)
            continue;
        fmi3Float64 v;
        check(fmus[1 - to].get(fmus[1 - to].inst, &links[i].src, 1, &v, 1), "fmi3GetFloat64");
        check(fmus[to].set(fmus[to].inst, &links[i].dst, 1, &v, 1), "fmi3SetFloat64");
    }
}

static void record(FILE *out, Fmu *fmus, const Rec *recs, int n, double t)
{
    fprintf(out, "%a", t);
    for (int i = 0; i < n; i++) {
        fmi3Float64 v;
        check(fmus[recs[i].who].get(fmus[recs[i].who].inst, &recs[i].vr, 1, &v, 1),
              "fmi3GetFloat64");
        fprintf(out, ",%a", v);
    }
    fputc('\n', out);
}

int main(int argc, char **argv)
{
    if (argc < 10) {
        fprintf(stderr, "usage: fmi3_host A.so A_ID A_TOKEN B.so B_ID B_TOKEN STOP H OUT.csv "
                        "SPEC...\n");
        return 2;
    }
    Fmu fmus[2];
    load(&fmus[0], argv[1], argv[2], argv[3]);
    load(&fmus[1], argv[4], argv[5], argv[6]);
    double stop = strtod(argv[7], NULL), h = strtod(argv[8], NULL);
    FILE *out = fopen(argv[9], "w");
    Link links[MAX];
    Rec recs[MAX];
    int nl = 0, nr = 0;
    for (int i = 10; i < argc; i++) {
        const char *s = argv[i];
        int who = s[0] == 'B';
        if ((s[1] == '>') && nl < MAX) {
            unsigned src, dst;
            if (sscanf(s + 4, "%u:%u", &src, &dst) != 2) {
                fprintf(stderr, "bad connection %s\n", s);
                return 2;
            }
            links[nl++] = (Link){s[2] == 'B', src, dst};
        } else if (s[1] == '.' && s[2] == 'o' && nr < MAX) {
            recs[nr++] = (Rec){who, (fmi3ValueReference)strtoul(s + 4, NULL, 10)};
        } else if (s[1] == '.') {
            fmi3ValueReference vr = (fmi3ValueReference)strtoul(s + 4, NULL, 10);
            const char *value = strchr(s, '=') + 1;
            if (s[2] == 's')
                check(fmus[who].set_string(fmus[who].inst, &vr, 1, &value, 1), "fmi3SetString");
            else if (s[2] == 'i') {
                fmi3Int32 v = (fmi3Int32)atoi(value);
                check(fmus[who].set_int(fmus[who].inst, &vr, 1, &v, 1), "fmi3SetInt32");
            } else {
                fmi3Boolean v = atoi(value) != 0;
                check(fmus[who].set_bool(fmus[who].inst, &vr, 1, &v, 1), "fmi3SetBoolean");
            }
        }
    }
    for (int k = 0; k < 2; k++)
        check(fmus[k].enter_init(fmus[k].inst, fmi3False, 0.0, 0.0, fmi3True, stop),
              "fmi3EnterInitializationMode");
    for (int round = 0; round < 3; round++) {
        exchange(fmus, links, nl, 0);
        exchange(fmus, links, nl, 1);
    }
    for (int k = 0; k < 2; k++)
        check(fmus[k].exit_init(fmus[k].inst), "fmi3ExitInitializationMode");
    long n = (long)(stop / h + 0.5);
    record(out, fmus, recs, nr, 0.0);
    for (long k = 0; k < n; k++) {
        double t = (double)k * h; /* drift-free, as the master */
        for (int c = 0; c < 2; c++) {
            exchange(fmus, links, nl, c);
            fmi3Boolean event, terminate, early;
            fmi3Float64 last;
            check(fmus[c].do_step(fmus[c].inst, t, h, fmi3True, &event, &terminate, &early,
                                  &last), "fmi3DoStep");
            if (terminate || early || last != t + h) {
                fprintf(stderr, "fmi3DoStep at %g: terminate %d early %d last %a\n", t,
                        terminate, early, last);
                return 4;
            }
        }
        record(out, fmus, recs, nr, (double)(k + 1) * h);
    }
    fclose(out);
    for (int k = 0; k < 2; k++) {
        fmus[k].terminate(fmus[k].inst);
        fmus[k].free_instance(fmus[k].inst);
    }
    return 0;
}
