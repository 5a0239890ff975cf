"""The episode backends (``roomseg_jax.backends``): Ray gives the local backend's outputs, survives a
killed worker without losing or repeating an episode, and resumes a folder.

The Ray tests start a local Ray inside this module (2 CPUs, no dashboard) and shut it down at its
end; they skip, saying so, where ``ray`` is not installed (``pip install -e '.[ray]'``). Episodes: 3
on a small procedural apartment at batch 1 (one task per episode), ray-gap doors, a step budget of
24 and a little motion noise (so that the seed each task gets matters). The local run fills a scratch
persistent compilation cache that the Ray workers load from (a cold compile in each worker would
cost more than the test).
"""

from __future__ import annotations

import hashlib
import json
import os
import sys

import numpy as np
import pytest

from roomseg_jax.backends import check_backend, compile_stats, run_episodes

SPEC = "procedural:apartment:seed=105"
N, SEED, BATCH = 3, 0, 1
HASHED = ("labels.npy", "topology.json", "trajectory.json")
OVERRIDES = {"runner.door_source": "rays", "runner.step_budget": 24, "env.motion_noise_m": 0.02}


def test_backend_choice_checked_before_any_work(monkeypatch):
    with pytest.raises(ValueError, match="backend must be one of local, ray"):
        check_backend("dask")
    with pytest.raises(ValueError, match="apply to --backend ray only"):
        check_backend("local", address="auto")
    with pytest.raises(ValueError, match="--ray-cpus must be at least 1"):
        check_backend("ray", num_cpus=0)
    with pytest.raises(ValueError, match="does not apply with --address"):
        check_backend("ray", address="auto", num_cpus=2)
    monkeypatch.setitem(sys.modules, "ray", None)   # as if ray were not installed
    with pytest.raises(ValueError, match=r"pip install -e '\.\[ray\]'"):
        check_backend("ray")


def test_compile_stats_sums_the_splits():
    splits = [dict(compile=dict(seconds=1.5, programs=3, hits=2, written=1)), dict(compile=dict(seconds=0.5)), {}]
    assert compile_stats(splits) == dict(seconds=2.0, programs=3, hits=2, written=1)


