/* Python set-up of NeuroController.fmu's status shim (linux64): see neurofmu_python_setup.h.
 *
 * pythonfmu's library does not link libpython: it expects the host process to have loaded one
 * (a Python host has). In a C host the dynamic loader would refuse it ("undefined symbol:
 * _Py_NoneStruct"), and even with libpython preloaded the interpreter would guess its home from
 * the host's PATH and miss the build's site-packages. This file loads the recorded libpython
 * with RTLD_GLOBAL (so pythonfmu's library and numpy's extension modules resolve against it),
 * starts it and checks the runtime modules import, before pythonfmu's library is loaded.
 *
 * No libpython symbol is linked: everything is looked up with dlsym, so the FMU's binary loads
 * in any process. The C API used is the part whose signatures take and return opaque pointers,
 * ints and C strings, the same in every CPython 3 (the record's version is checked first).
 */
#define _GNU_SOURCE /* RTLD_DEFAULT, pipe2 */
#include "neurofmu_python_setup.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

#define RECORD_FILE "neurofmu_python.json"
#define RECORD_SCRIPT "neurofmu_python_record.py"
#define OVERRIDE "NEUROFMU_PYTHON"
#define PATH_SIZE 4096
#define MAX_ITEMS 16
#define NAME_SIZE 64
#define MAX_TEXT (1 << 20)    /* a record is a few hundred bytes */
#define PROBE_TIMEOUT_MS 60000 /* one interpreter start and three module look-ups */

/* ------------------------------------------------------------------ the record */

typedef struct {
    char implementation[NAME_SIZE];
    char version[NAME_SIZE]; /* "3.11" */
    char executable[PATH_SIZE];
    char libpython[PATH_SIZE]; /* "" when the interpreter has no shared libpython */
    char base_prefix[PATH_SIZE];
    char base_exec_prefix[PATH_SIZE];
    char stdlib[PATH_SIZE];
    char site_packages[MAX_ITEMS][PATH_SIZE];
    size_t n_site_packages;
    char modules[MAX_ITEMS][NAME_SIZE];
    size_t n_modules;
    char missing[MAX_ITEMS][NAME_SIZE];
    size_t n_missing;
} Record;

typedef enum { TEXT, TEXT_OR_NULL, LIST } FieldKind;

typedef struct {
    const char *key;
    FieldKind kind;
    size_t offset;       /* of the text, or of the first list item */
    size_t size;         /* of the text or of one list item */
    size_t count_offset; /* LIST: of the item count */
    int required;
} Field;

