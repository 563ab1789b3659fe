"""Sea states that change over a run: a schedule of significant wave height and peak period.

A schedule is a list of points ``(t_s, Hs_m, Tp_s)``.  Between two points Hs and Tp are
interpolated linearly in time; before the first point and after the last one they are held.
Each state (Hs, Tp) is a Bretschneider spectrum (:func:`degwec_plant.seas.bretschneider_spectrum`)
with::

    B_B = 1.25 (2 pi / Tp)^4        A_B = Hs^2 B_B / 4

so that its variance ``m0 = A_B / (4 B_B)`` gives ``4 sqrt(m0) = Hs`` and its peak lies at
``w_p = 2 pi / Tp``.  The paper's A_B = 0.0032, B_B = 0.1054 are Hs = 0.3485 m, Tp = 11.66 s
(:func:`spectrum_parameters`, :func:`sea_state_of`).

Which peak periods a grid of harmonics can represent
----------------------------------------------------
The synthetic sea has harmonics only at ``w_0 .. w_last`` (:class:`~.seas.BretschneiderConfig`).
A state is accepted when

* at most 5 % of its variance lies outside ``[w_0, w_last]``: the part of m0 between two
  frequencies has the closed form ``exp(-B_B / b^4) - exp(-B_B / a^4)`` (times m0), so the
  high-frequency tail above ``w_last`` is ``1 - exp(-1.25 (w_p / w_last)^4)`` and the
  low-frequency part below ``w_0`` is ``exp(-1.25 (w_p / w_0)^4)``;
* and the peak lies at least 4 line spacings above ``w_0`` (so the rising flank of the
  spectrum is sampled by several harmonics).

For the default grid (0.05 .. 1.885 rad/s, spacing 0.0375 rad/s) that is Tp in about
[7.41, 31.4] s (:func:`peak_period_range`).

Files
-----
YAML: a mapping with ``points:`` (a list of mappings with the keys ``t_s``, ``Hs_m``,
``Tp_s``) and an optional ``description:`` text; CSV: the header ``t_s,Hs_m,Tp_s`` and one
point per line (blank lines and lines starting with ``#`` are skipped).  The format is chosen
by the file's suffix (``.yaml``/``.yml`` or ``.csv``).

Public API
----------
SeaSchedule
    Validated points; ``state(t) -> (Hs, Tp)``, vectorised; ``spectrum_parameters(t)``.
load_sea_schedule(path)
    Read a schedule file (cached by path, size and modification time).
SeaScheduleError
    Invalid schedule; the message names the file, the point or line, and what was expected.
spectrum_parameters(Hs, Tp), sea_state_of(A_B, B_B)
    The conversion between (Hs, Tp) and (A_B, B_B), both ways.
peak_period_range(config)
    The Tp interval a grid of harmonics represents (the rule above).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from degwec_plant.excitation import WaveError, as_times, readonly
from degwec_plant.sea_config import BretschneiderConfig

__all__ = [
    "MAX_OUTSIDE_VARIANCE",
    "MIN_PEAK_LINES",
    "SeaSchedule",
    "SeaScheduleError",
    "load_sea_schedule",
    "peak_period_range",
    "sea_state_of",
    "spectrum_parameters",
]

#: Largest fraction of a state's variance that may lie outside the harmonics' band [-].
MAX_OUTSIDE_VARIANCE = 0.05
#: Fewest line spacings between the first harmonic and the spectral peak [-].
MIN_PEAK_LINES = 4

_COLUMNS = ("t_s", "Hs_m", "Tp_s")
_YAML_KEYS = ("description", "points")
_MAX_FILE_BYTES = 1 << 22


class SeaScheduleError(WaveError):
    """An invalid sea schedule; the message names the file, the point and the expectation."""


def spectrum_parameters(Hs_m: Any, Tp_s: Any) -> tuple[Any, Any]:
    """Bretschneider ``(A_B, B_B)`` of significant wave height Hs [m] and peak period Tp [s].

    ``B_B = 1.25 (2 pi / Tp)^4`` [rad^4/s^4], ``A_B = Hs^2 B_B / 4`` [m^2 rad^4/s^4];
    arrays broadcast.
    """
    B_B = 1.25 * (2.0 * math.pi / np.asarray(Tp_s, dtype=float)) ** 4
    A_B = np.asarray(Hs_m, dtype=float) ** 2 * B_B / 4.0
    if np.ndim(A_B) == 0:
        return float(A_B), float(B_B)
    return A_B, B_B


def sea_state_of(A_B: Any, B_B: Any) -> tuple[Any, Any]:
    """Inverse of :func:`spectrum_parameters`: ``(Hs, Tp)`` [m, s] of ``(A_B, B_B)``."""
    A = np.asarray(A_B, dtype=float)
    B = np.asarray(B_B, dtype=float)
    Hs = 2.0 * np.sqrt(A / B)
    Tp = 2.0 * math.pi / (B / 1.25) ** 0.25
    if np.ndim(Hs) == 0:
        return float(Hs), float(Tp)
    return Hs, Tp


def _outside_fraction(w_p: float, w_lo: float, w_hi: float) -> float:
    """Fraction of a Bretschneider spectrum's variance outside ``[w_lo, w_hi]``."""
    inside = math.exp(-1.25 * (w_p / w_hi) ** 4) - math.exp(-1.25 * (w_p / w_lo) ** 4)
    return 1.0 - inside


