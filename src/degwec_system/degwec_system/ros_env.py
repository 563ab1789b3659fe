"""The ROS environment of a run: its domain, its discovery range, the command that inspects
it from another terminal, and the Fast DDS profile its processes get (no rclpy import).

``degwec run`` follows the ROS conventions: the domain is ``--domain-id``, else the exported
``ROS_DOMAIN_ID``, else the ROS default (0); discovery stays on this host unless the run
allows the network.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only a type here: node_params imports this module
    from degwec_system.node_params import RunOptions

__all__ = ["domain_id", "discovery_range", "inspect_command", "discovery_profile",
           "FASTDDS_PROFILE", "PROFILE_VARIABLES"]


def domain_id(options: RunOptions, environ=None) -> int | None:
    """The run's ROS_DOMAIN_ID: ``options.domain_id``, else the exported ``ROS_DOMAIN_ID``,
    else None (unset: the ROS default, 0).  ValueError for a value outside 0..232."""
    environ = os.environ if environ is None else environ
    if options.domain_id is not None:
        value, name = options.domain_id, "domain_id"
    else:
        text = environ.get("ROS_DOMAIN_ID", "").strip()
        if not text:
            return None
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"ROS_DOMAIN_ID = {text!r}: expected an integer 0..232 "
                             "(or unset for the ROS default)") from None
        name = "ROS_DOMAIN_ID"
    if not 0 <= value <= 232:
        raise ValueError(f"{name} = {value!r}: expected 0..232")
    return value


def discovery_range(options: RunOptions, environ=None) -> str:
    """The run's ``ROS_AUTOMATIC_DISCOVERY_RANGE`` ("" = the ROS default, SUBNET)."""
    environ = os.environ if environ is None else environ
    if not options.network:
        return "LOCALHOST"
    return environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").strip()


def inspect_command(domain: int | None, range_: str, command: str = "ros2 topic list") -> str:
    """The shell command that sees the running system from another terminal (a terminal
    without the discovery range of a LOCALHOST run may not discover it)."""
    words = [f"ROS_DOMAIN_ID={domain if domain is not None else 0}"]
    if range_ and range_ != "SUBNET":
        words.append(f"ROS_AUTOMATIC_DISCOVERY_RANGE={range_}")
    return " ".join([*words, command])



#: Fast DDS profile the runner gives every process of a run (unless a profile file is set
#: already).  Participants: ten initial announcements 50 ms apart and a participant
#: announcement every 0.5 s instead of every 3 s.  Nodes that start at the same time then
#: find each other in well under a second; with the defaults, discovery took 2-3 s of the
#: ~5 s start-up of a run on a 2-core machine.  Writers: a heartbeat every 0.2 s instead of
#: every 3 s while a reader has not acknowledged everything, so that a reader that missed
#: samples (a recorder that fell behind, its shared-memory queue full) asks for them again
#: within 0.2 s; a stopping node waits for that (``degwec_ros.node_main``; what it is worth:
#: docs/failure_behaviour.md).
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="degwec_quick_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>10</count>
            <period><sec>0</sec><nanosec>50000000</nanosec></period>
          </initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="degwec_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>200000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def discovery_profile(env: dict[str, str], log_dir: Path) -> str:
    """Write :data:`FASTDDS_PROFILE` to the log directory and point ``env`` at it.

    Nothing is changed when a profile file is set already or another middleware than Fast
    DDS (the Jazzy default) is selected.  Returns the path used ("" if none).
    """
    if any(env.get(name) for name in PROFILE_VARIABLES):
        return ""
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        return ""
    path = log_dir / "fastdds_discovery.xml"
    path.write_text(FASTDDS_PROFILE)
    for name in PROFILE_VARIABLES:
        env[name] = str(path)
    return str(path)
