"""``degwec report BAG``: the summary JSON and the PNG plots of a recorded run.

Notebook API::

    from degwec_experiments.report import load_bag
    data = load_bag("runs/run1")
    costs = data["/degwec/plant/costs"]
    costs.t, costs.fields["position"][:, 2]      # time [s] and J2 [-]

:func:`write_report` loads the bag and writes the summary and the run description of
:mod:`degwec_experiments.report_data` and the figures of
:mod:`degwec_experiments.report_figures` (into :func:`default_report_dir`, ``<bag>_report``
next to the bag).  The data API (:class:`TopicData`, :func:`load_bag`, :func:`summarize`,
:func:`describe_run`) lives in :mod:`degwec_experiments.bag_data` (reading a bag) and
:mod:`degwec_experiments.report_data` (what the run's data mean) and is importable from here
as well.

Public API: :class:`TopicData`, :func:`load_bag`, :func:`summarize`, :func:`describe_run`,
:func:`default_report_dir`, :func:`write_report`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from degwec_experiments.report_data import (
    COUNTED_ONLY,
    DAMAGE_THRESHOLD_KV2,
    TopicData,
    describe_run,
    load_bag,
    summarize,
)
from degwec_experiments.report_figures import plot_run, run_title, start_figure_drawing
from degwec_ros import topic_names as itf

__all__ = ["TopicData", "load_bag", "summarize", "describe_run", "default_report_dir",
           "write_report", "DAMAGE_THRESHOLD_KV2"]


def default_report_dir(bag: str | Path) -> Path:
    """``<bag>_report`` next to the bag directory (a bag directory holds only rosbag2's
    files, so the report never goes inside it)."""
    bag = Path(bag)
    if bag.name in ("", ".", ".."):
        bag = bag.resolve()
    return bag.with_name(bag.name + "_report")


def write_report(bag: str | Path, out_dir: str | Path | None = None,
                 namespace: str = itf.DEFAULT_NAMESPACE,
                 plots: bool = True) -> dict[str, Any]:
    """Load ``bag``, write ``summary.json`` and the plots into ``out_dir`` (default
    :func:`default_report_dir`: ``<bag>_report`` next to the bag); returns the summary (with
    the written file names)."""
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else default_report_dir(bag)
    # matplotlib is imported by the process that draws the figures while the bag is read
    drawing = start_figure_drawing() if plots else None
    try:
        # what the report only counts is not decoded (its times only)
        data = load_bag(bag, times_only=[itf.topic(namespace, name) for name in COUNTED_ONLY])
        summary = summarize(data, namespace=namespace, bag=bag)
        info = describe_run(data, namespace, bag)
        summary["run"] = info
        out.mkdir(parents=True, exist_ok=True)
        files: list[str] = []
        if plots:
            files = [str(p) for p in plot_run(data, out, namespace,
                                              title=run_title(info, bag), info=info,
                                              drawing=drawing)]
    finally:
        if drawing is not None:
            drawing.close()  # ended, if the figures were not reached
    summary["files"] = files + [str(out / "summary.json")]
    summary = _clean(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n",
                                      encoding="utf-8")
    return summary


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
