/* Steps an FMI 2.0 Co-Simulation FMU's binary in C, without Python: the per-step cost of
 * the plant alone (benchmarks/bench_plant_passes.py).
 *
 * Usage: plant_step_harness BINARY.so SETUP.txt TICKS
 * SETUP.txt: the guid; the number of parameters, then "vr value" per line; the same for the
 * inputs (set before every step); the number of outputs, then one vr per line.
 * Each tick sets the inputs, calls fmi2DoStep over 1 ms and gets the outputs, as the
 * orchestrator does. Prints one line: median, p10 and p90 of the tick (us) and an FNV-1a
 * hash of every output bit of every tick (equal hashes: equal results bit for bit). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void* Component;
typedef struct { void* logger; void* allocate; void* free; void* step_finished; void* env; } Callbacks;

static void logger(void* env, const char* name, int status, const char* category, const char* message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    fprintf(stderr, "%s\n", message);
}

static int by_value(const void* a, const void* b) {
    double d = *(const double*)a - *(const double*)b;
    return (d > 0) - (d < 0);
}

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

int main(int argc, char** argv) {
    if (argc != 4) { fprintf(stderr, "usage: %s BINARY.so SETUP.txt TICKS\n", argv[0]); return 2; }
    void* so = dlopen(argv[1], RTLD_NOW);
    if (!so) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    Component (*instantiate)(const char*, int, const char*, const char*, const void*, int, int) = dlsym(so, "fmi2Instantiate");
    int (*setup)(Component, int, double, int, double) = dlsym(so, "fmi2SetupExperiment");
    int (*enter)(Component) = dlsym(so, "fmi2EnterInitializationMode");
    int (*leave)(Component) = dlsym(so, "fmi2ExitInitializationMode");
    int (*set_real)(Component, const unsigned*, size_t, const double*) = dlsym(so, "fmi2SetReal");
    int (*get_real)(Component, const unsigned*, size_t, double*) = dlsym(so, "fmi2GetReal");
    int (*do_step)(Component, double, double, int) = dlsym(so, "fmi2DoStep");
    FILE* f = fopen(argv[2], "r");
    char guid[128];
    int n_ticks = atoi(argv[3]), n;
    if (!f || fscanf(f, "%127s %d", guid, &n) != 2 || n_ticks < 1) { fprintf(stderr, "bad setup\n"); return 2; }
    Callbacks callbacks = { (void*)logger, (void*)calloc, (void*)free, NULL, NULL };
    Component c = instantiate("plant", 1, guid, "file:///tmp", &callbacks, 0, 0);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed (guid?)\n"); return 1; }
    setup(c, 0, 0.0, 0, 0.0);
    for (int i = 0; i < n; i++) {
        unsigned vr; double v;
        if (fscanf(f, "%u %lf", &vr, &v) != 2) return 2;
        set_real(c, &vr, 1, &v);
    }
    if (enter(c) || leave(c)) { fprintf(stderr, "initialization failed\n"); return 1; }
    int n_in, n_out;
    unsigned in_vr[512], out_vr[1024];
    double in_value[512], out_value[1024];
    if (fscanf(f, "%d", &n_in) != 1 || n_in > 512) return 2;
    for (int i = 0; i < n_in; i++) if (fscanf(f, "%u %lf", &in_vr[i], &in_value[i]) != 2) return 2;
    if (fscanf(f, "%d", &n_out) != 1 || n_out > 1024) return 2;
    for (int i = 0; i < n_out; i++) if (fscanf(f, "%u", &out_vr[i]) != 1) return 2;
    double* tick_us = malloc(sizeof(double) * n_ticks);
    unsigned long long hash = 1469598103934665603ULL;
    for (int k = 0; k < n_ticks; k++) {
        double start = now_us();
        set_real(c, in_vr, n_in, in_value);
        if (do_step(c, k * 1e-3, 1e-3, 1)) { fprintf(stderr, "fmi2DoStep failed at tick %d\n", k); return 1; }
        get_real(c, out_vr, n_out, out_value);
        tick_us[k] = now_us() - start;
        for (int i = 0; i < n_out; i++) {
            unsigned long long bits;
            memcpy(&bits, &out_value[i], sizeof bits);
            hash = (hash ^ bits) * 1099511628211ULL;
        }
    }
    qsort(tick_us, n_ticks, sizeof(double), by_value);
    printf("%.3f %.3f %.3f %016llx\n", tick_us[n_ticks / 2], tick_us[n_ticks / 10],
           tick_us[9 * n_ticks / 10], hash);
    return 0;
}