# ---------------------------------------------------------------------------- on a local Ray
@pytest.fixture(scope="module")
def episodes(tmp_path_factory):
    """(scenes, infos, specs, config) of the test's run; the compilation cache on in a scratch folder."""
    pytest.importorskip("ray", reason="ray is not installed (pip install -e '.[ray]'): Ray backend tests skipped")
    from roomseg_jax import compile_cache
    from roomseg_jax.config import Config
    from roomseg_jax.explore.run.scenes import scene_info
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.sim.maps_io import scene_from_spec
    from roomseg_jax.sim.scene import CELL_M
    from roomseg_jax.sim.starts import sample_starts
    config = Config().replace(OVERRIDES)
    scene = scene_from_spec(SPEC, seed=SEED)
    info = scene_info(scene, np.asarray(scene.room, np.int32), SPEC, "free")
    starts = sample_starts(info.passable, N, SEED, radius_cells=config.env.robot_radius_m / CELL_M)
    specs = [EpisodeSpec(k=i, scene=0, start=s) for i, s in enumerate(starts)]
    cache = tmp_path_factory.mktemp("ray_xla_cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv(compile_cache.ENV_OFF, "0")
        mp.setenv(compile_cache.ENV_DIR, str(cache))   # the in-process CLI (sweep test) keeps this folder
        compile_cache.enable(cache)
        try:
            yield [scene], [info], specs, config
        finally:
            compile_cache.enable(off=True)


@pytest.fixture(scope="module")
def local_run(episodes, tmp_path_factory):
    """The local backend's run folder and its hashes."""
    out = tmp_path_factory.mktemp("local")
    results, splits = run_episodes("local", *episodes, out, BATCH, SEED)
    assert sorted(r["episode"] for r in results) == list(range(N)) and len(splits) == N
    return out, _hashes(out)


@pytest.fixture(scope="module")
def ray_session(episodes):
    import ray
    ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


def _hashes(out) -> dict:
    """{(k, file): sha256} of every episode's labels / topology / trajectory."""
    found = {}
    for d in sorted(out.glob("episode_*")):
        assert (d / "metrics.json").is_file(), d
        for name in HASHED:
            found[(d.name, name)] = hashlib.sha256((d / name).read_bytes()).hexdigest()
    return found


@pytest.mark.slow
def test_ray_gives_the_local_outputs(ray_session, episodes, local_run, tmp_path):
    out = tmp_path / "ray"
    results, splits = run_episodes("ray", *episodes, out, BATCH, SEED, max_retries=0)
    assert sorted(r["episode"] for r in results) == list(range(N))
    assert len(splits) == N and all(s["counts"]["agent_steps"] > 0 for s in splits)   # one task per episode
    ref = local_run[1]
    assert len(ref) == N * len(HASHED)
    assert _hashes(out) == ref


@pytest.mark.slow
def test_a_killed_worker_loses_and_repeats_no_episode(ray_session, episodes, local_run, tmp_path):
    from roomseg_jax.backends import ray_backend
    out, marker = tmp_path / "ray_killed", tmp_path / "killed.json"
    # the first task to finish an episode ends its own worker process (os._exit) right after writing it
    results, _ = ray_backend.run_batches(*episodes, out, BATCH, SEED, max_retries=2, _fault_marker=str(marker))
    dead = json.loads(marker.read_text())
    assert dead["pid"] != os.getpid() and len(dead["wrote"]) == 1
    for k, inode in dead["wrote"].items():   # the rerun skipped it: the same folder, not written again
        assert os.stat(out / f"episode_{k}").st_ino == inode
    assert sorted(r["episode"] for r in results) == list(range(N))   # its metrics read back from disk
    assert not list(out.glob("*.tmp"))
    assert _hashes(out) == local_run[1]


@pytest.mark.slow
def test_ray_resumes_a_folder(ray_session, episodes, local_run, tmp_path):
    import shutil
    out = tmp_path / "resume"
    shutil.copytree(local_run[0], out)
    shutil.rmtree(out / "episode_1")          # as a run killed before its second episode was written
    kept = {k: os.stat(out / f"episode_{k}").st_ino for k in (0, 2)}
    results, _ = run_episodes("ray", *episodes, out, BATCH, SEED)
    assert [r["episode"] for r in results] == [1]
    assert {k: os.stat(out / f"episode_{k}").st_ino for k in (0, 2)} == kept
    assert _hashes(out) == local_run[1]
    results, _ = run_episodes("ray", *episodes, out, BATCH, SEED)   # nothing left to do
    assert results == []


def _run_takes_backend() -> bool:
    from experiments._episodes import _run_takes
    return _run_takes("backend")


@pytest.mark.slow
def test_sweep_on_ray_gives_the_local_outputs(ray_session, episodes, local_run, tmp_path):
    """``experiments.sweep --backend ray``: the runs go through ``roomseg run --backend ray``; a grid of
    the default value (frontier.w_size=2) makes the local run's episodes."""
    if not _run_takes_backend():
        pytest.skip("roomseg run has no --backend option yet (commands/run.py change of issue 16 item 4)")
    from experiments import sweep
    from roomseg_jax.config import Config
    assert Config().frontier.w_size == 2
    runs = tmp_path / "runs"
    argv = ["--method", "ours", "--grid", "frontier.w_size=2", "--maps", SPEC, "--starts", str(N), "--seed", str(SEED),
            "--runs", str(runs), "--out", str(tmp_path), "--no-progress", "--backend", "ray",
            "--run-arg=--max-steps=24", "--run-arg=--door-source=rays", "--run-arg=--batch=1",
            "--run-arg=--set", "--run-arg=env.motion_noise_m=0.02"]
    assert sweep.main(argv) == 0
    (run_dir,) = [p.parent for p in runs.rglob("summary.json")]
    assert _hashes(run_dir) == local_run[1]
    assert '"backend": "ray"' in (run_dir / "config.json").read_text()
    assert "| 2 | 3 |" in (tmp_path / "sweep_ours.md").read_text()
