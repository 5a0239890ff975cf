"""Trains the learned exploration baseline (ANS-style global policy) with PPO on the jitted world.

    python -m roomseg_jax.learned.train --seed 0 --minutes 40 --out runs/learned [--resume CKPT] [--ship]

Scenes: procedural apartments and offices of ``TRAIN_SEEDS`` (7000-7399) that fit the training grid
``TRAIN_GRID`` (256 x 256 cells), padded to it; these seeds are apart from every evaluation seed of
the project (``EVAL_SEEDS``: Table II 0-2, demo 11-15, suite 100-112 and 300-309, the detector's
1000-1199 / 5000-5023 / 9000-9023), which is checked at start. Each iteration draws ``--batch``
(scene, start) pairs from the pool, starts them (reset + first scan), runs one jitted training
rollout of ``--rounds`` decisions (``rollout.World``), then one PPO update (``ppo.update``).

The training world uses a 64 x 64 camera with every pixel projected (``TRAIN_ENV``) instead of
128 x 128 with every 2nd pixel: the same points per frame, a quarter of the rendering.

Writes to ``--out``: ``curve.csv`` (one row per iteration), ``curve.png`` (coverage after the rollout
and return against environment steps), ``checkpoint.npz`` (every ``--ckpt-every`` iterations and at
the end; ``--resume`` continues from one, counters and curve included), ``policy.npz`` +
``manifest.json``; with ``--ship`` also into ``roomseg_jax/learned/weights/``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import platform
import shutil
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from roomseg_jax.explore import navigate as nv
from roomseg_jax.kernels.camera import CameraIntrinsics
from roomseg_jax.learned import policy as pol
from roomseg_jax.learned import ppo
from roomseg_jax.learned import weights_io as wio
from roomseg_jax.learned.rollout import RolloutConfig, World
from roomseg_jax.sim import env as sim_env

TRAIN_SEEDS = tuple(range(7000, 7400))
EVAL_SEEDS = frozenset(list(range(0, 3)) + list(range(11, 16)) + list(range(100, 113)) + list(range(300, 310))
                       + list(range(1000, 1200)) + list(range(5000, 5024)) + list(range(9000, 9024)))
TRAIN_GRID = (256, 256)
TRAIN_KINDS = ("apartment", "office")
# slide=False: the shipped weights were trained before sliding became the world's default (DECISIONS 1.7)
TRAIN_ENV = sim_env.EnvParams(camera=CameraIntrinsics(width=64, height=64), stride=1, slide=False)

assert not EVAL_SEEDS & set(TRAIN_SEEDS), "train seeds overlap evaluation seeds"


@dataclasses.dataclass
class ScenePool:
    """Training scenes stacked on a leading axis P (padded to one grid) and their start candidates."""

    scenes: object            # Scene [P, H, W, ...] (device arrays)
    starts: list              # float32[S, 3] per scene
    names: list               # the scene specs

    def sample(self, rng: np.random.Generator, b: int):
        """(Scene [b, ...], starts float32[b, 3]): b (scene, start) pairs drawn with ``rng``."""
        idx = rng.integers(0, len(self.names), b)
        starts = np.stack([self.starts[i][rng.integers(0, len(self.starts[i]))] for i in idx]).astype(np.float32)
        j = jnp.asarray(idx)
        return jax.tree.map(lambda x: x[j], self.scenes), starts


def scene_pool(seeds, limit: int, grid=TRAIN_GRID, kinds=TRAIN_KINDS, starts_per_scene: int = 8) -> ScenePool:
    """Up to ``limit`` procedural scenes of ``seeds`` (each seed tried as every kind in turn) that fit
    ``grid``, padded to it."""
    from roomseg_jax.sim.maps_io import scene_from_spec
    from roomseg_jax.sim.scene import pad_scene, passable
    from roomseg_jax.sim.starts import sample_starts
    bad = EVAL_SEEDS & set(seeds)
    if bad:
        raise ValueError(f"training seeds overlap evaluation seeds: {sorted(bad)[:10]}")
    picked, names = [], []
    for i, s in enumerate(seeds):
        spec = f"procedural:{kinds[i % len(kinds)]}:seed={s}"
        sc = scene_from_spec(spec)
        if sc.shape[0] <= grid[0] and sc.shape[1] <= grid[1]:
            picked.append(sc)
            names.append(spec)
        if len(picked) >= limit:
            break
    S = max(s.surface_kind.shape[0] for s in picked)
    D = max(max(s.doors.shape[0] for s in picked), 1)
    padded = [pad_scene(s, grid[0], grid[1], S, D) for s in picked]
    starts = [sample_starts(np.asarray(passable(p)), starts_per_scene, seed=100_000 + k)
              for k, p in enumerate(padded)]
    stacked = type(padded[0])(**{k: jnp.asarray(np.stack([np.asarray(p[k]) for p in padded])) for k in padded[0].keys()})
    return ScenePool(scenes=stacked, starts=starts, names=names)


def episode_row(traj, metrics: dict) -> dict:
    """Learning-curve values of one rollout (means over its B episodes)."""
    ret = np.asarray(traj.reward).sum(0)
    return dict(return_mean=float(ret.mean()), coverage_final=float(np.asarray(traj.coverage)[-1].mean()),
                gained_m2=float(np.asarray(traj.gained_m2).sum(0).mean()),
                steps_per_episode=float(np.asarray(traj.steps).sum(0).mean()),
                idle_frac=float(np.asarray(traj.idle).mean()),
                **{k: float(v) for k, v in metrics.items()})


def write_curve(rows: list[dict], out: Path) -> None:
    """curve.csv and curve.png (matplotlib, Agg)."""
    if not rows:
        return
    with open(out / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    x = np.asarray([r["env_steps"] for r in rows]) / 1e3
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    for a, key, label in zip(ax, ("coverage_final", "return_mean", "entropy"),
                             ("coverage after the rollout", "episode return", "policy entropy")):
        y = np.asarray([r[key] for r in rows])
        a.plot(x, y, ".", alpha=0.4)
        k = min(5, len(y))
        a.plot(x[k - 1:], np.convolve(y, np.ones(k) / k, "valid"), "-")
        a.set_xlabel("env steps (thousands)")
        a.set_title(label)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "curve.png", dpi=110)
    plt.close(fig)


def machine() -> str:
    dev = jax.devices()[0]
    return f"{platform.node()} {platform.processor() or platform.machine()} {dev.platform}:{dev.device_kind}"


def write_weights(directory: Path, params: dict, manifest: dict) -> dict:
    sha = wio.save_params(directory / wio.WEIGHTS_FILE, params)
    manifest = dict(manifest, sha256=sha, weights_file=wio.WEIGHTS_FILE)
    (directory / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))
    return manifest


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--minutes", type=float, default=40.0, help="wall-clock budget of the training loop")
    ap.add_argument("--out", type=Path, default=Path("runs/learned"))
    ap.add_argument("--resume", type=Path, help="checkpoint.npz to continue from")
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--pool", type=int, default=48, help="training scenes in the pool")
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--ckpt-every", type=int, default=5)
    ap.add_argument("--max-iters", type=int, default=0, help="stop after this many iterations (0: time only)")
    ap.add_argument("--ship", action="store_true", help="also write the final weights into roomseg_jax/learned/weights/")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)

    pcfg, rcfg = pol.PolicyConfig(), RolloutConfig(rounds=args.rounds)
    pp = ppo.PPOConfig(lr=args.lr)
    pool = scene_pool(TRAIN_SEEDS, args.pool)
    print(f"pool: {len(pool.names)} scenes ({pool.names[0]} ... {pool.names[-1]}) in {time.perf_counter() - t0:.0f} s",
          flush=True)
    world = World(env_params=TRAIN_ENV, nav_params=nv.NavParams(), policy_cfg=pcfg, cfg=rcfg)
    state = ppo.init_state(pol.init_params(jax.random.PRNGKey(args.seed), pcfg), pp)
    rows, done = [], dict(iterations=0, env_steps=0, decisions=0, train_s=0.0)
    if args.resume:
        state, rec = wio.load_checkpoint(args.resume, state, pcfg)
        rows, done = rec["rows"], rec["done"]
        print(f"resumed {args.resume}: iteration {done['iterations']}, {done['env_steps']} env steps", flush=True)
    key = jax.random.PRNGKey(args.seed)
    budget_s = 60.0 * args.minutes
    t_loop, last = time.perf_counter(), 0.0

    def record():
        return dict(rows=rows, done=done, seed=args.seed, policy=pcfg.to_dict(), rollout=rcfg.to_dict(),
                    ppo=pp.to_dict())

    it_here = 0
    while True:
        elapsed = time.perf_counter() - t_loop
        if elapsed + last > budget_s or (args.max_iters and it_here >= args.max_iters):
            break
        t = time.perf_counter()
        it = done["iterations"]
        k_start, k_roll, k_upd = jax.random.split(jax.random.fold_in(key, it), 3)
        rng = np.random.default_rng([args.seed, it])
        scenes, starts = pool.sample(rng, args.batch)
        ep = world.start(k_start, scenes, starts)
        ep, traj = world.train_rollout(state.params, ep, scenes, k_roll)
        state, metrics = ppo.update(state, traj, k_upd, pcfg, pp)
        jax.block_until_ready(state.params)
        last = time.perf_counter() - t
        steps = int(np.asarray(traj.steps).sum()) + args.batch * world.scan_turns   # + the first scans
        done = dict(iterations=it + 1, env_steps=done["env_steps"] + steps,
                    decisions=done["decisions"] + args.batch * args.rounds, train_s=done["train_s"] + last)
        row = dict(iteration=it + 1, env_steps=done["env_steps"], decisions=done["decisions"],
                   wall_s=round(done["train_s"], 1), iter_s=round(last, 2), **episode_row(traj, metrics))
        rows.append(row)
        it_here += 1
        print(f"it {it + 1:4d} steps {done['env_steps']:8d} cov {row['coverage_final']:.3f} ret {row['return_mean']:.2f} "
              f"ent {row['entropy']:.2f} kl {row['approx_kl']:.4f} idle {row['idle_frac']:.2f} {last:.1f} s", flush=True)
        if done["iterations"] % args.ckpt_every == 0:
            wio.save_checkpoint(args.out / "checkpoint.npz", state, record())
            write_curve(rows, args.out)
    wio.save_checkpoint(args.out / "checkpoint.npz", state, record())
    write_curve(rows, args.out)
    tail = rows[-5:]
    manifest = dict(
        command="python -m roomseg_jax.learned.train " + " ".join(argv), seed=args.seed,
        train_seeds=[int(n.rsplit("=", 1)[1]) for n in pool.names], train_scenes=pool.names,
        train_grid=list(TRAIN_GRID), train_camera=dataclasses.asdict(TRAIN_ENV.camera), train_stride=TRAIN_ENV.stride,
        policy=pcfg.to_dict(), rollout=rcfg.to_dict(), ppo=pp.to_dict(), batch=args.batch,
        iterations=done["iterations"], env_steps=done["env_steps"], decisions=done["decisions"],
        train_wall_s=round(done["train_s"], 1), machine=machine(), jax=jax.__version__,
        parameters=pol.n_params(state.params),
        final_coverage_mean_last5=float(np.mean([r["coverage_final"] for r in tail])) if tail else None,
        first_coverage_mean_first5=float(np.mean([r["coverage_final"] for r in rows[:5]])) if rows else None)
    manifest = write_weights(args.out, state.params, manifest)
    if args.ship:
        wio.WEIGHTS_DIR.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / wio.WEIGHTS_FILE, wio.WEIGHTS_DIR / wio.WEIGHTS_FILE)
        (wio.WEIGHTS_DIR / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True))
        shutil.copyfile(args.out / "curve.png", wio.WEIGHTS_DIR / "curve.png")
        shutil.copyfile(args.out / "curve.csv", wio.WEIGHTS_DIR / "curve.csv")
        print(f"shipped weights to {wio.WEIGHTS_DIR}")
    print(f"done: {done['iterations']} iterations, {done['env_steps']} env steps, {done['train_s']:.0f} s "
          f"training; total {time.perf_counter() - t0:.0f} s; weights {args.out / wio.WEIGHTS_FILE} sha256 {manifest['sha256']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
