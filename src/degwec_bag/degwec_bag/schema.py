"""Message definitions and type hashes of ROS 2 interface types, found without rclpy.

A rosbag2 MCAP file stores, per message type, the ``.msg`` text of the type and of every type
it depends on (schema encoding ``ros2msg``) and, per channel, the RIHS01 type description hash.
Both come from the interface package's share directory (``share/<pkg>/msg/<Type>.msg`` and
``<Type>.json``), located through the ament index when ``AMENT_PREFIX_PATH`` is set and
otherwise under the Python prefix (the layout of the pip-installed ``ros-jazzy-*`` wheels).

Public API: :func:`message_definition`, :func:`type_hash`, :func:`message_dependencies`,
:func:`find_share_directory`, :func:`normalize_type_name`, :class:`SchemaError`.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import os
import re
import sys
from pathlib import Path

__all__ = [
    "DEPENDENCY_SEPARATOR",
    "SchemaError",
    "find_share_directory",
    "message_definition",
    "message_dependencies",
    "normalize_type_name",
    "type_hash",
]

#: rosbag2 separates the definitions of dependencies with a line of 80 ``=``.
DEPENDENCY_SEPARATOR = "=" * 80

_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


class SchemaError(LookupError):
    """A message type, its ``.msg`` file or its type hash could not be found."""


def normalize_type_name(type_name: str) -> str:
    """Return the canonical ``pkg/msg/Type`` form of ``pkg/Type`` or ``pkg/msg/Type``.

    Raises
    ------
    SchemaError
        If ``type_name`` is not of one of those two forms.
    """
    match = _TYPE_NAME.match(type_name.strip())
    if not match:
        raise SchemaError(
            f"bad message type name {type_name!r}: expected 'package/msg/Type' or "
            "'package/Type'")
    return f"{match.group(1)}/msg/{match.group(2)}"


def _split(type_name: str) -> tuple[str, str]:
    package, _, name = normalize_type_name(type_name).split("/")
    return package, name


@functools.cache
def find_share_directory(package: str) -> Path:
    """The ``share/<package>`` directory of an installed ROS 2 package.

    Looks in the ament index first, then under ``sys.prefix/share`` and next to the Python
    module of the package (``<prefix>/lib/pythonX.Y/site-packages/<package>``).

    Raises
    ------
    SchemaError
        If no share directory with a ``package.xml`` or ``msg`` folder is found.
    """
    candidates: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import (
                PackageNotFoundError,
                get_package_share_directory,
            )
            try:
                candidates.append(Path(get_package_share_directory(package)))
            except PackageNotFoundError:
                pass
        except ImportError:
            pass
    candidates.append(Path(sys.prefix) / "share" / package)
    spec = importlib.util.find_spec(package) if package.isidentifier() else None
    if spec is not None and spec.origin:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py -> <prefix>/share/<package>
        candidates.append(Path(spec.origin).resolve().parents[4] / "share" / package)
    for candidate in candidates:
        if (candidate / "msg").is_dir() or (candidate / "package.xml").is_file():
            return candidate
    raise SchemaError(
        f"share directory of ROS package {package!r} not found (looked in "
        f"{', '.join(str(c) for c in candidates)}); is the interface package installed?")


@functools.cache
def _msg_text(type_name: str) -> str:
    package, name = _split(type_name)
    path = find_share_directory(package) / "msg" / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SchemaError(f"definition of {type_name!r} not readable at {path}: {exc}") from None


def message_dependencies(type_name: str) -> list[str]:
    """Direct dependencies of a message type as ``pkg/msg/Type``, in field order, unique.

    Field types without a package (``JointTrajectoryPoint``) belong to the package of
    ``type_name``; primitive types, arrays' brackets and string bounds are stripped.
    """
    package, _ = _split(type_name)
    deps: list[str] = []
    for raw_line in _msg_text(normalize_type_name(type_name)).splitlines():
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type = line.split()[0]  # constants ('byte OK=0') are primitive: skipped below
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES:
            continue
        dep = normalize_type_name(base if "/" in base else f"{package}/{base}")
        if dep not in deps:
            deps.append(dep)
    return deps


@functools.cache
def message_definition(type_name: str) -> str:
    """Full ``ros2msg`` schema text of a message type, as rosbag2 writes it into MCAP.

    The root ``.msg`` text, then depth first for every not yet listed dependency a newline,
    a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` text.

    Raises
    ------
    SchemaError
        If the type or one of its dependencies is not installed.
    """
    root = normalize_type_name(type_name)
    seen = {root}
    parts: list[str] = []

    def append(current: str) -> None:
        parts.append(_msg_text(current))
        for dep in message_dependencies(current):
            if dep in seen:
                continue
            seen.add(dep)
            package, name = _split(dep)
            parts.append(f"\n{DEPENDENCY_SEPARATOR}\nMSG: {package}/{name}\n")
            append(dep)

    append(root)
    return "".join(parts)


@functools.cache
def type_hash(type_name: str) -> str:
    """RIHS01 type description hash of a message type (from ``share/<pkg>/msg/<Type>.json``).

    Raises
    ------
    SchemaError
        If the JSON file is missing or does not list the type's hash.
    """
    full = normalize_type_name(type_name)
    package, name = _split(full)
    path = find_share_directory(package) / "msg" / f"{name}.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise SchemaError(f"type description of {full!r} not readable at {path}: {exc}") from None
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry["hash_string"])
    raise SchemaError(f"{path} lists no type hash for {full!r}")
