/*
 * A minimal, independent FMI 2.0 / FMI 3.0 Co-Simulation importer for the cross-platform
 * test (tests/python/test_cross_platform.py). Built with gcc, x86_64-w64-mingw32-gcc and
 * aarch64-linux-gnu-gcc; it computes only with +, -, *, / so that its own arithmetic is
 * the same on every platform, and prints every value as the hex of its IEEE-754 bits.
 *
 * The plan comes on stdin, one item per line ("key value"), written by the test from
 * modelDescription.xml:
 *
 *   fmi 2|3                 mode closed|ref
 *   h HEX   steps N   every M           (step size bits, steps, output every M steps)
 *   fmu controller|plant|model          (starts one FMU's section)
 *     library PATH (UTF-8)   resources LOCATION   token GUID   name INSTANCE
 *     in VR...               out VR:COUNT...     (inputs; outputs, COUNT values each)
 *   um K HEX                 (closed: u_m = HEX from step K on; piecewise constant)
 *   row HEX...               (ref: time, then one value per input; linear interpolation)
 *
 * closed: the controller (in: y, u_m; out: u first) against the plant (in: u; out: y
 * first); at each t_k = k h: y from the plant, y and u_m to the controller, u from it,
 * u to the plant, then both step. Prints "t outputs-of-plant outputs-of-controller".
 * ref: one FMU, its inputs interpolated at t_k, outputs printed every M steps.
 * Every status is checked: anything but OK prints the call and exits with status 1.
 * Log messages of the FMUs go to stderr as "log INSTANCE STATUS CATEGORY: MESSAGE".
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#else
#include <dlfcn.h>
#endif

/* ---- the few FMI 2.0 types and functions used (written from the standard's text) ---- */
typedef void *Fmi2Component;
typedef unsigned int Fmi2Vr;
typedef int Fmi2Bool;
typedef void (*Fmi2Logger)(void *env, const char *instance, int status, const char *category,
                           const char *message, ...);
typedef struct {
    Fmi2Logger logger;
    void *(*allocate)(size_t n, size_t size);
    void (*release)(void *p);
    void (*step_finished)(void *env, int status);
    void *env;
} Fmi2Callbacks;
typedef Fmi2Component (*Fmi2Instantiate)(const char *name, int type, const char *guid,
                                         const char *resources, const Fmi2Callbacks *cb,
                                         Fmi2Bool visible, Fmi2Bool logging);
typedef int (*Fmi2Setup)(Fmi2Component c, Fmi2Bool tol_defined, double tol, double start,
                         Fmi2Bool stop_defined, double stop);
typedef int (*Fmi2Call)(Fmi2Component c);
typedef void (*Fmi2Free)(Fmi2Component c);
typedef int (*Fmi2Real)(Fmi2Component c, const Fmi2Vr *vr, size_t n, double *v);
typedef int (*Fmi2SetReal)(Fmi2Component c, const Fmi2Vr *vr, size_t n, const double *v);
typedef int (*Fmi2DoStep)(Fmi2Component c, double t, double h, Fmi2Bool no_set_prior);
#define FMI2_COSIMULATION 1

/* ---- the few FMI 3.0 types and functions used ---- */
typedef void *Fmi3Instance;
typedef uint32_t Fmi3Vr;
typedef void (*Fmi3Logger)(void *env, int status, const char *category, const char *message);
typedef Fmi3Instance (*Fmi3Instantiate)(const char *name, const char *token,
                                        const char *resources, bool visible, bool logging,
                                        bool event_mode_used, bool early_return_allowed,
                                        const Fmi3Vr *required, size_t n_required, void *env,
                                        Fmi3Logger logger, void *intermediate_update);
typedef int (*Fmi3EnterInit)(Fmi3Instance c, bool tol_defined, double tol, double start,
                             bool stop_defined, double stop);
