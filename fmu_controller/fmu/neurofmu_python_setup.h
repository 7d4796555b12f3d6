/* Python set-up of NeuroController.fmu's status shim (linux64): gives pythonfmu's library an
 * interpreter when the host process has none (a C host), before that library is loaded.
 *
 * The FMU's resources/ hold the build interpreter's record (neurofmu_python.json, written by
 * fmu_controller/fmu/neurofmu_python_record.py). NEUROFMU_PYTHON=/path/to/python3 names another
 * interpreter, which is run once on the bundled record script to print its own record.
 */
#ifndef NEUROFMU_PYTHON_SETUP_H
#define NEUROFMU_PYTHON_SETUP_H

#include <stddef.h>

/* Make a CPython interpreter available to pythonfmu's library. A host that already runs one
 * (a Python process: fmpy, libcosimpy, ...) keeps it and nothing else happens. Otherwise the
 * recorded libpython is loaded with RTLD_GLOBAL, started with the recorded PYTHONHOME (unless
 * the user set PYTHONHOME) and the recorded site-packages on sys.path, and the runtime modules
 * are imported once to prove they load; the GIL is released before returning.
 *
 * resources: the FMU's resources folder. Returns 0 on success; otherwise -1 with a one-line
 * reason (naming what is missing and what to set) in error[0..size). Never aborts the process:
 * everything Python would abort on (no standard library at the home) is checked first. */
int neurofmu_python_setup(const char *resources, char *error, size_t size);

#endif
