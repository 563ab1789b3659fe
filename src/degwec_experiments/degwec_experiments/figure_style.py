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
panel_layout(fig, right_label=False)
format_duration(seconds) -> str
style_faults(fig) -> list of str (what breaks the style in a drawn figure; empty: none)
"""

from __future__ import annotations

import math
import textwrap

__all__ = ["STYLE", "DEG_PER_RAD", "pyplot", "wrap_title", "suptitle", "panel_layout",
           "format_duration", "style_faults"]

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


#: Margins of :func:`panel_layout` [in]: room for a two-line y label and tick labels of up
#: to seven characters on the left, for tick labels and the x label below, between panels
#: for their tick marks only (they share the x axis), on the right for a twin axis' label.
PANEL_MARGINS_IN = {"left": 1.05, "right": 0.15, "right_label": 0.75, "bottom": 0.5,
                    "gap": 0.14, "title_pad": 0.2}


def panel_layout(fig, right_label: bool = False) -> None:
    """Place a figure's stacked panels (one column sharing its x axis) with fixed margins
    in inches, and its title above them.

    What constrained layout finds by measuring every tick label in two passes before the
    drawing (most of the drawing time of a report's overview, docs/performance.md), taken
    from the style's known sizes instead; ``right_label``: a panel has a twin axis with a
    label on the right.  :func:`style_faults` finds a label that does not fit.  Call it
    after :func:`suptitle` (the title keeps the style's size).  The figure must not have a
    layout engine.
    """
    width, height = fig.get_size_inches()
    m = PANEL_MARGINS_IN
    title = fig.get_suptitle()
    lines = len(title.splitlines()) if title else 0
    title_in = lines * STYLE["figure.titlesize"] * 1.3 / 72.0 + m["title_pad"]
    axes = [ax for ax in fig.axes if ax.get_subplotspec() is not None]
    rows = axes[0].get_subplotspec().get_gridspec().nrows if axes else 1
    top, bottom = height - title_in, m["bottom"]
    panel = (top - bottom - (rows - 1) * m["gap"]) / rows
    fig.subplots_adjust(left=m["left"] / width,
                        right=1.0 - m["right_label" if right_label else "right"] / width,
                        bottom=bottom / height, top=top / height,
                        hspace=m["gap"] / panel)
    if title:
        fig.suptitle(title, y=1.0 - 0.06 / height, fontsize=STYLE["figure.titlesize"])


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
    labels of its axes, an axis offset or multiplier text ("1e-5+0.115") shown, an axis
    label or a tick label cut off by the figure's edge, an axis label over its tick labels,
    a figure title that runs off the figure or over a panel.  Empty when the figure keeps
    the style."""
    fig.canvas.draw()
    faults = []
    renderer = fig.canvas.get_renderer()
    edge = fig.bbox.padded(1.0)  # a pixel of rounding

    def inside(box) -> bool:
        return (box.x0 >= edge.x0 and box.x1 <= edge.x1 and box.y0 >= edge.y0
                and box.y1 <= edge.y1)

    for n, ax in enumerate(fig.axes):
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            shown = [t for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            ticks = [t.get_fontsize() for t in shown]
            label = axis.label
            if ticks and label.get_text() and label.get_fontsize() < max(ticks):
                faults.append(f"axes {n} {name}: label {label.get_text()!r} "
                              f"{label.get_fontsize():g} pt < ticks {max(ticks):g} pt")
            offset = axis.get_offset_text()
            if offset.get_visible() and offset.get_text():
                faults.append(f"axes {n} {name}: offset text {offset.get_text()!r}")
            # the labels drawn: matplotlib also lays out those of ticks beyond the limits
            low, high = sorted(axis.get_view_interval())
            tol = 1e-9 * max(1.0, abs(high - low))
            coordinate = 0 if name == "x" else 1
            boxes = [t.get_window_extent(renderer) for t in shown
                     if low - tol <= t.get_position()[coordinate] <= high + tol]
            if any(not inside(box) for box in boxes):
                faults.append(f"axes {n} {name}: a tick label runs off the figure")
            if label.get_visible() and label.get_text():
                box = label.get_window_extent(renderer)
                if not inside(box):
                    faults.append(f"axes {n} {name}: label {label.get_text()!r} runs off "
                                  "the figure")
                if any(box.overlaps(tick) for tick in boxes):
                    faults.append(f"axes {n} {name}: label {label.get_text()!r} overlaps "
                                  "its tick labels")
    for text in fig.texts:  # the title (suptitle is one of them): over no panel
        if not text.get_text():
            continue
        box = text.get_window_extent(renderer)
        if box.x0 < 0 or box.x1 > fig.bbox.x1 or box.y1 > fig.bbox.y1:
            faults.append(f"figure text {text.get_text()[:30]!r}... runs off the figure")
        if any(box.overlaps(ax.get_window_extent(renderer)) for ax in fig.axes):
            faults.append(f"figure text {text.get_text()[:30]!r}... overlaps a panel")
    return faults