def peak_period_range(config=None) -> tuple[float, float]:
    """``(Tp_min, Tp_max)`` [s] that the harmonics of ``config`` represent (module docstring).

    Parameters
    ----------
    config : BretschneiderConfig, optional
        The grid of harmonics (default: the paper's).
    """
    cfg = BretschneiderConfig() if config is None else config
    w_lo = cfg.omega_0_rad_s
    w_hi = cfg.omega_0_rad_s + cfg.delta_omega_rad_s * (cfg.n_frequencies - 1)
    w_min = w_lo + MIN_PEAK_LINES * cfg.delta_omega_rad_s
    # Largest peak frequency with at most MAX_OUTSIDE_VARIANCE outside: the outside fraction
    # grows with w_p above w_min (the low-frequency part is negligible there); bisect.
    lo, hi = w_min, w_hi
    if _outside_fraction(lo, w_lo, w_hi) > MAX_OUTSIDE_VARIANCE:
        raise SeaScheduleError(f"harmonics {w_lo:g}..{w_hi:g} rad/s: too narrow a band for "
                               "any sea state (expected more harmonics)")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if _outside_fraction(mid, w_lo, w_hi) > MAX_OUTSIDE_VARIANCE:
            hi = mid
        else:
            lo = mid
    return 2.0 * math.pi / lo, 2.0 * math.pi / w_min


