"""agg_core.numeric_platform: the SIMD cap that makes `agg sim` reproduce across machines."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from agg_core.numeric_platform import PORTABLE_SIMD_ENV, numeric_platform, numpy_simd_at_most_avx2, pin_portable_simd


def test_the_cap_takes_effect_when_set_before_numpy():
    script = ("import sys; from agg_core.numeric_platform import pin_portable_simd, numpy_simd_at_most_avx2; "
              "pinned = pin_portable_simd(); import numpy; print(pinned, numpy_simd_at_most_avx2())")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NPY_")}
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["True", "True"]


def test_numpy_already_imported_or_a_user_setting_is_left_alone():
    import numpy  # noqa: F401  (its loops are chosen from here on, so nothing is changed)

    env: dict[str, str] = {}
    assert pin_portable_simd(env) is False and env == {}
    assert pin_portable_simd({"NPY_ENABLE_CPU_FEATURES": "X86_V3"}) is False
    assert pin_portable_simd(dict(PORTABLE_SIMD_ENV)) is True


def test_the_platform_record_names_what_computed_a_dataset():
    record = numeric_platform()
    assert set(record) >= {"machine", "cpu", "numpy", "numpy_simd", "numpy_simd_at_most_avx2", "mujoco", "open3d"}
    assert isinstance(record["numpy_simd"], list) and record["cpu"]


def test_an_evaluation_is_warned_of_a_dataset_that_may_be_another_copy(tmp_path):
    from agg_core.jsonio import dump_json
    from agg_core.numeric_platform import dataset_origin_note

    capped = {**numeric_platform(), "numpy_simd": ["X86_V3"], "numpy_simd_at_most_avx2": True}
    (tmp_path / "new").mkdir()
    dump_json(tmp_path / "new" / "dataset.json", {"kind": "images", "platform": capped})
    assert dataset_origin_note(tmp_path / "new") is None
    assert dataset_origin_note(tmp_path / "not_a_dataset") is None
    for name, manifest in (("old", {"kind": "piles"}),
                           ("avx512", {"kind": "piles", "platform": {**capped, "numpy_simd_at_most_avx2": False}})):
        (tmp_path / "piles" / name).mkdir(parents=True)
        dump_json(tmp_path / "piles" / name / "dataset.json", manifest)
    note = dataset_origin_note(tmp_path / "piles")   # a folder of datasets, as data/piles_test
    assert "old: made before dataset.json recorded" in note and "avx512: made with numpy's AVX-512 loops" in note


def test_the_suite_itself_runs_with_numpy_capped():
    """conftest pins the cap before numpy is imported, so seeded figures hold on AVX-512
    machines as on AVX2 ones (unless the user set numpy's CPU features themselves)."""
    if "NPY_ENABLE_CPU_FEATURES" in os.environ or (
            os.environ.get("NPY_DISABLE_CPU_FEATURES", PORTABLE_SIMD_ENV["NPY_DISABLE_CPU_FEATURES"])
            != PORTABLE_SIMD_ENV["NPY_DISABLE_CPU_FEATURES"]):
        pytest.skip("numpy's CPU features were set by the user, left as set")
    assert numpy_simd_at_most_avx2()


def test_the_commands_that_make_the_world_or_its_truth_run_capped():
    from agg_tools.cli.main import needs_portable_simd

    for words in (["sim", "images", "--out", "x"], ["eval", "recon", "--truth", "bags/sim_uav_orbit"],
                  ["eval", "stockpile", "--orbits", "data/uav_orbits"], ["eval", "completion"], ["eval", "particles"]):
        assert needs_portable_simd(words), words
    for words in (["eval", "seg2d"], ["eval", "seg3d"], ["launch", "graphs/demo.yaml"], ["play", "bag"], [], ["eval"]):
        assert not needs_portable_simd(words), words


@pytest.mark.parametrize("module", ["agg_capture.ros.sim_rig_node"])
def test_the_sim_rig_node_pins_the_cap_before_numpy(module):
    """The generator node sets the cap in its own process, whatever the environment it is
    started from."""
    tools = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tools")
    script = (f"import os, sys; sys.path.insert(0, {tools!r}); import {module}; "
              "print(os.environ.get('NPY_DISABLE_CPU_FEATURES'))")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NPY_")}
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == PORTABLE_SIMD_ENV["NPY_DISABLE_CPU_FEATURES"]
