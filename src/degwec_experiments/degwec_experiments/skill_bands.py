"""Lead bands of the forecast skill as table columns: ``"5-15s"`` <-> ``skill_5-15s``.

The wave node and :mod:`degwec_plant.forecast_skill` label a lead band by its edges
(``"5-15 s"``); a study's rows carry one ``skill_<band>`` column per band.  The forecast study
writes these columns and its plots read them back, both through this module.

Public API: :func:`band_edges`, :func:`skill_column`, :func:`skill_bands`.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

__all__ = ["band_edges", "skill_column", "skill_bands"]


def band_edges(band: str) -> tuple[float, float]:
    """``"5-15s"`` (or ``"5-15 s"``) -> ``(5.0, 15.0)``."""
    lo, _, hi = band.removesuffix("s").strip().partition("-")
    return float(lo), float(hi)


def skill_column(band: str) -> str:
    """Table column of a lead band: ``"5-15s"`` -> ``"skill_5-15s"``."""
    return "skill_" + band.replace(" ", "")


def skill_bands(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The lead bands (``"5-15s"``) of the rows' ``skill_*`` columns, by their edges."""
    bands = {c.removeprefix("skill_") for r in rows for c in r if c.startswith("skill_")}
    return sorted(bands, key=band_edges)
