"""The runner benchmark's outputs hash (``roomseg_jax.benchmarks.runner.outputs_hash``): what a
speed-up that claims the same episodes is checked with (docs/DECISIONS.md 8.20)."""

import json

import numpy as np

from roomseg_jax.benchmarks.runner import outputs_hash


def _episode(folder, k, labels, rc):
    d = folder / f"episode_{k}"
    d.mkdir(parents=True)
    np.save(d / "labels.npy", np.asarray(labels, np.int32))
    (d / "trajectory.json").write_text(json.dumps({"rc": rc}))


def test_outputs_hash_follows_labels_trajectories_and_episode_order(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for k in (0, 2, 10):   # episode 10 after 2: numeric order, not the names' order
        _episode(a, k, [[k, 1]], [[k, 0.5]])
        _episode(b, k, [[k, 1]], [[k, 0.5]])
    assert outputs_hash(a) == outputs_hash(b) and len(outputs_hash(a)) == 10
    (b / "episode_10" / "trajectory.json").write_text(json.dumps({"rc": [[10, 0.25]]}))
    assert outputs_hash(a) != outputs_hash(b)
    c = tmp_path / "c"
    _episode(c, 0, [[0, 1]], [[0, 0.5]])
    _episode(c, 2, [[10, 1]], [[10, 0.5]])   # the outputs of 2 and 10 swapped
    _episode(c, 10, [[2, 1]], [[2, 0.5]])
    assert outputs_hash(a) != outputs_hash(c)
    np.save(a / "episode_0" / "labels.npy", np.asarray([[0, 2]], np.int32))
    assert outputs_hash(a) != outputs_hash(b)
