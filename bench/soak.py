#!/usr/bin/env python3
"""Soak benchmark: a long lockstep run through the ROS node processes with the recorder on.

The script starts ``degwec run`` (the nodes as separate processes, the recorder included)
with a unique topic prefix, samples the memory of every process of the run from
``/proc/<pid>/status`` (``VmRSS``, ``VmHWM``) while it runs, and afterwards compares the
per-topic message counts of the bag with what one message per step means, and with the
counters the nodes report.  It prints a table (``--json FILE`` also writes the figures as JSON;
``--json -`` prints them instead of the table).

What it checks (and reports as ``ok``): every lockstep topic holds exactly one message per
instant (plus the plant's state resends and the answers to them), no fallback, no safe-input
step, no deadline miss, no node restart, the run complete, and the memory of no process
grows by more than ``--rss-growth-mb`` between the first and the last quarter of the run.
Like every command that starts nodes it runs in the exported ``ROS_DOMAIN_ID`` (the ROS
default when unset) unless ``--domain-id`` is given.

Usage with the project's virtual environment active (``source .venv/bin/activate``;
without it: ``.venv/bin/python bench/soak.py ...``)::

    bench/soak.py                          # 3000 s scenario (6000 MPC steps)
    bench/soak.py --duration 300 --out runs/soak --json runs/soak.json
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _env  # noqa: F401 - first: a clear message outside the project's environment

from degwec_bag import read_metadata

#: Module names of the run's processes, as they appear on their command lines.
PROCESS_NAMES = {
    "degwec_plant.nodes.plant_node": "plant",
    "degwec_plant.nodes.wave_node": "wave",
    "degwec_mpc.nodes.mpc_node": "mpc",
    "degwec_weight_ctrl.nodes.weight_ctrl_node": "weight_ctrl",
    "degwec_bag.nodes.recorder_node": "recorder",
}


def _proc_status(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM of a process [kB] ({} when it is gone)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return {}
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0])
    return out


def _processes_of_run(tag: str, runner_pid: int) -> dict[str, int]:
    """name -> pid of the run's processes: the runner and every child whose command line
    carries the run's unique topic prefix."""
    found = {"runner": runner_pid}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            args = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        text = " ".join(a.decode(errors="replace") for a in args)
        if tag not in text:
            continue
        for module, name in PROCESS_NAMES.items():
            if module in text:
                found[name] = int(entry.name)
    return found


