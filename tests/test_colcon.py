"""The packages build with colcon (from PyPI's colcon-common-extensions), as in a ROS 2
Jazzy workspace on a rig: agg_msgs through ament_cmake/rosidl, the rest as ament_python."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGES = {
    "agg_msgs", "agg_core", "agg_ros", "agg_tools", "agg_capture",
    "agg_segment2d", "agg_recon3d", "agg_seg3d", "agg_complete", "agg_eval",
}


@pytest.mark.slow
def test_colcon_build_of_the_workspace(tmp_path):
    venv = Path(sys.prefix)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(venv), CMAKE_PREFIX_PATH=str(venv),
               PATH=f"{venv / 'bin'}{os.pathsep}{os.environ['PATH']}")
    listing = subprocess.run([str(venv / "bin" / "colcon"), "list", "--names-only", "--base-paths", str(REPO / "src")],
                             env=env, capture_output=True, text=True, check=True)
    assert set(listing.stdout.split()) == PACKAGES
    result = subprocess.run(
        [str(venv / "bin" / "colcon"), "--log-base", str(tmp_path / "log"), "build", "--base-paths", str(REPO / "src"),
         "--build-base", str(tmp_path / "build"), "--install-base", str(tmp_path / "install"),
         "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
        env=env, capture_output=True, text=True, cwd=tmp_path, timeout=900)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert f"Summary: {len(PACKAGES)} packages finished" in result.stdout
    install = tmp_path / "install"
    site = f"lib/python{sys.version_info.major}.{sys.version_info.minor}/site-packages"
    assert (install / "agg_capture" / "lib" / "agg_capture" / "bag_player").is_file()
    assert (install / "agg_tools" / "bin" / "agg").is_file()
    assert (install / "agg_ros" / site / "agg_ros" / "data" / "fastdds_large_data.xml").is_file()
    assert (install / "agg_msgs" / "share" / "agg_msgs" / "msg" / "GradationReport.msg").is_file()
    # every graph as a ROS 2 launch file where `ros2 launch agg_tools <graph>.launch.yaml` finds it
    installed = {p.name for p in (install / "agg_tools" / "share" / "agg_tools" / "launch").glob("*.launch.yaml")}
    assert installed == {f"{g.stem}.launch.yaml" for g in (REPO / "graphs").glob("*.yaml")}
    assert (install / "agg_seg3d" / "lib" / "agg_seg3d" / "cloud_merge").is_file()
    # the interfaces built by colcon import and serialise from the install prefix
    check = subprocess.run(
        [sys.executable, "-c",
         "import agg_msgs.msg as m, rclpy.serialization as s; r = m.GradationReport(bin_edges=[0.1, 0.2]); "
         "assert s.deserialize_message(s.serialize_message(r), m.GradationReport).bin_edges.tolist() == [0.1, 0.2]; "
         "print(m.__file__)"],
        env=dict(env, PYTHONPATH=str(install / "agg_msgs" / site),
                 LD_LIBRARY_PATH=f"{install / 'agg_msgs' / 'lib'}{os.pathsep}{os.environ.get('LD_LIBRARY_PATH', '')}"),
        capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert str(install) in check.stdout
