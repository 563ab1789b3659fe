"""Bring up the DEG-WEC closed loop on a full ROS 2 install.

    ros2 launch degwec_bringup degwec.launch.py
    ros2 launch degwec_bringup degwec.launch.py topic_prefix:=/wec1 record:=true \\
        bag_path:=runs/wec1

Starts ``wave`` and ``plant`` (degwec_plant), ``mpc`` (degwec_mpc), ``weight_ctrl``
(degwec_weight_ctrl) and, with ``record:=true``, ``recorder`` (degwec_bringup).  Each node
reads its parameter file ``share/<package>/config/<node>.yaml`` (launch argument
``<node>_params`` to use another file); ``topic_prefix`` and ``use_sim_time`` given here
override the files.  The plant publishes ``/clock`` and never runs on sim time itself; the
other nodes follow that clock (``use_sim_time:=true``, the default).

Without ``ros2 launch`` (pip/venv installs) the same system starts with ``degwec run``.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

#: (node name, package, executable) of the closed loop; parameters in
#: share/<package>/config/<node name>.yaml
NODES = (
    ("wave", "degwec_plant", "degwec-wave"),
    ("plant", "degwec_plant", "degwec-plant"),
    ("mpc", "degwec_mpc", "degwec-mpc"),
    ("weight_ctrl", "degwec_weight_ctrl", "degwec-weight-ctrl"),
)
#: the optional recorder (its parameters are given here, it has no parameter file)
RECORDER = ("recorder", "degwec_bringup", "degwec-recorder")
#: the node that publishes /clock (so it must not wait for /clock itself)
CLOCK_SOURCE = "plant"

DEFAULT_TOPIC_PREFIX = "/degwec"


def generate_launch_description() -> LaunchDescription:
    """Launch arguments and the node actions of the DEG-WEC system."""
    # typed: launch would otherwise YAML-parse the strings (and refuse an empty bag_path)
    topic_prefix = ParameterValue(LaunchConfiguration("topic_prefix"), value_type=str)
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    bag_path = ParameterValue(LaunchConfiguration("bag_path"), value_type=str)

    actions = [
        DeclareLaunchArgument(
            "topic_prefix", default_value=DEFAULT_TOPIC_PREFIX,
            description="namespace of every topic of the system"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="true",
            description="run the nodes other than the plant on the plant's /clock"),
        DeclareLaunchArgument(
            "record", default_value="false",
            description="also start the MCAP recorder (rosbag2-compatible bag)"),
        DeclareLaunchArgument(
            "bag_path", default_value="",
            description="bag directory of the recorder (default: degwec_<date-time>)"),
    ]
    for name, package, _ in NODES:
        actions.append(DeclareLaunchArgument(
            f"{name}_params",
            default_value=PathJoinSubstitution(
                [FindPackageShare(package), "config", f"{name}.yaml"]),
            description=f"parameter file of the {name} node"))

    for name, package, executable in NODES:
        sim_time = False if name == CLOCK_SOURCE else use_sim_time
        actions.append(Node(
            package=package, executable=executable, name=name, output="screen",
            parameters=[
                LaunchConfiguration(f"{name}_params"),
                {"topic_prefix": topic_prefix, "use_sim_time": sim_time},
            ]))

    name, package, executable = RECORDER
    actions.append(Node(
        package=package, executable=executable, name=name, output="screen",
        condition=IfCondition(LaunchConfiguration("record")),
        parameters=[{
            "namespace": topic_prefix,
            "bag_path": bag_path,
            "use_sim_time": use_sim_time,
        }]))
    return LaunchDescription(actions)
