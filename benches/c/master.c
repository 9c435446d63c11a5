/* Issue 11: what a co-simulation master sees. A plain C master that dlopen()s two FMU
 * binaries into one process - the FractionalIsolator and the Reference FMUs' Feedthrough
 * (the FMI call floor: its fmi2DoStep does almost nothing) - and drives both with the same
 * loop, interleaved in chunks, printing ns per communication step for both, their ratio,
 * ns per internal step and the real-time factor. Run by benches/fmu_master.rs
 * (`cargo bench --bench fmu_master`), which builds this file and Feedthrough.so with gcc.
 *
 *   master ISO.so FEEDTHROUGH.so ISO_GUID VR_X1 VR_X2 VR_F1 VR_F2 [--quick] [--only CASE]
 *
 * One communication step of the loop: fmi2SetReal(x1, x2); [fmi2SetRealInputDerivatives
 * (x1', x2')]; fmi2DoStep(t, h); fmi2GetReal(F1, F2). The Feedthrough FMU cannot take input
 * derivatives (canInterpolateInputs = false: its fmi2SetRealInputDerivatives is an error that
 * ends the instance), so in the derivative cases the floor makes a second fmi2SetReal of
 * the same shape (two value references, two values) in its place.
 *
 * Each case instantiates both FMUs, initializes them, then alternates chunks of 2000
 * internal steps (isolator, floor, isolator, ...); the figure is the median over the
 * chunks (min in brackets), so a burst of other load on the machine hits both alike.
 * The ratio of the fastest chunks, "(fast)", is the figure least disturbed by other load.
 * `--only CASE` runs only the isolator in one case (for callgrind / perf profiles). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    const char *label;
    void *lib;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2SetRealInputDerivativesTYPE *set_der;
    fmi2DoStepTYPE *do_step;
    fmi2GetRealTYPE *get_real;
    fmi2TerminateTYPE *terminate;
    const char *guid;
    fmi2ValueReference in[2], out[2];
    int is_floor; /* 1: replace fmi2SetRealInputDerivatives by a second fmi2SetReal */
} Fmu;

static void *sym(void *lib, const char *name, const char *path) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "master: %s has no symbol %s\n", path, name);
        exit(2);
    }
    return f;
}

static void load(Fmu *f, const char *path) {
    /* RTLD_LOCAL: both libraries export the same fmi2* names */
    f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "master: dlopen %s: %s\n", path, dlerror());
        exit(2);
    }
    f->instantiate = (fmi2InstantiateTYPE *)sym(f->lib, "fmi2Instantiate", path);
    f->free_instance = (fmi2FreeInstanceTYPE *)sym(f->lib, "fmi2FreeInstance", path);
    f->setup = (fmi2SetupExperimentTYPE *)sym(f->lib, "fmi2SetupExperiment", path);
    f->enter = (fmi2EnterInitializationModeTYPE *)sym(f->lib, "fmi2EnterInitializationMode", path);
    f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(f->lib, "fmi2ExitInitializationMode", path);
    f->set_real = (fmi2SetRealTYPE *)sym(f->lib, "fmi2SetReal", path);
    f->set_der = (fmi2SetRealInputDerivativesTYPE *)sym(f->lib, "fmi2SetRealInputDerivatives", path);
    f->do_step = (fmi2DoStepTYPE *)sym(f->lib, "fmi2DoStep", path);
    f->get_real = (fmi2GetRealTYPE *)sym(f->lib, "fmi2GetReal", path);
    f->terminate = (fmi2TerminateTYPE *)sym(f->lib, "fmi2Terminate", path);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String cat, fmi2String msg, ...) {
    (void)env;
    if (status != fmi2OK) fprintf(stderr, "[%s] %s: %s\n", name ? name : "?", cat ? cat : "?", msg ? msg : "");
}

static void check(fmi2Status s, const Fmu *f, const char *what, long k) {
    if (s != fmi2OK) {
        fprintf(stderr, "master: %s: %s returned %d at communication step %ld\n", f->label, what, (int)s, k);
        exit(1);
    }
}

typedef struct {
    const char *name;
    double h;           /* communication step [s] */
    int internal;       /* internal steps per communication step (h / max_step) */
    int derivatives;    /* set input derivatives every step */
    int stop;           /* give a stop time in fmi2SetupExperiment */
    int accumulate;     /* t += h instead of t = k h */
    double stop_steps;  /* stop time = stop_steps * max_step (0: just the run's length) */
    long steps;         /* communication steps of the run */
} Case;

