"""The shipped parameter files load with ``--ros-args --params-file`` and match the nodes."""

from __future__ import annotations

from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context

from degwec_mpc.nodes.mpc_node import PARAMS as MPC_PARAMS
from degwec_mpc.nodes.mpc_node import MpcNode
from degwec_plant.nodes.plant_node import PARAMS as PLANT_PARAMS
from degwec_plant.nodes.plant_node import PlantNode
from degwec_plant.nodes.wave_node import PARAMS as WAVE_PARAMS
from degwec_plant.nodes.wave_node import WaveNode
from degwec_weight_ctrl.nodes.weight_ctrl_node import PARAMS as WEIGHT_PARAMS
from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

pytestmark = pytest.mark.ros

SRC = Path(__file__).resolve().parents[1] / "src"
FILES = {
    "plant": (SRC / "degwec_plant" / "config" / "plant.yaml", PLANT_PARAMS, PlantNode),
    "wave": (SRC / "degwec_plant" / "config" / "wave.yaml", WAVE_PARAMS, WaveNode),
    "mpc": (SRC / "degwec_mpc" / "config" / "mpc.yaml", MPC_PARAMS, MpcNode),
    "weight_ctrl": (SRC / "degwec_weight_ctrl" / "config" / "weight_ctrl.yaml", WEIGHT_PARAMS,
                    WeightCtrlNode),
}


@pytest.mark.parametrize("name", sorted(FILES))
def test_parameter_file_lists_every_declared_parameter_with_its_default(name):
    path, specs, _ = FILES[name]
    values = yaml.safe_load(path.read_text())["/**"]["ros__parameters"]
    assert set(values) == {s.name for s in specs} | {"use_sim_time"}
    for spec in specs:
        assert values[spec.name] == spec.default, spec.name


@pytest.mark.parametrize("name", sorted(FILES))
def test_parameter_file_loads_with_ros_args(name, tmp_path):
    path, _, node_class = FILES[name]
    # Change one value in a copy to see that the file is really read.
    data = yaml.safe_load(path.read_text())
    key = {"plant": "plan_timeout_s", "wave": "status_every", "mpc": "default_w2",
           "weight_ctrl": "c_d"}[name]
    data["/**"]["ros__parameters"][key] = {"plant": 7.5, "wave": 3, "mpc": 0.25,
                                           "weight_ctrl": 0.5}[name]
    copy = tmp_path / f"{name}.yaml"
    copy.write_text(yaml.safe_dump(data))
    context = Context()
    rclpy.init(args=["node", "--ros-args", "--params-file", str(copy)], context=context)
    try:
        node = node_class(context=context)
        assert node.get_parameter(key).value == data["/**"]["ros__parameters"][key]
        node.destroy_node()
    finally:
        context.try_shutdown()


def test_invalid_start_value_is_refused_with_the_parameter_name(tmp_path):
    from rclpy.parameter import Parameter

    context = Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(Exception, match="plan_timeout_s"):
            PlantNode(context=context,
                      parameter_overrides=[Parameter("plan_timeout_s", value=-1.0)])
    finally:
        context.try_shutdown()