typedef int (*Fmi3Call)(Fmi3Instance c);
typedef void (*Fmi3Free)(Fmi3Instance c);
typedef int (*Fmi3Get)(Fmi3Instance c, const Fmi3Vr *vr, size_t n, double *v, size_t nv);
typedef int (*Fmi3Set)(Fmi3Instance c, const Fmi3Vr *vr, size_t n, const double *v, size_t nv);
typedef int (*Fmi3DoStep)(Fmi3Instance c, double t, double h, bool no_set_prior,
                          bool *event_needed, bool *terminate, bool *early_return,
                          double *last_time);

typedef void (*Fn)(void); /* any function, cast to its type at the call */

#define MAXV 64
#define LINE 8192

typedef struct {
    char role[16], library[LINE], resources[LINE], token[256], name[128];
    Fmi2Vr in[MAXV], out[MAXV];
    size_t n_in, n_out, n_values; /* n_values: sum of the outputs' counts */
    size_t count[MAXV];
    void *lib, *inst;
    Fn f[8]; /* instantiate, setup/enter-init, exit-init, get, set, do-step, terminate, free */
} Fmu;

enum { F_INST, F_INIT, F_EXIT, F_GET, F_SET, F_STEP, F_TERM, F_FREE };

static int fmi = 0;

static _Noreturn void fail(const char *what, const char *detail)
{
    printf("FAIL %s %s\n", what, detail ? detail : "");
    fflush(stdout);
    exit(1);
}

static void check(int status, const Fmu *m, const char *call)
{
    if (status != 0) {
        printf("FAIL %s %s: returned status %d\n", m->name, call, status);
        fflush(stdout);
        exit(1);
    }
}

/* ---- loading: dlopen, or LoadLibraryW of the UTF-8 path made wide ---- */
static void *load_library(const char *path)
{
#ifdef _WIN32
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, NULL, 0);
    if (n <= 0)
        return NULL;
    wchar_t *wide = malloc(sizeof(wchar_t) * (size_t)n);
    if (!wide)
        return NULL;
    MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, wide, n);
    void *lib = (void *)LoadLibraryW(wide);
    free(wide);
    return lib;
#else
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
#endif
}

static Fn symbol(Fmu *m, const char *name)
{
#ifdef _WIN32
    Fn f = (Fn)GetProcAddress((HMODULE)m->lib, name);
#else
    void *p = dlsym(m->lib, name);
    Fn f;
    memcpy(&f, &p, sizeof f); /* POSIX: a dlsym result may be used as a function pointer */
#endif
    if (!f)
        fail("missing symbol", name);
    return f;
}

static const char *const FMI2_NAMES[8] = {
    "fmi2Instantiate", "fmi2SetupExperiment", "fmi2ExitInitializationMode", "fmi2GetReal",
    "fmi2SetReal", "fmi2DoStep", "fmi2Terminate", "fmi2FreeInstance"};
static const char *const FMI3_NAMES[8] = {
    "fmi3InstantiateCoSimulation", "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3DoStep",
    "fmi3Terminate", "fmi3FreeInstance"};

