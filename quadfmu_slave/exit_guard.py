"""Work around pythonfmu 0.7.0's use-after-free at process exit (Linux).

pythonfmu's binary (``PySlaveInstance.cpp``) keeps the embedded interpreter in
a namespace-scope ``std::shared_ptr<PyState> pyState`` and also resets it from
``__attribute__((destructor)) onLibraryUnload()`` -> ``finalizePythonInterpreter()``
(``pyState = nullptr``). At ``exit()`` the C++ static destructor of ``pyState``
(registered with ``__cxa_atexit`` when the binary was loaded) runs first: it
finalizes Python and frees the shared_ptr's control block, but leaves the
shared_ptr's pointers as they were. ``_dl_fini`` then runs ``onLibraryUnload``,
whose ``pyState = nullptr`` decrements the use count inside the freed block.
When that block is in glibc's unsorted bin the decrement hits its ``bk`` link,
and the next ``free()`` (numpy's libgfortran ``close_units``) aborts with
``free(): corrupted unsorted chunks``.

The fix: register each loaded pythonfmu binary's own (exported)
``finalizePythonInterpreter`` with ``__cxa_atexit`` at instantiation. Exit
handlers run last-registered-first, so it runs before the static destructor:
Python is finalized the way a real unload would do it, ``pyState`` is left
empty, and the two later resets do nothing. Each binary is also pinned
(``dlopen(RTLD_NOLOAD)`` without ``dlclose``) so that the registered function
cannot be unloaded before exit (pythonfmu binaries are never unloaded anyway:
their STB_GNU_UNIQUE symbols make them NODELETE). Calling it twice (two FMUs
registering the same binary) is harmless: the second call finds ``pyState``
empty.

Harmless where the bug does not bite (Python hosts, Windows: nothing done off
Linux) and never raises.
"""

from __future__ import annotations

import sys

__all__ = ["guard_pythonfmu_exit"]

_registered: dict[int, int] = {}  # address of finalizePythonInterpreter -> pinning handle
_last_adds = -1  # dlpi_adds when the loaded objects were last scanned
_disabled = False


_TYPES: list = []  # (the dl_phdr_info structure, the callback type, libc), made once: ctypes caches
# the pointer type of every structure class for good, so a class made per call would leak per call


def _types():
    if not _TYPES:
        import ctypes

        class DlPhdrInfo(ctypes.Structure):
            _fields_ = [("dlpi_addr", ctypes.c_void_p), ("dlpi_name", ctypes.c_char_p),
                        ("dlpi_phdr", ctypes.c_void_p), ("dlpi_phnum", ctypes.c_uint16),
                        ("dlpi_adds", ctypes.c_ulonglong), ("dlpi_subs", ctypes.c_ulonglong)]

        callback_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(DlPhdrInfo), ctypes.c_size_t,
                                         ctypes.c_void_p)
        _TYPES.extend([DlPhdrInfo, callback_type, ctypes.CDLL(None, use_errno=True)])
    return _TYPES


def guard_pythonfmu_exit() -> int:
    """Register every newly loaded pythonfmu binary's finalizer to run first at exit; return how many."""
    global _last_adds, _disabled
    if _disabled or not sys.platform.startswith("linux"):
        return 0
    try:
        import ctypes

        DlPhdrInfo, callback_type, libc = _types()
        names: list[bytes] = []
        adds = [0]

        def collect(info, size, _data):
            entry = info.contents
            if size >= ctypes.sizeof(DlPhdrInfo):
                adds[0] = entry.dlpi_adds
            if entry.dlpi_name:
                names.append(entry.dlpi_name)
            return 0

        libc.dl_iterate_phdr.argtypes = [callback_type, ctypes.c_void_p]
        libc.dl_iterate_phdr(callback_type(collect), None)
        if adds[0] and adds[0] == _last_adds:
            return 0  # nothing loaded since the last scan
        _last_adds = adds[0]

        dlopen, dlsym = libc.dlopen, libc.dlsym
        dlopen.restype, dlopen.argtypes = ctypes.c_void_p, [ctypes.c_char_p, ctypes.c_int]
        dlsym.restype, dlsym.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]
        dlclose = libc.dlclose
        dlclose.argtypes = [ctypes.c_void_p]
        cxa_atexit = libc["__cxa_atexit"]
        cxa_atexit.restype = ctypes.c_int
        cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        rtld_lazy, rtld_noload = 0x1, 0x4

        count = 0
        for name in names:
            handle = dlopen(name, rtld_lazy | rtld_noload)  # the loaded object itself, by its l_name
            if not handle:
                continue
            finalize = dlsym(handle, b"finalizePythonInterpreter")
            if not finalize or finalize in _registered or not dlsym(handle, b"fmi2Instantiate"):
                dlclose(handle)
                continue
            if cxa_atexit(finalize, None, None) != 0:
                dlclose(handle)
                continue
            _registered[finalize] = handle  # never closed: keeps the binary mapped until exit
            count += 1
        return count
    except Exception:  # noqa: BLE001 - a missing ctypes or libc symbol only leaves pythonfmu as it is
        _disabled = True
        return 0
