"""Packaging checks: package.xml / setup.py / setup.cfg of the ament_python packages.

The static tests read the packaging files and scan each package's modules for imports, so a
missing ``exec_depend`` or ``install_requires`` entry, a console script that points nowhere or
a missing ament resource marker shows up here rather than on somebody's full ROS install.

The slow tests build ``ros_ws/`` with the environment's colcon into a temporary folder and
start a built node executable from ``install/<pkg>/lib/<pkg>/``.
"""

from __future__ import annotations

import ast
import configparser
import os
import shutil
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from helpers import StreamLines

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
WORKSPACE = REPO / "ros_ws"
PACKAGES = ("degwec_ros", "degwec_plant", "degwec_mpc", "degwec_weight_ctrl", "degwec_estimator",
            "degwec_bag", "degwec_foxglove", "degwec_system", "degwec_experiments", "degwec_cli",
            "degwec_bringup")
#: packages that hold no Python module (launch files and configuration only)
DATA_ONLY = {"degwec_bringup"}

#: console script -> package that must provide it
CONSOLE_SCRIPTS = {
    "degwec-wave": "degwec_plant",
    "degwec-plant": "degwec_plant",
    "degwec-mpc": "degwec_mpc",
    "degwec-weight-ctrl": "degwec_weight_ctrl",
    "degwec-estimator": "degwec_estimator",
    "degwec-recorder": "degwec_bag",
    "degwec-replay": "degwec_bag",
    "degwec-foxglove": "degwec_foxglove",
    "degwec": "degwec_cli",
}

#: ROS packages a module may import (besides any package with a share/<name>/package.xml
#: in this environment); each needs an exec_depend of the same name.
ROS_PACKAGES = {
    "rclpy", "launch", "launch_ros", "ament_index_python", "rosidl_runtime_py", "rpyutils",
    "builtin_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs", "trajectory_msgs",
    "diagnostic_msgs", "rosgraph_msgs", "rcl_interfaces", "action_msgs", "lifecycle_msgs",
    "std_srvs", "unique_identifier_msgs", "type_description_interfaces", "service_msgs",
}

#: third-party import -> (PyPI distribution for install_requires, rosdep key or None).
#: A rosdep key, where one exists, must be an exec_depend too.
THIRD_PARTY = {
    "numpy": ("numpy", "python3-numpy"),
    "yaml": ("pyyaml", "python3-yaml"),
    "matplotlib": ("matplotlib", "python3-matplotlib"),
    "scipy": ("scipy", "python3-scipy"),
    "casadi": ("casadi", None),
    "mcap": ("mcap", None),
    "mcap_ros2": ("mcap-ros2-support", None),
    "zstandard": ("zstandard", None),
    "lz4": ("lz4", None),
    "foxglove": ("foxglove-sdk", None),
}


# ------------------------------------------------------------------------------ helpers
def _package_xml(pkg: str) -> ET.Element:
    return ET.parse(SRC / pkg / "package.xml").getroot()


def _depends(root: ET.Element, *kinds: str) -> set[str]:
    return {(e.text or "").strip() for kind in kinds for e in root.findall(kind)}


def _setup_kwargs(pkg: str) -> dict[str, ast.expr]:
    """Keyword arguments of the ``setup(...)`` call in src/<pkg>/setup.py, as AST nodes."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text(), filename=f"{pkg}/setup.py")
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            return {kw.arg: kw.value for kw in node.keywords if kw.arg}
    raise AssertionError(f"src/{pkg}/setup.py has no setup(...) call")


def _setup_constants(pkg: str) -> dict[str, object]:
    """Module-level string constants of setup.py (``PACKAGE = 'degwec_plant'``)."""
    tree = ast.parse((SRC / pkg / "setup.py").read_text())
    constants: dict[str, object] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    constants[target.id] = node.value.value
    return constants


def _literal(node: ast.expr, constants: dict[str, object]) -> object:
    """Evaluate a literal that may use setup.py's constants and ``+`` on strings."""
    if isinstance(node, ast.Name) and node.id in constants:
        return constants[node.id]
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _literal(node.left, constants) + _literal(node.right, constants)
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_literal(e, constants) for e in node.elts]
    if isinstance(node, ast.Dict):
        return {_literal(k, constants): _literal(v, constants)
                for k, v in zip(node.keys, node.values, strict=True)}
    return ast.literal_eval(node)


