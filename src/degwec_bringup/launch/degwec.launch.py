"""Bring up the DEG-WEC closed loop on a full ROS 2 install.

    ros2 launch degwec_bringup degwec.launch.py
    ros2 launch degwec_bringup degwec.launch.py duration:=300 wave_record:=records.csv \\
        wave_column:=seed_4_Nm plant:=nominal w2:=0.4 record:=true bag_path:=runs/wec1
    ros2 launch degwec_bringup degwec.launch.py adaptive:=true damage_target:=0.2 realtime:=10
    ros2 launch degwec_bringup degwec.launch.py adaptive:=true supervisor:=budget
    ros2 launch degwec_bringup degwec.launch.py estimator:=kf forecast:=ar velocity_noise:=off
    ros2 launch degwec_bringup degwec.launch.py --show-args      # every argument

Starts ``wave`` and ``plant`` (degwec_plant), ``mpc`` (degwec_mpc), ``weight_ctrl``
(degwec_weight_ctrl), with ``estimator:=kf`` ``estimator`` (degwec_estimator: the system
then runs from the plant's measurements) and, with ``record:=true``, ``recorder``
(degwec_bag).  The
scenario arguments are the scenario options of ``degwec run`` (``--wave-record`` ->
``wave_record:=``); :mod:`degwec_system.launch_plan` turns them into the same node
parameters as ``degwec run`` and checks them before anything starts.  Each node reads its
parameter file ``share/<package>/config/<node>.yaml`` (``<node>_params:=FILE`` for another)
and then the parameters the arguments give (written to ``<launch log dir>/degwec/``), which
override the file.  ``wave``, ``mpc``, ``weight_ctrl`` and ``estimator`` are started again
when they die
(after ``respawn_delay``, at most ``max_restarts`` times each; the supervisor resumes from its
``state_file``).  The launch ends when the plant has finished the scenario and exited, when a
node has used up its restarts, or on Ctrl-C; every node is then stopped, and the last line
says which of these ended it.  The nodes get degwec run's quick-discovery Fast DDS profile.

Without ``ros2 launch`` (pip/venv installs) the same system starts with ``degwec run``.
"""

from pathlib import Path

import launch.logging
from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    EmitEvent,
    LogInfo,
    OpaqueFunction,
    RegisterEventHandler,
)
from launch.event_handlers import OnProcessExit, OnShutdown
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from degwec_system.launch_plan import (
    ARGUMENTS,
    RESPAWNED,
    LaunchEnding,
    default_text,
    launch_node,
    launch_plan,
    write_parameter_files,
)

#: (node name, package, executable) of the closed loop (the system's table of nodes,
#: degwec_system.node_params.NODES); parameters in share/<package>/config/<node name>.yaml
NODES = tuple(launch_node(name) for name in ("wave", "plant", "mpc", "weight_ctrl"))
#: the optional estimator (estimator:=kf); parameters in
#: share/degwec_estimator/config/estimator.yaml
ESTIMATOR = launch_node("estimator")
#: the optional recorder (its parameters are given here; its shipped file is not loaded)
RECORDER = launch_node("recorder")
#: the optional live view (foxglove:=true; its parameters are given here)
FOXGLOVE = launch_node("foxglove")
#: the node that publishes /clock and ends the launch when it exits
CLOCK_SOURCE = "plant"
#: the nodes started again when they die (the plant is the run; a new recorder would need
#: a new bag): those of degwec run
RESPAWN = RESPAWNED


def generate_launch_description() -> LaunchDescription:
    """Launch arguments; the nodes are set up from their values when the launch runs."""
    actions = []
    for argument in ARGUMENTS:
        description = argument.description
        if argument.choices:
            description += f" ({' | '.join(argument.choices)})"
        actions.append(DeclareLaunchArgument(
            argument.name, default_value=default_text(argument), description=description))
    for name, package, _ in NODES + (ESTIMATOR,):
        actions.append(DeclareLaunchArgument(
            f"{name}_params",
            default_value=PathJoinSubstitution(
                [FindPackageShare(package), "config", f"{name}.yaml"]),
            description=f"parameter file of the {name} node (the arguments override it)"))
    actions.append(OpaqueFunction(function=start_nodes))
    return LaunchDescription(actions)


def start_nodes(context):
    """The node actions and the end-of-run handlers for the arguments' values."""
    values = {a.name: LaunchConfiguration(a.name).perform(context) for a in ARGUMENTS}
    run_dir = Path(launch.logging.launch_config.log_dir)
    plan = launch_plan(values, run_dir=run_dir)  # a ValueError names the bad argument
    files = write_parameter_files(plan.parameters, run_dir / "degwec")
    nodes = {}
    optional = tuple(node for node in (ESTIMATOR, RECORDER, FOXGLOVE)
                     if node[0] in plan.parameters)
    for name, package, executable in NODES + optional:
        own_file = [] if name in (RECORDER[0], FOXGLOVE[0]) \
            else [LaunchConfiguration(f"{name}_params")]
        respawn = name in RESPAWN
        nodes[name] = Node(
            package=package, executable=executable, name=name, output="screen",
            parameters=[*own_file, str(files[name])], additional_env=plan.environment,
            respawn=respawn, respawn_delay=plan.respawn_delay_s if respawn else None,
            # launch stops starting it again after max_restarts; ending() then ends the run
            respawn_max_retries=plan.max_restarts if respawn else -1)
    # the live view is not the run: its exit ends nothing
    ending = LaunchEnding([n for n in nodes if n != FOXGLOVE[0]],
                          respawning=[n for n in nodes if n in RESPAWN],
                          max_restarts=plan.max_restarts, clock_source=CLOCK_SOURCE)
    names = {id(action): name for name, action in nodes.items()}

    def exited(event, context):
        name = names[id(event.action)]
        reason = ending.exited(name, event.returncode, context.is_shutdown)
        actions = []
        if reason is not None:
            ending.shutdown(reason)
            actions = [LogInfo(msg=f"degwec: {reason}: stopping the nodes"),
                       EmitEvent(event=Shutdown(reason=reason))]
        if context.is_shutdown and ending.done:
            actions.append(LogInfo(msg=ending.last_line))
        return actions

    def shutting_down(event, context):
        ending.shutdown(event.reason)

    return [
        LogInfo(msg=f"degwec: {plan.describe()}; parameters in {run_dir / 'degwec'}"),
        *nodes.values(),
        *(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=exited))
          for node in nodes.values()),
        RegisterEventHandler(OnShutdown(on_shutdown=shutting_down)),
    ]
