"""Parallel, resumable runner of independent experiment cases.

A :class:`Case` is one closed loop (offline or through the ROS node system) or one
ground-truth OCP, described by a JSON-able configuration.  Its key is a hash of that whole
configuration (and of the packaged model parameters and wave-record contents), so a result
file ``<out>/cases/<key>.json`` belongs to exactly one configuration.  :func:`run_cases`

* skips a case whose result file exists, parses and carries the same key and configuration
  (so an interrupted sweep resumes where it stopped, and a corrupted or stale file is
  recomputed),
* runs the remaining cases in worker processes (``spawn``; ``jobs = 1`` runs in-process), or
  hands them to a running dask.distributed scheduler (``dask_scheduler = "tcp://host:8786"``;
  there a ROS case runs in a child process of the worker, see :func:`execute_case_isolated`),
* writes each result atomically (temporary file + ``os.replace``) as soon as it arrives, in
  the calling process (so the workers of a cluster need no access to ``<out>``),
* appends one line per execution to ``<out>/executions.log`` (what ran, where, how long),
* reports progress (cases done, time left) through a callback.

Public API
----------
Case
    Kind (``"closed_loop"`` or ``"ocp"``), label and configuration; ``key`` is its hash.
closed_loop_case(scenario, label, mpc_options=None, ros=False)
    The key covers every MpcConfig field (defaults included, see effective_mpc_options).
ocp_case(wave, t0, window_s, step_s, weights, label, x0=None, u0=0.0, mpc_options=None)
wave_name(wave)
    Short name of a sea (record column or generator seed).
scenario_of(config) -> Scenario
    The scenario a closed-loop case was made from (its files checked).
run_cases(cases, out_dir, jobs=None, dask_scheduler="", progress=None, domain_id=None)
    -> dict[str, dict]
execute_case(case, runtime) -> dict
    Compute one case (what a worker does); also usable directly.
execute_case_isolated(case, runtime) -> dict
    The same in a fresh Python process (what a dask worker does for a ROS case).
load_result(out_dir, case) -> dict | None
SweepProgress
    Progress printer for the command line.
SweepError
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import functools
import hashlib
import importlib
import json
import multiprocessing
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from degwec_experiments.ground_truth import solve_ground_truth
from degwec_mpc.config import MpcConfig
from degwec_plant.params import default_params
from degwec_plant.wave_spec import AR_FIELDS, WaveSpec
from degwec_system.closed_loop import run_closed_loop
from degwec_system.node_params import RunOptions
from degwec_system.scenario import Scenario
from degwec_weight_ctrl.budget import SupervisorConfig

__all__ = [
    "Case",
    "wave_name",
    "closed_loop_case",
    "scenario_of",
    "ocp_case",
    "run_cases",
    "execute_case",
    "execute_case_isolated",
    "load_result",
    "effective_mpc_options",
    "result_path",
    "ros_namespace",
    "SweepProgress",
    "SweepError",
    "RESULT_VERSION",
    "EXECUTION_LOG",
]

#: Bumped when the content of result files changes (older files are then recomputed).
RESULT_VERSION = 1
#: One line per executed case (key, wall time, host:pid that computed it, label), appended by
#: the calling process when the result arrives.
EXECUTION_LOG = "executions.log"
CASE_KINDS = ("closed_loop", "ocp")
#: Trace columns kept in a closed-loop result (the string columns are summarised instead).
RESULT_TRACE_COLUMNS = ("time_s", "u_kV2", "theta_rad", "delta_rad_s", "J1_MJ", "J2",
                        "weight_index", "w2", "solve_ms", "iterations")


class SweepError(RuntimeError):
    """A case could not be computed; the message names the case."""


def _canonical(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON-serialisable: {value!r}")


@functools.lru_cache(maxsize=1)
def params_digest() -> str:
    """Hash of the packaged model parameters (part of every case key)."""
    return hashlib.sha256(_canonical(default_params().as_dict()).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=32)
def _file_digest(path: str, size: int, mtime_ns: int) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def record_digest(path: str) -> str:
    """Content hash of a wave-record file ("" for the generated sea)."""
    if not path:
        return ""
    st = os.stat(path)
    return _file_digest(os.path.abspath(path), st.st_size, st.st_mtime_ns)


@dataclasses.dataclass(frozen=True)
class Case:
    """One independent computation of a sweep."""

    kind: str
    """``"closed_loop"`` or ``"ocp"``."""
    label: str
    """Human-readable name (not part of the key)."""
    config: Mapping[str, Any]
    """Everything that defines the result (JSON-able)."""

    def __post_init__(self) -> None:
        if self.kind not in CASE_KINDS:
            raise ValueError(f"case kind = {self.kind!r}: expected one of {CASE_KINDS}")
        # Normalise to plain JSON types so equality with a loaded file is exact.
        object.__setattr__(self, "config", json.loads(_canonical(dict(self.config))))

    @property
    def key(self) -> str:
        """Hash of kind, configuration and result format."""
        payload = {"kind": self.kind, "config": self.config, "version": RESULT_VERSION}
        return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:20]

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "label": self.label, "config": self.config}


def wave_name(wave) -> str:
    """Short name of a sea for tables and legends: the record column or the generator seed."""
    if wave.record:
        return wave.column.removesuffix("_Nm")
    name = f"seed {wave.seed}" + (f" x{wave.scale:g}" if wave.scale != 1.0 else "")
    return name + (f" {Path(wave.sea_schedule).stem}" if wave.sea_schedule else "")


def _wave_config(wave) -> dict[str, Any]:
    data = dataclasses.asdict(wave)
    if wave.forecast != "ar":
        # Implied by forecast_error (and the AR options are then the defaults): without them
        # a perfect or noisy case keeps the key it had before the AR forecast existed.
        for name in ("forecast", *AR_FIELDS.values()):
            data.pop(name)
    data["record_sha256"] = record_digest(wave.record)
    if wave.sea_schedule:
        data["sea_schedule_sha256"] = record_digest(wave.sea_schedule)
    else:
        data.pop("sea_schedule")  # a stationary case keeps the key it had before schedules
    return data


def effective_mpc_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """Every :class:`~degwec_mpc.config.MpcConfig` field but horizon and step, defaults filled in.

    The case key hashes these, so a change of a default (e.g. the solver) invalidates the
    stored results instead of silently reusing results of the old configuration.
    """
    config = dataclasses.asdict(MpcConfig(**dict(options or {})))
    config.pop("horizon_s")
    config.pop("step_s")
    return config


def mpc_config_kwargs(config: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`effective_mpc_options` after a JSON round trip (lists -> tuples)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in config.items()}


def closed_loop_case(scenario, label: str, mpc_options: Mapping[str, Any] | None = None,
                     ros: bool = False) -> Case:
    """A closed-loop case of ``scenario`` (offline, or through the node system with ``ros``).

    ``mpc_options`` are :class:`~degwec_mpc.config.MpcConfig` fields other than horizon and
    step (the ROS node system accepts none).
    """
    options = dict(mpc_options or {})
    if ros and options:
        raise ValueError(f"mpc options {sorted(options)} cannot be passed to the ROS node "
                         "system: expected none with --ros")
    scen = scenario.to_dict()
    scen["wave"] = _wave_config(scenario.wave)
    if scen.get("supervisor") == "heuristic":
        scen.pop("supervisor")  # the default: heuristic and fixed cases keep their keys
    if scen.get("estimator") == "none":
        # full information: the sensor and estimator fields do not enter the result, and
        # the cases computed before the estimator existed keep their keys
        for name in _ESTIMATION_FIELDS:
            scen.pop(name, None)
    if not scen.get("plant_params"):
        scen.pop("plant_params", None)
    config = {"scenario": scen, "mpc": effective_mpc_options(options),
              "backend": "ros" if ros else "offline", "params": params_digest()}
    if scenario.adaptive and scenario.supervisor != "heuristic":
        # The rule's gains are package defaults, not scenario fields: a change of them must
        # not reuse results computed with the old ones.
        config["supervisor_settings"] = supervisor_settings()
    return Case("closed_loop", label, config)


#: Scenario fields of running from measurements (left out of a full-information case's key).
_ESTIMATION_FIELDS = ("estimator", "estimator_model", "sensor_rate_hz", "angle_noise_deg",
                      "velocity_noise_deg_s")


def supervisor_settings() -> dict[str, Any]:
    """The budget rule's default gains (``budget_*`` of
    :class:`~degwec_weight_ctrl.budget.SupervisorConfig`), part of a budget case's key."""
    return {k: v for k, v in dataclasses.asdict(SupervisorConfig()).items()
            if k.startswith("budget_")}


