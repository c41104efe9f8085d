"""The completion SnowflakeNet: layer shapes for the seed's and the CPU sizes, the Chamfer
loss, the normalisation, a tiny training run on a generated shape-pair dataset (loss falls,
resumes from its checkpoint, deterministic by seed), weights round trip, bad weight files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from agg_complete.models.snowflake import (
    CPU_CONFIG,
    SnowflakeConfig,
    SnowflakeNet,
    chamfer_l1,
    denormalise,
    load_snowflake,
    normalise_partial,
    save_snowflake,
)
from agg_complete.models.training import TrainConfig, load_split, pair_files, support_gap, train
from agg_core.directions import fibonacci_directions
from agg_core.errors import AggError

TINY = SnowflakeConfig(input_points=256, encoder_points=(64, 16), neighbours=8, shape_code=32, seeds=16,
                       coarse_points=32, up_factors=(1, 2), transformer_dim=8, attention_multiplier=2, width=16)


@pytest.fixture(scope="module")
def pairs(tmp_path_factory):
    from agg_capture.core.datasets import write_pairs

    out = tmp_path_factory.mktemp("pairs")
    write_pairs(out, 2, 3, orientations=4)
    return out


def test_stage_sizes_follow_the_split_factors():
    torch.manual_seed(0)
    stages = SnowflakeNet(TINY)(torch.randn(2, 256, 3))
    assert [s.shape for s in stages] == [(2, 16, 3), (2, 32, 3), (2, 64, 3)]
    assert TINY.output_points == 64
    assert SnowflakeConfig().output_points == 16384 and CPU_CONFIG.output_points == 2048


def test_chamfer_is_zero_for_equal_clouds_and_grows_with_an_offset():
    cloud = torch.rand(1, 100, 3)
    assert float(chamfer_l1(cloud, cloud)) == pytest.approx(0.0, abs=1e-3)     # cdist by matrix products
    shifted = cloud + torch.tensor([0.1, 0.0, 0.0])
    assert 0.0 < float(chamfer_l1(cloud, shifted)) <= 0.1 + 1e-6


def test_support_gap_measures_the_hull_extents(pairs, tmp_path):
    """Zero for the same hull (an interior point added changes nothing), the scale gap for
    a scaled cloud, and blind to what Chamfer sees: a cloud thinned inside its hull."""
    directions = torch.as_tensor(fibonacci_directions(256), dtype=torch.float32)
    cube = torch.tensor([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])[None]
    with_interior = torch.cat([cube, torch.zeros(1, 1, 3)], dim=1)
    assert float(support_gap(cube, with_interior, directions)) == pytest.approx(0.0, abs=1e-6)
    support = (cube @ directions.T).max(dim=1).values.mean()
    assert float(support_gap(1.1 * cube, cube, directions)) == pytest.approx(0.1 * float(support), rel=1e-5)
    with pytest.raises(AggError, match="support_weight"):
        train(Path("unused"), Path("unused.pt"), TrainConfig(support_weight=-1.0), TINY, progress=False)
    config = TrainConfig(epochs=1, batch_size=4, learning_rate=3e-3, warmup_steps=2)
    plain = train(pairs, tmp_path / "plain.pt", config, TINY, progress=False, log=lambda *_: None)
    extents = train(pairs, tmp_path / "extents.pt", TrainConfig(**{**config.__dict__, "support_weight": 1.0}), TINY,
                    progress=False, log=lambda *_: None)
    assert extents["train_config"]["support_weight"] == 1.0
    assert extents["history"][0]["loss"] > plain["history"][0]["loss"]       # the term adds to the same batches


def test_normalisation_round_trips_and_bounds_the_partial():
    points = np.random.default_rng(0).normal(size=(500, 3)) * 0.05 + [1.0, 2.0, 0.3]
    normalised, centre, scale = normalise_partial(points)
    assert np.linalg.norm(normalised, axis=1).max() == pytest.approx(1.0, rel=1e-5)
    np.testing.assert_allclose(denormalise(normalised, centre, scale), points, atol=1e-6)


def test_split_is_by_shape_and_orientation(pairs):
    split = load_split(pairs)
    assert not set(split["test"]["shapes"]) & set(split["train"]["shapes"])
    assert not set(split["val"]["orientations"]) & set(split["train"]["orientations"])
    train_files, val_files = pair_files(pairs, "train"), pair_files(pairs, "val")
    assert train_files and val_files and not set(train_files) & set(val_files)
    with pytest.raises(AggError, match="no split"):
        pair_files(pairs, "nope")


def test_tiny_training_learns_resumes_and_is_deterministic(pairs, tmp_path):
    config = TrainConfig(epochs=4, batch_size=4, learning_rate=3e-3, warmup_steps=2)
    first = train(pairs, tmp_path / "a.pt", config, TINY, progress=False, log=lambda *_: None)
    losses = [h["loss"] for h in first["history"]]
    assert len(losses) == 4 and losses[-1] < losses[0]
    again = train(pairs, tmp_path / "b.pt", config, TINY, progress=False, log=lambda *_: None)
    assert [h["loss"] for h in again["history"]] == losses
    said = []
    resumed = train(pairs, tmp_path / "a.pt", config, TINY, progress=False, log=said.append)
    assert any("resuming" in line for line in said) and len(resumed["history"]) == 4
    model, metadata = load_snowflake(tmp_path / "a.pt")
    assert model.config == TINY and metadata["train_pairs"] == first["train_pairs"]


def test_a_second_stage_goes_on_from_saved_weights(pairs, tmp_path):
    """--init: the first stage's weights, its architecture (the config passed is
    ignored), a fresh schedule; the loss starts where the first stage ended, not from scratch."""
    first = train(pairs, tmp_path / "first.pt", TrainConfig(epochs=4, batch_size=4, learning_rate=3e-3, warmup_steps=2),
                  TINY, progress=False, log=lambda *_: None)
    second = train(pairs, tmp_path / "second.pt", TrainConfig(epochs=1, batch_size=4, learning_rate=1e-3, warmup_steps=1),
                   SnowflakeConfig(), init=tmp_path / "first.pt", progress=False, log=lambda *_: None)
    scratch = train(pairs, tmp_path / "scratch.pt", TrainConfig(epochs=1, batch_size=4, learning_rate=1e-3, warmup_steps=1),
                    TINY, progress=False, log=lambda *_: None)
    assert second["history"][0]["loss"] < scratch["history"][0]["loss"]
    assert second["init"]["metadata"]["history"] == first["history"]
    assert load_snowflake(tmp_path / "second.pt")[0].config == TINY


def test_bad_weight_files_are_refused(tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(AggError, match="cannot read"):
        load_snowflake(tmp_path / "junk.pt")
    torch.save({"architecture": "pointgroup"}, tmp_path / "other.pt")
    with pytest.raises(AggError, match="not snowflakenet weights"):
        load_snowflake(tmp_path / "other.pt")
    save_snowflake(tmp_path / "ok.pt", SnowflakeNet(TINY))
    assert load_snowflake(tmp_path / "ok.pt")[0].config == TINY
