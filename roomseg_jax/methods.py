"""Exploration methods by name, and a list of episodes run with one of them in device batches.

``ours`` is the paper's room-by-room explorer (``explore.policy.RoomPolicy``, doors from
``config.runner.door_source``); ``wfd`` / ``ffd`` are the frontier baselines
(``baselines.exploration``), which look for no doors. ``roomseg run`` / ``demo``, the experiments
and the benchmarks all run episodes through :func:`run_batches`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # importing this module stays free of jax: the CLI checks --method before any import
    from roomseg_jax.config import Config

METHODS = ("ours", "wfd", "ffd", "learned")


def selector_factory(method: str, config: Config, infos=None):
    """``BatchRunner``'s per-episode selector factory for ``method``; None: the runner's own (ours).
    ``infos``: the batch's ``SceneInfo`` list, whose map extents WFD / FFD's stop check looks in
    (issue 40; None: the whole grid)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "ours":
        return None
    if method == "learned":  # the PPO-trained goal policy (roomseg_jax.learned), shipped weights
        from roomseg_jax.learned.selector import make_factory
        return make_factory(config)
    from roomseg_jax.baselines.exploration import make_selector
    from roomseg_jax.explore.policy.reachable_unknown import StopCheck

    def stop(spec, shape):   # issue 40: the same map-wide check before "done"
        extent = shape if infos is None else infos[spec.scene].passable.shape
        return StopCheck.from_config(config, shape, extent) if config.policy.stop_map_check else None
    return lambda spec, shape: make_selector(method, spec.start[:2], shape, config.frontier, stop=stop(spec, shape))


def run_batches(scenes, infos, specs, config: Config, out, batch: int, seed: int, progress=None, env=None,
                method: str = "ours", precompile: bool = False):
    """Runs ``specs`` in device batches of at most ``batch`` episodes; returns (results, time splits).

    ``env``: an ``EnvAdapter`` (default: the embedded world with ``config.env``, camera frames only
    for the door sources that read them); ``precompile``: ``BatchRunner.precompile`` before each
    batch runs (warm-ups: compile apart). Every batch runs with ``seed``: an episode's noise comes from
    (seed, its index), so the split into batches changes no episode."""
    from roomseg_jax.explore.run.runner import BatchRunner
    from roomseg_jax.sim.adapter import SimEnv
    env = env or SimEnv(config.env, views=config.needs_views)
    factory = selector_factory(method, config, infos)
    results, splits = [], []
    for i in range(0, len(specs), batch):
        runner = BatchRunner(env, scenes, infos, specs[i:i + batch], config, out, seed=seed,
                             selector_factory=factory)
        if precompile:
            runner.precompile()
        results += runner.run(progress)
        splits.append(runner.time_split())
    return results, splits


def splits_that_ran(splits: list) -> list:
    """The time splits of the batches that ran a rollout (a resumed batch whose episodes were all
    written already ran none: its split is empty)."""
    return [s for s in splits if s.get("counts", {}).get("rollouts", 0)]


def _earlier_splits(path: Path) -> list:
    """The time splits of an earlier ``summary.json``; none when it is missing or unreadable (it is
    rewritten)."""
    try:
        splits = json.loads(path.read_text()).get("time_split", [])
    except (OSError, ValueError, AttributeError):
        return []
    return splits if isinstance(splits, list) else []


def write_run_files(out: Path, n: int, record: dict, config: Config, splits: list) -> dict:
    """``summary.json`` (with the time splits) and ``config.json`` (the command's ``record``, the
    resolved configuration tree, package versions, git revision) of a run folder.

    A resumed run keeps the time splits of the earlier ``summary.json`` and appends those of its own
    batches that ran, so its episodes' time is not lost (that of a killed run, which wrote no
    summary, is)."""
    from roomseg_jax.explore.run import outputs as out_io
    earlier = _earlier_splits(out / "summary.json")
    summary = out_io.summarize(out, n)
    summary["time_split"] = splits_that_ran(earlier) + splits_that_ran(splits)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    rec = out_io.run_config_record(dict(record, tree=config.to_dict()))
    (out / "config.json").write_text(json.dumps(rec, indent=1, default=str))
    return summary