def ocp_case(wave, t0: float, window_s: float, step_s: float, weights, label: str,
             x0=None, u0: float = 0.0, mpc_options: Mapping[str, Any] | None = None) -> Case:
    """A ground-truth OCP case over ``[t0, t0 + window_s]``."""
    return Case("ocp", label, {
        "wave": _wave_config(wave), "t0": float(t0), "window_s": float(window_s),
        "step_s": float(step_s), "weights": [float(w) for w in weights],
        "x0": None if x0 is None else [float(v) for v in x0], "u0": float(u0),
        "mpc": effective_mpc_options({"warm_start": False, **dict(mpc_options or {})}),
        "params": params_digest()})


# ------------------------------------------------------------------------------------------
# execution (runs in the worker)
# ------------------------------------------------------------------------------------------
def _check_record(wave: Mapping[str, Any]) -> None:
    """The wave record (and sea schedule) this process reads is the one the case key was
    made from.

    On a cluster the workers open the record by its path: a missing file or one with other
    contents (another copy, a relative path resolved in another directory) is refused here
    instead of silently giving results under the wrong key.
    """
    if wave.get("sea_schedule"):
        _check_file("sea schedule", wave["sea_schedule"], wave.get("sea_schedule_sha256", ""))
    path, expected = wave.get("record", ""), wave.get("record_sha256", "")
    if not path:
        return
    _check_file("wave record", path, expected)


