"""Imported first by every bench script: outside the project's environment, say how to get in.

Started with a Python that cannot import the project (the system's ``python3`` when the
virtual environment is not active), a bench script ends with this one line instead of an
``ImportError`` traceback.
"""

import importlib.util
import sys
from pathlib import Path

_missing = [m for m in ("rclpy", "degwec_cli") if importlib.util.find_spec(m) is None]
if _missing:
    _script = Path(sys.argv[0]).name
    sys.exit(f"{_script}: cannot import {', '.join(_missing)} with {sys.executable}: activate "
             f"the project's virtual environment (source .venv/bin/activate) or run "
             f".venv/bin/python bench/{_script}")
