"""Stockpiles by gravity in MuJoCo: settle, stay in place, poses that match the physics."""

from __future__ import annotations

import numpy as np
import pytest
from agg_capture.core.particles import generate_library
from agg_capture.core.stockpile import PileConfig, SceneConfigError, assemble_pile


@pytest.fixture(scope="module")
def pool():
    return generate_library({"RR3": 6}, seed=21)


@pytest.mark.parametrize("config", [PileConfig(form="cone", layers=(15, 15), grid_fraction=0.25),
                                    PileConfig(form="layered", layers=(6, 6), roi_m=1.2)], ids=["cone", "layered"])
def test_piles_settle_on_the_ground(pool, config):
    scene = assemble_pile(pool, config, np.random.default_rng(1))
    stats = scene.stats
    assert stats["at_rest"], stats
    assert stats["max_penetration_m"] < 0.005
    assert stats["instances"] == len(scene.instances) > 10
    lowest = [scene.instance_mesh(i)[0][:, 2].min() for i in range(len(scene.instances))]
    assert min(lowest) > -0.01          # nothing sank through the ground
    assert max(lowest) > 0.02           # rocks stand on rocks: a pile, not a carpet
    assert len({i.particle_index for i in scene.instances}) > 1  # the pool is reused
    for instance in scene.instances:
        assert np.allclose(instance.rotation @ instance.rotation.T, np.eye(3), atol=1e-6)


def test_same_seed_same_pile(pool):
    config = PileConfig(layers=(2, 2), roi_m=1.0)
    a = assemble_pile(pool, config, np.random.default_rng(3))
    b = assemble_pile(pool, config, np.random.default_rng(3))
    np.testing.assert_allclose([i.translation for i in a.instances], [i.translation for i in b.instances])


@pytest.mark.parametrize("config,reason", [
    (PileConfig(form="heap"), "form must be"),
    (PileConfig(layers=(5, 2)), "L_min <= L_max"),
    (PileConfig(grid_n=20, roi_m=1.0), "do not fit without contact"),
    (PileConfig(timestep_s=0.5), "timestep_s"),
    (PileConfig(release="above"), "release must be one of legacy, clear"),
    (PileConfig(max_sim_s=0), "max_sim_s"),
])
def test_impossible_scene_configs_are_named(pool, config, reason):
    with pytest.raises(SceneConfigError, match=reason):
        assemble_pile(pool, config, np.random.default_rng(0))


def test_one_rock_waves_released_clear_of_the_rocks_below_build_a_cone():
    """A cone whose largest rock leaves room for one rock per wave: the legacy release, 0.8
    spacings (the largest rock's size) above the highest rock, which is the one dropped 0.2 s
    before and still falling, ratchets up and scatters the small rocks into a flat heap; released
    just clear of the rocks below, they build a cone and come to rest."""
    pool = generate_library({"RR3": 5, "RR4": 2}, seed=21)
    scenes = {release: assemble_pile(pool, PileConfig(form="cone", grid_n=1, layers=(60, 60), release=release),
                                     np.random.default_rng(1)) for release in ("legacy", "clear")}
    clear, legacy = scenes["clear"].stats, scenes["legacy"].stats
    assert clear["at_rest"] and clear["max_penetration_m"] < 0.005, clear
    assert clear["slope_deg"] > legacy["slope_deg"] + 5, (clear, legacy)
    assert clear["pile_height_m"] > legacy["pile_height_m"], (clear, legacy)
