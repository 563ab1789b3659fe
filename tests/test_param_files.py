"""The shipped parameter files are the generator's output (``tools/param_tables.py``) and
load with ``--ros-args --params-file`` into the nodes."""

from __future__ import annotations

import importlib.util
import struct
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter

from degwec_bag.nodes.recorder_node import RecorderNode
from degwec_bag.nodes.replay_node import BagPlayer
from degwec_estimator.nodes.estimator_node import EstimatorNode
from degwec_mpc.nodes.mpc_node import MpcNode
from degwec_plant.nodes.plant_node import PlantNode
from degwec_plant.nodes.wave_node import WaveNode
from degwec_weight_ctrl.nodes.weight_ctrl_node import WeightCtrlNode

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("param_tables", ROOT / "tools" / "param_tables.py")
tables = sys.modules.setdefault("param_tables", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(tables)

NODE_CLASSES = {"plant": PlantNode, "wave": WaveNode, "mpc": MpcNode,
                "estimator": EstimatorNode, "weight_ctrl": WeightCtrlNode,
                "recorder": RecorderNode, "replay": BagPlayer}
#: per node: a parameter and a value other than its default, to see that the file is read
CHANGED = {"plant": ("plan_timeout_s", 7.5), "wave": ("status_every", 3),
           "mpc": ("default_w2", 0.25), "estimator": ("status_every", 7),
           "weight_ctrl": ("c_d", 0.5),
           "recorder": ("qos_depth", 10), "replay": ("rate", 4.0)}


def _values(name: str) -> dict:
    return yaml.safe_load(tables.config_path(name).read_text())["/**"]["ros__parameters"]


def test_every_node_with_a_parameter_table_has_a_shipped_file_and_a_load_case():
    assert set(tables.NODES) == set(NODE_CLASSES) == set(CHANGED)
    for name, node in tables.NODES.items():
        assert node.params is importlib.import_module(NODE_CLASSES[name].__module__).PARAMS


@pytest.mark.parametrize("name", sorted(NODE_CLASSES))
def test_shipped_file_is_the_generators_output(name):
    path = tables.config_path(name)
    assert path.is_file(), f"{path.relative_to(ROOT)} is missing: run tools/param_tables.py " \
                           "--write"
    assert path.read_text() == tables.parameter_file(name), \
        f"{path.relative_to(ROOT)} is out of date: run tools/param_tables.py --write"


@pytest.mark.parametrize("name", sorted(NODE_CLASSES))
def test_parameter_file_lists_every_declared_parameter_with_its_default(name):
    values = _values(name)
    specs = tables.NODES[name].params
    with_default = {s.name for s in specs if not isinstance(s.default, Parameter.Type)}
    assert set(values) == with_default | {"use_sim_time"}
    assert values["use_sim_time"] is tables.NODES[name].use_sim_time
    for spec in specs:
        if spec.name in with_default:
            assert values[spec.name] == spec.default, spec.name
            assert type(values[spec.name]) is type(spec.default), spec.name
    text = tables.config_path(name).read_text()
    for spec in specs:  # a parameter without a default is there as a commented key
        if spec.name not in with_default:
            assert f"    # {spec.name}: []\n" in text, spec.name


def test_check_finds_a_file_that_differs(tmp_path, monkeypatch):
    assert tables.stale_files() == [] and not tables.doc_is_stale()
    assert tables.main(["--check"]) == 0
    monkeypatch.setattr(tables, "ROOT", tmp_path)
    (tmp_path / "src" / "degwec_mpc" / "config").mkdir(parents=True)
    tables.config_path("mpc").write_text(tables.parameter_file("mpc").replace("3000", "30"))
    assert set(tables.stale_files()) == set(tables.NODES)  # one differs, the others missing
    assert tables.doc_is_stale()  # the page is missing
    assert tables.main(["--check"]) == 1
    assert tables.main(["--write"]) == 0 and tables.stale_files() == []
    assert not tables.doc_is_stale()


def test_write_replaces_only_the_generated_section_of_the_page(tmp_path, monkeypatch):
    monkeypatch.setattr(tables, "ROOT", tmp_path)
    page = tables.doc_path()
    page.parent.mkdir(parents=True)
    page.write_text(f"# Node parameters\n\nprose before\n\n{tables.BEGIN}\nstale\n"
                    f"{tables.END}\n\nprose after\n")
    assert tables.doc_is_stale()
    assert tables.main(["--write"]) == 0
    text = page.read_text()
    assert text.startswith("# Node parameters\n\nprose before\n\n")
    assert text.endswith(f"{tables.END}\n\nprose after\n")
    assert tables.markdown_tables() in text and "stale" not in text
    assert not tables.doc_is_stale() and tables.main(["--check"]) == 0
    page.write_text("# Node parameters\n\nno markers\n")  # refused, the page left alone
    assert tables.main(["--write"]) == 1 and tables.main(["--check"]) == 1
    assert page.read_text() == "# Node parameters\n\nno markers\n"


def _small_bag(path: Path) -> Path:
    from degwec_bag import BagWriter

    with BagWriter(path) as bag:
        bag.write("/t/steady", "std_msgs/msg/Int32", b"\x00\x01\x00\x00" + struct.pack("<i", 1),
                  0)
    return path


@pytest.mark.parametrize("name", sorted(NODE_CLASSES))
def test_parameter_file_loads_with_ros_args(name, tmp_path):
    data = yaml.safe_load(tables.config_path(name).read_text())
    values = data["/**"]["ros__parameters"]
    key, value = CHANGED[name]
    assert values[key] != value
    values[key] = value  # in a copy, to see that the file is really read
    if name == "recorder":
        values["bag_path"] = str(tmp_path / "bag")
    elif name == "replay":
        values["bag_path"] = str(_small_bag(tmp_path / "bag"))
        values["autostart"] = False
    copy = tmp_path / f"{name}.yaml"
    copy.write_text(yaml.safe_dump(data))
    context = Context()
    rclpy.init(args=["node", "--ros-args", "--params-file", str(copy)], context=context)
    try:
        node = NODE_CLASSES[name](context=context)
        try:
            for param, expected in values.items():
                assert node.get_parameter(param).value == expected, param
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()


def test_invalid_start_value_is_refused_with_the_parameter_name(tmp_path):
    context = Context()
    rclpy.init(context=context)
    try:
        with pytest.raises(Exception, match="plan_timeout_s"):
            PlantNode(context=context,
                      parameter_overrides=[Parameter("plan_timeout_s", value=-1.0)])
    finally:
        context.try_shutdown()
