"""`agg eval three-view` on tiny conveyor datasets (a calibration set and a test set)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest


def _agg(*args, cwd):
    return subprocess.run([sys.executable, "-m", "agg_tools.cli.main", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    root = tmp_path_factory.mktemp("conveyor")
    for name, seed in (("cal", 1), ("test", 100)):
        done = _agg("sim", "conveyor", "--out", root / name, "--rocks", 1, "--seed", seed, "--width", 480,
                    "--height", 360, "--quiet", cwd=root)
        assert done.returncode == 0, done.stderr
    return root


def test_eval_prints_the_table_mapes_and_iou(datasets):
    done = _agg("eval", "three-view", "--dataset", datasets / "test", "--fit-c1-on", datasets / "cal",
                "--json", datasets / "result.json", "--quiet", cwd=datasets)
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert re.search(r"c1 fitted on .* \(3 runs\): 0\.\d+", out)
    assert re.search(r"^RR3_0000 +\d+\.\d", out, re.M)                   # the per-rock row
    for label in ("seed c1 (c1 = 0.9540)", "fitted c1", "hand measurement", "segmentation IoU rock/"):
        assert label in out, out
    result = json.loads((datasets / "result.json").read_text())
    summary = result["primary"]
    assert summary["runs"] == 3 and summary["diagnosed_runs"] == 0
    assert 0 <= summary["mape_averaged_pct"] < 25 and summary["hand_mape_pct"] > summary["mape_single_pct"]
    assert all(stats["mean"] > 0.95 for stats in summary["iou"].values())


def test_eval_refuses_the_test_set_as_calibration_and_missing_datasets(datasets):
    same = _agg("eval", "three-view", "--dataset", datasets / "test", "--fit-c1-on", datasets / "test", cwd=datasets)
    assert same.returncode == 2 and "other than the test" in same.stderr
    missing = _agg("eval", "three-view", "--dataset", datasets / "nothing", cwd=datasets)
    assert missing.returncode == 2 and "not a conveyor dataset" in missing.stderr
