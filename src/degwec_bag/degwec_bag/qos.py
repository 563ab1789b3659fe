"""QoS profiles as rosbag2 stores them, without rclpy.

rosbag2 (metadata version 9, Jazzy) stores the QoS profiles offered by a topic's publishers as
a list of maps with lower-case policy names and ``{sec, nsec}`` durations; infinite durations
are ``{sec: 9223372036, nsec: 854775807}``.  The MCAP channel metadata holds the same list as a
YAML string.  Older bags (version <= 8) use the integer policy values and a YAML string in
metadata.yaml too; :func:`parse_profiles` reads both.

The adaptation rules follow rosbag2's: a recorder asks for reliable only if every publisher
offers reliable and for transient_local only if every publisher offers transient_local; a
player offers what the recorded publishers offered when they agree and the weaker policy
otherwise.

Public API: :func:`make_profile`, :func:`parse_profiles`, :func:`dump_profiles_yaml`,
:func:`adapt_request_to_offers`, :func:`adapt_offer_to_recorded`, :func:`load_overrides`,
:data:`INFINITE_DURATION`, :class:`QosError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import yaml

__all__ = [
    "INFINITE_DURATION",
    "QosError",
    "adapt_offer_to_recorded",
    "adapt_request_to_offers",
    "dump_profiles_yaml",
    "load_overrides",
    "make_profile",
    "merge_override",
    "parse_profiles",
]

#: rmw's "infinite" duration (INT64_MAX ns) in rosbag2's {sec, nsec} form.
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}

# Integer values of rmw_qos_*_policy_t (the order of rclpy's enums), used by version <= 8 bags.
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
               "best_available")
_POLICIES = {"history": _HISTORY, "reliability": _RELIABILITY, "durability": _DURABILITY,
             "liveliness": _LIVELINESS}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
         "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")


class QosError(ValueError):
    """A QoS profile or an override file is malformed."""


def _duration(value: Any, key: str) -> dict[str, int]:
    if value is None:
        return dict(INFINITE_DURATION)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        ns = int(value)
        return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    if isinstance(value, dict) and {"sec", "nsec"} <= set(value):
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    raise QosError(f"QoS {key}: expected {{sec, nsec}} or nanoseconds, got {value!r}")


def _policy(value: Any, key: str) -> str:
    names = _POLICIES[key]
    if isinstance(value, bool):
        raise QosError(f"QoS {key}: expected a name or an integer, got {value!r}")
    if isinstance(value, int):
        if 0 <= value < len(names):
            return names[value]
        raise QosError(f"QoS {key}: integer {value} is not a known policy value")
    if isinstance(value, str) and value.strip().lower() in names:
        return value.strip().lower()
    raise QosError(f"QoS {key}: {value!r} is not one of {list(names)}")


def make_profile(history: str | int = "keep_last", depth: int = 10,
                 reliability: str | int = "reliable", durability: str | int = "volatile",
                 deadline: Any = None, lifespan: Any = None,
                 liveliness: str | int = "automatic", liveliness_lease_duration: Any = None,
                 avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """One QoS profile in rosbag2's version-9 map form (durations as ``{sec, nsec}``).

    Policies are names (``"reliable"``) or rmw integer values; durations ``None`` (infinite),
    nanoseconds, or ``{sec, nsec}``.
    """
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise QosError(f"QoS depth: expected an integer >= 0, got {depth!r}")
    return {
        "history": _policy(history, "history"),
        "depth": int(depth),
        "reliability": _policy(reliability, "reliability"),
        "durability": _policy(durability, "durability"),
        "deadline": _duration(deadline, "deadline"),
        "lifespan": _duration(lifespan, "lifespan"),
        "liveliness": _policy(liveliness, "liveliness"),
        "liveliness_lease_duration": _duration(liveliness_lease_duration,
                                               "liveliness_lease_duration"),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def _from_mapping(item: Any) -> dict[str, Any]:
    if not isinstance(item, dict):
        raise QosError(f"QoS profile: expected a map, got {item!r}")
    unknown = set(item) - set(_KEYS)
    if unknown:
        raise QosError(f"QoS profile: unknown keys {sorted(unknown)} (known: {list(_KEYS)})")
    return make_profile(**{k: item[k] for k in _KEYS if k in item})


def parse_profiles(value: Any) -> list[dict[str, Any]]:
    """Profiles from metadata.yaml / MCAP channel metadata (YAML string or list, v8 or v9).

    An empty string or ``None`` gives an empty list.
    """
    if value is None or (isinstance(value, str) and not value.strip()):
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise QosError(f"offered_qos_profiles is not valid YAML: {exc}") from None
        if value is None:
            return []
    if isinstance(value, tuple):
        value = list(value)
    if not isinstance(value, list):
        raise QosError(f"offered_qos_profiles: expected a list of maps, got {value!r}")
    return [_from_mapping(item) for item in value]


def dump_profiles_yaml(profiles: Iterable[dict[str, Any]]) -> str:
    """The YAML string rosbag2 stores in the MCAP channel metadata ``offered_qos_profiles``."""
    profiles = list(profiles)
    if not profiles:
        return ""
    return yaml.safe_dump([{k: p[k] for k in _KEYS} for p in profiles],
                          default_flow_style=False, sort_keys=False).strip()


def adapt_request_to_offers(offers: Iterable[dict[str, Any]], depth: int) -> dict[str, Any]:
    """Subscription profile a recorder uses for publishers offering ``offers``.

    Reliable only if every offer is reliable, transient_local only if every offer is
    transient_local (so nothing is missed and no publisher is incompatible); keep_last
    ``depth``.
    """
    offers = list(offers)
    reliable = bool(offers) and all(o["reliability"] == "reliable" for o in offers)
    latched = bool(offers) and all(o["durability"] == "transient_local" for o in offers)
    return make_profile(depth=depth, reliability="reliable" if reliable else "best_effort",
                        durability="transient_local" if latched else "volatile")


def adapt_offer_to_recorded(recorded: Iterable[dict[str, Any]], depth: int) -> dict[str, Any]:
    """Publisher profile a player uses for a topic whose publishers offered ``recorded``.

    With no recorded offers: reliable, volatile.  Otherwise best effort if any recorded
    publisher was best effort, transient_local if all were; keep_last ``depth``.
    """
    recorded = list(recorded)
    if not recorded:
        return make_profile(depth=depth)
    best_effort = any(o["reliability"] == "best_effort" for o in recorded)
    latched = all(o["durability"] == "transient_local" for o in recorded)
    return make_profile(depth=depth, reliability="best_effort" if best_effort else "reliable",
                        durability="transient_local" if latched else "volatile")


def load_overrides(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a QoS override file (rosbag2's ``--qos-profile-overrides-path`` format).

    The file maps topic names to (partial) profiles, e.g.::

        /degwec/plant/state:
          reliability: best_effort
          depth: 5

    Missing keys take :func:`make_profile` defaults, so callers merge with their own choice
    through :func:`merge_override`.

    Raises
    ------
    QosError
        If the file is unreadable, not a map of maps, or has a bad policy value.
    """
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise QosError(f"QoS override file {path}: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise QosError(f"QoS override file {path}: expected a map topic -> profile")
    result: dict[str, dict[str, Any]] = {}
    for topic, profile in data.items():
        if not isinstance(profile, dict):
            raise QosError(f"QoS override file {path}: entry {topic!r} is not a map")
        unknown = set(profile) - set(_KEYS)
        if unknown:
            raise QosError(f"QoS override file {path}: topic {topic!r} has unknown keys "
                           f"{sorted(unknown)} (known: {list(_KEYS)})")
        # validate each given value now so a typo is reported before playback starts
        _from_mapping(profile)
        result[str(topic)] = dict(profile)
    return result


def merge_override(base: dict[str, Any], override: dict[str, Any] | None) -> dict[str, Any]:
    """``base`` with the keys given in ``override`` replaced (validated)."""
    if not override:
        return dict(base)
    merged = dict(base)
    merged.update(override)
    return _from_mapping(merged)

