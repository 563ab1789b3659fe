"""The one style of every figure: font sizes, number format, units and titles.

Every figure of the project (``degwec report``, ``degwec ocp``, the studies) takes pyplot
from :func:`pyplot`, which selects the Agg backend (unless a backend was chosen already)
and puts :data:`STYLE` into matplotlib's rcParams.  The style sets the sizes of axis
labels, tick labels, titles and legends in one place, with axis labels never smaller than
tick labels, and switches off the axis offset ("1e-5+0.115" above a panel, where it runs
into the panel above) and, down to 1e-7, the multiplier: the ticks show the values
themselves.

Angles are drawn in degrees in every figure (:data:`DEG_PER_RAD` converts the model's
radians).  :func:`wrap_title` breaks a figure title at its separators to the figure's width;
:func:`format_duration` writes a duration with a unit that never shows it as 0.0.

Public API
----------
STYLE, DEG_PER_RAD
pyplot() -> matplotlib.pyplot (styled)
wrap_title(text, fig, fontsize) -> str
suptitle(fig, text, fontsize=None)
format_duration(seconds) -> str
style_faults(fig) -> list of str (what breaks the style in a drawn figure; empty: none)
"""

from __future__ import annotations

import math
import textwrap

__all__ = ["STYLE", "DEG_PER_RAD", "pyplot", "wrap_title", "suptitle", "format_duration",
           "style_faults"]

#: Tick labels [pt]; axis labels are at least this large.
TICK_SIZE = 8.0
#: Axis labels [pt].
LABEL_SIZE = 9.0

#: rcParams of every figure.
STYLE = {
    "font.size": LABEL_SIZE,
    "axes.labelsize": LABEL_SIZE,
    "axes.titlesize": LABEL_SIZE,
    "xtick.labelsize": TICK_SIZE,
    "ytick.labelsize": TICK_SIZE,
    "legend.fontsize": 7.5,
    "legend.title_fontsize": 7.5,
    "figure.titlesize": 10.0,
    # no "1e-5+0.115" offset above an axis: its ticks carry the digits instead, and no
    # "1e-6" multiplier there either down to ticks of 1e-7 (a small damage)
    "axes.formatter.useoffset": False,
    "axes.formatter.limits": (-7, 7),
}

#: Degrees per radian: the figures draw angles (theta, delta) in degrees.
DEG_PER_RAD = 180.0 / math.pi


def pyplot():
    """matplotlib.pyplot with :data:`STYLE` set (Agg backend unless one was selected)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    plt.rcParams.update(STYLE)
    return plt


def wrap_title(text: str, fig, fontsize: float) -> str:
    """``text`` with each line broken to the width of ``fig`` (a title never runs off): at
    its "; " separators first, then at ", ", then between words."""
    width = max(20, int(fig.get_figwidth() * 72.0 / (0.6 * fontsize)))
    out: list[str] = []
    for line in text.splitlines():
        out.extend(_break(line, width, ("; ", ", ")))
    return "\n".join(out)


def _break(line: str, width: int, separators: tuple[str, ...]) -> list[str]:
    if len(line) <= width:
        return [line]
    if not separators:
        return textwrap.wrap(line, width) or [""]
    sep, rest = separators[0], separators[1:]
    parts = _split_outside_brackets(line, sep)
    if len(parts) == 1:
        return _break(line, width, rest)
    out: list[str] = []
    current = ""
    for part in parts:
        joined = f"{current}{sep}{part}" if current else part
        if len(joined) <= width or not current:
            current = joined
        else:
            out.append(current + sep.rstrip())
            current = part
    out.append(current)
    return [piece for chunk in out for piece in _break(chunk, width, rest)]


def _split_outside_brackets(line: str, sep: str) -> list[str]:
    """``line.split(sep)``, but not inside brackets ("[0, 320] s" stays whole)."""
    parts, depth, start, i = [], 0, 0, 0
    while i < len(line):
        char = line[i]
        if char in "([{":
            depth += 1
        elif char in ")]}":
            depth = max(0, depth - 1)
        elif depth == 0 and line.startswith(sep, i):
            parts.append(line[start:i])
            start = i = i + len(sep)
            continue
        i += 1
    parts.append(line[start:])
    return parts


def suptitle(fig, text: str, fontsize: float | None = None) -> None:
    """The figure's title, each line broken by :func:`wrap_title`."""
    size = STYLE["figure.titlesize"] if fontsize is None else fontsize
    fig.suptitle(wrap_title(text, fig, size), fontsize=size)


def format_duration(seconds: float) -> str:
    """A duration with a unit that shows its digits: ``12 s``, ``3.4 s``, ``850 ms``,
    ``42 ms``, ``0.35 ms``; below 0.01 ms ``< 0.01 ms`` (never ``0.0``)."""
    if not math.isfinite(seconds):
        return "unknown"
    if seconds >= 10.0:
        return f"{seconds:.0f} s"
    if seconds >= 1.0:
        return f"{seconds:.1f} s"
    ms = seconds * 1e3
    if ms >= 10.0:
        return f"{ms:.0f} ms"
    if ms >= 0.01:
        return f"{ms:.2g} ms"
    return "< 0.01 ms"


def style_faults(fig) -> list[str]:
    """What breaks the style in ``fig`` once drawn: an axis label smaller than the tick
    labels of its axes, an axis offset or multiplier text ("1e-5+0.115") shown, a figure
    title that runs off the figure or over a panel.  Empty when the figure keeps the
    style."""
    fig.canvas.draw()
    faults = []
    for n, ax in enumerate(fig.axes):
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            ticks = [t.get_fontsize() for t in axis.get_ticklabels()
                     if t.get_visible() and t.get_text()]
            label = axis.label
            if ticks and label.get_text() and label.get_fontsize() < max(ticks):
                faults.append(f"axes {n} {name}: label {label.get_text()!r} "
                              f"{label.get_fontsize():g} pt < ticks {max(ticks):g} pt")
            offset = axis.get_offset_text()
            if offset.get_visible() and offset.get_text():
                faults.append(f"axes {n} {name}: offset text {offset.get_text()!r}")
    renderer = fig.canvas.get_renderer()
    for text in fig.texts:  # the title: inside the figure, over no panel
        if not text.get_text():
            continue
        box = text.get_window_extent(renderer)
        if box.x0 < 0 or box.x1 > fig.bbox.x1 or box.y1 > fig.bbox.y1:
            faults.append(f"figure text {text.get_text()[:30]!r}... runs off the figure")
        if any(box.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes):
            faults.append(f"figure text {text.get_text()[:30]!r}... overlaps a panel")
    return faults