/* the state of one master loop over one instance */
typedef struct {
    const Fmu *f;
    fmi2Component c;
    long k;
    double t;
    double sn, cs, cr, sr, w; /* 550 Hz input by a rotation recurrence */
    double acc;
} Loop;

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void start(Loop *L, const Fmu *f, const Case *cs, double max_step) {
    memset(L, 0, sizeof *L);
    L->f = f;
    L->c = f->instantiate(f->label, fmi2CoSimulation, f->guid, "file:///tmp/", &callbacks, fmi2False, fmi2False);
    if (!L->c) {
        fprintf(stderr, "master: %s: fmi2Instantiate failed\n", f->label);
        exit(1);
    }
    double stop = cs->stop_steps > 0 ? cs->stop_steps * max_step : cs->steps * cs->h;
    check(f->setup(L->c, fmi2False, 0.0, 0.0, cs->stop ? fmi2True : fmi2False, stop), f, "fmi2SetupExperiment", -1);
    check(f->enter(L->c), f, "fmi2EnterInitializationMode", -1);
    check(f->exit_init(L->c), f, "fmi2ExitInitializationMode", -1);
    L->w = 2.0 * M_PI * 550.0;
    L->cr = cos(L->w * cs->h);
    L->sr = sin(L->w * cs->h);
    L->sn = 0.0;
    L->cs = 1.0;
}

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

/* n communication steps; returns ns per communication step */
static double run(Loop *L, const Case *cs, long n) {
    const Fmu *f = L->f;
    static const fmi2Integer order[2] = {1, 1};
    double x[2], dx[2], out[2];
    double t0 = now_ns();
    for (long i = 0; i < n; i++, L->k++) {
        double t = cs->accumulate ? L->t : L->k * cs->h;
        x[0] = 2e-4 * L->sn;
        x[1] = -1e-4 * L->cs;
        dx[0] = 2e-4 * L->w * L->cs;
        dx[1] = 1e-4 * L->w * L->sn;
        double sn = L->sn * L->cr + L->cs * L->sr;
        L->cs = L->cs * L->cr - L->sn * L->sr;
        L->sn = sn;
        check(f->set_real(L->c, f->in, 2, x), f, "fmi2SetReal", L->k);
        if (cs->derivatives) {
            if (f->is_floor)
                check(f->set_real(L->c, f->in, 2, dx), f, "fmi2SetReal (in place of derivatives)", L->k);
            else
                check(f->set_der(L->c, f->in, 2, order, dx), f, "fmi2SetRealInputDerivatives", L->k);
        }
        check(f->do_step(L->c, t, cs->h, fmi2True), f, "fmi2DoStep", L->k);
        check(f->get_real(L->c, f->out, 2, out), f, "fmi2GetReal", L->k);
        L->acc += out[1];
        L->t += cs->h;
    }
    return (now_ns() - t0) / n;
}

