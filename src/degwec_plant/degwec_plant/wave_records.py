"""Recorded seas: excitation-torque records read from CSV files, validated and linearly
interpolated.

A record is a time column [s] and one or more torque columns [N m] (for instance the
published wave records, one column per seed).  Reading refuses anything that would give a
torque no sea produces: an unreadable or binary file, a malformed or non-finite value,
unsorted or duplicate times, a gap longer than :data:`MAX_GAP_FACTOR` median steps, fewer
than 2 rows, an unknown column; every message names the file and, where it applies, the
line and column.  A :class:`WaveRecord` is an
:class:`~degwec_plant.excitation.ExcitationSource` that covers ``[t_start, t_end]`` only;
outside it raises :class:`~degwec_plant.excitation.OutOfRecordError`.

Public API
----------
WaveRecord
    Recorded excitation torque (a CSV column or two arrays), linearly interpolated.
RecordFormatError
    A record that cannot be used; the message names line and column.
MAX_RECORD_FILE_BYTES
    Default size limit of a wave-record file [bytes].
MAX_GAP_FACTOR
    Longest sample interval of a record, in median intervals [-].
"""

from __future__ import annotations

import csv
import math
import numbers
from pathlib import Path
from typing import Any

import numpy as np

from degwec_plant.excitation import (
    TIME_SLACK,
    OutOfRecordError,
    WaveError,
    as_times,
    readonly,
)

__all__ = ["MAX_GAP_FACTOR", "MAX_RECORD_FILE_BYTES", "RecordFormatError", "WaveRecord"]

#: Largest wave-record file that :meth:`WaveRecord.from_csv` reads by default [bytes].
MAX_RECORD_FILE_BYTES = 200_000_000

#: A sample interval longer than this many median intervals is a gap in a record (refused).
MAX_GAP_FACTOR = 2.0


class RecordFormatError(WaveError):
    """A wave-record file (or array) that cannot be used; the message names line and column."""


def _not_text(path: Path) -> str:
    """Message for a wave record that is not UTF-8 text: where the first bad byte is."""
    data = path.read_bytes()
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        where = f"byte 0x{data[exc.start]:02x} at offset {exc.start}, line {line}"
    else:  # pragma: no cover - only called after a decoding error
        where = "undecodable bytes"
    return (f"wave record {str(path)!r} is not UTF-8 text ({where}): expected a CSV text "
            "file of a time column and torque columns, not a binary file")


