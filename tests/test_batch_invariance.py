"""An episode's outputs do not depend on its batch (issue 18): batch size, neighbours, slot,
compaction, the rollout's wake fraction, padding to a larger scene, noise.

Every output but the wall time is compared bit for bit: labels.npy, topology.json, trajectory.json,
coverage.json and metrics.json. Batch-wide quantities that used to leak into one agent: the
rollout's step count driving each agent's replanning (now each agent's own plan age), one PRNG key
split over the slots (now one key per episode), waiting agents still sensing (now they do not).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import make_runner

from roomseg_jax.config import Config
from roomseg_jax.explore.run.scenes import scene_info
from roomseg_jax.explore.types import EpisodeSpec
from roomseg_jax.methods import run_batches
from roomseg_jax.sim.maps_io import scene_from_spec
from roomseg_jax.sim.starts import sample_starts

COMPARED = ("labels.npy", "topology.json", "trajectory.json", "coverage.json", "metrics.json")


def outputs(out: Path, k: int) -> dict:
    """An episode's compared outputs (metrics without the wall time)."""
    d = out / f"episode_{k}"
    got = {}
    for name in COMPARED:
        if not (d / name).exists():
            continue
        if name == "metrics.json":
            m = json.loads((d / name).read_text())
            m.pop("wall_s")
            got[name] = m
        else:
            got[name] = (d / name).read_bytes()
    assert "labels.npy" in got and "trajectory.json" in got, f"{d} holds no episode"
    return got


def assert_same(a: Path, b: Path, ks) -> None:
    for k in ks:
        oa, ob = outputs(a, k), outputs(b, k)
        assert oa.keys() == ob.keys()
        for name in oa:
            assert oa[name] == ob[name], f"episode {k}: {name} differs between {a.name} and {b.name}"


# ---------------------------------------------------------------- the toy world (runner logic)
def test_toy_episodes_alone_equal_the_batch_whatever_the_wake_fraction(tmp_path):
    """Three toy episodes run together (the rollout returning when a third of them wait, so agents
    are cut mid-drive), together with wake fraction 1, and each alone: the same outputs."""
    make_runner(tmp_path / "batch", wake_fraction=0.3).run()
    make_runner(tmp_path / "all_wait", wake_fraction=1.0).run()
    for k in range(3):
        alone = make_runner(tmp_path / "alone", wake_fraction=0.3)
        alone.specs = [s for s in alone.specs if s.k == k]
        alone.run()
    assert_same(tmp_path / "batch", tmp_path / "alone", range(3))
    assert_same(tmp_path / "batch", tmp_path / "all_wait", range(3))


# ---------------------------------------------------------------- the embedded world
SPEC, OTHER = "procedural:apartment:seed=105", "procedural:office:seed=106"   # development scenes


@pytest.fixture(scope="module")
def world():
    """(scenes, infos, specs): three episodes on apartment 105 (scene 0) and one on a larger office
    (scene 1, so that a batch holding both pads the apartment)."""
    scenes, infos = [], []
    for spec in (SPEC, OTHER):
        sc = scene_from_spec(spec)
        scenes.append(sc)
        infos.append(scene_info(sc, np.asarray(sc.room, np.int32), spec, "free"))
    assert scenes[1].shape != scenes[0].shape
    starts = sample_starts(infos[0].passable, 3, seed=4)
    specs = [EpisodeSpec(k=k, scene=0, start=s) for k, s in enumerate(starts)]
    specs.append(EpisodeSpec(k=3, scene=1, start=sample_starts(infos[1].passable, 1, seed=5)[0]))
    return scenes, infos, specs


CONFIG = Config().replace({"runner.door_source": "rays", "runner.step_budget": 90,
                           # noise on: the per-episode keys are part of what is checked
                           "env.motion_noise_m": 0.01, "env.turn_noise_deg": 1.0, "env.depth_noise": 0.005})


@pytest.mark.slow
def test_sim_episodes_equal_at_batch_1_3_and_mixed_with_a_larger_scene(world, tmp_path):
    scenes, infos, specs = world
    apt = specs[:3]
    run_batches(scenes, infos, apt, CONFIG, tmp_path / "b3", 3, seed=2)
    run_batches(scenes, infos, apt, CONFIG, tmp_path / "b1", 1, seed=2)
    # episodes 1 and 2 beside the office (padded to its size), in another order: slots change
    run_batches(scenes, infos, [specs[3], specs[2], specs[1]], CONFIG, tmp_path / "mixed", 3, seed=2)
    assert_same(tmp_path / "b3", tmp_path / "b1", range(3))
    assert_same(tmp_path / "b3", tmp_path / "mixed", (1, 2))
