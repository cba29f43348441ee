"""The exit guard of the PythonFMU FMUs: release PythonFMU 0.7's static interpreter state
before the process exits, so that its ELF destructor does not touch freed memory and abort the
process (docs/native_hosts.md, section 1).

``NewtFmuBase.__init__`` calls :func:`guard_pythonfmu_exit`. Copied into every FMU under a unique
name by ``build_fmus.py``; imports nothing of the project.
"""

from __future__ import annotations

import atexit
import sys
import types

__all__ = ["guard_pythonfmu_exit"]

# the exit guard (docs/native_hosts.md section 1); a marker module in sys.modules, not a module
# global, because every FMU carries its own renamed copy of this module and one handler, which
# visits every loaded library, serves them all
_EXIT_GUARD = "_newt_pythonfmu_exit_guard"


def _reset_pythonfmu_states():
    """Release the static ``PyState`` of the PythonFMU 0.7 libraries in the process now.

    At a normal exit glibc runs the libraries' C++ static destructors (``__cxa_atexit``) before
    their ELF destructors; PythonFMU's ELF destructor then resets its already destroyed static
    ``shared_ptr<PyState>`` and decrements a counter in freed heap memory (``free(): corrupted
    unsorted chunks``, SIGABRT). Resetting it first, through the library's own exported
    ``finalizePythonInterpreter``, leaves both destructors an empty pointer. In a Python program
    (``sys.orig_argv`` set) atexit handlers run before any of that, with every library intact.
    In an interpreter PythonFMU itself started in a C host they run inside the exit handlers,
    after later-loaded libraries were destroyed: safe there only with a single library.
    """
    import ctypes
    import os

    class PhdrInfo(ctypes.Structure):  # the head of struct dl_phdr_info
        _fields_ = [("addr", ctypes.c_void_p), ("name", ctypes.c_char_p)]

    class DlInfo(ctypes.Structure):  # struct Dl_info
        _fields_ = [("fname", ctypes.c_char_p), ("fbase", ctypes.c_void_p),
                    ("sname", ctypes.c_char_p), ("saddr", ctypes.c_void_p)]

    libc, names, resets = ctypes.CDLL(None), [], []
    visitor = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(PhdrInfo), ctypes.c_size_t,
                               ctypes.c_void_p)
    libc.dl_iterate_phdr(visitor(lambda info, size, data: names.append(info.contents.name) or 0),
                         None)
    for name in filter(None, names):
        try:
            lib = ctypes.CDLL(name.decode(), os.RTLD_NOLOAD | os.RTLD_LAZY)
            fn = lib.finalizePythonInterpreter
        except (OSError, AttributeError, UnicodeError):
            continue
        found = DlInfo()  # only the library's own symbol, not one of its dependencies'
        if (libc.dladdr(ctypes.cast(fn, ctypes.c_void_p), ctypes.byref(found))
                and found.fname == name and found.sname == b"finalizePythonInterpreter"):
            resets.append(fn)
    if getattr(sys, "orig_argv", None) or len(resets) == 1:
        for fn in resets:
            fn()


def guard_pythonfmu_exit():
    """Register :func:`_reset_pythonfmu_states` once per process, however many FMUs (module
    copies) are loaded (Linux: the only platform measured)."""
    if sys.platform.startswith("linux") and _EXIT_GUARD not in sys.modules:
        sys.modules[_EXIT_GUARD] = types.ModuleType(_EXIT_GUARD)
        atexit.register(_reset_pythonfmu_states)