class WaveRecord:
    """A recorded excitation torque, linearly interpolated between its samples.

    Parameters
    ----------
    time_s : array_like
        Strictly increasing sample times [s], at least 2, finite.
    torque_Nm : array_like
        Excitation torque at those times [N m], finite.
    column : str, optional
        Name of the record (e.g. the CSV column it came from).
    columns : sequence of str, optional
        Names of all torque columns of the source file (default: ``[column]``).
    origin : str, optional
        Where the record came from, used in error messages.
    """

    def __init__(self, time_s: Any, torque_Nm: Any, column: str = "torque_Nm",
                 columns: Any = None, origin: str = "wave record") -> None:
        t = np.asarray(time_s, dtype=float)
        d = np.asarray(torque_Nm, dtype=float)
        if t.ndim != 1 or d.shape != t.shape:
            raise RecordFormatError(
                f"{origin}: time has shape {t.shape} and torque has shape {d.shape}: expected "
                "two 1-D arrays of the same length")
        _validate_samples(t, d, origin=origin, column=column, lines=None)
        self._t = readonly(t)
        self._d = readonly(d)
        self._column = str(column)
        self._columns = tuple(str(c) for c in (columns if columns is not None else [column]))
        self._origin = origin

    @classmethod
    def from_csv(cls, path: str | Path, column: str | int | None = None, *,
                 max_bytes: int = MAX_RECORD_FILE_BYTES) -> WaveRecord:
        """Load one torque column of a CSV wave-record file.

        Format: comma-separated; the first column is time [s], every further column a torque
        [N m]; an optional header line of column names (e.g. ``time_s,seed_1_Nm,...``); blank
        lines and lines starting with ``#`` are skipped.  Values are parsed with ``float`` only.

        Parameters
        ----------
        path : str or pathlib.Path
            The CSV file.
        column : str or int, optional
            Torque column by header name (``"seed_4_Nm"``) or by 0-based file-column index
            (``4`` is the fifth column; 0 is the time column and is refused).  Default: the
            first torque column.  Without a header the names are ``column_1``, ``column_2``...
        max_bytes : int, optional
            Refuse files larger than this [bytes].

        Raises
        ------
        RecordFormatError
            Missing, unreadable or oversized file, not UTF-8 text (a binary file, another
            encoding), malformed or non-finite value (with line number and column), unsorted
            or duplicate times, fewer than 2 rows, unknown column.
        """
        path = Path(path)
        origin = str(path)
        if not path.is_file():
            raise RecordFormatError(f"wave record {origin!r} does not exist or is not a file")
        size = path.stat().st_size
        if size > max_bytes:
            raise RecordFormatError(
                f"wave record {origin!r} is {size} bytes: expected at most {max_bytes} bytes "
                "(pass max_bytes= to read larger files)")
        try:
            with path.open("r", newline="", encoding="utf-8-sig") as stream:
                reader = csv.reader(stream)
                try:
                    return cls._parse(reader, column, origin)
                except csv.Error as exc:
                    raise RecordFormatError(
                        f"{origin}, line {reader.line_num}: not readable as CSV ({exc}): "
                        "expected comma-separated numbers, a time column and torque "
                        "columns") from None
        except UnicodeDecodeError:
            raise RecordFormatError(_not_text(path)) from None
        except OSError as exc:
            raise RecordFormatError(f"wave record {origin!r} cannot be read: "
                                    f"{exc.strerror or exc}") from None

    @classmethod
    def _parse(cls, reader: Any, column: str | int | None, origin: str) -> WaveRecord:
        header: list[str] | None = None
        col_index: int | None = None
        col_name = ""
        times: list[float] = []
        values: list[float] = []
        lines: list[int] = []
        n_fields = 0
        for row in reader:
            line = reader.line_num
            if not row or all(not field.strip() for field in row):
                continue
            if row[0].lstrip().startswith("#"):
                continue
            if header is None:
                if _is_numeric_row(row):
                    header = ["time"] + [f"column_{k}" for k in range(1, len(row))]
                    numeric_first = True
                else:
                    header = [field.strip() for field in row]
                    numeric_first = False
                n_fields = len(header)
                if n_fields < 2:
                    raise RecordFormatError(
                        f"{origin}, line {line}: found {n_fields} column: expected a time "
                        "column and at least one torque column")
                _check_header(header, origin, line)
                col_index, col_name = _select_column(header, column, origin)
                if not numeric_first:
                    continue
            if len(row) != n_fields:
                raise RecordFormatError(
                    f"{origin}, line {line}: found {len(row)} fields: expected {n_fields} "
                    f"(one per header column {header})")
            times.append(_parse_value(row[0], origin, line, header[0]))
            values.append(_parse_value(row[col_index], origin, line, col_name))
            lines.append(line)
        if header is None:
            raise RecordFormatError(f"{origin}: no data: expected a header and >= 2 rows")
        t = np.array(times)
        d = np.array(values)
        _validate_samples(t, d, origin=origin, column=col_name, lines=lines,
                          time_name=header[0])
        return cls(t, d, column=col_name, columns=header[1:], origin=origin)

    # ---- properties ----------------------------------------------------------------------
    @property
    def t_start(self) -> float:
        """First sample time [s]."""
        return float(self._t[0])

    @property
    def t_end(self) -> float:
        """Last sample time [s]."""
        return float(self._t[-1])

    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s], read-only."""
        return self._t

    @property
    def torque_Nm(self) -> np.ndarray:
        """Recorded torque at the sample times [N m], read-only."""
        return self._d

    @property
    def column(self) -> str:
        """Name of the loaded torque column."""
        return self._column

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of all torque columns of the source (the time column excluded)."""
        return self._columns

    @property
    def rms_Nm(self) -> float:
        """RMS of the recorded samples [N m]."""
        return float(np.sqrt(np.mean(self._d ** 2)))

    # ---- evaluation ----------------------------------------------------------------------
    def covers(self, t_first: float, t_last: float) -> bool:
        """Whether ``[t_first, t_last]`` [s] lies within the recorded time range."""
        slack = TIME_SLACK * max(1.0, abs(self.t_start), abs(self.t_end))
        return bool(t_first >= self.t_start - slack and t_last <= self.t_end + slack)

    def excitation(self, t: Any) -> np.ndarray:
        """Linearly interpolated torque d(t) [N m] at times ``t`` [s], same shape as ``t``.

        Raises
        ------
        OutOfRecordError
            If any time lies outside ``[t_start, t_end]`` (up to rounding slack).
        """
        arr = as_times(t)
        if arr.size:
            lo, hi = float(arr.min()), float(arr.max())
            if not self.covers(lo, hi):
                bad = lo if lo < self.t_start else hi
                raise OutOfRecordError(
                    f"{self._origin} ({self._column}): requested time {bad!r} s lies outside "
                    f"the recorded range [{self.t_start!r}, {self.t_end!r}] s")
        return np.interp(arr, self._t, self._d)

    def __repr__(self) -> str:
        return (f"WaveRecord({self._origin!r}, column={self._column!r}, "
                f"t=[{self.t_start:g}, {self.t_end:g}] s, n={self._t.size})")


