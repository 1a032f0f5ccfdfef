/*
 * Bring up a Python interpreter for pythonfmu's export library when the host process has none
 * (see python_runtime.c).
 */
#ifndef QUADCOSIM_PYTHON_RUNTIME_H
#define QUADCOSIM_PYTHON_RUNTIME_H

#include <stddef.h>

/* A python executable whose installation (libpython, prefix, sys.path) replaces the one
 * recorded at build time; docs/hosts.md. */
#define PYTHON_OVERRIDE_VARIABLE "QUADCOSIM_FMU_PYTHON"
/* In <FMU>/resources/: the build interpreter's description, and the script that describes an
 * interpreter (fmus/shim/python_environment.py). */
#define PYTHON_RECORD "quadcosim_python.txt"
#define PYTHON_PROBE "quadcosim_python_environment.py"

/* Make sure that an initialised Python runs in this process with no thread holding its GIL.
 * `resources` is the FMU's resources folder (a file system path). Returns NULL, or a
 * description of what was looked for and why it failed, written into `problem`. Thread-safe;
 * the interpreter, once up, stays up until the process ends. */
const char *ensure_python(const char *resources, char *problem, size_t size);

/* Called before each call into pythonfmu: a thread that Python does not know gets one thread
 * state for good, instead of one created and destroyed by pythonfmu in every call. */
void keep_thread_state(void);

#endif
