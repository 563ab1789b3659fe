"""Workspace-wide test configuration: DDS discovery on this host and the automatic ``ros``
marker, for the system tests in ``tests/`` and the package tests in ``src/<pkg>/test``.

A test is marked ``ros`` (so that ``-m "not ros"`` never starts ROS) when it uses a ROS
fixture (:data:`ROS_FIXTURES`) or its module imports a node module (``degwec_*.nodes``), or
when the code it runs (its function, the fixtures of its
module it uses, the functions of its module these call, transitively) refers to rclpy's nodes,
contexts or executors or to a node module, or names a command line that
starts nodes: a node's ``--ros-args``, ``--ros`` of a study, ``ros=True`` of a sweep case, or
one of the verbs :data:`ROS_VERBS` of the ``degwec`` command. The rule errs on the side of the
mark: a test that only parses such a command line is marked too.
"""

from __future__ import annotations

import os
import re
import types

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

#: The fixtures of ``tests/conftest.py`` that start rclpy.
ROS_FIXTURES = frozenset({"ros_context", "executor", "spin"})
#: The verbs of ``degwec`` that start the node processes.
ROS_VERBS = frozenset({"run", "record", "replay"})
#: Command-line words that start nodes: a node's ROS arguments, the studies' ``--ros``.
ROS_WORDS = frozenset({"--ros-args", "--ros"})
#: Modules whose objects start or are ROS nodes, contexts or executors.
ROS_MODULES = re.compile(r"rclpy|rclpy\.(node|context|executors)|degwec_\w+\.nodes(\..*)?")
#: The node modules of the packages.
NODE_MODULES = re.compile(r"degwec_\w+\.nodes(\..*)?")
#: What runs the ``degwec`` command (tests/helpers.py, or its main function).
DEGWEC_RUNNERS = frozenset({"run_degwec", "degwec_process", "degwec_script_process", "main"})


def _is_ros_object(value: object) -> bool:
    name = value.__name__ if isinstance(value, types.ModuleType) \
        else getattr(value, "__module__", None)
    return isinstance(name, str) and ROS_MODULES.fullmatch(name) is not None


def _codes(code: types.CodeType):
    """``code`` and the code objects nested in it (lambdas, inner functions)."""
    yield code
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _codes(const)


def _starts_ros(item: pytest.Function) -> bool:
    if ROS_FIXTURES & set(item.fixturenames):
        return True
    module = item.module
    namespace = vars(module)
    if any(NODE_MODULES.fullmatch(getattr(v, "__name__", "")) for v in namespace.values()
           if isinstance(v, types.ModuleType)) or any(
            NODE_MODULES.fullmatch(getattr(v, "__module__", None) or "")
            for v in namespace.values() if isinstance(v, type)):
        return True
    start = [item.function]
    for defs in item._fixtureinfo.name2fixturedefs.values():
        start += [d.func for d in defs if getattr(d.func, "__module__", None) == module.__name__]
    seen: set[types.CodeType] = set()
    todo = [getattr(f, "__code__", None) for f in start]
    words: set[str] = set()
    runners = False
    while todo:
        code = todo.pop()
        if code is None or code in seen:
            continue
        for c in _codes(code):
            seen.add(c)
            for const in c.co_consts:
                if isinstance(const, str):
                    words.add(const)
                elif isinstance(const, tuple) and "ros" in const:  # a call's ros=... keyword
                    return True
            for name in c.co_names:
                value = namespace.get(name)
                if value is None:
                    continue
                if _is_ros_object(value):
                    return True
                runners |= name in DEGWEC_RUNNERS
                if isinstance(value, types.FunctionType) and value.__module__ == module.__name__:
                    todo.append(value.__code__)
    return bool(words & ROS_WORDS) or (runners and bool(words & ROS_VERBS))


def pytest_collection_modifyitems(config, items):
    """Mark every test that starts ROS ``ros`` (see the module's docstring)."""
    for item in items:
        if isinstance(item, pytest.Function) and not item.get_closest_marker("ros") \
                and _starts_ros(item):
            item.add_marker(pytest.mark.ros)


def pytest_sessionfinish(session, exitstatus):
    """Remove the Fast DDS shared-memory files that the test processes killed on purpose
    left behind (only those nobody holds: :func:`degwec_system.shm.clean_dead_segments`)."""
    try:
        from degwec_system.shm import clean_dead_segments
    except ImportError:  # the project is not installed in this interpreter
        return
    clean_dead_segments()
