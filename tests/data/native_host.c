/* A native FMI 2.0 co-simulation host: one FMU, its whole life, then a normal exit.

   native_host FMUDIR STEPS SET_VRS OUT_VRS

   FMUDIR   an unzipped FMU (modelDescription.xml, binaries/linux64/<id>.so, resources/)
   STEPS    doSteps of 1 ms after initialization
   SET_VRS  comma-separated value references set to 1.0 in initialization mode ("-" for none)
   OUT_VRS  comma-separated value references printed after the last step

   It loads the binary with dlopen, calls fmi2Instantiate, fmi2SetupExperiment,
   fmi2EnterInitializationMode, fmi2SetReal, fmi2ExitInitializationMode, the
   steps, fmi2GetReal, fmi2Terminate and fmi2FreeInstance, and returns 0 from
   main: what any C or C++ importer does. Any call not fmi2OK exits with 4.

   cc -o native_host native_host.c -ldl
*/
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef const char* fmi2String;
typedef int fmi2Boolean;
typedef double fmi2Real;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef struct {
    void (*logger)(void*, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(void*, fmi2Status);
    void* componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void* env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...)
{
    (void)env;
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    printf("log %s %d %s: %s\n", name ? name : "?", (int)status, category ? category : "-", text);
}

static int attribute(const char* xml, const char* name, char* out, size_t size)
{
    char key[64];
    snprintf(key, sizeof key, " %s=\"", name);
    const char* start = strstr(xml, key);
    if (!start) return -1;
    start += strlen(key);
    const char* end = strchr(start, '"');
    if (!end || (size_t)(end - start) >= size) return -1;
    memcpy(out, start, end - start);
    out[end - start] = 0;
    return 0;
}

static size_t references(const char* list, fmi2ValueReference* out, size_t max)
{
    size_t n = 0;
    if (strcmp(list, "-") == 0) return 0;
    for (const char* p = list; *p && n < max; p = strchr(p, ',') ? strchr(p, ',') + 1 : p + strlen(p))
        out[n++] = (fmi2ValueReference)strtoul(p, NULL, 10);
    return n;
}

static void* symbol(void* library, const char* name)
{
    void* address = dlsym(library, name);
    if (!address) { fprintf(stderr, "no %s\n", name); exit(3); }
    return address;
}

#define CHECK(call)                                                                                  \
    do {                                                                                             \
        fmi2Status status_ = (call);                                                                 \
        if (status_ != fmi2OK) { fprintf(stderr, "%s returned %d\n", #call, (int)status_); exit(4); } \
    } while (0)

int main(int argc, char** argv)
{
    if (argc != 5) { fprintf(stderr, "usage: %s FMUDIR STEPS SET_VRS OUT_VRS\n", argv[0]); return 1; }
    char dir[PATH_MAX], path[PATH_MAX + 64], uri[PATH_MAX + 16], guid[256], id[256];
    if (!realpath(argv[1], dir)) { perror(argv[1]); return 2; }
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    FILE* file = fopen(path, "rb");
    if (!file) { perror(path); return 2; }
    static char xml[1 << 20];
    xml[fread(xml, 1, sizeof xml - 1, file)] = 0;
    fclose(file);
    if (attribute(xml, "guid", guid, sizeof guid) || attribute(xml, "modelIdentifier", id, sizeof id)) return 2;
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    void* library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 2; }

    fmi2Component (*instantiate)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions*, fmi2Boolean,
                                 fmi2Boolean) = symbol(library, "fmi2Instantiate");
    fmi2Status (*setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) =
        symbol(library, "fmi2SetupExperiment");
    fmi2Status (*enter)(fmi2Component) = symbol(library, "fmi2EnterInitializationMode");
    fmi2Status (*leave)(fmi2Component) = symbol(library, "fmi2ExitInitializationMode");
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference*, size_t, const fmi2Real*) =
        symbol(library, "fmi2SetReal");
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*) =
        symbol(library, "fmi2GetReal");
    fmi2Status (*do_step)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) = symbol(library, "fmi2DoStep");
    fmi2Status (*terminate)(fmi2Component) = symbol(library, "fmi2Terminate");
    void (*free_instance)(fmi2Component) = symbol(library, "fmi2FreeInstance");

    static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("native", 1, guid, uri, &callbacks, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 5; }
    fmi2ValueReference set_vrs[64], out_vrs[64];
    fmi2Real ones[64], out[64];
    size_t n_set = references(argv[3], set_vrs, 64), n_out = references(argv[4], out_vrs, 64);
    for (size_t i = 0; i < n_set; i++) ones[i] = 1.0;
    CHECK(setup(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(enter(c));
    if (n_set) CHECK(set_real(c, set_vrs, n_set, ones));
    CHECK(leave(c));
    int steps = atoi(argv[2]);
    for (int k = 0; k < steps; k++) CHECK(do_step(c, k * 1e-3, 1e-3, 1));
    if (n_out) CHECK(get_real(c, out_vrs, n_out, out));
    printf("outputs");
    for (size_t i = 0; i < n_out; i++) printf(" %.17g", out[i]);
    printf("\n");
    CHECK(terminate(c));
    free_instance(c);
    printf("freed\n");
    return 0;
}