def _console_scripts(pkg: str) -> dict[str, str]:
    kwargs = _setup_kwargs(pkg)
    entry_points = _literal(kwargs["entry_points"], _setup_constants(pkg)) \
        if "entry_points" in kwargs else {}
    scripts = {}
    for spec in entry_points.get("console_scripts", []):
        name, _, target = spec.partition("=")
        scripts[name.strip()] = target.strip()
    return scripts


def _modules(pkg: str) -> list[Path]:
    return sorted(p for p in (SRC / pkg / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def _imported_top_levels(path: Path) -> set[str]:
    """Top-level names of every absolute import in a module, nested imports included."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _is_ros_package(name: str) -> bool:
    return name in ROS_PACKAGES or (Path(sys.prefix) / "share" / name / "package.xml").is_file()


def _requirement_name(spec: str) -> str:
    for sep in "<>=!~;[ ":
        spec = spec.split(sep)[0]
    return spec.strip().lower().replace("_", "-")


# --------------------------------------------------------------------- static checks
@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_is_format3_ament_python(pkg):
    root = _package_xml(pkg)
    assert root.tag == "package" and root.get("format") == "3", \
        f"src/{pkg}/package.xml: expected <package format=\"3\">"
    assert root.findtext("name") == pkg, f"src/{pkg}/package.xml: <name> must be {pkg}"
    assert root.findtext("export/build_type") == "ament_python", \
        f"src/{pkg}/package.xml: expected <export><build_type>ament_python</build_type>"
    for tag in ("version", "description", "maintainer", "license"):
        assert (root.findtext(tag) or "").strip(), f"src/{pkg}/package.xml: <{tag}> is empty"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_py_matches_package_xml(pkg):
    root = _package_xml(pkg)
    constants = _setup_constants(pkg)
    kwargs = _setup_kwargs(pkg)
    assert _literal(kwargs["name"], constants) == pkg
    assert _literal(kwargs["version"], constants) == root.findtext("version"), \
        f"{pkg}: setup.py version differs from package.xml"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_ament_resource_marker_and_data_files(pkg):
    assert (SRC / pkg / "resource" / pkg).is_file(), f"src/{pkg}/resource/{pkg} is missing"
    # data_files call glob(), so they are checked in the text of setup.py
    text = (SRC / pkg / "setup.py").read_text()
    assert "share/ament_index/resource_index/packages" in text, \
        f"src/{pkg}/setup.py does not install the ament resource marker"
    assert "'resource/' + PACKAGE" in text or f"resource/{pkg}" in text
    assert "package.xml" in text, f"src/{pkg}/setup.py does not install package.xml"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_setup_cfg_script_dirs(pkg):
    cfg = configparser.ConfigParser()
    cfg.read(SRC / pkg / "setup.cfg")
    expected = f"$base/lib/{pkg}"
    assert cfg.get("develop", "script_dir", fallback=None) == expected, \
        f"src/{pkg}/setup.cfg: [develop] script_dir must be {expected}"
    assert cfg.get("install", "install_scripts", fallback=None) == expected, \
        f"src/{pkg}/setup.cfg: [install] install_scripts must be {expected}"


@pytest.mark.parametrize("script, pkg", sorted(CONSOLE_SCRIPTS.items()))
def test_console_script_declared_and_resolves(script, pkg):
    scripts = _console_scripts(pkg)
    assert script in scripts, f"src/{pkg}/setup.py declares no console script {script!r}"
    module, _, function = scripts[script].partition(":")
    assert module.split(".")[0] == pkg, f"{script} -> {module}: module outside {pkg}"
    path = SRC / pkg / Path(*module.split(".")).with_suffix(".py")
    assert path.is_file(), f"{script} -> {module}: {path.relative_to(REPO)} does not exist"
    tree = ast.parse(path.read_text())
    functions = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert function in functions, f"{script} -> {module}:{function}: no such function"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_imports_are_declared(pkg):
    """Every import of the package's modules is a declared dependency.

    ROS packages and sibling degwec packages need an exec_depend (or depend) in package.xml;
    third-party Python packages need an install_requires entry in setup.py and, where a rosdep
    key exists, an exec_depend on it.
    """
    root = _package_xml(pkg)
    declared = _depends(root, "exec_depend", "depend")
    requires = {_requirement_name(r) for r in
                _literal(_setup_kwargs(pkg).get("install_requires", ast.List([])), {})}
    stdlib = set(sys.stdlib_module_names)
    problems = []
    for path in _modules(pkg):
        where = path.relative_to(REPO)
        for name in sorted(_imported_top_levels(path)):
            if name in stdlib or name == "__future__" or name == pkg:
                continue
            if name in PACKAGES or _is_ros_package(name):
                if name not in declared:
                    problems.append(f"{where}: imports {name}, no <exec_depend>{name}")
            elif name in THIRD_PARTY:
                dist, key = THIRD_PARTY[name]
                if dist not in requires:
                    problems.append(f"{where}: imports {name}, {dist!r} not in install_requires")
                if key and key not in declared:
                    problems.append(f"{where}: imports {name}, no <exec_depend>{key}")
            else:
                problems.append(f"{where}: imports {name}: unknown package (add it to this "
                                "test's ROS_PACKAGES or THIRD_PARTY with its dependency names)")
    assert not problems, "\n".join(problems)


#: what each package may import of the others: nothing imports from a package above it
LAYERS = {
    "degwec_ros": set(),
    "degwec_plant": {"degwec_ros"},
    "degwec_mpc": {"degwec_ros", "degwec_plant"},
    "degwec_weight_ctrl": {"degwec_ros"},
    "degwec_estimator": {"degwec_ros", "degwec_plant"},
    "degwec_bag": {"degwec_ros"},
    "degwec_foxglove": {"degwec_ros", "degwec_bag"},
    "degwec_system": {"degwec_ros", "degwec_plant", "degwec_mpc", "degwec_weight_ctrl",
                      "degwec_estimator", "degwec_bag", "degwec_foxglove"},
    "degwec_experiments": {"degwec_ros", "degwec_plant", "degwec_mpc", "degwec_weight_ctrl",
                           "degwec_estimator", "degwec_bag", "degwec_foxglove", "degwec_system"},
    "degwec_cli": {"degwec_ros", "degwec_plant", "degwec_mpc", "degwec_weight_ctrl",
                   "degwec_estimator", "degwec_bag", "degwec_foxglove", "degwec_system",
                   "degwec_experiments"},
    "degwec_bringup": {"degwec_system"},
}
#: core modules of degwec_ros (the rest of that package is ROS glue by definition)
ROS_CORE = {"degwec_ros.timegrid", "degwec_ros.cdr", "degwec_ros.cdr_any",
            "degwec_ros.topic_names"}
#: modules outside nodes/ that are ROS glue all the same, each for the reason given
ROS_SIDE = {
    "degwec_bag": (
        "ros_glue.py",           # rclpy message types of the recorded topics
    ),
    "degwec_system": (
        "processes.py",          # degwec run: starts and watches the node processes
        "monitor.py",            # the run's own node that watches the plant
    ),
    "degwec_cli": (
        "",                      # the commands (degwec run, record, replay ...): all of it
    ),
}


def _imported_at_import_time(path: Path) -> set[str]:
    """Full names of the absolute imports that importing a module runs (``from a.b import c``
    gives a.b and a.b.c): its module-level statements, not the bodies of its functions, where
    an optional backend is imported when it is used (``--ros`` of an experiment)."""
    names = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    pending = list(tree.body)
    nodes = []
    while pending:
        node = pending.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            continue
        nodes.append(node)
        pending.extend(ast.iter_child_nodes(node))
    for node in nodes:
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_package_imports_from_a_package_above_it(pkg):
    assert set(LAYERS) == set(PACKAGES)
    problems = []
    for path in _modules(pkg):
        for name in sorted(_imported_top_levels(path)):
            if name in PACKAGES and name != pkg and name not in LAYERS[pkg]:
                problems.append(f"{path.relative_to(REPO)} imports {name}")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("pkg", PACKAGES)
def test_the_core_of_each_package_needs_no_rclpy(pkg):
    """Modules outside ``nodes/`` are the pure core: importing one imports neither rclpy nor
    any module that does (a node, the ROS side of degwec_ros, a listed ROS-side module)."""
    base = SRC / pkg / pkg
    glue = ROS_SIDE.get(pkg, ())

    def is_glue(path: Path) -> bool:
        rel = path.relative_to(base).as_posix()
        return rel.startswith("nodes/") or rel.startswith(glue) or (
            pkg == "degwec_ros" and f"degwec_ros.{path.stem}" not in ROS_CORE
            and path.name != "__init__.py")

    def needs_rclpy(module: str) -> bool:
        parts = module.split(".")
        if parts[0] in {"rclpy", "launch", "launch_ros"} or "nodes" in parts:
            return True
        if parts[0] == "degwec_ros" and len(parts) > 1:
            return ".".join(parts[:2]) not in ROS_CORE
        if parts[0] in ROS_SIDE and len(parts) > 1:
            rel = "/".join(parts[1:])
            return any(rel == g.removesuffix(".py") or rel.startswith(g)
                       for g in ROS_SIDE[parts[0]])
        return False

    core = [p for p in _modules(pkg) if not is_glue(p)]
    if pkg in DATA_ONLY or ROS_SIDE.get(pkg) == ("",):
        assert not core
        return
    assert core, f"{pkg} has no core module"
    problems = [f"{p.relative_to(REPO)} imports {m}"
                for p in core for m in sorted(_imported_at_import_time(p)) if needs_rclpy(m)]
    assert not problems, "\n".join(problems)


def test_workspace_links_every_package():
    for pkg in PACKAGES:
        link = WORKSPACE / "src" / pkg
        assert link.is_symlink(), f"ros_ws/src/{pkg} should be a symlink to ../../src/{pkg}"
        assert not os.path.isabs(os.readlink(link)), f"ros_ws/src/{pkg}: use a relative link"
        assert link.resolve() == (SRC / pkg).resolve()


# ------------------------------------------------------------------ colcon build (slow)
def _colcon() -> Path:
    """The colcon next to this interpreter (the venv's), or skip."""
    pytest.importorskip("colcon_core", reason="colcon not installed (tools/bootstrap.sh --test)")
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.is_file():
        pytest.skip(f"colcon_core is importable but {colcon} does not exist")
    return colcon


def _shebang_interpreter(script: Path) -> Path:
    first = script.read_text().splitlines()[0]
    assert first.startswith("#!"), f"{script} has no shebang"
    return Path(first[2:].strip().split()[0])


@pytest.fixture(scope="module", params=["copy", "symlink"], ids=["install", "symlink-install"])
def colcon_install(request, tmp_path_factory) -> Path:
    """ros_ws built with colcon into a temporary folder; yields the install base."""
    colcon = _colcon()
    out = tmp_path_factory.mktemp(f"colcon_{request.param}")
    command = [str(colcon), "--log-base", str(out / "log"), "build",
               "--build-base", str(out / "build"), "--install-base", str(out / "install"),
               "--event-handlers", "console_direct-"]
    if request.param == "symlink":
        command.append("--symlink-install")
    result = subprocess.run(command, cwd=WORKSPACE, capture_output=True, text=True,
                            timeout=600, check=False)
    assert result.returncode == 0, \
        f"colcon build failed ({result.returncode}):\n{result.stdout}\n{result.stderr}"
    for pkg in PACKAGES:
        assert f"Finished <<< {pkg}" in result.stdout, result.stdout
    yield out / "install"
    shutil.rmtree(out, ignore_errors=True)


def _in_workspace_env(install: Path, *command: str) -> list[str]:
    """``command`` run after sourcing the workspace's setup.sh, as a user would."""
    return ["bash", "-c", '. "$0/setup.sh" && exec "$@"', str(install), *command]


@pytest.mark.slow
@pytest.mark.ros
def test_colcon_build_installs_executables(colcon_install):
    for script, pkg in CONSOLE_SCRIPTS.items():
        exe = colcon_install / pkg / "lib" / pkg / script
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"
        interpreter = _shebang_interpreter(exe)
        # ament_python builds use the Python that runs colcon: here, this environment's
        assert interpreter.parent == _colcon().parent, f"{exe}: shebang {interpreter}"
        assert os.access(interpreter, os.X_OK), f"{exe}: {interpreter} is not executable"
    for pkg in PACKAGES:
        share = colcon_install / pkg / "share"
        assert (share / "ament_index" / "resource_index" / "packages" / pkg).is_file()
        assert (share / pkg / "package.xml").is_file()
    launch = colcon_install / "degwec_bringup" / "share" / "degwec_bringup" / "launch"
    assert (launch / "degwec.launch.py").is_file()
    weight_config = colcon_install / "degwec_weight_ctrl" / "share" / "degwec_weight_ctrl"
    assert (weight_config / "config" / "weight_ctrl.yaml").is_file()


@pytest.mark.slow
@pytest.mark.ros
def test_colcon_workspace_environment_uses_installed_packages(colcon_install):
    """After sourcing install/setup.sh the packages import from the install tree."""
    exe = colcon_install / "degwec_weight_ctrl" / "lib" / "degwec_weight_ctrl" / \
        "degwec-weight-ctrl"
    probe = ("import os, degwec_plant, degwec_weight_ctrl; "
             "print(os.path.realpath(degwec_plant.__file__)); "
             "print(os.environ['AMENT_PREFIX_PATH'])")
    result = subprocess.run(
        _in_workspace_env(colcon_install, str(_shebang_interpreter(exe)), "-c", probe),
        capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    module_file, prefix_path = result.stdout.strip().splitlines()[-2:]
    build_base = colcon_install.parent
    # copied into install/ (plain build) or linked from build/ to src/ (symlink install)
    assert module_file.startswith(str(build_base)) or \
        module_file.startswith(str((SRC / "degwec_plant").resolve())), module_file
    assert str(colcon_install / "degwec_weight_ctrl") in prefix_path.split(os.pathsep)


@pytest.mark.slow
@pytest.mark.ros
def test_colcon_built_node_starts_and_stops_on_sigint(colcon_install, ros_context, executor):
    """The built weight_ctrl executable comes up, answers, and exits 0 on Ctrl-C."""
    import rclpy
    from helpers import spin_until
    from rclpy.parameter_client import AsyncParameterClient

    exe = colcon_install / "degwec_weight_ctrl" / "lib" / "degwec_weight_ctrl" / \
        "degwec-weight-ctrl"
    prefix = f"/packaging_test_{os.getpid()}"
    node_name = f"packaging_weight_ctrl_{os.getpid()}"
    proc = subprocess.Popen(
        _in_workspace_env(colcon_install, str(exe), "--ros-args", "-r", f"__node:={node_name}",
                          "-p", f"topic_prefix:={prefix}"),
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        text=True, env={**os.environ, "RCUTILS_LOGGING_BUFFERED_STREAM": "0"})
    probe = rclpy.create_node("packaging_probe", context=ros_context)
    executor.add_node(probe)
    try:
        ready, output = StreamLines(proc).until(f"listening on {prefix}/", timeout_s=120.0)
        assert ready, f"no readiness line from {exe.name} (exit {proc.poll()}):\n{output}"
        # The log line comes from the constructor; a parameter service answer shows that the
        # node spins, so the SIGINT below reaches rclpy.spin() and not the start-up.
        client = AsyncParameterClient(probe, node_name)
        assert client.wait_for_services(timeout_sec=60.0), "no parameter services"
        future = client.get_parameters(["topic_prefix"])
        assert spin_until(executor, future.done, timeout_s=60.0), "no parameter answer"
        assert future.result().values[0].string_value == prefix

        proc.send_signal(signal.SIGINT)
        returncode = proc.wait(timeout=60)
        rest = proc.stderr.read()
        assert returncode == 0, f"exit status {returncode} after SIGINT:\n{output}{rest}"
        assert "Traceback" not in output + rest, output + rest
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stderr.close()


@pytest.mark.slow
@pytest.mark.parametrize("colcon_install", ["copy"], indirect=True, ids=["install"])
def test_colcon_test_runs_every_packages_pure_core_tests(colcon_install):
    """``colcon test`` in ros_ws/ runs pytest on each package's test/ folder, and they pass."""
    colcon = _colcon()
    base = colcon_install.parent
    result = subprocess.run(
        [str(colcon), "--log-base", str(base / "log"), "test", "--build-base",
         str(base / "build"), "--install-base", str(colcon_install),
         "--event-handlers", "console_direct-"],
        cwd=WORKSPACE, capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, f"colcon test failed:\n{result.stdout}\n{result.stderr}"
    for pkg in PACKAGES:
        if pkg in DATA_ONLY:  # launch files and configuration: no Python to test
            continue
        report = ET.parse(base / "build" / pkg / "pytest.xml").getroot()
        suite = report if report.tag == "testsuite" else report.find("testsuite")
        n_tests = int(suite.get("tests"))
        on_disk = len(list((SRC / pkg / "test").glob("test_*.py")))
        assert on_disk > 0, f"{pkg} has no test/ folder of its own"
        assert n_tests > 0, f"colcon test ran no test of {pkg}"
        assert int(suite.get("failures")) == 0 and int(suite.get("errors")) == 0, pkg
        assert int(suite.get("skipped")) == 0, f"{pkg}: skipped tests in a source checkout"
