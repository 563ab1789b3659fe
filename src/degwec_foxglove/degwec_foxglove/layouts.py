"""The Foxglove layout shipped with the package (``layouts/degwec.json``), without rclpy.

The layout reads topics under ``/degwec`` with message paths that hold for a live system
(``degwec-foxglove``) and for a recorded bag alike. Installed to
``share/degwec_foxglove/layouts/``; in a source checkout it is found next to the package.

Public API: :data:`LAYOUT_NAME`, :func:`layout_path`, :func:`load_layout`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

__all__ = ["LAYOUT_NAME", "layout_path", "load_layout"]

#: File name of the system's layout.
LAYOUT_NAME = "degwec.json"


def layout_path(name: str = LAYOUT_NAME) -> Path:
    """Path of a shipped layout: the source checkout's ``layouts/`` next to the package, else
    the installed ``share/degwec_foxglove/layouts/``.

    Raises
    ------
    FileNotFoundError
        If neither holds the file.
    """
    candidates = [Path(__file__).resolve().parents[1] / "layouts" / name,
                  Path(sys.prefix) / "share" / "degwec_foxglove" / "layouts" / name]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"Foxglove layout {name!r} not found (looked in "
                            f"{', '.join(str(c) for c in candidates)})")


def load_layout(name: str = LAYOUT_NAME) -> dict[str, Any]:
    """The shipped layout as a dict (Foxglove's layout JSON)."""
    return json.loads(layout_path(name).read_text(encoding="utf-8"))