class MemorySampler:
    """Periodic VmRSS/VmHWM samples of named processes."""

    def __init__(self) -> None:
        self.samples: dict[str, list[tuple[float, int]]] = {}
        self.peak_kb: dict[str, int] = {}
        self.pids: dict[str, int] = {}

    def sample(self, processes: dict[str, int], t: float) -> None:
        for name, pid in processes.items():
            status = _proc_status(pid)
            if not status:
                continue
            self.pids[name] = pid
            self.samples.setdefault(name, []).append((t, status.get("VmRSS", 0)))
            self.peak_kb[name] = max(self.peak_kb.get(name, 0), status.get("VmHWM", 0))

    def figures(self) -> dict[str, dict[str, float]]:
        out = {}
        for name, series in self.samples.items():
            rss = [kb for _, kb in series]
            quarter = max(1, len(rss) // 4)
            early = max(rss[:quarter])
            late = max(rss[-quarter:])
            out[name] = {"pid": self.pids[name], "samples": len(rss),
                         "peak_rss_mb": self.peak_kb[name] / 1024,
                         "final_rss_mb": rss[-1] / 1024,
                         "first_quarter_max_mb": early / 1024,
                         "last_quarter_max_mb": late / 1024,
                         "growth_mb": (late - early) / 1024}
        return out


def expected_counts(n_steps: int, nodes: dict) -> dict[str, tuple[int, int]]:
    """(least, most) messages each lockstep topic must hold for ``n_steps`` periods.

    The plant publishes instants 0..n (n + 1 of each, plus state resends); the wave node and
    the MPC answer every state, but the run stops right after the plant's last instant, so
    their answer to instant n may or may not be out (hence a range).  The wave node sends
    each forecast one instant early (``publish_ahead``), so there is one for 0..n+1, plus one
    per resend.  The supervisor publishes its initial value, then the weights of every
    instant once (decided or announced early), possibly those of n + 1, and once more after a
    live reconfiguration; its index goes out at start and at every change.  The plant
    republishes the pending state and costs to a reader that matches late (counted as
    resends).
    """
    plant = nodes.get("plant", {})
    weight = nodes.get("weight_ctrl", {})
    resends = int(plant.get("state_resends", 0) or 0)
    costs_resends = int(plant.get("costs_resends", 0) or 0)
    changes = int(weight.get("changes", 0) or 0)
    instants = n_steps + 1
    return {
        "/clock": (instants, instants),
        "plant/state": (instants + resends, instants + resends),
        "plant/costs": (instants + costs_resends, instants + costs_resends),
        "plant/joint_states": (instants, instants),
        "wave/forecast": (instants, instants + 1 + resends),
        "wave/excitation": (n_steps, instants + resends),
        "mpc/plan": (n_steps, instants + resends),
        "mpc/prediction": (n_steps, instants + resends),
        "weight_ctrl/weights": (instants + 1, instants + 2 + changes),
        "weight_ctrl/index": (1 + changes, 1 + changes),
    }


#: Bag topic -> (node, counter) the publisher reports: the bag must hold exactly that many.
PUBLISHED_COUNTERS = {
    "wave/forecast": ("wave", "forecasts_published"),
    "wave/excitation": ("wave", "excitations_published"),
    "mpc/plan": ("mpc", "plans_published"),
    "mpc/prediction": ("mpc", "plans_published"),
}


def bag_counts(bag: Path, prefix: str) -> dict[str, int]:
    """Per-topic message counts of a closed (or repaired) bag, relative names."""
    meta = read_metadata(bag)
    out = {}
    for topic in meta.topics:
        name = topic.name
        if name.startswith(prefix + "/"):
            name = name[len(prefix) + 1:]
        out[name] = topic.message_count
    return out


def run(args: argparse.Namespace) -> dict:
    out = Path(args.out or tempfile.mkdtemp(prefix="degwec_soak_"))
    if (out / "bag").exists():
        raise SystemExit(f"soak: {out / 'bag'} exists: expected a new --out directory")
    out.mkdir(parents=True, exist_ok=True)
    tag = f"/soak_{os.getpid()}"
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    command = [sys.executable, "-m", "degwec_cli.main", "run", "--duration",
               str(args.duration), "--horizon", str(args.horizon), "--topic-prefix", tag,
               "--out", str(out), "--quiet", "--plan-timeout", str(args.plan_timeout)]
    if args.domain_id is not None:
        command += ["--domain-id", str(args.domain_id)]
    if args.wave_record:
        command += ["--wave-record", args.wave_record, "--wave-column", args.wave_column]
    sampler = MemorySampler()
    start = time.monotonic()
    with open(out / "runner.log", "wb") as log:
        proc = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env)
        try:
            while proc.poll() is None:
                sampler.sample(_processes_of_run(tag, proc.pid), time.monotonic() - start)
                try:
                    proc.wait(timeout=args.sample_period)
                except subprocess.TimeoutExpired:
                    pass
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=60)
    wall = time.monotonic() - start
    summary = json.loads((out / "summary.json").read_text())
    n_steps = int(summary["mpc_steps"])
    nodes = summary.get("nodes", {})
    expected = expected_counts(n_steps, nodes)
    recorded = bag_counts(out / "bag", tag)
    topics = {}
    for name in sorted(set(expected) | set(recorded)):
        got = recorded.get(name, 0)
        row = {"expected": None, "published": None, "recorded": got, "lost": None}
        if name in expected:
            least, most = expected[name]
            row["expected"] = f"{least}" if least == most else f"{least}..{most}"
            row["lost"] = max(0, least - got)
            if got > most:
                row["extra"] = got - most
        if name in PUBLISHED_COUNTERS:
            node, counter = PUBLISHED_COUNTERS[name]
            published = nodes.get(node, {}).get(counter)
            if published is not None:
                row["published"] = int(published)
                row["lost"] = max(row["lost"] or 0, int(published) - got)
        topics[name] = row
    sent = {
        "plant messages_published": nodes.get("plant", {}).get("messages_published"),
        "plant plans_received": nodes.get("plant", {}).get("plans_received"),
        "plant plans_used": nodes.get("plant", {}).get("plans_used"),
        "mpc plans_published": nodes.get("mpc", {}).get("plans_published"),
        "mpc solves": nodes.get("mpc", {}).get("solves"),
        "wave forecasts_published": nodes.get("wave", {}).get("forecasts_published"),
        "wave states_received": nodes.get("wave", {}).get("states_received"),
    }
    memory = sampler.figures()
    plant = nodes.get("plant", {})
    problems = []
    if not summary.get("complete"):
        problems.append(f"run not complete: {summary.get('error')}")
    if summary.get("recorder_error"):
        problems.append(f"recorder: {summary['recorder_error']}")
    for name, row in topics.items():
        if row["lost"] or row.get("extra"):
            problems.append(f"{name}: {row['recorded']} recorded, {row['expected']} expected, "
                            f"{row['published']} published")
    for key in ("safe_input_steps", "deadline_misses"):
        if plant.get(key):
            problems.append(f"plant {key} = {plant[key]}")
    if summary.get("fallbacks"):
        problems.append(f"fallbacks = {summary['fallbacks']}")
    restarted = {node: n for node, n in (summary.get("restarts") or {}).items() if n}
    if restarted:
        problems.append(f"node restarts: {restarted}")
    for name, row in memory.items():
        if row["growth_mb"] > args.rss_growth_mb:
            problems.append(f"{name} RSS grew by {row['growth_mb']:.1f} MB")
    return {
        "duration_s": args.duration, "horizon_s": args.horizon, "mpc_steps": n_steps,
        "complete": summary.get("complete"), "wall_time_s": wall,
        "run_wall_time_s": summary.get("wall_time_s"),
        "ms_per_step": 1e3 * wall / max(n_steps, 1),
        "solve_ms": summary.get("solve_ms"), "fallbacks": summary.get("fallbacks"),
        "solver_failures": summary.get("solver_failures"),
        "safe_input_steps": plant.get("safe_input_steps"),
        "deadline_misses": plant.get("deadline_misses"),
        "state_resends": plant.get("state_resends"),
        "J1_MJ": summary.get("J1_MJ"), "J2": summary.get("J2"),
        "topics": topics, "node_counters": sent, "nodes": nodes, "memory": memory,
        "out": str(out), "ok": not problems, "problems": problems,
    }


