"""Every file and module that the documentation names exists.

Scans the README, ``CONTRIBUTING.md``, ``docs/*.md``, the packages' sources (docstrings and
comments included), the tests, tools and benchmarks for two kinds of references and checks
each one:

- file paths ending in ``.py``, ``.md``, ``.yaml`` or ``.launch.py`` that contain a ``/``
  (``src/degwec_plant/degwec_plant/model.py``, ``degwec_ros/cdr.py``, ``docs/performance.md``):
  some file of the repository must end with that path;
- dotted names of the project (``degwec_plant.wave_spec.WaveSpec``, ``degwec_ros.timegrid``):
  the longest importable module prefix must exist and the rest must be attributes of it.

So a module that moves or is renamed cannot leave a stale name behind in a docstring.
"""

from __future__ import annotations

import importlib
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("degwec_ros", "degwec_plant", "degwec_mpc", "degwec_weight_ctrl", "degwec_bag",
            "degwec_system", "degwec_experiments", "degwec_cli", "degwec_bringup")
PATH_RE = re.compile(r"(?<![\w./-])((?:[\w.-]+/)+[\w.-]+\.(?:py|md|yaml|csv))\b")
DOTTED_RE = re.compile(r"(?<![\w.])((?:" + "|".join(PACKAGES) + r")(?:\.\w+)+)")
#: path prefixes that name places outside the repository or made at run time
FOREIGN = ("runs/", "share/", "install/", "build/", "log/", "results/", "~/", "/opt/",
           "my_", "records/", "out/", "OUT/", "DIR/", "/data/", "launch/degwec_", "path/to/")


#: an upper-case segment (``bench/NAME.py``) is a placeholder, not a file
PLACEHOLDER = re.compile(r"(^|/)[A-Z_]{2,}(\.|/)")


def _sources() -> list[Path]:
    files = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "ros_ws" / "README.md",
             *sorted((ROOT / "docs").glob("*.md"))]
    for top in ("src", "tests", "tools", "bench"):
        files += [p for p in sorted((ROOT / top).rglob("*.py")) if "egg-info" not in str(p)]
    files += sorted((ROOT / "src").rglob("*.yaml"))
    return [f for f in files if f.is_file()]


@cache
def _repo_files() -> tuple[str, ...]:
    out = []
    for p in ROOT.rglob("*"):
        parts = p.relative_to(ROOT).parts
        if p.is_file() and not ({".git", ".venv", "__pycache__"} & set(parts)):
            out.append("/" + "/".join(parts))
    return tuple(out)


def _path_exists(ref: str, where: Path = ROOT) -> bool:
    if ref.startswith("../"):
        return (where.parent / ref).resolve().is_file()
    ref = ref.removeprefix("./")
    return any(f.endswith("/" + ref) for f in _repo_files())


def _name_exists(dotted: str) -> bool:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _references():
    for source in _sources():
        if source == Path(__file__).resolve():
            continue
        text = source.read_text(encoding="utf-8")
        rel = source.relative_to(ROOT)
        in_tests = rel.parts[0] == "tests" or (rel.parts[0] == "src" and "test" in rel.parts)
        for m in PATH_RE.finditer(text):
            ref = m.group(1)
            if ref.startswith(FOREIGN) or "<" in ref or PLACEHOLDER.search(ref):
                continue
            if in_tests and not ref.endswith((".py", ".md")):  # test data made by the test
                continue
            yield source, "path", ref
        for m in DOTTED_RE.finditer(text):
            ref = m.group(1).rstrip(".")
            if ref.endswith(("_py", "_json")):  # a file name written with dots elsewhere
                continue
            yield source, "name", ref


def test_every_named_file_and_module_exists():
    stale = []
    for where, kind, ref in _references():
        ok = _path_exists(ref, where) if kind == "path" else _name_exists(ref)
        if not ok:
            stale.append(f"{where.relative_to(ROOT)}: {kind} {ref}")
    assert not stale, "stale references:\n" + "\n".join(sorted(set(stale)))


@pytest.mark.parametrize("ref, exists", [
    ("degwec_plant.wave_spec.WaveSpec", True),
    ("degwec_plant.wave_spec.NoSuchThing", False),
    ("degwec_plant.no_such_module", False),
])
def test_the_name_check_tells_a_stale_name_from_a_good_one(ref, exists):
    assert _name_exists(ref) is exists


def test_the_path_check_tells_a_stale_path_from_a_good_one():
    assert _path_exists("degwec_plant/model.py")
    assert not _path_exists("degwec_plant/no_such_file.py")