def _check_file(kind: str, path: str, expected: str) -> None:
    host = socket.gethostname()
    try:
        found = record_digest(path)
    except OSError as exc:
        raise SweepError(f"{kind} {path!r} cannot be read on {host} ({exc.strerror}): "
                         "every worker needs the file at the same path") from None
    if found != expected:
        raise SweepError(f"{kind} {path!r} on {host} has other contents (sha256 "
                         f"{found}...) than the one the case was made from ({expected}...): "
                         "every worker needs the same file at the same path")


def scenario_of(config: Mapping[str, Any]) -> Scenario:
    """The :class:`~degwec_system.scenario.Scenario` of a closed-loop case's ``config``
    (:attr:`Case.config`), after checking that its record and sea-schedule files are the ones
    the case was made from."""
    scen = json.loads(json.dumps(config["scenario"]))
    _check_record(scen["wave"])
    scen["wave"].pop("record_sha256", None)
    scen["wave"].pop("sea_schedule_sha256", None)
    return Scenario.from_dict(scen)


def _wave_spec_of(data: Mapping[str, Any]):
    _check_record(data)
    data = dict(data)
    data.pop("record_sha256", None)
    data.pop("sea_schedule_sha256", None)
    return WaveSpec(**data)


def _trace_columns(rows) -> dict[str, list]:
    return {name: [getattr(r, name) for r in rows] for name in RESULT_TRACE_COLUMNS}


def _run_closed_loop_case(case: Case, runtime: Mapping[str, Any]) -> dict[str, Any]:
    scenario = scenario_of(case.config)
    if case.config["backend"] == "ros":
        from degwec_system.processes import run_system

        out_dir = Path(runtime["out_dir"])
        bag = out_dir / "bags" / case.key
        if bag.exists():  # a bag of an interrupted attempt: start over
            shutil.rmtree(bag)
        bag.parent.mkdir(parents=True, exist_ok=True)
        # Cases that run at the same time share the domain; each one's nodes, topics and
        # sim time (/clock) live in a namespace of its own, so that they never meet.
        namespace = ros_namespace(case)
        summary = run_system(scenario, RunOptions(
            bag=str(bag), domain_id=runtime.get("domain_id"), topic_prefix=namespace,
            namespace=namespace, log_dir=str(out_dir / "logs" / case.key)))
        rows = summary.pop("rows")
        if not summary.get("complete", False):
            raise SweepError(f"case {case.label!r}: the ROS run did not complete "
                             f"({summary.get('error') or 'interrupted'})")
    else:
        result = run_closed_loop(scenario,
                                 mpc_config=MpcConfig(**mpc_config_kwargs(case.config["mpc"])))
        summary, rows = result.summary, result.rows
    summary = dict(summary)
    summary["fallback_steps"] = sum(1 for r in rows if r.fallback)
    summary["solver_statuses"] = sorted({r.solver_status for r in rows})
    return {"summary": summary, "trace": _trace_columns(rows)}


def ros_namespace(case: Case) -> str:
    """The ROS namespace of a case run through the nodes (nodes, topics and its /clock)."""
    return f"/degwec_{case.key[:10]}"


