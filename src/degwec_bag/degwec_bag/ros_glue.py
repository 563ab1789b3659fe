"""rclpy glue of the bag package: QoS conversion, message classes, topic selection.

The only module under ``bag/`` that imports rclpy; the writer, reader, repair and QoS rules
stay pure.  Used by the recorder node and the player.

Public API: :func:`profile_from_rclpy`, :func:`profile_to_rclpy`, :func:`message_class`,
:func:`offered_profiles`, :func:`select_topics`.
"""

from __future__ import annotations

import importlib
import re
from typing import Any, Iterable, Mapping

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from degwec_bag.qos import INFINITE_DURATION, make_profile
from degwec_bag.schema import SchemaError, normalize_type_name

__all__ = [
    "message_class",
    "offered_profiles",
    "profile_from_rclpy",
    "profile_to_rclpy",
    "select_topics",
]

_INFINITE_NS = INFINITE_DURATION["sec"] * 1_000_000_000 + INFINITE_DURATION["nsec"]


def _duration_ns(duration: Duration) -> int:
    return min(int(duration.nanoseconds), _INFINITE_NS)


def profile_from_rclpy(profile: QoSProfile) -> dict[str, Any]:
    """rclpy QoSProfile -> rosbag2 version-9 map."""
    return make_profile(
        history=int(profile.history), depth=int(profile.depth),
        reliability=int(profile.reliability), durability=int(profile.durability),
        deadline=_duration_ns(profile.deadline), lifespan=_duration_ns(profile.lifespan),
        liveliness=int(profile.liveliness),
        liveliness_lease_duration=_duration_ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _to_duration(value: Mapping[str, int]) -> Duration:
    ns = int(value["sec"]) * 1_000_000_000 + int(value["nsec"])
    return Duration(nanoseconds=0 if ns >= _INFINITE_NS else ns)


def profile_to_rclpy(profile: Mapping[str, Any]) -> QoSProfile:
    """rosbag2 version-9 map -> rclpy QoSProfile.

    ``unknown``/``system_default`` history becomes keep_last; infinite durations become rmw's
    "unspecified" (0), which the middleware treats as infinite.
    """
    history = HistoryPolicy[profile["history"].upper()]
    if history in (HistoryPolicy.UNKNOWN, HistoryPolicy.SYSTEM_DEFAULT):
        history = HistoryPolicy.KEEP_LAST
    reliability = ReliabilityPolicy[profile["reliability"].upper()]
    if reliability == ReliabilityPolicy.UNKNOWN:
        reliability = ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy[profile["durability"].upper()]
    if durability == DurabilityPolicy.UNKNOWN:
        durability = DurabilityPolicy.VOLATILE
    liveliness = LivelinessPolicy[profile["liveliness"].upper()]
    if liveliness == LivelinessPolicy.UNKNOWN:
        liveliness = LivelinessPolicy.SYSTEM_DEFAULT
    return QoSProfile(
        history=history, depth=max(1, int(profile["depth"])), reliability=reliability,
        durability=durability, deadline=_to_duration(profile["deadline"]),
        lifespan=_to_duration(profile["lifespan"]), liveliness=liveliness,
        liveliness_lease_duration=_to_duration(profile["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=bool(profile["avoid_ros_namespace_conventions"]))


def message_class(type_name: str) -> type:
    """The Python message class of ``pkg/msg/Type`` (imported from ``pkg.msg``).

    Raises
    ------
    SchemaError
        If the package or the type is not installed.
    """
    package, _, name = normalize_type_name(type_name).split("/")
    try:
        module = importlib.import_module(f"{package}.msg")
        return getattr(module, name)
    except (ImportError, AttributeError) as exc:
        raise SchemaError(f"message type {type_name!r} is not installed: {exc}") from None


def offered_profiles(node, topic: str) -> list[dict[str, Any]]:
    """QoS profiles offered by the current publishers of ``topic`` (rosbag2 maps)."""
    return [profile_from_rclpy(info.qos_profile)
            for info in node.get_publishers_info_by_topic(topic)]


def _under(name: str, namespace: str) -> bool:
    prefix = "/" + namespace.strip("/")
    return prefix == "/" or name == prefix or name.startswith(prefix + "/")


def select_topics(available: Iterable[tuple[str, list[str]]], namespace: str,
                  topics: Iterable[str] = (), regex: str = "", exclude_regex: str = "",
                  include_clock: bool = True,
                  always_exclude: Iterable[str] = ()) -> dict[str, str]:
    """Topics to record among ``available`` (name, types) pairs -> {name: type}.

    An explicit ``topics`` list and/or ``regex`` (matched against the full name) select
    exactly those; with neither, every topic under ``namespace`` (plus ``/clock`` when
    ``include_clock``) is selected.  ``exclude_regex`` and ``always_exclude`` remove topics.
    Topics with more than one type are skipped (rosbag2 cannot record them either).
    """
    wanted = set(topics)
    pattern = re.compile(regex) if regex else None
    exclude = re.compile(exclude_regex) if exclude_regex else None
    skip = set(always_exclude)
    chosen: dict[str, str] = {}
    for name, types in available:
        if name in skip or (exclude is not None and exclude.search(name)):
            continue
        if wanted or pattern is not None:
            selected = name in wanted or (pattern is not None and bool(pattern.search(name)))
        else:
            selected = _under(name, namespace) or (include_clock and name == "/clock")
        if selected and len(types) == 1:
            chosen[name] = types[0]
    return chosen