def print_table(result: dict, stream=sys.stdout) -> None:
    p = lambda *a: print(*a, file=stream)  # noqa: E731
    p(f"soak: {result['duration_s']:g} s scenario, horizon {result['horizon_s']:g} s, "
      f"{result['mpc_steps']} steps, complete {result['complete']}, wall time "
      f"{result['wall_time_s']:.1f} s ({result['ms_per_step']:.1f} ms/step)")
    ms = result.get("solve_ms") or {}
    p(f"solve time median {ms.get('median', float('nan')):.1f} ms, p95 "
      f"{ms.get('p95', float('nan')):.1f} ms, max {ms.get('max', float('nan')):.1f} ms; "
      f"fallbacks {result['fallbacks']}, solver failures {result['solver_failures']}, "
      f"safe-input steps {result['safe_input_steps']}, deadline misses "
      f"{result['deadline_misses']}, state resends {result['state_resends']}")
    p("")
    p(f"{'topic':<24} {'expected':>12} {'published':>10} {'recorded':>9} {'lost':>6}")
    for name, row in result["topics"].items():
        text = {key: "-" if row.get(key) is None else str(row[key])
                for key in ("expected", "published", "lost")}
        p(f"{name:<24} {text['expected']:>12} {text['published']:>10} {row['recorded']:>9} "
          f"{text['lost']:>6}")
    p("")
    p("node counters: " + ", ".join(f"{k} {v}" for k, v in result["node_counters"].items()))
    p("")
    p(f"{'process':<12} {'samples':>7} {'peak RSS MB':>12} {'final RSS MB':>13} "
      f"{'growth MB':>10}")
    for name, row in sorted(result["memory"].items()):
        p(f"{name:<12} {row['samples']:>7} {row['peak_rss_mb']:>12.1f} "
          f"{row['final_rss_mb']:>13.1f} {row['growth_mb']:>10.1f}")
    p("")
    p("result: ok" if result["ok"] else "result: PROBLEMS\n  " + "\n  ".join(result["problems"]))
    p(f"bag, logs and summary in {result['out']}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3000.0, metavar="S",
                        help="simulated time [s] (default %(default)s)")
    parser.add_argument("--horizon", type=float, default=60.0, metavar="S",
                        help="MPC horizon [s] (default %(default)s)")
    parser.add_argument("--out", default="", metavar="DIR",
                        help="directory for bag, logs, summary (default: a temporary one)")
    parser.add_argument("--json", default="", metavar="FILE",
                        help="write the figures as JSON to FILE ('-': print JSON, no table)")
    parser.add_argument("--sample-period", type=float, default=1.0, metavar="S",
                        help="memory sampling period [s] (default %(default)s)")
    parser.add_argument("--rss-growth-mb", type=float, default=50.0, metavar="MB",
                        help="largest acceptable RSS growth of a process (default %(default)s)")
    parser.add_argument("--plan-timeout", type=float, default=10.0, metavar="S",
                        help="the plant's plan timeout [s] (default %(default)s)")
    parser.add_argument("--domain-id", type=int, default=None, metavar="N",
                        help="ROS_DOMAIN_ID of the run (default: the exported one, else the "
                             "ROS default)")
    parser.add_argument("--wave-record", default="", metavar="FILE")
    parser.add_argument("--wave-column", default="", metavar="NAME")
    args = parser.parse_args(argv)
    result = run(args)
    if args.json == "-":
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print_table(result)
        if args.json:
            Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
