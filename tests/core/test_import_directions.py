"""DESIGN's import directions, read from the source: sslrl_core, calibration and uarm import nothing of the
project's (lazily inside a function included), sim_twin not sslrl_core, ros_nodes not the sslrl app."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PROJECT = {"sslrl_core", "calibration", "uarm", "sim_twin", "ros_nodes", "sslrl"}
FORBIDDEN = {
    "sslrl_core": PROJECT - {"sslrl_core"},
    "calibration": PROJECT - {"calibration"},
    "uarm": PROJECT - {"uarm"},
    "sim_twin": {"sslrl_core", "ros_nodes", "sslrl"},
}


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_a_package_imports_only_what_design_allows(package: str) -> None:
    wrong = {str(path.relative_to(ROOT)): sorted(_imports(path) & FORBIDDEN[package])
             for path in sorted((ROOT / package).rglob("*.py"))}
    assert {path: names for path, names in wrong.items() if names} == {}


# The learner node records its run with the app's rosbag2 writer (sslrl.recording), which has no lower home yet.
ROS_NODES_USING_THE_APP = {"ros_nodes/learner_node.py": ["sslrl"]}


def test_ros_nodes_import_the_sslrl_app_only_where_listed() -> None:
    upward = {str(path.relative_to(ROOT)): sorted(_imports(path) & {"sslrl"})
              for path in sorted((ROOT / "ros_nodes").rglob("*.py"))}
    assert {path: names for path, names in upward.items() if names} == ROS_NODES_USING_THE_APP
