"""The batch sharded over devices gives the same episodes as one device, bit for bit (issue 16, item 3).

Two host CPU devices (``XLA_FLAGS=--xla_force_host_platform_device_count=2``, which must be set before
jax is imported, hence a subprocess). Three episodes on apartment 105 run with ``runner.devices=2``
(padded to four slots, two per device; episode 0 with a shorter budget and ``compact_min=2``, so
that once it ends the batch compacts to two slots, one per device, and is placed again) and with ``runner.devices=1``; every episode's outputs
but the wall time are compared. The subprocess also reports the shardings it saw, to prove that the
sharded run's state really lay on two devices.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from roomseg_jax.explore.run import sharding

COMPARED = ("labels.npy", "topology.json", "trajectory.json", "coverage.json", "metrics.json", "rooms.json")

SCRIPT = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import jax
    import numpy as np
    from roomseg_jax.explore.run import runner as runner_mod
    from roomseg_jax.config import Config
    from roomseg_jax.explore.run.scenes import scene_info
    from roomseg_jax.explore.types import EpisodeSpec
    from roomseg_jax.methods import selector_factory
    from roomseg_jax.sim.adapter import SimEnv
    from roomseg_jax.sim.maps_io import scene_from_spec
    from roomseg_jax.sim.starts import sample_starts

    out = Path(sys.argv[1])
    spec = "procedural:apartment:seed=105"
    sc = scene_from_spec(spec)
    info = scene_info(sc, np.asarray(sc.room, np.int32), spec, "free")
    specs = [EpisodeSpec(k=k, scene=0, start=s) for k, s in enumerate(sample_starts(info.passable, 3, seed=4))]
    report = dict(local_devices=jax.local_device_count())
    for n in (2, 1):
        config = Config().replace({"runner.door_source": "rays", "runner.step_budget": 60,
                                   "runner.compact_min": 2, "runner.devices": n,
                                   "env.motion_noise_m": 0.01, "env.depth_noise": 0.005})
        env = SimEnv(config.env, views=config.needs_views)
        # episode 0 gets a shorter budget, so it ends first and the batch compacts (the hook after
        # slots.take_slots places the smaller batch on the mesh again)
        runner_mod.step_budget = lambda passable, params, it=iter([24, 60, 60]): next(it)
        r = runner_mod.BatchRunner(env, [sc], [info], specs, config, out / f"d{n}", seed=2,
                                   selector_factory=selector_factory("ours", config))
        seen = []
        rollout = r._rollout
        def spy(state, nav, scenes, min_wait, rollout=rollout, seen=seen):
            got = rollout(state, nav, scenes, min_wait)
            seen.append(dict(batch=int(nav.live.shape[0]),
                             state_in=len(state.pose.sharding.device_set),
                             plan_in=len(nav.plan.sharding.device_set),
                             scenes_in=len(scenes.top_m.sharding.device_set),
                             state_out=len(got[0].amap.hits.sharding.device_set),
                             shard_rows=[int(s.data.shape[0]) for s in got[0].pose.addressable_shards]))
            return got
        r._rollout = spy
        r.run()
        report[n] = dict(rollouts=seen, compactions=r.meters.counts["compactions"], ndev=r._ndev)
    print("REPORT " + json.dumps(report))
""")


def _outputs(d: Path) -> dict:
    got = {}
    for name in COMPARED:
        p = d / name
        if not p.exists():
            continue
        if name == "metrics.json":
            m = json.loads(p.read_text())
            m.pop("wall_s", None)
            got[name] = m
        else:
            got[name] = p.read_bytes()
    assert "labels.npy" in got and "trajectory.json" in got, f"{d} holds no episode"
    return got


@pytest.mark.slow
def test_two_devices_give_the_episodes_of_one(tmp_path):
    env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2").strip(),
               JAX_PLATFORMS="cpu")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], env=env, capture_output=True, text=True,
                          timeout=1200, cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == 0, proc.stderr[-4000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("REPORT ")][-1]
    report = json.loads(line[len("REPORT "):])
    print(json.dumps(report, indent=1))
    assert report["local_devices"] == 2
    two, one = report["2"], report["1"]
    assert two["ndev"] == 2 and one["ndev"] == 1
    # the sharded run: 3 episodes padded to 4 slots, 2 per device, then compacted to 2 slots, 1 per device
    assert two["rollouts"][0]["batch"] == 4 and two["rollouts"][0]["shard_rows"] == [2, 2]
    assert two["compactions"] >= 1 and two["rollouts"][-1]["shard_rows"] == [1, 1]
    for r in two["rollouts"]:
        assert r["state_in"] == r["plan_in"] == r["scenes_in"] == r["state_out"] == 2, r
    for r in one["rollouts"]:
        assert r["batch"] == 3 and r["state_out"] == 1, r
    for k in range(3):
        a, b = _outputs(tmp_path / "d2" / f"episode_{k}"), _outputs(tmp_path / "d1" / f"episode_{k}")
        assert a.keys() == b.keys()
        for name in a:
            assert a[name] == b[name], f"episode {k}: {name} differs between 2 devices and 1"


def test_sizes_round_up_to_the_device_count():
    assert [sharding.round_up(n, 2) for n in (1, 2, 3, 8)] == [2, 2, 4, 8]
    assert sharding.device_sizes([20, 8, 3], 3) == [21, 9, 3]
    assert sharding.device_sizes([16, 8], 1) == [16, 8]
    with pytest.raises(ValueError, match="runner.devices"):
        sharding.device_count(10_000)