@dataclasses.dataclass(frozen=True)
class SeaSchedule:
    """Points ``(t_s, Hs_m, Tp_s)`` of a sea state that changes over time, validated.

    Parameters
    ----------
    points : sequence of (t_s, Hs_m, Tp_s)
        Strictly increasing times [s]; Hs > 0 [m]; Tp [s] within :func:`peak_period_range`.
    description : str
        Free text (from the file).
    source : str
        Where the points come from (a file name), used in error messages.
    tp_range_s : (float, float)
        Accepted peak periods [s] (default: those of the paper's harmonics).
    """

    points: tuple[tuple[float, float, float], ...]
    description: str = ""
    source: str = ""
    tp_range_s: tuple[float, float] = dataclasses.field(default_factory=peak_period_range)

    def __post_init__(self) -> None:
        where = f"sea schedule {self.source}" if self.source else "sea schedule"
        pts = tuple(tuple(p) for p in self.points)
        if not pts:
            raise SeaScheduleError(f"{where}: no points: expected at least one (t_s, Hs_m, Tp_s)")
        lo, hi = self.tp_range_s
        clean = []
        for k, point in enumerate(pts, start=1):
            if len(point) != 3:
                raise SeaScheduleError(f"{where}, point {k}: {point!r}: expected (t_s, Hs_m, "
                                       "Tp_s)")
            values = []
            for name, value in zip(_COLUMNS, point, strict=True):
                if isinstance(value, bool) or not isinstance(value, (int, float, np.floating,
                                                                     np.integer)) \
                        or not math.isfinite(value):
                    raise SeaScheduleError(f"{where}, point {k}: {name} = {value!r}: expected "
                                           "a finite number")
                values.append(float(value))
            t, hs, tp = values
            if clean and t <= clean[-1][0]:
                raise SeaScheduleError(f"{where}, point {k}: t_s = {t!r}: expected a time "
                                       f"after the previous point's ({clean[-1][0]!r})")
            if hs <= 0:
                raise SeaScheduleError(f"{where}, point {k}: Hs_m = {hs!r}: expected a height "
                                       "> 0")
            if not lo <= tp <= hi:
                raise SeaScheduleError(
                    f"{where}, point {k}: Tp_s = {tp!r}: expected a peak period in "
                    f"[{lo:.4g}, {hi:.4g}] s (the harmonics' band must hold 95 % of the "
                    f"spectrum, its peak {MIN_PEAK_LINES} lines above the first)")
            clean.append((t, hs, tp))
        object.__setattr__(self, "points", tuple(clean))
        arr = np.array(clean)
        object.__setattr__(self, "_t", readonly(arr[:, 0]))
        object.__setattr__(self, "_hs", readonly(arr[:, 1]))
        object.__setattr__(self, "_tp", readonly(arr[:, 2]))

    @property
    def times_s(self) -> np.ndarray:
        """Times of the points [s], read-only."""
        return self._t

    @property
    def hs_m(self) -> np.ndarray:
        """Significant wave heights of the points [m], read-only."""
        return self._hs

    @property
    def tp_s(self) -> np.ndarray:
        """Peak periods of the points [s], read-only."""
        return self._tp

    @property
    def t_first_s(self) -> float:
        """Time of the first point [s]."""
        return float(self._t[0])

    @property
    def t_last_s(self) -> float:
        """Time of the last point [s]."""
        return float(self._t[-1])

    def state(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(Hs, Tp)`` [m, s] at times ``t`` [s]: linear between points, held outside.

        Each value depends on its own time only; both have the shape of ``t``.
        """
        arr = as_times(t)
        return (np.interp(arr, self._t, self._hs).reshape(arr.shape),
                np.interp(arr, self._t, self._tp).reshape(arr.shape))

    def spectrum_parameters(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(A_B, B_B)`` of the state at times ``t`` (see :func:`spectrum_parameters`)."""
        hs, tp = self.state(t)
        A_B, B_B = spectrum_parameters(hs, tp)
        return np.asarray(A_B), np.asarray(B_B)

    def is_constant(self) -> bool:
        """True when every point has the same Hs and Tp."""
        return bool(np.all(self._hs == self._hs[0]) and np.all(self._tp == self._tp[0]))


def _number(text: str, where: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SeaScheduleError(f"{where}: {name} = {text.strip()!r}: expected a number") \
            from None
    return value


def _read_csv(path: Path, text: str) -> tuple[list, str]:
    rows = [(n, line) for n, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise SeaScheduleError(f"sea schedule {path}: empty: expected the header "
                               f"{','.join(_COLUMNS)} and one point per line")
    n, header = rows[0]
    names = [c.strip() for c in next(csv.reader([header]))]
    if tuple(names) != _COLUMNS:
        raise SeaScheduleError(f"sea schedule {path}, line {n}: header {header.strip()!r}: "
                               f"expected {','.join(_COLUMNS)}")
    points = []
    for n, line in rows[1:]:
        cells = next(csv.reader([line]))
        if len(cells) != 3:
            raise SeaScheduleError(f"sea schedule {path}, line {n}: {line.strip()!r}: expected "
                                   "3 values t_s,Hs_m,Tp_s")
        where = f"sea schedule {path}, line {n}"
        points.append(tuple(_number(c, where, name) for c, name in zip(cells, _COLUMNS,
                                                                       strict=True)))
    return points, ""


def _read_yaml(path: Path, text: str) -> tuple[list, str]:
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f", line {mark.line + 1}" if mark is not None else ""
        raise SeaScheduleError(f"sea schedule {path}{line}: not valid YAML: expected a "
                               "mapping with points:") from None
    if not isinstance(data, dict):
        raise SeaScheduleError(f"sea schedule {path}: {type(data).__name__}: expected a "
                               "mapping with points: (and optionally description:)")
    unknown = sorted(str(k) for k in set(data) - set(_YAML_KEYS))
    if unknown:
        raise SeaScheduleError(f"sea schedule {path}: unknown key(s) {unknown}: expected "
                               f"{list(_YAML_KEYS)}")
    description = data.get("description", "")
    if description is None:
        description = ""
    if not isinstance(description, str):
        raise SeaScheduleError(f"sea schedule {path}: description = {description!r}: expected "
                               "a text")
    raw = data.get("points")
    if not isinstance(raw, list) or not raw:
        raise SeaScheduleError(f"sea schedule {path}: points = {raw!r}: expected a non-empty "
                               "list of {t_s, Hs_m, Tp_s}")
    points = []
    for k, item in enumerate(raw, start=1):
        if not isinstance(item, dict) or set(item) != set(_COLUMNS):
            keys = sorted(map(str, item)) if isinstance(item, dict) else item
            raise SeaScheduleError(f"sea schedule {path}, point {k}: {keys!r}: expected the "
                                   f"keys {list(_COLUMNS)}")
        points.append(tuple(item[name] for name in _COLUMNS))
    return points, description


@functools.lru_cache(maxsize=32)
def _load(path: str, size: int, mtime_ns: int, tp_range: tuple[float, float]) -> SeaSchedule:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".yaml", ".yml", ".csv"):
        raise SeaScheduleError(f"sea schedule {path}: suffix {p.suffix!r}: expected .yaml, "
                               ".yml or .csv")
    if size > _MAX_FILE_BYTES:
        raise SeaScheduleError(f"sea schedule {path}: {size} bytes: expected a small text "
                               f"file (at most {_MAX_FILE_BYTES} bytes)")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise SeaScheduleError(f"sea schedule {path}: not UTF-8 text: expected a "
                               f"{suffix.lstrip('.').upper()} file") from None
    reader = _read_csv if suffix == ".csv" else _read_yaml
    points, description = reader(p, text)
    return SeaSchedule(tuple(points), description=description, source=str(path),
                       tp_range_s=tp_range)


def load_sea_schedule(path: str | os.PathLike, config=None) -> SeaSchedule:
    """Read a schedule file (YAML or CSV by suffix; see the module docstring).

    Parameters
    ----------
    path : str or path-like
        The file.
    config : BretschneiderConfig, optional
        Grid of harmonics whose :func:`peak_period_range` bounds Tp (default: the paper's).

    Raises
    ------
    SeaScheduleError
        Missing or unreadable file, bad format or bad value; the message names the file and
        the line or point.
    """
    text = os.fspath(path)
    if not text:
        raise SeaScheduleError("sea schedule '': expected a file name")
    try:
        st = os.stat(text)
    except OSError as exc:
        raise SeaScheduleError(f"sea schedule {text}: {exc.strerror.lower()}: expected a "
                               "readable YAML or CSV file") from None
    if not os.path.isfile(text):
        raise SeaScheduleError(f"sea schedule {text}: not a file: expected a YAML or CSV file")
    return _load(text, st.st_size, st.st_mtime_ns, peak_period_range(config))
