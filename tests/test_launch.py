"""The launch description ``degwec_bringup/launch/degwec.launch.py``.

Where ``launch_ros`` is importable (full ROS 2 installs) the file is loaded and its node
actions are checked.  ``launch`` is not installable from PyPI here, so the file is also read
as source: its AST must name the right executables, packages, node names and parameter files,
and the parameter files it names must exist in the packages' ``config/`` folders and be ROS
parameter files for that node.
"""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
LAUNCH_FILE = SRC / "degwec_bringup" / "launch" / "degwec.launch.py"

#: node name -> (package, executable); the recorder is optional (record:=true)
EXPECTED_NODES = {
    "wave": ("degwec_plant", "degwec-wave"),
    "plant": ("degwec_plant", "degwec-plant"),
    "mpc": ("degwec_mpc", "degwec-mpc"),
    "weight_ctrl": ("degwec_weight_ctrl", "degwec-weight-ctrl"),
}
RECORDER = ("recorder", "degwec_bringup", "degwec-recorder")
CLOCK_SOURCE = "plant"  # publishes /clock, never on sim time itself
LAUNCH_ARGUMENTS = {"topic_prefix", "use_sim_time", "record", "bag_path",
                    *(f"{name}_params" for name in EXPECTED_NODES)}


def _tree() -> ast.Module:
    return ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))


def _module_constant(name: str):
    for node in _tree().body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError(f"{LAUNCH_FILE.name} defines no constant {name}")


def _setup_installs_config(pkg: str) -> bool:
    return "'/config', glob('config/*.yaml')" in (SRC / pkg / "setup.py").read_text()


# ------------------------------------------------------------- without launch installed
def test_launch_file_is_installed_by_setup_py():
    assert LAUNCH_FILE.is_file()
    assert "glob('launch/*.launch.py')" in (SRC / "degwec_bringup" / "setup.py").read_text()


def test_launch_file_names_the_nodes():
    nodes = {name: (pkg, exe) for name, pkg, exe in _module_constant("NODES")}
    assert nodes == EXPECTED_NODES
    assert tuple(_module_constant("RECORDER")) == RECORDER
    assert _module_constant("DEFAULT_TOPIC_PREFIX") == "/degwec"
    assert _module_constant("CLOCK_SOURCE") == CLOCK_SOURCE


def test_launch_file_declares_arguments():
    declared = set()
    for node in ast.walk(_tree()):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "DeclareLaunchArgument":
            first = node.args[0]
            if isinstance(first, ast.Constant):
                declared.add(first.value)
            elif isinstance(first, ast.JoinedStr):  # f"{name}_params"
                declared.update(f"{name}_params" for name in EXPECTED_NODES)
    assert LAUNCH_ARGUMENTS <= declared, f"missing: {sorted(LAUNCH_ARGUMENTS - declared)}"


def test_launch_file_uses_share_config_and_sim_time():
    text = LAUNCH_FILE.read_text()
    assert "FindPackageShare(package)" in text and '"config"' in text
    assert '"use_sim_time", default_value="true"' in text
    assert "False if name == CLOCK_SOURCE else use_sim_time" in text
    assert "generate_launch_description" in {
        n.name for n in _tree().body if isinstance(n, ast.FunctionDef)}


@pytest.mark.parametrize("name", sorted(EXPECTED_NODES))
def test_parameter_file_exists_for_node(name):
    """share/<pkg>/config/<node>.yaml: strict for weight_ctrl, the others once written."""
    pkg, _ = EXPECTED_NODES[name]
    path = SRC / pkg / "config" / f"{name}.yaml"
    if not path.exists() and name != "weight_ctrl":
        pytest.skip(f"{path.relative_to(REPO)} is not written yet")
    assert path.is_file(), f"{path.relative_to(REPO)} is missing"
    assert _setup_installs_config(pkg), f"src/{pkg}/setup.py does not install config/*.yaml"
    document = yaml.safe_load(path.read_text())
    assert isinstance(document, dict) and len(document) == 1, \
        f"{path.name}: expected one node key (/** or {name})"
    (key, section), = document.items()
    assert key in ("/**", name, f"/{name}"), f"{path.name}: node key {key!r}"
    parameters = section["ros__parameters"]
    sim_time = name != CLOCK_SOURCE
    assert parameters.get("use_sim_time") is sim_time, \
        f"{path.name}: use_sim_time must be {str(sim_time).lower()}"
    assert parameters.get("topic_prefix", "/degwec") == "/degwec"


# ---------------------------------------------------------------- with launch installed
def _load_description():
    spec = importlib.util.spec_from_file_location("degwec_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _text(value, context) -> str:
    """A str, or a substitution (list) performed in ``context``."""
    if isinstance(value, str):
        return value
    from launch.utilities import normalize_to_list_of_substitutions, perform_substitutions

    return perform_substitutions(context, normalize_to_list_of_substitutions(value))


def test_launch_description_node_actions(tmp_path):
    pytest.importorskip("launch_ros", reason="launch_ros is not installed (full ROS only)")
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument
    from launch_ros.actions import Node

    description = _load_description()
    arguments = {e.name: e for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    assert LAUNCH_ARGUMENTS <= set(arguments)
    nodes = [e for e in description.entities if isinstance(e, Node)]
    assert len(nodes) == len(EXPECTED_NODES) + 1

    # Argument defaults, except the parameter files: those look the packages up in the ament
    # index, which needs a built and sourced workspace; stand-in files take their place.
    context = LaunchContext()
    for argument in arguments.values():
        if argument.name.endswith("_params"):
            stand_in = tmp_path / f"{argument.name}.yaml"
            stand_in.write_text("/**:\n  ros__parameters: {}\n")
            context.launch_configurations[argument.name] = str(stand_in)
        else:
            context.launch_configurations[argument.name] = _text(argument.default_value, context)

    found = {}
    for node in nodes:
        try:  # expands name and parameters as execute() would (internal API: best effort)
            node._perform_substitutions(context)
            name = node.node_name.rsplit("/", 1)[-1]
        except TypeError:  # a launch_ros whose _perform_substitutions takes more arguments
            name = node._Node__node_name
        found[name] = (_text(node.node_package, context), _text(node.node_executable, context))
        if name == RECORDER[0]:
            assert node.condition is not None and not node.condition.evaluate(context)
            continue
        assert node.condition is None
        expanded = (getattr(node, "_Node__expanded_parameter_arguments", None)
                    or getattr(node, "_Node__expanded_parameter_files", None))
        if expanded:  # [the node's parameter file, the overrides given in the launch file]
            paths = [entry[0] if isinstance(entry, tuple) else entry for entry in expanded]
            assert str(paths[0]) == str(tmp_path / f"{name}_params.yaml")
            overrides = yaml.safe_load(Path(paths[1]).read_text())["/**"]["ros__parameters"]
            assert overrides == {"topic_prefix": "/degwec",
                                 "use_sim_time": name != CLOCK_SOURCE}
    assert found == {**EXPECTED_NODES, RECORDER[0]: RECORDER[1:]}