def _is_numeric_row(row: list[str]) -> bool:
    try:
        for field in row:
            float(field)
    except ValueError:
        return False
    return True


def _check_header(header: list[str], origin: str, line: int) -> None:
    seen: set[str] = set()
    for k, name in enumerate(header):
        if not name:
            raise RecordFormatError(f"{origin}, line {line}: column {k} has an empty name: "
                                    "expected a name for every column")
        if name in seen:
            raise RecordFormatError(f"{origin}, line {line}: column name {name!r} appears "
                                    "twice: expected unique names")
        seen.add(name)


def _select_column(header: list[str], column: str | int | None,
                   origin: str) -> tuple[int, str]:
    available = ", ".join(header[1:])
    if column is None:
        return 1, header[1]
    if isinstance(column, bool):
        raise RecordFormatError(f"column = {column!r}: expected a column name or index")
    if isinstance(column, numbers.Integral):
        index = int(column)
        if index == 0:
            raise RecordFormatError(
                f"{origin}: column 0 ({header[0]!r}) is the time column: expected a torque "
                f"column index 1..{len(header) - 1} or a name ({available})")
        if not 1 <= index < len(header):
            raise RecordFormatError(
                f"{origin}: column index {index} does not exist: expected 1..{len(header) - 1} "
                f"(available torque columns: {available})")
        return index, header[index]
    if isinstance(column, str):
        if column == header[0]:
            raise RecordFormatError(
                f"{origin}: column {column!r} is the time column: expected one of the torque "
                f"columns ({available})")
        if column not in header:
            raise RecordFormatError(
                f"{origin}: column {column!r} not found; available torque columns: {available}")
        return header.index(column), column
    raise RecordFormatError(f"column = {column!r}: expected a column name (str) or index (int)")


def _parse_value(text: str, origin: str, line: int, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise RecordFormatError(
            f"{origin}, line {line}, column {name!r}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise RecordFormatError(
            f"{origin}, line {line}, column {name!r}: value {text.strip()!r} is not finite: "
            "expected a finite number")
    return value


def _validate_samples(t: np.ndarray, d: np.ndarray, *, origin: str, column: str,
                      lines: list[int] | None, time_name: str = "time") -> None:
    def where(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"sample {k}"

    if t.size < 2:
        raise RecordFormatError(
            f"{origin}: {t.size} data row(s): expected at least 2 to interpolate")
    for name, arr in ((time_name, t), (column, d)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            k = int(bad[0])
            raise RecordFormatError(
                f"{origin}, {where(k)}, column {name!r}: value {float(arr[k])!r} is not finite: "
                "expected a finite number")
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        kind = "duplicate time" if steps[k - 1] == 0 else "time goes backwards"
        raise RecordFormatError(
            f"{origin}, {where(k)}: {kind}: {time_name} = {float(t[k])!r} s after "
            f"{float(t[k - 1])!r} s on "
            f"{where(k - 1)}: expected strictly increasing times")
    median = float(np.median(steps))
    limit = MAX_GAP_FACTOR * median
    gaps = np.flatnonzero(steps > limit)
    if gaps.size:
        k = int(gaps[0]) + 1
        raise RecordFormatError(
            f"{origin}, {where(k)}: gap in the record: {time_name} jumps from "
            f"{float(t[k - 1])!r} s ({where(k - 1)}) to {float(t[k])!r} s, "
            f"{float(steps[k - 1]):.6g} s where the median step is {median:.6g} s: expected "
            f"no step longer than {MAX_GAP_FACTOR:g} x the median (a gap would be bridged by "
            "a straight line that no sea produces)")

