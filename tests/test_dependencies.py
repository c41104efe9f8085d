"""Declared dependencies are the imported ones, so `rosdep install --from-paths src` on a rig
with ROS 2 from apt installs what the nodes need: every package's package.xml names a rosdep
key for each third-party module and ROS package it imports (rosdep/python.yaml maps modules
to keys), its setup.py requires the matching pip distributions, requirements.txt pins them,
and the pip keys that ros/rosdistro lacks resolve, with rosdep itself, from rosdep/agg.yaml."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
KEYS = yaml.safe_load((REPO / "rosdep" / "python.yaml").read_text())
PROJECT = ("agg_core", "agg_ros", "agg_tools", "agg_capture", "agg_segment2d", "agg_recon3d", "agg_seg3d",
           "agg_complete", "agg_eval", "agg_msgs")
PYTHON_PACKAGES = PROJECT[:-1]


def _is_ros(name: str) -> bool:
    return name in ("rclpy", "builtin_interfaces", "rcl_interfaces") or name.endswith(("_msgs", "_srvs"))


def _imports(package: str) -> set[str]:
    names = set()
    for path in (SRC / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {package}


def _declared(package: str) -> list[str]:
    return re.findall(r"<exec_depend>([\w-]+)</exec_depend>", (SRC / package / "package.xml").read_text())


def _install_requires(package: str) -> list[str]:
    tree = ast.parse((SRC / package / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "install_requires":
            return [element.value for element in node.value.elts]
    raise AssertionError(f"{package}/setup.py has no install_requires")


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_package_xml_and_setup_py_declare_what_the_package_imports(package):
    imported = _imports(package)
    third_party = sorted(n for n in imported if not _is_ros(n) and n not in PROJECT)
    unmapped = [n for n in third_party if n not in KEYS]
    assert unmapped == [], f"add these modules to rosdep/python.yaml: {unmapped}"
    expected_keys = {KEYS[n]["key"] for n in third_party} | \
        {e["key"] for e in KEYS.values() if package in e.get("also_for", ())}
    declared = set(_declared(package))
    ros_needed = {n for n in imported if _is_ros(n) and n not in PROJECT} | {n for n in imported if n in PROJECT}
    assert sorted(ros_needed - declared) == [], "ROS or project packages imported but not in package.xml"
    assert sorted(expected_keys - declared) == [], "rosdep keys missing from package.xml"
    python_keys = {d for d in declared if d.startswith("python3-")}
    assert sorted(python_keys - expected_keys) == [], "package.xml declares Python keys the package does not import"
    expected_pip = {"setuptools"} | {KEYS[n]["pip"] for n in third_party} | \
        {e["pip"] for e in KEYS.values() if package in e.get("also_for", ())}
    assert set(_install_requires(package)) == expected_pip


def test_every_pip_distribution_is_pinned_and_agg_yaml_defines_our_keys():
    pinned = {line.split("==")[0].strip().lower() for line in (REPO / "requirements.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")}
    pinned = {re.sub(r"\[.*\]", "", name) for name in pinned}
    assert sorted(e["pip"] for e in KEYS.values() if e["pip"].lower() not in pinned) == []
    ours = {e["key"]: e["pip"] for e in KEYS.values() if e["source"] == "ours"}
    source = yaml.safe_load((REPO / "rosdep" / "agg.yaml").read_text())
    assert set(source) == set(ours)
    for key, pip in ours.items():
        assert all(entry == {"pip": {"packages": [pip]}} for entry in source[key].values()), key
    assert all(e["source"] in ("ours", "rosdistro") for e in KEYS.values())


@pytest.mark.slow
def test_rosdep_resolves_our_pip_keys_from_rosdep_agg_yaml(tmp_path):
    """rosdep itself (no network: a sources list with only our file) resolves each of our keys
    to its pip package on Ubuntu Noble, the platform of Jazzy from apt."""
    rosdep = Path(sys.executable).with_name("rosdep")
    sources = tmp_path / "sources.list.d"
    sources.mkdir()
    (sources / "50-agg.list").write_text(f"yaml file://{REPO / 'rosdep' / 'agg.yaml'}\n")
    index = tmp_path / "index-v4.yaml"         # an empty distribution index: nothing fetched
    index.write_text("%YAML 1.1\n---\ndistributions: {}\ntype: index\nversion: 4\n")
    env = dict(os.environ, ROSDEP_SOURCE_PATH=str(sources), ROS_HOME=str(tmp_path / "ros_home"), ROS_DISTRO="jazzy",
               ROS_PYTHON_VERSION="3", ROSDISTRO_INDEX_URL=f"file://{index}")
    update = subprocess.run([str(rosdep), "update", "--include-eol-distros"], env=env, capture_output=True, text=True,
                            timeout=120)
    assert "agg.yaml" in update.stdout + update.stderr, update.stdout + update.stderr
    for entry in (e for e in KEYS.values() if e["source"] == "ours"):
        done = subprocess.run([str(rosdep), "resolve", entry["key"], "--os=ubuntu:noble", "--rosdistro=jazzy"],
                              env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stdout + done.stderr
        assert done.stdout.split() == ["#pip", entry["pip"]], done.stdout
    # the keys rosdep reads from our package.xml files: ours, rosdistro's, or ROS packages
    keys = subprocess.run([str(rosdep), "keys", "--from-paths", str(SRC), "--ignore-src"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert keys.returncode == 0, keys.stderr
    listed = set(keys.stdout.split())
    known = {e["key"] for e in KEYS.values()} | {"python3-pytest"}
    ros_packages = {k for k in listed if _is_ros(k) or k in ("rosidl_default_generators", "rosidl_default_runtime",
                                                               "ament_cmake", "ament_cmake_python")}
    assert sorted(listed - known - ros_packages) == []
    assert {e["key"] for e in KEYS.values()} <= listed