def _optional_module(name: str, why: str):
    """Import a module that only some features need (by name: degwec_bringup depends on this
    package, so a static import would make the package dependencies circular; the
    distributed engine is an optional extra)."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise SweepError(f"{why}: {exc}") from exc


def _run_ocp_case(case: Case, runtime: Mapping[str, Any]) -> dict[str, Any]:
    c = case.config
    gt = solve_ground_truth(_wave_spec_of(c["wave"]), t0=c["t0"], window_s=c["window_s"],
                            step_s=c["step_s"], weights=tuple(c["weights"]), x0=c["x0"],
                            u0=c["u0"], mpc_options=mpc_config_kwargs(c["mpc"]))
    return gt.to_dict()


def execute_case(case: Case, runtime: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Compute ``case`` and return its result document (what is written to the file).

    ``runtime`` holds settings that do not change the result: ``out_dir`` (where a ROS case
    writes its bag and node logs, on the machine that computes it), ``domain_id`` (ROS runs;
    None: the exported ``ROS_DOMAIN_ID``, else the ROS default).
    """
    runtime = dict(runtime or {})
    start = time.perf_counter()
    if case.kind == "closed_loop":
        result = _run_closed_loop_case(case, runtime)
    else:
        result = _run_ocp_case(case, runtime)
    elapsed = time.perf_counter() - start
    return {"key": case.key, "case": case.to_dict(), "result": result,
            "computed": {"wall_time_s": elapsed,
                         "where": f"{socket.gethostname()}:{os.getpid()}",
                         "finished_unix": time.time()}}