#define TEXT_FIELD(name, kind, required) \
    {#name, kind, offsetof(Record, name), sizeof(((Record *)0)->name), 0, required}
#define LIST_FIELD(name)                                                          \
    {#name, LIST, offsetof(Record, name), sizeof(((Record *)0)->name[0]),         \
     offsetof(Record, n_##name), 1}

static const Field FIELDS[] = {
    TEXT_FIELD(implementation, TEXT, 1), TEXT_FIELD(version, TEXT, 1),
    TEXT_FIELD(executable, TEXT, 1),     TEXT_FIELD(libpython, TEXT_OR_NULL, 1),
    TEXT_FIELD(base_prefix, TEXT, 1),    TEXT_FIELD(base_exec_prefix, TEXT, 0),
    TEXT_FIELD(stdlib, TEXT, 1),         LIST_FIELD(site_packages),
    LIST_FIELD(modules),                 LIST_FIELD(missing),
};
#define N_FIELDS (sizeof FIELDS / sizeof FIELDS[0])

/* A reader of the JSON the record script writes: objects, arrays, strings, numbers, literals. */
typedef struct {
    const char *text, *p;
    int failed;
} Json;

static void json_ws(Json *j) {
    while (*j->p == ' ' || *j->p == '\t' || *j->p == '\n' || *j->p == '\r') j->p++;
}

static int json_take(Json *j, char c) {
    json_ws(j);
    if (*j->p != c) return 0;
    j->p++;
    return 1;
}

static int json_literal(Json *j, const char *word) {
    json_ws(j);
    size_t n = strlen(word);
    if (strncmp(j->p, word, n) != 0) return 0;
    j->p += n;
    return 1;
}

static int hex4(const char *p, unsigned *value) {
    *value = 0;
    for (int i = 0; i < 4; i++) {
        char c = p[i];
        unsigned digit = (c >= '0' && c <= '9')   ? (unsigned)(c - '0')
                         : (c >= 'a' && c <= 'f') ? (unsigned)(c - 'a' + 10)
                         : (c >= 'A' && c <= 'F') ? (unsigned)(c - 'A' + 10)
                                                  : 16u;
        if (digit == 16u) return 0;
        *value = *value * 16u + digit;
    }
    return 1;
}

/* A JSON string into out[0..size) as UTF-8; out may be NULL (skip). */
static void json_string(Json *j, char *out, size_t size) {
    size_t n = 0;
    if (!json_take(j, '"')) {
        j->failed = 1;
        return;
    }
    while (!j->failed && *j->p != '"') {
        unsigned char bytes[4];
        size_t len = 1;
        unsigned c = (unsigned char)*j->p++;
        if (c < 0x20) {
            j->failed = 1; /* also the end of the text */
            break;
        }
        if (c == '\\') {
            char e = *j->p++;
            const char *simple = strchr("\"\\/bfnrt", e);
            if (e && simple) {
                c = (unsigned char)"\"\\/\b\f\n\r\t"[simple - "\"\\/bfnrt"];
            } else if (e == 'u' && hex4(j->p, &c)) {
                j->p += 4;
                unsigned low;
                if (c >= 0xD800 && c < 0xDC00 && j->p[0] == '\\' && j->p[1] == 'u' &&
                    hex4(j->p + 2, &low) && low >= 0xDC00 && low < 0xE000) {
                    c = 0x10000 + ((c - 0xD800) << 10) + (low - 0xDC00);
                    j->p += 6;
                }
                if (c == 0 || (c >= 0xD800 && c < 0xE000)) {
                    j->failed = 1; /* NUL or a lone surrogate: no C path holds it */
                    break;
                }
            } else {
                j->failed = 1;
                break;
            }
        }
        if (c < 0x80) {
            bytes[0] = (unsigned char)c;
        } else if (c < 0x800) {
            bytes[0] = (unsigned char)(0xC0 | (c >> 6));
            bytes[1] = (unsigned char)(0x80 | (c & 0x3F));
            len = 2;
        } else if (c < 0x10000) {
            bytes[0] = (unsigned char)(0xE0 | (c >> 12));
            bytes[1] = (unsigned char)(0x80 | ((c >> 6) & 0x3F));
            bytes[2] = (unsigned char)(0x80 | (c & 0x3F));
            len = 3;
        } else {
            bytes[0] = (unsigned char)(0xF0 | (c >> 18));
            bytes[1] = (unsigned char)(0x80 | ((c >> 12) & 0x3F));
            bytes[2] = (unsigned char)(0x80 | ((c >> 6) & 0x3F));
            bytes[3] = (unsigned char)(0x80 | (c & 0x3F));
            len = 4;
        }
        if (out) {
            if (n + len >= size) {
                j->failed = 1; /* longer than any field */
                break;
            }
            memcpy(out + n, bytes, len);
        }
        n += len;
    }
    if (!j->failed) j->p++; /* the closing quote */
    if (out && size) out[j->failed ? 0 : n] = '\0';
}

static void json_skip(Json *j, int depth) {
    json_ws(j);
    if (depth > 16) {
        j->failed = 1;
    } else if (*j->p == '"') {
        json_string(j, NULL, 0);
    } else if (json_take(j, '[')) {
        if (json_take(j, ']')) return;
        do json_skip(j, depth + 1);
        while (!j->failed && json_take(j, ','));
        if (!j->failed && !json_take(j, ']')) j->failed = 1;
    } else if (json_take(j, '{')) {
        if (json_take(j, '}')) return;
        do {
            json_string(j, NULL, 0);
            if (!j->failed && !json_take(j, ':')) j->failed = 1;
            if (!j->failed) json_skip(j, depth + 1);
        } while (!j->failed && json_take(j, ','));
        if (!j->failed && !json_take(j, '}')) j->failed = 1;
    } else if (!json_literal(j, "true") && !json_literal(j, "false") &&
               !json_literal(j, "null")) {
        char *end;
        (void)strtod(j->p, &end);
        if (end == j->p) j->failed = 1;
        j->p = end;
    }
}

static void json_field(Json *j, const Field *f, Record *r) {
    char *base = (char *)r + f->offset;
    if (f->kind == TEXT_OR_NULL && json_literal(j, "null")) {
        base[0] = '\0';
    } else if (f->kind != LIST) {
        json_string(j, base, f->size);
    } else {
        size_t *count = (size_t *)((char *)r + f->count_offset);
        *count = 0;
        if (!json_take(j, '[')) {
            j->failed = 1;
        } else if (!json_take(j, ']')) {
            do {
                if (*count == MAX_ITEMS) j->failed = 1;
                else json_string(j, base + (*count)++ * f->size, f->size);
            } while (!j->failed && json_take(j, ','));
            if (!j->failed && !json_take(j, ']')) j->failed = 1;
        }
    }
}

/* Parse a record; 0 on success, else -1 with the reason (source names where the text came from). */
static int parse_record(const char *text, const char *source, Record *r, char *error,
                        size_t size) {
    Json j = {text, text, 0};
    unsigned seen = 0;
    char key[NAME_SIZE];
    memset(r, 0, sizeof *r);
    if (!json_take(&j, '{')) j.failed = 1;
    if (!j.failed && !json_take(&j, '}')) {
        do {
            json_string(&j, key, sizeof key);
            if (!j.failed && !json_take(&j, ':')) j.failed = 1;
            if (j.failed) break;
            size_t k = 0;
            while (k < N_FIELDS && strcmp(FIELDS[k].key, key) != 0) k++;
            if (k < N_FIELDS) {
                json_field(&j, &FIELDS[k], r);
                seen |= 1u << k;
            } else {
                json_skip(&j, 0);
            }
        } while (!j.failed && json_take(&j, ','));
        if (!j.failed && !json_take(&j, '}')) j.failed = 1;
    }
    if (j.failed) {
        snprintf(error, size, "%s: not a valid Python record (at byte %ld)", source,
                 (long)(j.p - j.text));
        return -1;
    }
    for (size_t k = 0; k < N_FIELDS; k++) {
        if (FIELDS[k].required && !(seen & (1u << k))) {
            snprintf(error, size, "%s: the Python record has no \"%s\"", source, FIELDS[k].key);
            return -1;
        }
    }
    if (!r->base_exec_prefix[0]) strcpy(r->base_exec_prefix, r->base_prefix);
    return 0;
}

static char *read_text(const char *path, char *error, size_t size) {
    FILE *file = fopen(path, "rb");
    if (!file) {
        snprintf(error, size, "cannot read %s: %s (rebuild the FMU)", path, strerror(errno));
        return NULL;
    }
    char *text = (char *)malloc(MAX_TEXT + 1);
    size_t n = text ? fread(text, 1, MAX_TEXT, file) : 0;
    fclose(file);
    if (!text) {
        snprintf(error, size, "out of memory reading %s", path);
        return NULL;
    }
    text[n] = '\0';
    return text;
}

/* ------------------------------------------------------------------ NEUROFMU_PYTHON */

static long elapsed_ms(const struct timespec *start) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (long)(now.tv_sec - start->tv_sec) * 1000 + (now.tv_nsec - start->tv_nsec) / 1000000;
}

/* Run `python script` once and return what it printed on stdout (malloc'd), or NULL. */
static char *probe(const char *python, const char *script, char *error, size_t size) {
    if (strchr(python, '/') && access(python, X_OK) != 0) {
        snprintf(error, size, OVERRIDE "=%s: %s (set it to a python3 executable)", python,
                 strerror(errno));
        return NULL;
    }
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) {
        snprintf(error, size, "cannot run " OVERRIDE "=%s: pipe: %s", python, strerror(errno));
        return NULL;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
    /* its own process group, so that a timeout ends whatever it started too */
    posix_spawnattr_t attributes;
    posix_spawnattr_init(&attributes);
    posix_spawnattr_setflags(&attributes, POSIX_SPAWN_SETPGROUP);
    posix_spawnattr_setpgroup(&attributes, 0);
    char *argv[] = {(char *)python, (char *)script, NULL};
    pid_t pid;
    int failed = posix_spawnp(&pid, python, &actions, &attributes, argv, environ);
    posix_spawnattr_destroy(&attributes);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (failed) {
        close(fds[0]);
        snprintf(error, size, OVERRIDE "=%s: cannot run it: %s (set it to a python3 executable)",
                 python, strerror(failed));
        return NULL;
    }
    char *text = (char *)malloc(MAX_TEXT + 1);
    size_t n = 0;
    int timed_out = 0;
    struct timespec start;
    clock_gettime(CLOCK_MONOTONIC, &start);
    while (text && n < MAX_TEXT) {
        long left = PROBE_TIMEOUT_MS - elapsed_ms(&start);
        struct pollfd p = {fds[0], POLLIN, 0};
        int ready = left > 0 ? poll(&p, 1, (int)left) : 0;
        if (ready < 0 && errno == EINTR) continue;
        if (ready == 0) {
            timed_out = 1;
            break;
        }
        ssize_t got = ready > 0 ? read(fds[0], text + n, MAX_TEXT - n) : -1;
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        n += (size_t)got;
    }
    close(fds[0]);
    if (timed_out) kill(-pid, SIGKILL);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
    }
    /* (waitpid fails with ECHILD in a host that ignores SIGCHLD: the output still counts) */
    if (!text) {
        snprintf(error, size, "out of memory running " OVERRIDE "=%s", python);
        return NULL;
    }
    text[n] = '\0';
    if (timed_out || n == 0) {
        if (timed_out)
            snprintf(error, size, OVERRIDE "=%s did not answer within %d s", python,
                     PROBE_TIMEOUT_MS / 1000);
        else
            snprintf(error, size,
                     OVERRIDE "=%s printed no Python record (exit status %d; run `%s %s` to see "
                              "why)",
                     python, WIFEXITED(status) ? WEXITSTATUS(status) : -1, python, script);
        free(text);
        return NULL;
    }
    return text;
}

/* ------------------------------------------------------------------ the interpreter */

typedef void PyObject; /* opaque: only pointers cross this interface */

typedef struct {
    int (*IsInitialized)(void);
    const char *(*GetVersion)(void);
    void (*InitializeEx)(int);
    void *(*SaveThread)(void);
    PyObject *(*SysGetObject)(const char *);
    PyObject *(*DecodeFSDefault)(const char *);
    int (*SequenceContains)(PyObject *, PyObject *);
    int (*ListAppend)(PyObject *, PyObject *);
    PyObject *(*ImportModule)(const char *);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    PyObject *(*ObjectStr)(PyObject *);
    PyObject *(*GetAttrString)(PyObject *, const char *);
    const char *(*AsUTF8)(PyObject *);
    void (*DecRef)(PyObject *);
    int *NoSiteFlag; /* may be NULL (a future CPython without it: site then runs) */
} PythonApi;

static const char *bind_api(void *lib, PythonApi *py) {
#define BIND_PY(field, symbol)                                   \
    if (!(*(void **)(&py->field) = dlsym(lib, symbol))) return symbol;
    BIND_PY(IsInitialized, "Py_IsInitialized");
    BIND_PY(GetVersion, "Py_GetVersion");
    BIND_PY(InitializeEx, "Py_InitializeEx");
    BIND_PY(SaveThread, "PyEval_SaveThread");
    BIND_PY(SysGetObject, "PySys_GetObject");
    BIND_PY(DecodeFSDefault, "PyUnicode_DecodeFSDefault");
    BIND_PY(SequenceContains, "PySequence_Contains");
    BIND_PY(ListAppend, "PyList_Append");
    BIND_PY(ImportModule, "PyImport_ImportModule");
    BIND_PY(ErrFetch, "PyErr_Fetch");
    BIND_PY(ObjectStr, "PyObject_Str");
    BIND_PY(GetAttrString, "PyObject_GetAttrString");
    BIND_PY(AsUTF8, "PyUnicode_AsUTF8");
    BIND_PY(DecRef, "Py_DecRef");
#undef BIND_PY
    py->NoSiteFlag = (int *)dlsym(lib, "Py_NoSiteFlag");
    return NULL;
}

/* "a, b, c" of names[0..n) into out (sized for MAX_ITEMS names). */
static void join_names(char *out, size_t size, const char (*names)[NAME_SIZE], size_t n) {
    out[0] = '\0';
    for (size_t i = 0; i < n; i++) {
        size_t used = strlen(out);
        snprintf(out + used, size - used, "%s%s", i ? ", " : "", names[i]);
    }
}

static void release(const PythonApi *py, PyObject *o) {
    if (o) py->DecRef(o);
}

/* "ExceptionType: message" of the pending Python exception (cleared) into out; of a message
 * of several lines (numpy's advice, say) only the last, which names the cause. */
static void exception_text(const PythonApi *py, char *out, size_t size) {
    PyObject *type = NULL, *value = NULL, *traceback = NULL;
    py->ErrFetch(&type, &value, &traceback);
    PyObject *name = type ? py->GetAttrString(type, "__name__") : NULL;
    PyObject *text = value ? py->ObjectStr(value) : NULL;
    const char *n = name ? py->AsUTF8(name) : NULL;
    const char *t = text ? py->AsUTF8(text) : NULL;
    size_t length = t ? strlen(t) : 0;
    while (length && (t[length - 1] == '\n' || t[length - 1] == ' ')) length--;
    const char *last = t;
    for (size_t i = 0; i < length; i++)
        if (t[i] == '\n') last = t + i + 1;
    snprintf(out, size, "%s: %.*s", n ? n : "error", (int)(t ? t + length - last : 0),
             t ? last : "");
    release(py, name);
    release(py, text);
    release(py, type);
    release(py, value);
    release(py, traceback);
    py->ErrFetch(&type, &value, &traceback); /* whatever the look-ups above raised */
    release(py, type);
    release(py, value);
    release(py, traceback);
}

/* sys.path += the record's site-packages; then import every runtime module once. */
static int load_modules(const PythonApi *py, const Record *r, char *error, size_t size) {
    PyObject *path = py->SysGetObject("path"); /* borrowed */
    for (size_t i = 0; path && i < r->n_site_packages; i++) {
        PyObject *folder = py->DecodeFSDefault(r->site_packages[i]);
        if (folder && py->SequenceContains(path, folder) == 0) py->ListAppend(path, folder);
        release(py, folder);
    }
    for (size_t i = 0; i < r->n_modules; i++) {
        PyObject *module = py->ImportModule(r->modules[i]);
        if (module) {
            release(py, module);
            continue;
        }
        char reason[1024], folders[2048] = "", names[MAX_ITEMS * (NAME_SIZE + 2)];
        exception_text(py, reason, sizeof reason);
        for (size_t k = 0; k < r->n_site_packages; k++) {
            size_t used = strlen(folders);
            snprintf(folders + used, sizeof folders - used, "%s%s", k ? ", " : "",
                     r->site_packages[k]);
        }
        const char *home = getenv("PYTHONHOME"); /* the user's (the record's is unset again) */
        join_names(names, sizeof names, r->modules, r->n_modules);
        snprintf(error, size, "%s not importable from %s: %s (%s%s%sset " OVERRIDE
                 " to a CPython %s that has %s)", r->modules[i],
                 r->n_site_packages ? folders : "sys.path", reason, home ? "PYTHONHOME=" : "",
                 home ? home : "", home ? " is set: unset it, or " : "", r->version, names);
        return -1;
    }
    return 0;
}

static int readable(const char *folder, const char *file) {
    char path[PATH_SIZE];
    int n = snprintf(path, sizeof path, "%s/%s", folder, file);
    return n > 0 && (size_t)n < sizeof path && access(path, R_OK) == 0;
}

/* Whether `found` ("3.11.7 (main, ...)" or "3.11") is the minor version `built` ("3.11"). */
static int same_minor(const char *built, const char *found) {
    size_t n = strlen(built);
    return strncmp(built, found, n) == 0 && (found[n] == '.' || found[n] == '\0' ||
                                             found[n] == ' ');
}

static int fail(char *error, size_t size, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(error, size, format, args);
    va_end(args);
    return -1;
}

/* The checks and the start, from the record `use` (the build's, or NEUROFMU_PYTHON's). */
static int start_python(const Record *built, const Record *use, const char *override,
                        int preloaded, char *error, size_t size) {
    const char *hint = override ? "point " OVERRIDE " at another interpreter" : "set " OVERRIDE;
    if (strcmp(use->implementation, "cpython") != 0)
        return fail(error, size, "%s is %s, not CPython (%s)", use->executable,
                    use->implementation, hint);
    if (!same_minor(built->version, use->version))
        return fail(error, size, "built with CPython %s, found %s at %s (set " OVERRIDE
                    " to a CPython %s)", built->version, use->version, use->executable,
                    built->version);
    if (use->n_missing) {
        char names[MAX_ITEMS * (NAME_SIZE + 2)];
        join_names(names, sizeof names, use->missing, use->n_missing);
        return fail(error, size, "%s not importable by %s (%s)", names, use->executable,
                    override ? "install them there, or point " OVERRIDE " at another "
                               "interpreter" : "set " OVERRIDE);
    }
    void *lib = RTLD_DEFAULT;
    const char *lib_name = preloaded ? "the host's libpython" : use->libpython;
    if (!preloaded) {
        if (!use->libpython[0])
            return fail(error, size, "%s has no shared libpython (%s, one built with "
                        "--enable-shared)", use->executable, hint);
        if (access(use->libpython, R_OK) != 0)
            return fail(error, size, "libpython%s not found at %s (%s)", use->version,
                        use->libpython, hint);
        lib = dlopen(use->libpython, RTLD_NOW | RTLD_GLOBAL); /* never closed */
        if (!lib) return fail(error, size, "cannot load %s (%s): %s", use->libpython, hint,
                              dlerror());
    }
    PythonApi py;
    const char *absent = bind_api(lib, &py);
    if (absent) return fail(error, size, "%s has no %s (%s)", lib_name, absent, hint);
    if (py.IsInitialized()) return 0; /* a host that embeds Python in a local scope */
    if (!same_minor(built->version, py.GetVersion()))
        return fail(error, size, "built with CPython %s, found %.*s in %s (set " OVERRIDE
                    " to a CPython %s)", built->version, (int)strcspn(py.GetVersion(), " "),
                    py.GetVersion(), lib_name, built->version);

    /* PYTHONHOME: the record's, unless the user set one. CPython aborts the process when the
     * home has no standard library, so that is checked first. */
    const char *user_home = getenv("PYTHONHOME");
    char home[2 * PATH_SIZE + 2] = "", stdlib[3 * PATH_SIZE];
    if (user_home) {
        size_t prefix = strcspn(user_home, ":");
        size_t base = strlen(use->base_prefix);
        const char *relative = strncmp(use->stdlib, use->base_prefix, base) == 0
                                   ? use->stdlib + base
                                   : NULL;
        if (relative)
            snprintf(stdlib, sizeof stdlib, "%.*s%s", (int)prefix, user_home, relative);
        else
            snprintf(stdlib, sizeof stdlib, "%.*s/lib/python%s", (int)prefix, user_home,
                     use->version);
    } else {
        if (strcmp(use->base_prefix, use->base_exec_prefix) == 0)
            snprintf(home, sizeof home, "%s", use->base_prefix);
        else
            snprintf(home, sizeof home, "%s:%s", use->base_prefix, use->base_exec_prefix);
        snprintf(stdlib, sizeof stdlib, "%s", use->stdlib);
    }
    if (!readable(stdlib, "os.py") || !readable(stdlib, "encodings/__init__.py"))
        return fail(error, size, "no CPython %s standard library at %s (%s)", use->version,
                    stdlib, user_home ? "unset PYTHONHOME, or point it at that Python's prefix"
                                      : hint);

    /* Started without site (no base site-packages, no .pth code): sys.path is the standard
     * library, PYTHONPATH if the user set one, then the record's site-packages, as in the
     * build's virtual environment. No signal handlers: the host keeps its own. PYTHONHOME is
     * set for the start only, so the host's child processes do not inherit it. */
    if (py.NoSiteFlag) *py.NoSiteFlag = 1;
    if (!user_home) setenv("PYTHONHOME", home, 1);
    py.InitializeEx(0);
    if (!user_home) unsetenv("PYTHONHOME");
    int loaded = load_modules(&py, use, error, size);
    (void)py.SaveThread(); /* release the GIL: pythonfmu takes it per call (PyGILState) */
    return loaded;
}

int neurofmu_python_setup(const char *resources, char *error, size_t size) {
    int (*is_initialized)(void);
    *(void **)(&is_initialized) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized && is_initialized()) return 0; /* a Python host: its own interpreter */

    char path[PATH_SIZE + 64], script[PATH_SIZE + 64];
    snprintf(path, sizeof path, "%s/" RECORD_FILE, resources);
    snprintf(script, sizeof script, "%s/" RECORD_SCRIPT, resources);
    const char *override = getenv(OVERRIDE);
    if (override && !*override) override = NULL;
    Record *built = (Record *)calloc(1, sizeof(Record));
    Record *other = override ? (Record *)calloc(1, sizeof(Record)) : NULL;
    char *text = NULL, source[PATH_SIZE + 64];
    int result = -1;
    if (!built || (override && !other)) {
        snprintf(error, size, "out of memory");
        goto done;
    }
    if (!(text = read_text(path, error, size))) goto done;
    if (parse_record(text, path, built, error, size) != 0) goto done;
    if (override) {
        free(text);
        if (!(text = probe(override, script, error, size))) goto done;
        snprintf(source, sizeof source, OVERRIDE "=%s", override);
        if (parse_record(text, source, other, error, size) != 0) goto done;
    }
    /* a libpython already in the global scope (LD_PRELOAD, or linked by the host) is used */
    result = start_python(built, override ? other : built, override, is_initialized != NULL,
                          error, size);
done:
    free(text);
    free(built);
    free(other);
    for (char *c = error; result != 0 && *c; c++)
        if (*c == '\n' || *c == '\r') *c = ' '; /* one line */
    return result;
}
