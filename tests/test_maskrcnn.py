"""The stockpile Mask R-CNN: build, size, tiny training with resume, tiled inference, CLI.
(Real training is `agg train seg2d`, not a test.)"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import torch
from agg_segment2d.models.maskrcnn import MaskRCNNConfig, build_model, load_model, save_model
from agg_segment2d.models.segmenter import MaskRCNNSegmenter, tile_origins
from agg_segment2d.models.training import TrainConfig, train
from test_seg2d_baseline import _discs

TINY = MaskRCNNConfig(min_size=160, max_size=160)
ONE_EPOCH = TrainConfig(architecture="maskrcnn", epochs=1, crop_px=160)
TWO_EPOCHS = TrainConfig(architecture="maskrcnn", epochs=2, crop_px=160)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    from test_seg2d_baseline import write_disc_dataset

    return write_disc_dataset(tmp_path_factory.mktemp("images"), ball=True)


def test_weights_fit_in_one_file_under_50_mb_and_load_back(tmp_path):
    model = build_model(seed=3)
    path = tmp_path / "model.pt"
    save_model(path, model, MaskRCNNConfig(), {"note": "untrained"})
    assert path.stat().st_size < 50e6
    loaded, config, metadata = load_model(path)
    assert config == MaskRCNNConfig() and metadata == {"note": "untrained"}
    key = "roi_heads.box_predictor.cls_score.weight"
    assert torch.allclose(loaded.state_dict()[key], model.state_dict()[key].half().float())


def test_training_is_seeded_and_resumes(tiny_dataset, tmp_path):
    out = tmp_path / "tiny.pt"
    first = train(tiny_dataset, out, ONE_EPOCH, TINY, progress=False, log=lambda _: None)
    assert (tmp_path / "tiny.pt.ckpt").is_file() and len(first["history"]) == 1
    again = train(tiny_dataset, tmp_path / "again.pt", ONE_EPOCH, TINY, progress=False,
                  log=lambda _: None)
    assert again["history"][0]["loss"] == pytest.approx(first["history"][0]["loss"], rel=1e-5)   # same seed, same run
    lines = []
    resumed = train(tiny_dataset, out, TWO_EPOCHS, TINY, progress=False, log=lines.append)
    assert any("resuming" in line and "after epoch 1" in line for line in lines)
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]


def test_tiles_cover_the_image_and_the_segmenter_merges_them(tiny_dataset, tmp_path):
    assert tile_origins(100, 768, 128) == [0]
    assert tile_origins(1000, 400, 100) == [0, 300, 600]
    assert tile_origins(1100, 400, 100)[-1] == 700
    out = tmp_path / "tiny.pt"
    train(tiny_dataset, out, ONE_EPOCH, TINY, progress=False, log=lambda _: None)
    segmenter = MaskRCNNSegmenter(out, score_threshold=0.0, tile_px=160, overlap_px=40)
    image, _ = _discs(size=(300, 420))
    instances = segmenter.segment(image)
    assert instances.labels.shape == (300, 420) and instances.labels.max() == instances.count
    # no pixel is claimed twice: duplicates from overlapping tiles were merged away
    assert set(np.unique(instances.labels)) <= set(range(instances.count + 1))


def test_train_and_eval_commands(tiny_dataset, tmp_path):
    weights = tmp_path / "cli.pt"
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "train", "seg2d", "--architecture", "maskrcnn",
                           "--dataset", str(tiny_dataset),
                           "--out", str(weights), "--epochs", "1", "--crop", "160", "--min-size", "160", "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "wrote" in done.stdout and weights.is_file()
    done = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tiny_dataset),
                           "--model", "maskrcnn", "--weights", str(weights), "--quiet"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    assert "maskrcnn on 2 images" in done.stdout
    missing = subprocess.run([sys.executable, "-m", "agg_tools.cli.main", "eval", "seg2d", "--dataset", str(tiny_dataset),
                              "--model", "maskrcnn", "--weights", str(tmp_path / "none.pt")], capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode == 2 and "not found" in missing.stderr and "agg train seg2d" in missing.stderr