def execute_case_isolated(case: Case, runtime: Mapping[str, Any] | None = None
                          ) -> dict[str, Any]:
    """:func:`execute_case` in a fresh Python process; returns the same document.

    A dask worker runs its tasks in threads of one long-lived process, but the node runner of
    a ROS case needs the main thread (its Ctrl-C/SIGTERM handlers) and sets process-wide
    environment variables (``ROS_DOMAIN_ID``), so on a cluster each ROS case gets a process of
    its own.  The document comes back through a JSON file, the format it is stored in anyway.
    """
    with tempfile.TemporaryDirectory(prefix="degwec_case_") as tmp:
        request, answer = Path(tmp) / "case.json", Path(tmp) / "result.json"
        request.write_text(_canonical({"case": case.to_dict(), "runtime": dict(runtime or {})}))
        proc = subprocess.run(
            [sys.executable, "-c", "from degwec_experiments.sweep import _isolated_main; "
             "_isolated_main()", str(request), str(answer)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            text=True, check=False)
        if proc.returncode != 0 or not answer.is_file():
            lines = proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"]
            raise SweepError(f"case {case.label!r} in a child process of "
                             f"{socket.gethostname()}: {lines[-1]}")
        return json.loads(answer.read_text())


def _isolated_main() -> None:
    """The child process of :func:`execute_case_isolated`: argv = request and answer file."""
    request_file, answer_file = sys.argv[1:3]
    request = json.loads(Path(request_file).read_text())
    case = Case(**request["case"])
    try:
        doc = execute_case(case, request["runtime"])
    except Exception as exc:  # noqa: BLE001 - one line for the parent's error message
        print(f"{type(exc).__name__}: {exc}".replace("\n", " "), file=sys.stderr)
        sys.exit(1)
    Path(answer_file).write_text(json.dumps(doc, default=_json_default))


# ------------------------------------------------------------------------------------------
# result files
# ------------------------------------------------------------------------------------------
def result_path(out_dir: str | Path, case: Case) -> Path:
    """Where the result of ``case`` lives."""
    return Path(out_dir) / "cases" / f"{case.key}.json"


def load_result(out_dir: str | Path, case: Case) -> dict[str, Any] | None:
    """The stored result of ``case``, or None if absent, unreadable or not this case's."""
    path = result_path(out_dir, case)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("key") != case.key or "result" not in doc:
        return None
    stored = doc.get("case", {})
    if stored.get("kind") != case.kind or stored.get("config") != case.config:
        return None
    return doc


def _write_atomic(path: Path, doc: Mapping[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(json.dumps(doc, default=_json_default))
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# ------------------------------------------------------------------------------------------
# the runner
# ------------------------------------------------------------------------------------------
class SweepProgress:
    """Progress line: cases done (of which reused), elapsed, estimated time left."""

    def __init__(self, stream=sys.stderr) -> None:
        self._stream = stream
        self._start = time.monotonic()

    def __call__(self, done: int, total: int, reused: int, label: str) -> None:
        elapsed = time.monotonic() - self._start
        computed = done - reused
        remaining = total - done
        if computed > 0 and remaining:
            left = f"{elapsed / computed * remaining:7.0f} s"
        else:
            left = "      - " if remaining else "    0 s"
        print(f"  cases {done}/{total} ({reused} reused)  elapsed {elapsed:7.0f} s  "
              f"left {left}  {label}", file=self._stream, flush=True)


def run_cases(cases: Iterable[Case], out_dir: str | Path, *, jobs: int | None = None,
              dask_scheduler: str = "", progress: Callable[[int, int, int, str], None] | None
              = None, domain_id: int | None = None,
              dask_client=None) -> dict[str, dict[str, Any]]:
    """Compute every case not already stored in ``out_dir``; return all results by key.

    Parameters
    ----------
    cases : iterable of Case
        Duplicates (same key) are computed once.
    out_dir : path
        Output directory; results go to ``out_dir/cases/<key>.json``.
    jobs : int, optional
        Worker processes (default ``os.cpu_count()``); 1 computes in this process.
    dask_scheduler : str
        Address of a dask.distributed scheduler; the cases are submitted there instead.
    progress : callable, optional
        ``progress(done, total, reused, label)`` after each case.
    domain_id : int, optional
        ROS_DOMAIN_ID of the ROS cases (default: the exported ``ROS_DOMAIN_ID``, else the ROS
        default).  Cases that run at the same time share it: each runs in its own namespace
        (:func:`ros_namespace`: node names, topics and ``/clock`` under it).
    dask_client : distributed.Client, optional
        An existing client (instead of ``dask_scheduler``), e.g. of a LocalCluster.

    Raises
    ------
    SweepError
        If a case failed; every other case still ran and was stored.
    """
    out = Path(out_dir)
    (out / "cases").mkdir(parents=True, exist_ok=True)
    unique: dict[str, Case] = {}
    for case in cases:
        unique.setdefault(case.key, case)
    total = len(unique)
    results: dict[str, dict[str, Any]] = {}
    pending: list[Case] = []
    for key, case in unique.items():
        doc = load_result(out, case)
        if doc is not None:
            results[key] = doc
        else:
            pending.append(case)
    reused = len(results)
    if progress is not None and reused:
        progress(reused, total, reused, "stored results")
    runtimes = {case.key: {"out_dir": str(out.resolve()), "domain_id": domain_id}
                for case in pending}
    failures: list[str] = []

    def accept(case: Case, doc: dict[str, Any] | None, error: BaseException | None) -> None:
        if error is not None:
            failures.append(f"{case.label} ({case.key}): {type(error).__name__}: {error}")
        else:
            _write_atomic(result_path(out, case), doc)
            results[case.key] = doc
            _log_execution(out, case, doc)
        if progress is not None:
            progress(len(results) + len(failures), total, reused, case.label)

    if not pending:
        pass
    elif dask_scheduler or dask_client is not None:
        _run_dask(pending, runtimes, dask_scheduler, dask_client, accept)
    elif (jobs or os.cpu_count() or 1) <= 1 or len(pending) == 1:
        for case in pending:
            try:
                doc = execute_case(case, runtimes[case.key])
            except Exception as exc:  # noqa: BLE001 - reported with the case name below
                accept(case, None, exc)
            else:
                accept(case, doc, None)
    else:
        workers = min(int(jobs or os.cpu_count() or 1), len(pending))
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = {pool.submit(execute_case, case, runtimes[case.key]): case
                       for case in pending}
            try:
                for future in concurrent.futures.as_completed(futures):
                    case = futures[future]
                    try:
                        doc = future.result()
                    except Exception as exc:  # noqa: BLE001
                        accept(case, None, exc)
                    else:
                        accept(case, doc, None)
            except KeyboardInterrupt:
                for future in futures:
                    future.cancel()
                raise
    if failures:
        raise SweepError(f"{len(failures)} of {total} case(s) failed (the others are stored "
                         "in " + str(out / "cases") + "):\n  " + "\n  ".join(failures))
    return {key: results[key] for key in unique}


def _log_execution(out: Path, case: Case, doc: Mapping[str, Any]) -> None:
    computed = doc.get("computed", {})
    with open(out / EXECUTION_LOG, "a") as log:
        log.write(f"{case.key} {computed.get('wall_time_s', 0.0):.2f}s "
                  f"{computed.get('where', '?')} {case.label}\n")


def _run_dask(pending: list[Case], runtimes: dict, address: str, client, accept) -> None:
    distributed = _optional_module("distributed", "--dask-scheduler needs the 'distributed' "
                                   "package (pip install dask distributed)")
    Client, as_completed = distributed.Client, distributed.as_completed
    own = client is None
    if own:
        client = Client(address)
    try:
        futures = {}
        for case in pending:
            ros = case.kind == "closed_loop" and case.config["backend"] == "ros"
            future = client.submit(execute_case_isolated if ros else execute_case, case,
                                   runtimes[case.key], pure=False,
                                   key=f"degwec-{case.key}-{time.time_ns()}")
            futures[future] = case
        for future in as_completed(list(futures)):
            case = futures[future]
            try:
                doc = future.result()
            except Exception as exc:  # noqa: BLE001
                accept(case, None, exc)
            else:
                accept(case, doc, None)
    finally:
        if own:
            client.close()
