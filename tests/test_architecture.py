"""Thin nodes, pure core: the rules the layout depends on, checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
ROS_MODULES = ("rclpy", "rosidl_runtime_py")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _is_ros(name: str) -> bool:
    return name in ROS_MODULES or name.endswith("_msgs") or name.endswith("_srvs") or name == "builtin_interfaces"


def _python_files(*parts: str):
    yield from (p for p in SRC.glob("/".join(parts)) if p.is_file())


def test_core_and_models_never_import_ros():
    offenders = []
    for path in list(_python_files("*", "*", "core", "**", "*.py")) + list(_python_files("*", "*", "models", "**", "*.py")):
        bad = sorted(n for n in _imports(path) if _is_ros(n))
        if bad:
            offenders.append(f"{path.relative_to(REPO)}: {', '.join(bad)}")
    assert offenders == []


PROJECT_PACKAGES = ("agg_core", "agg_ros", "agg_tools", "agg_capture", "agg_segment2d", "agg_recon3d", "agg_seg3d",
                    "agg_complete", "agg_eval")
PERCEPTION_PACKAGES = ("agg_segment2d", "agg_recon3d", "agg_seg3d", "agg_complete")


def test_agg_core_is_only_core():
    """agg_core is the pure shared core: no ROS, and none of the layers built on it (the ROS
    layer agg_ros, the tools agg_tools)."""
    offenders = []
    for path in _python_files("agg_core", "agg_core", "**", "*.py"):
        bad = sorted(n for n in _imports(path) if _is_ros(n) or n in PROJECT_PACKAGES[1:])
        if bad:
            offenders.append(f"{path.relative_to(REPO)}: {', '.join(bad)}")
    assert offenders == []


def test_agg_ros_builds_on_the_core_alone_and_the_nodes_need_no_tools():
    """agg_ros (conversions, QoS, diagnostics, parameters, node runner) imports no project
    package but agg_core; the perception packages never import agg_tools (the CLI, bag I/O,
    launcher, test harness), so a rig runs their nodes without them."""
    offenders = []
    for path in _python_files("agg_ros", "agg_ros", "**", "*.py"):
        bad = sorted(n for n in _imports(path) if n in PROJECT_PACKAGES and n not in ("agg_core", "agg_ros"))
        if bad:
            offenders.append(f"{path.relative_to(REPO)}: {', '.join(bad)}")
    for package in PERCEPTION_PACKAGES:
        for path in _python_files(package, package, "**", "*.py"):
            if "agg_tools" in _imports(path):
                offenders.append(f"{path.relative_to(REPO)}: agg_tools")
        if "<exec_depend>agg_tools</exec_depend>" in (SRC / package / "package.xml").read_text():
            offenders.append(f"src/{package}/package.xml declares agg_tools")
    assert offenders == []


def test_packages_import_each_other_only_as_declared_and_without_cycles():
    """A package imports another only when its package.xml declares the dependency (agg_core
    and agg_ros included; agg_recon3d's three-view rig uses agg_segment2d's colour
    segmentation), and the dependencies form no cycle."""
    import re

    packages = PROJECT_PACKAGES
    declared = {p: set(re.findall(r"<exec_depend>(\w+)</exec_depend>", (SRC / p / "package.xml").read_text())) for p in packages}
    offenders = []
    for package in packages:
        for path in _python_files(package, package, "**", "*.py"):
            others = sorted(n for n in _imports(path) if n in packages and n != package and n not in declared[package])
            if others:
                offenders.append(f"{path.relative_to(REPO)}: {', '.join(others)} (not in package.xml)")
    assert offenders == []
    graph = {p: declared[p] & set(packages) for p in packages}

    def reaches(start, target, seen=()):
        return any(n == target or (n not in seen and reaches(n, target, (*seen, n))) for n in graph[start])

    assert [p for p in packages if reaches(p, p)] == []


def test_every_package_has_the_ament_python_skeleton():
    for package in PROJECT_PACKAGES:
        root = SRC / package
        assert (root / "package.xml").is_file() and "<build_type>ament_python</build_type>" in (root / "package.xml").read_text()
        assert (root / "resource" / package).is_file()
        assert (root / "setup.py").is_file()
        assert (root / package / "__init__.py").is_file()


def test_nothing_but_the_simulator_imports_it_and_no_perception_package_declares_it():
    """Ground truth is data (agg_core.truth): evaluations, demo reports and the perception
    packages read what `agg sim` stored and never run the simulator, so a rig installs
    agg_segment2d, agg_recon3d, agg_seg3d and agg_complete without MuJoCo."""
    import re

    offenders = []
    for package in ("agg_core", "agg_ros", "agg_tools", *PERCEPTION_PACKAGES, "agg_eval"):
        for path in _python_files(package, package, "**", "*.py"):
            if "agg_capture" in _imports(path):
                offenders.append(str(path.relative_to(REPO)))
        if re.search(r"<\w*depend>agg_capture</", (SRC / package / "package.xml").read_text()):
            offenders.append(f"src/{package}/package.xml")
    for path in (REPO / "tools").glob("demo_*.py"):
        if "agg_capture" in _imports(path):
            offenders.append(str(path.relative_to(REPO)))
    assert offenders == []


def test_evaluation_code_lives_in_agg_eval():
    """Every `agg eval` verb is agg_eval's, and the perception packages import nothing of it."""
    offenders = []
    for package in ("agg_core", "agg_ros", "agg_tools", "agg_capture", *PERCEPTION_PACKAGES):
        if '"agg.eval"' in (SRC / package / "setup.py").read_text():
            offenders.append(f"src/{package}/setup.py declares agg.eval verbs")
        for path in _python_files(package, package, "**", "*.py"):
            if "agg_eval" in _imports(path):
                offenders.append(str(path.relative_to(REPO)))
    assert offenders == []
    assert '"agg.eval"' in (SRC / "agg_eval" / "setup.py").read_text()
