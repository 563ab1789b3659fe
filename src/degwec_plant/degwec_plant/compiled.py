"""CasADi functions compiled to C once and kept in a cache, for the numerical kernels that run
every sample or every step (the estimator's filter; the MPC has its own NLP libraries in the
same directory, :mod:`degwec_mpc.codegen`).

Public API
----------
cache_dir()
    ``$DEGWEC_CACHE_DIR``, else ``$XDG_CACHE_HOME/degwec``, else ``~/.cache/degwec``.
find_compiler()
    The C compiler (``$CC``, else ``gcc``, else ``cc``), or None.
compiled(function, prefix, flags=("-O2",))
    The function as an ``external`` of a shared library in the cache, compiled first if the
    library of its generated source is not there; the function itself (CasADi's virtual
    machine, same results to rounding) without a compiler.
BoundFunction(function, inputs=None, outputs=None)
    ``function`` evaluated in place on arrays registered with its buffer once (no conversion
    of the arguments per call).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["cache_dir", "find_compiler", "compiled", "BoundFunction"]

_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Directory of the compiled libraries: ``$DEGWEC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/degwec``, else ``~/.cache/degwec``."""
    env = os.environ.get("DEGWEC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "degwec"


def find_compiler() -> str | None:
    """Path of the C compiler: ``$CC`` (default ``gcc``), else ``cc``; None without one."""
    name = os.environ.get("CC", "gcc")
    return shutil.which(name) or shutil.which("cc")


def compiled(function: ca.Function, prefix: str,
             flags: tuple[str, ...] = ("-O2",)) -> ca.Function:
    """``function`` compiled to C and loaded from the cache (see the module docstring).

    The library is named for a hash of the generated source, the flags and the CasADi
    version, so any change of the function makes a new one; it is written atomically, so a
    process loading it never sees a half-written file.
    """
    compiler = find_compiler()
    if compiler is None:
        warnings.warn(f"no C compiler found: {function.name()} runs in CasADi's virtual "
                      "machine (set CC or install gcc for the compiled kernel)", stacklevel=2)
        return function
    with tempfile.TemporaryDirectory(prefix="degwec_gen_") as tmp:
        source_name = f"{function.name()}.c"
        generator = ca.CodeGenerator(source_name, {"with_header": False})
        generator.add(function)
        generator.generate(tmp + os.sep)
        source = Path(tmp) / source_name
        text = source.read_bytes()
        key = hashlib.sha256(text + repr((flags, ca.__version__)).encode()).hexdigest()[:20]
        folder = cache_dir()
        lib = folder / f"{prefix}_{key}.so"
        with _LOCK:
            if not lib.is_file():
                folder.mkdir(parents=True, exist_ok=True)
                # compiled beside its final name: the rename is then atomic
                partial = folder / f".{lib.stem}.{os.getpid()}.so"
                try:
                    subprocess.run([compiler, "-fPIC", "-shared", *flags, str(source), "-o",
                                    str(partial), "-lm"], check=True, capture_output=True,
                                   timeout=1800)
                    os.replace(partial, lib)
                finally:
                    partial.unlink(missing_ok=True)
    return ca.external(function.name(), str(lib))


class BoundFunction:
    """``function`` evaluated in place on arrays registered with its buffer once: calling it
    computes :attr:`outputs` from the present values of :attr:`inputs`, with the numbers of
    a normal call (which converts its NumPy arguments element by element, as long as a small
    kernel's evaluation takes).

    ``inputs``/``outputs``: one array per argument/result, of its number of nonzeros in
    column-major order (a Fortran-ordered matrix, or a vector); default zero vectors.  They
    stay registered while this object lives: write into them, never rebind them.
    """

    def __init__(self, function: ca.Function, inputs=None, outputs=None) -> None:
        self.inputs = inputs if inputs is not None else [
            np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self.outputs = outputs if outputs is not None else [
            np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        self._buffer, self._evaluate = function.buffer()
        for i, array in enumerate(self.inputs):
            self._buffer.set_arg(i, memoryview(array.reshape(-1, order="F")))
        for i, array in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(array.reshape(-1, order="F")))

    def __call__(self) -> None:
        self._evaluate()
