"""Compiled NLP libraries: C code generated from the transcription, compiled once and cached.

Public API
----------
cache_dir(), clear_cache()
    The directory of compiled NLP libraries (``$DEGWEC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/degwec``, else ``~/.cache/degwec``), and a way to empty it.
cache_key(params, config) -> str
    Hash of everything that defines the generated functions: model parameters, the
    configuration fields that change the NLP, the CasADi version and
    :data:`degwec_mpc.transcription.TRANSCRIPTION_VERSION`.  A library is
    ``cache_dir() / f"mpc_{key}.so"``.
cached_library(params, config, layout) -> (path, compile_s)
    The library of this problem from the cache, compiled into it first if it is missing.
jit_library(params, config, layout) -> (folder, path, compile_s)
    A library compiled into a temporary folder (kept while ``folder`` lives).
find_compiler() -> str | None
    The C compiler (``$CC``, else ``gcc``, else ``cc``).
CODEGEN_COUNTERS
    Process-wide counts of libraries compiled and loaded from the cache.

A library holds the solver plugin's NLP functions (:func:`~degwec_mpc.transcription.
structured_functions` with ``graph="map"``, the plugin's own generated dependencies with
``graph="sx"``) and the interval increments
(:data:`~degwec_mpc.transcription.INCREMENT_FUNCTION`).  It is written atomically, so a
process loading it never sees a half-written file.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import casadi as ca

from degwec_mpc.config import MpcConfig
from degwec_mpc.transcription import (
    TRANSCRIPTION_VERSION,
    Layout,
    build_nlp,
    increment_stage,
    solver_options,
    structured_functions,
)
from degwec_plant.params import ModelParams

__all__ = [
    "CODEGEN_COUNTERS",
    "cache_dir",
    "cache_key",
    "cached_library",
    "clear_cache",
    "find_compiler",
    "jit_library",
]

#: Process-wide counters of the compiled-library cache (read by tests and the benchmark).
CODEGEN_COUNTERS = {"compiled": 0, "loaded": 0}
_CACHE_LOCK = threading.Lock()

#: The configuration fields that change the generated code (the rest are solver options).
_KEY_FIELDS = ("horizon_s", "step_s", "solver", "cost_form", "damage_form", "graph", "scaling",
               "hessian", "compiler_flags")


def cache_dir() -> Path:
    """Directory of compiled NLP libraries: ``$DEGWEC_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/degwec``, else ``~/.cache/degwec``."""
    env = os.environ.get("DEGWEC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "degwec"


def clear_cache() -> int:
    """Delete every cached NLP library of this project; returns the number of files removed."""
    folder = cache_dir()
    removed = 0
    if folder.is_dir():
        for path in folder.glob("mpc_*.so"):
            path.unlink(missing_ok=True)
            removed += 1
    return removed


def find_compiler() -> str | None:
    """Path of the C compiler: ``$CC`` (default ``gcc``), else ``cc``; None without one."""
    name = os.environ.get("CC", "gcc")
    return shutil.which(name) or shutil.which("cc")


def cache_key(params: ModelParams, config: MpcConfig) -> str:
    """Hash of everything that defines the generated NLP functions."""
    fields = {name: getattr(config, name) for name in _KEY_FIELDS}
    payload = {"params": params.as_dict(), "config": fields,
               "casadi": ca.__version__, "transcription": TRANSCRIPTION_VERSION}
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def cached_library(params: ModelParams, config: MpcConfig, layout: Layout) -> tuple[Path, float]:
    """``(path, compile seconds)`` of the problem's library in :func:`cache_dir`; it is
    compiled first if it is not there (else the seconds are 0)."""
    folder = cache_dir()
    lib = folder / f"mpc_{cache_key(params, config)}.so"
    with _CACHE_LOCK:
        if lib.is_file():
            CODEGEN_COUNTERS["loaded"] += 1
            return lib, 0.0
        return lib, _compile_library(params, config, layout, folder, lib)


def jit_library(params: ModelParams, config: MpcConfig,
                layout: Layout) -> tuple[tempfile.TemporaryDirectory, Path, float]:
    """``(folder, path, compile seconds)`` of a library compiled into a temporary folder,
    which is removed when ``folder`` is cleaned up or collected."""
    folder = tempfile.TemporaryDirectory(prefix="degwec_jit_")
    lib = Path(folder.name) / "mpc_jit.so"
    return folder, lib, _compile_library(params, config, layout, Path(folder.name), lib)


def _generate_source(params: ModelParams, config: MpcConfig, layout: Layout,
                     folder: Path) -> list[Path]:
    plugin, opts = solver_options(config, layout, warm=False)
    increments = ca.CodeGenerator("increments.c", {"with_header": False})
    increments.add(increment_stage(params, config, layout))
    increments.generate(str(folder) + os.sep)
    if config.graph == "map":
        generator = ca.CodeGenerator("nlp.c", {"with_header": False})
        for function in structured_functions(params, config, layout, plugin):
            generator.add(function)
        generator.generate(str(folder) + os.sep)
    else:
        nlp = build_nlp(params, config, layout)
        solver = ca.nlpsol("mpc_codegen", plugin, nlp, opts)
        cwd = os.getcwd()
        os.chdir(folder)
        try:
            solver.generate_dependencies("nlp.c")
        finally:
            os.chdir(cwd)
    return [folder / "nlp.c", folder / "increments.c"]


def _compile_library(params: ModelParams, config: MpcConfig, layout: Layout, folder: Path,
                     lib: Path) -> float:
    """Generate and compile the library ``lib``; returns the seconds it took."""
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        sources = _generate_source(params, config, layout, Path(tmp))
        partial = Path(tmp) / "nlp.so"
        cmd = [find_compiler() or "gcc", "-fPIC", "-shared", *config.compiler_flags,
               *map(str, sources), "-o", str(partial), "-lm"]
        subprocess.run(cmd, check=True, capture_output=True, timeout=1800)
        os.replace(partial, lib)  # atomic: a reader never sees a half-written library
    CODEGEN_COUNTERS["compiled"] += 1
    return time.perf_counter() - t0
