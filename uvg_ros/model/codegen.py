"""Compile CasADi functions to C for the simulator's hot loop (generated code).

The generated C is written to a cache directory (``$UVG_ROS_CACHE`` or
``~/.cache/uvg_ros``) under a name that hashes the functions' serialised form, so it
is compiled once per model and CasADi version and reused. The C is CasADi's own
output for the same symbolic expressions, so results equal the interpreted
functions' to rounding. Without a C compiler the interpreted functions are used
(slower, same numbers) and a note says so once.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from uvg_ros import progress
from uvg_ros.model.cache import cache_dir, cache_key

_warned = False


def compiler() -> str | None:
    """The C compiler code generation uses ($CC, else cc or gcc), or None (no compiler, or
    $UVG_ROS_NO_CODEGEN set)."""
    if os.environ.get("UVG_ROS_NO_CODEGEN"):
        return None
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def compile_functions(functions: dict, label: str) -> dict:
    """Return {key: callable} with the same signatures, compiled when possible."""
    lib, compiled = compile_library(functions, label)
    return compiled if lib is not None else dict(functions)


def compile_library(functions: dict, label: str, extra_source: str = "",
                    flags: tuple[str, ...] = ("-O1",)):
    """Generate C for ``functions`` (and append ``extra_source``, hand-written C that
    calls them), compile it with ``flags`` into one shared library in the cache, and
    return (the ctypes library, {key: CompiledFunction}); (None, {}) without a compiler
    or when compilation fails (a note on stderr says so once). The cache name hashes
    the CasADi version, every function, the extra source and the flags, so a change to
    any of them compiles anew."""
    global _warned
    cc = compiler()
    if cc is None:
        if not _warned and not os.environ.get("UVG_ROS_NO_CODEGEN"):
            print("uvg_ros: no C compiler found; using interpreted CasADi functions",
                  file=sys.stderr)
            _warned = True
        return None, {}
    name = library_name(functions, label, extra_source, flags)
    directory = cache_dir()
    library = directory / f"{name}.so"
    if not library.exists():
        directory.mkdir(parents=True, exist_ok=True)
        with _build_lock(directory / f"{name}.lock", name):
            # (another process may have built it while this one waited for the lock)
            if not library.exists() and not _build(cc, flags, name, functions,
                                                   extra_source, directory, library):
                return None, {}
    lib = ctypes.CDLL(str(library))
    return lib, {key: CompiledFunction(lib, fn) for key, fn in functions.items()}


def library_name(functions: dict, label: str, extra_source: str = "",
                 flags: tuple[str, ...] = ("-O1",)) -> str:
    """The cached library's name: ``label`` and a key (``cache.cache_key``) of the CasADi
    version, every function's serialised form, the extra source and the flags."""
    keyed = [[str(key), functions[key].serialize()] for key in sorted(functions, key=str)]
    key = cache_key("codegen", ca.CasadiMeta.version(), keyed, extra_source, list(flags),
                    length=16)
    return f"{label}_{key}"


@contextlib.contextmanager
def _build_lock(path: Path, name: str):
    """Hold an exclusive lock on ``path`` while the block runs: one builder per library.
    Processes that ask for the same library at once (nodes starting together on a cold
    cache, Dask workers, parallel tests) each compiled it before: in a cold-cache run of
    the suite, 3 builds (8 s) overlapped another process's build of the same library.
    A process that has to wait says so. Where the cache cannot hold a lock file, the
    block runs unlocked, as before."""
    try:
        handle = open(path, "a")
    except OSError:
        yield
        return
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            with progress.activity(f"waiting for another process building {name}"):
                fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _build(cc: str, flags, name: str, functions: dict, extra_source: str,
           directory: Path, library: Path) -> bool:
    """Generate and compile the library into ``library``; False (and a note) when the
    compiler fails."""
    with progress.activity(f"generating C code for {name} (once; cached in "
                           f"{directory})"), \
            tempfile.TemporaryDirectory(dir=directory) as tmp:
        generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in functions.values():
            generator.add(fn)
        generator.generate(tmp + os.sep)
        source = Path(tmp) / f"{name}.c"
        if extra_source:
            with source.open("a") as out:
                out.write("\n" + extra_source)
        built = Path(tmp) / f"{name}.so"
        try:
            subprocess.run([cc, *flags, "-shared", "-fPIC", "-o", str(built),
                            str(source), "-lm"],
                           check=True, capture_output=True, text=True)
        except subprocess.CalledProcessError as err:  # keep working, just slower
            print(f"uvg_ros: code generation failed ({err.stderr.strip()[:200]}); "
                  "using interpreted CasADi functions", file=sys.stderr)
            return False
        os.replace(built, library)  # atomic: a reader never sees half a library
    return True


class CompiledFunction:
    """Calls one generated C function through ctypes with preallocated buffers: the
    same inputs and outputs as the CasADi Function (NumPy arrays; column vectors come
    back flat), at a few microseconds of overhead instead of tens."""

    def __init__(self, lib, fn: ca.Function):
        self.name = fn.name()
        self._call = getattr(lib, self.name)
        work = getattr(lib, f"{self.name}_work")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        if work(*(ctypes.byref(v) for v in sizes)):
            raise RuntimeError(f"{self.name}_work failed")
        n_arg, n_res, n_iw, n_w = (v.value for v in sizes)
        self._inputs = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._outputs = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i in range(fn.n_in()):
            if fn.nnz_in(i) != fn.numel_in(i):
                raise ValueError(f"{self.name}: sparse input {i} is not supported")
        self._shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self._scatter = []
        for i in range(fn.n_out()):
            sp = fn.sparsity_out(i)
            self._scatter.append(None if sp.is_dense() else (np.array(sp.row()),
                                                              np.array(sp.get_col())))
        self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
        self._w = np.zeros(max(n_w, 1))
        ptr = ctypes.c_void_p
        self._arg = (ptr * max(n_arg, 1))(*[b.ctypes.data for b in self._inputs])
        self._res = (ptr * max(n_res, 1))(*[b.ctypes.data for b in self._outputs])
        self._call.argtypes = [ptr, ptr, ptr, ptr, ctypes.c_int]
        self._call.restype = ctypes.c_int
        self._ptrs = (ctypes.addressof(self._arg), ctypes.addressof(self._res),
                      self._iw.ctypes.data, self._w.ctypes.data)
        # dense column vectors (most outputs) come back as a flat copy of the buffer
        self._flat = [scatter is None and cols == 1
                      for scatter, (_, cols) in zip(self._scatter, self._shapes, strict=True)]

    def __call__(self, *args):
        for buf, value in zip(self._inputs, args, strict=True):
            if getattr(value, "ndim", 0) == 1:
                buf[:] = value  # a vector: no ravel (it is most calls, per control period)
            else:
                buf[:] = np.ravel(value, order="F")
        if self._call(*self._ptrs, 0):
            raise RuntimeError(f"{self.name}: evaluation failed")
        outs = []
        for buf, (rows, cols), scatter, flat in zip(self._outputs, self._shapes,
                                                    self._scatter, self._flat, strict=True):
            if flat:
                outs.append(buf.copy())
                continue
            if scatter is None:
                out = buf.reshape((rows, cols), order="F").copy()
            else:
                out = np.zeros((rows, cols))
                out[scatter[0], scatter[1]] = buf
            outs.append(out[:, 0] if cols == 1 else out)
        return outs[0] if len(outs) == 1 else tuple(outs)