/* ---- logging callbacks ---- */
static void logger2(void *env, const char *instance, int status, const char *category,
                 const char *message, ...)
{
    va_list ap;
    (void)env;
    fprintf(stderr, "log %s %d %s: ", instance ? instance : "?", status,
            category ? category : "?");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void logger3(void *env, int status, const char *category, const char *message)
{
    const Fmu *m = env;
    fprintf(stderr, "log %s %d %s: %s\n", m->name, status, category ? category : "?",
            message ? message : "");
}

static const Fmi2Callbacks CALLBACKS2 = {logger2, calloc, free, NULL, NULL};

/* ---- one FMU through either version ---- */
static void open_fmu(Fmu *m, double stop)
{
    const char *const *names = fmi == 2 ? FMI2_NAMES : FMI3_NAMES;
    m->lib = load_library(m->library);
    if (!m->lib) {
#ifdef _WIN32
        char e[32];
        snprintf(e, sizeof e, " (error %lu)", (unsigned long)GetLastError());
        fprintf(stderr, "cannot load %s%s\n", m->library, e);
#else
        fprintf(stderr, "cannot load %s: %s\n", m->library, dlerror());
#endif
        fail("cannot load", m->library);
    }
    for (int i = 0; i < 8; i++)
        m->f[i] = symbol(m, names[i]);
    if (fmi == 2) {
        m->inst = ((Fmi2Instantiate)m->f[F_INST])(m->name, FMI2_COSIMULATION, m->token,
                                                  m->resources, &CALLBACKS2, 0, 0);
        if (!m->inst)
            fail("instantiate returned NULL:", m->name);
        check(((Fmi2Setup)m->f[F_INIT])(m->inst, 0, 0.0, 0.0, 1, stop), m,
              "fmi2SetupExperiment");
        Fmi2Call enter = (Fmi2Call)symbol(m, "fmi2EnterInitializationMode");
        check(enter(m->inst), m, "fmi2EnterInitializationMode");
    } else {
        /* loggingOn: FMI 3.0 logs nothing at all without it, not even why it failed */
        m->inst = ((Fmi3Instantiate)m->f[F_INST])(m->name, m->token, m->resources, false, true,
                                                  false, false, NULL, 0, m, logger3, NULL);
        if (!m->inst)
            fail("instantiate returned NULL:", m->name);
        check(((Fmi3EnterInit)m->f[F_INIT])(m->inst, false, 0.0, 0.0, true, stop), m,
              "fmi3EnterInitializationMode");
    }
}

static void exit_init(Fmu *m)
{
    check(((Fmi2Call)m->f[F_EXIT])(m->inst), m, "ExitInitializationMode");
}

static void set_values(Fmu *m, const Fmi2Vr *vr, size_t n, const double *v)
{
    if (fmi == 2)
        check(((Fmi2SetReal)m->f[F_SET])(m->inst, vr, n, v), m, "fmi2SetReal");
    else
        check(((Fmi3Set)m->f[F_SET])(m->inst, vr, n, v, n), m, "fmi3SetFloat64");
}

/* All outputs (n_values values): FMI 2.0 one scalar each, FMI 3.0 COUNT values each. */
static void get_outputs(Fmu *m, double *v)
{
    if (fmi == 2)
        check(((Fmi2Real)m->f[F_GET])(m->inst, m->out, m->n_out, v), m, "fmi2GetReal");
    else
        check(((Fmi3Get)m->f[F_GET])(m->inst, m->out, m->n_out, v, m->n_values), m,
              "fmi3GetFloat64");
}

static void do_step(Fmu *m, double t, double h)
{
    if (fmi == 2) {
        check(((Fmi2DoStep)m->f[F_STEP])(m->inst, t, h, 1), m, "fmi2DoStep");
        return;
    }
    bool event = false, terminate = false, early = false;
    double last = 0.0;
    check(((Fmi3DoStep)m->f[F_STEP])(m->inst, t, h, true, &event, &terminate, &early, &last), m,
          "fmi3DoStep");
    if (event || terminate || early)
        fail(m->name, "fmi3DoStep asked for event handling, termination or returned early");
}

static void close_fmu(Fmu *m)
{
    check(((Fmi2Call)m->f[F_TERM])(m->inst), m, "Terminate");
    ((Fmi2Free)m->f[F_FREE])(m->inst);
    /* The library stays loaded: unloading is not what this test is about. */
}

/* ---- output ---- */
static void put_hex(double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    printf(" %016" PRIx64, bits);
}

static void print_values(const double *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        put_hex(v[i]);
}

/* ---- the plan ---- */
static double hex_double(const char *s)
{
    char *end;
    uint64_t bits = strtoull(s, &end, 16);
    double x;
    if (end == s)
        fail("not a hex double:", s);
    memcpy(&x, &bits, sizeof x);
    return x;
}

typedef struct {
    char mode[16];
    double h;
    long steps, every;
    Fmu fmu[2];
    int n_fmu;
    long um_k[MAXV];
    double um_v[MAXV];
    int n_um;
    double *rows; /* n_rows x (1 + n_in) */
    size_t n_rows, cap_rows;
} Plan;

static void copy_value(char *dst, size_t size, const char *value)
{
    if (strlen(value) >= size)
        fail("plan value too long:", value);
    strcpy(dst, value);
}

static void parse_list(Fmu *m, const char *key, char *value)
{
    for (char *tok = strtok(value, " "); tok; tok = strtok(NULL, " ")) {
        unsigned long vr = strtoul(tok, &tok, 10), count = 1;
        if (*tok == ':')
            count = strtoul(tok + 1, NULL, 10);
        if (strcmp(key, "in") == 0) {
            if (m->n_in == MAXV)
                fail("too many inputs", m->name);
            m->in[m->n_in++] = (Fmi2Vr)vr;
        } else {
            if (m->n_out == MAXV || m->n_values + count > MAXV || count == 0)
                fail("too many outputs", m->name);
            m->count[m->n_out] = count;
            m->out[m->n_out++] = (Fmi2Vr)vr;
            m->n_values += count;
        }
    }
}

static void parse_row(Plan *p, char *value)
{
    size_t width = 1 + p->fmu[0].n_in;
    if (p->n_rows == p->cap_rows) {
        p->cap_rows = p->cap_rows ? 2 * p->cap_rows : 256;
        p->rows = realloc(p->rows, p->cap_rows * width * sizeof(double));
        if (!p->rows)
            fail("out of memory", NULL);
    }
    size_t i = 0;
    for (char *tok = strtok(value, " "); tok; tok = strtok(NULL, " ")) {
        if (i == width)
            fail("row has too many values", NULL);
        p->rows[p->n_rows * width + i++] = hex_double(tok);
    }
    if (i != width)
        fail("row has too few values", NULL);
    p->n_rows++;
}

static void read_plan(Plan *p)
{
    static char line[LINE];
    Fmu *m = NULL;
    while (fgets(line, sizeof line, stdin)) {
        line[strcspn(line, "\r\n")] = '\0';
        char *value = strchr(line, ' ');
        if (!value)
            continue;
        *value++ = '\0';
        const char *key = line;
        if (strcmp(key, "fmi") == 0)
            fmi = atoi(value);
        else if (strcmp(key, "mode") == 0)
            copy_value(p->mode, sizeof p->mode, value);
        else if (strcmp(key, "h") == 0)
            p->h = hex_double(value);
        else if (strcmp(key, "steps") == 0)
            p->steps = atol(value);
        else if (strcmp(key, "every") == 0)
            p->every = atol(value);
        else if (strcmp(key, "fmu") == 0) {
            if (p->n_fmu == 2)
                fail("more than two FMUs", NULL);
            m = &p->fmu[p->n_fmu++];
            copy_value(m->role, sizeof m->role, value);
        } else if (strcmp(key, "um") == 0) {
            char *rest;
            if (p->n_um == MAXV)
                fail("too many um steps", NULL);
            p->um_k[p->n_um] = strtol(value, &rest, 10);
            p->um_v[p->n_um++] = hex_double(rest);
        } else if (strcmp(key, "row") == 0)
            parse_row(p, value);
        else if (!m)
            fail("plan item before any fmu:", key);
        else if (strcmp(key, "library") == 0)
            copy_value(m->library, sizeof m->library, value);
        else if (strcmp(key, "resources") == 0)
            copy_value(m->resources, sizeof m->resources, value);
        else if (strcmp(key, "token") == 0)
            copy_value(m->token, sizeof m->token, value);
        else if (strcmp(key, "name") == 0)
            copy_value(m->name, sizeof m->name, value);
        else if (strcmp(key, "in") == 0 || strcmp(key, "out") == 0)
            parse_list(m, key, value);
        else
            fail("unknown plan item", key);
    }
    if ((fmi != 2 && fmi != 3) || p->h <= 0.0 || p->steps <= 0 || p->every <= 0)
        fail("plan lacks fmi, h, steps or every", NULL);
}

static Fmu *role(Plan *p, const char *name, size_t n_in)
{
    for (int i = 0; i < p->n_fmu; i++)
        if (strcmp(p->fmu[i].role, name) == 0) {
            if (p->fmu[i].n_in != n_in || p->fmu[i].n_out == 0)
                fail(name, "has the wrong number of inputs or no outputs");
            return &p->fmu[i];
        }
    fail("plan has no fmu", name);
}

/* ---- (a) the closed loop ---- */
static double u_m_at(const Plan *p, long k)
{
    double v = 0.0;
    for (int i = 0; i < p->n_um; i++)
        if (k >= p->um_k[i])
            v = p->um_v[i];
    return v;
}

static void closed_loop(Plan *p)
{
    Fmu *c = role(p, "controller", 2), *plant = role(p, "plant", 1);
    double stop = (double)p->steps * p->h, yv[MAXV], cv[MAXV];
    open_fmu(c, stop);
    open_fmu(plant, stop);
    exit_init(c);
    exit_init(plant);
    for (long k = 0; k <= p->steps; k++) {
        double t = (double)k * p->h;
        get_outputs(plant, yv);
        double in[2] = {yv[0], u_m_at(p, k)};
        set_values(c, c->in, 2, in);
        get_outputs(c, cv);
        set_values(plant, plant->in, 1, cv);
        if (k % p->every == 0) {
            put_hex(t);
            print_values(yv, plant->n_values);
            print_values(cv, c->n_values);
            putchar('\n');
        }
        if (k < p->steps) {
            do_step(c, t, p->h);
            do_step(plant, t, p->h);
        }
    }
    close_fmu(c);
    close_fmu(plant);
}

/* ---- (b) the reference experiment of one FMU ---- */
static void interpolate(const Plan *p, double t, size_t *seg, double *v)
{
    size_t w = 1 + p->fmu[0].n_in;
    const double *r = p->rows;
    while (*seg + 2 < p->n_rows && r[(*seg + 1) * w] <= t)
        (*seg)++;
    double t0 = r[*seg * w], t1 = r[(*seg + 1) * w];
    if (t < t0 || t > t1)
        fail("time outside the input table", NULL);
    double s = (t - t0) / (t1 - t0);
    for (size_t i = 1; i < w; i++) {
        double a = r[*seg * w + i], b = r[(*seg + 1) * w + i];
        v[i - 1] = a + (b - a) * s;
    }
}

static void reference(Plan *p)
{
    Fmu *m = &p->fmu[0];
    double stop = (double)p->steps * p->h, in[MAXV], out[MAXV];
    size_t seg = 0;
    if (p->n_fmu != 1 || p->n_rows < 2 || m->n_out == 0)
        fail("ref needs one FMU with outputs and two input rows or more", NULL);
    open_fmu(m, stop);
    interpolate(p, 0.0, &seg, in);
    set_values(m, m->in, m->n_in, in);
    exit_init(m);
    for (long k = 0;; k++) {
        double t = (double)k * p->h;
        if (k % p->every == 0) {
            get_outputs(m, out);
            put_hex(t);
            print_values(out, m->n_values);
            putchar('\n');
        }
        if (k == p->steps)
            break;
        interpolate(p, t, &seg, in);
        set_values(m, m->in, m->n_in, in);
        do_step(m, t, p->h);
    }
    close_fmu(m);
}

int main(void)
{
    static Plan plan;
    read_plan(&plan);
    if (strcmp(plan.mode, "closed") == 0)
        closed_loop(&plan);
    else if (strcmp(plan.mode, "ref") == 0)
        reference(&plan);
    else
        fail("unknown mode", plan.mode);
    printf("END\n");
    return fflush(stdout) == 0 ? 0 : 1;
}