static void finish(Loop *L) {
    check(L->f->terminate(L->c), L->f, "fmi2Terminate", L->k);
    L->f->free_instance(L->c);
    if (!isfinite(L->acc)) {
        fprintf(stderr, "master: %s: non-finite outputs\n", L->f->label);
        exit(1);
    }
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *v, int n) {
    qsort(v, n, sizeof *v, cmp);
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

#define MAX_CHUNKS 1000

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: master ISO.so FEEDTHROUGH.so ISO_GUID VR_X1 VR_X2 VR_F1 VR_F2 [--quick] [--only CASE]\n");
        return 2;
    }
    int quick = 0;
    const char *only = NULL;
    for (int i = 8; i < argc; i++) {
        if (!strcmp(argv[i], "--quick")) quick = 1;
        else if (!strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    }
    Fmu iso = {.label = "isolator", .guid = argv[3], .is_floor = 0};
    iso.in[0] = (fmi2ValueReference)atoi(argv[4]);
    iso.in[1] = (fmi2ValueReference)atoi(argv[5]);
    iso.out[0] = (fmi2ValueReference)atoi(argv[6]);
    iso.out[1] = (fmi2ValueReference)atoi(argv[7]);
    /* Feedthrough (config.h): 7 Float64_continuous_input, 9 Float64_discrete_input,
     * 8 Float64_continuous_output, 10 Float64_discrete_output */
    Fmu ft = {.label = "feedthrough", .guid = "{37B954F1-CC86-4D8F-B97F-C7C36F6670D2}", .in = {7, 9}, .out = {8, 10}, .is_floor = 1};
    load(&iso, argv[1]);
    load(&ft, argv[2]);

    const double max_step = 1e-5;
    const long n = quick ? 100000 : 1000000; /* communication steps per case at h = 1e-5 */
    const Case cases[] = {
        {"h=1e-5 derivatives stop", 1e-5, 1, 1, 1, 0, 0, n},
        {"h=1e-5 derivatives no-stop", 1e-5, 1, 1, 0, 0, 0, n},
        {"h=1e-5 held stop", 1e-5, 1, 0, 1, 0, 0, n},
        {"h=1e-5 derivatives stop t+=h", 1e-5, 1, 1, 1, 1, 0, n},
        {"h=1e-4 derivatives stop", 1e-4, 10, 1, 1, 0, 0, n / 10},
        {"h=1e-4 derivatives no-stop", 1e-4, 10, 1, 0, 0, 0, n / 10},
        {"horizon 1e4 steps", 1e-5, 1, 1, 1, 0, 1e4, 10000},
        {"horizon 1e5 steps", 1e-5, 1, 1, 1, 0, 1e5, quick ? 20000 : 100000},
        {"horizon 1e6 steps", 1e-5, 1, 1, 1, 0, 1e6, quick ? 20000 : 100000},
        {"horizon 1e7 steps", 1e-5, 1, 1, 1, 0, 1e7, quick ? 20000 : 100000},
        {"horizon 1e8 steps", 1e-5, 1, 1, 1, 0, 1e8, quick ? 20000 : 100000},
        {"horizon 1e9 steps", 1e-5, 1, 1, 1, 0, 1e9, quick ? 20000 : 100000},
    };
    const int ncases = sizeof cases / sizeof cases[0];

    if (only) {
        for (int i = 0; i < ncases; i++) {
            if (strcmp(cases[i].name, only)) continue;
            Loop L;
            start(&L, &iso, &cases[i], max_step);
            double ns = run(&L, &cases[i], cases[i].steps);
            finish(&L);
            printf("%s: isolator alone %.1f ns per communication step\n", only, ns);
            return 0;
        }
        fprintf(stderr, "master: no case named %s\n", only);
        return 2;
    }

    printf("ns per communication step (median over interleaved chunks, fastest chunk in brackets)\n");
    printf("%-30s %18s %18s %7s %7s %12s %9s\n", "case", "isolator", "floor", "ratio", "(fast)", "ns/internal", "RT factor");
    for (int i = 0; i < ncases; i++) {
        const Case *cs = &cases[i];
        /* chunks of 2000 internal steps (~0.3 ms): shorter than a scheduler time slice, so
         * most chunks run undisturbed by other load on the machine */
        long chunk = 2000 / cs->internal;
        int chunks = (int)(cs->steps / chunk);
        if (chunks > MAX_CHUNKS) chunks = MAX_CHUNKS;
        static double a[MAX_CHUNKS], b[MAX_CHUNKS];
        Loop Li, Lf;
        start(&Li, &iso, cs, max_step);
        start(&Lf, &ft, cs, max_step);
        /* warm-up: the first 100 steps (the recent-weights window fills) are not timed */
        run(&Li, cs, 100 < cs->steps / 10 ? 100 : cs->steps / 10);
        run(&Lf, cs, 100 < cs->steps / 10 ? 100 : cs->steps / 10);
        long left = cs->steps - Li.k;
        if (chunks * chunk > left) chunks = (int)(left / chunk);
        for (int j = 0; j < chunks; j++) {
            a[j] = run(&Li, cs, chunk);
            b[j] = run(&Lf, cs, chunk);
        }
        finish(&Li);
        finish(&Lf);
        double ma = median(a, chunks), mb = median(b, chunks);
        char sa[32], sb[32];
        snprintf(sa, sizeof sa, "%.1f (%.1f)", ma, a[0]);
        snprintf(sb, sizeof sb, "%.1f (%.1f)", mb, b[0]);
        printf("%-30s %18s %18s %7.2f %7.2f %12.1f %9.1f\n", cs->name, sa, sb, ma / mb, a[0] / b[0], ma / cs->internal, cs->h * 1e9 / ma);
        fflush(stdout);
    }
    dlclose(iso.lib);
    dlclose(ft.lib);
    return 0;
}
