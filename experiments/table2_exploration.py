"""Table II of the paper: exploration coverage ratio, coverage area, steps and wall time, ours vs WFD vs FFD.

    python -m experiments.table2_exploration [--maps MAP ...] [--starts 10] [--seed 0] [--runs runs/table2] [--out results] [--quick]

Every method runs ``--starts`` episodes per scene through ``roomseg run --method ours|wfd|ffd``
(same world, mapping and planner; only the goal selection differs). MAP is whatever ``roomseg run
--map`` accepts (an ipa PNG, a ROS YAML, ``procedural:apartment|office[:seed=N][:clutter=X]``); a bare
ipa name (e.g. ``lab_ipa``) stands for its plain map with its furniture and ground truth. Episode outputs stay under ``--runs`` (a rerun
resumes); the table goes to ``OUT/table2_exploration.md`` and ``.csv`` with the command and seed.
Each row also gives the steps to 90 % coverage (the first scan at or above it, ``coverage.json``).
Coverage guard (``experiments._guard``): per map and method, every episode below 95 % coverage is
printed with its termination and the rooms it left, and listed under the table.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from experiments import _guard
from experiments._episodes import (add_exploration_arguments, load_episodes, mean_std, run_method,
                                 write_csv)
from roomseg_jax import env_vars, host_devices, run_folder

DEFAULT_MAPS = tuple(f"procedural:{kind}:seed={s}" for kind in ("apartment", "office") for s in range(3))
QUICK = dict(maps=("procedural:apartment:seed=0",), starts=2)


def resolve_map(arg: str) -> tuple[str, list[str]]:
    """(scene name, map options of roomseg run): a bare ipa name becomes its plain PNG + furniture + GT."""
    from roomseg_jax import shared_data
    d = shared_data.ipa_maps_dir()
    if d is not None and (d / f"{arg}_furnitures.png").is_file():
        return arg, ["--map", str(d / f"{arg}.png"), "--furniture", str(d / f"{arg}_furnitures.png"),
                     "--gt", str(d / f"{arg}_gt_segmentation.png")]
    name = arg.replace(":", "_") if arg.startswith("procedural:") else Path(arg).stem
    return name, ["--map", arg]


REACH = 0.9   # the coverage ratio whose first step the table reports (issue 17: steps to 90 %)


def steps_to(episode: dict, ratio: float = REACH) -> int | None:
    """The agent steps at the first scan after which the episode's coverage reached ``ratio``
    (its ``coverage.json`` series); None where it never did (or has no series)."""
    cov = episode.get("coverage") or {}
    for step, r in zip(cov.get("steps", []), cov.get("ratio", [])):
        if r >= ratio:
            return int(step)
    return None


def summarise(scene: str, method: str, episodes: list[dict]) -> dict:
    """One table row: means (and the coverage ratio's std) over a scene's episodes of one method;
    ``steps_to_90``: the mean over the episodes that reached 90 % coverage, ``reached_90`` how many."""
    cov_m, cov_s = mean_std(e["coverage_ratio"] for e in episodes)
    reach = [s for s in (steps_to(e) for e in episodes) if s is not None]
    return dict(scene=scene, method=method, episodes=len(episodes),
                coverage_ratio=cov_m, coverage_ratio_std=cov_s,
                coverage_m2=mean_std(e["coverage_m2"] for e in episodes)[0],
                steps=mean_std(e["steps"] for e in episodes)[0],
                steps_to_90=mean_std(reach)[0] if reach else float("nan"), reached_90=len(reach),
                wall_s=mean_std(e["wall_s"] for e in episodes)[0])


def overall(rows: list[dict], methods) -> dict:
    """Per method: the mean over scenes of each column."""
    # steps to 90 %: over the scenes where every episode of every method reached it, the same scenes
    # for each row (a mean over a method's own successes would favour the one that fails on hard starts)
    common = {r["scene"] for r in rows}
    for r in rows:
        if r["method"] in methods and r["reached_90"] < r["episodes"]:
            common.discard(r["scene"])
    out = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        out[m] = {k: mean_std(r[k] for r in mine)[0] for k in ("coverage_ratio", "coverage_m2", "steps", "wall_s")}
        full = [r["steps_to_90"] for r in mine if r["scene"] in common]
        out[m]["steps_to_90"] = mean_std(full)[0] if full else float("nan")
        out[m]["scenes_90"] = len(full)
    return out


def _steps(v: float) -> str:
    return f"{v:.0f}" if v == v else "-"   # NaN: no episode (scene) reached it


def markdown(rows: list[dict], methods, command: str, seed: int, starts: int, guard: str = "") -> str:
    lines = ["# Table II: exploration performance", "",
             f"Command: `{command}`  ", f"Seed: {seed}; {starts} start points per scene and method.  ",
             "Paper (Gibson, 14 scenes, 50 starts): WFD 94.6 % / 31.83 m2 / 463 s, FFD 93.5 % / 31.29 m2 / 315 s, "
             "ours 93.7 % / 31.33 m2 / 363 s.", "",
             "| scene | method | episodes | coverage ratio % (std) | coverage m2 | steps | steps to 90 % (episodes) "
             "| wall s |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['method']} | {r['episodes']} | {100 * r['coverage_ratio']:.1f} "
                     f"({100 * r['coverage_ratio_std']:.1f}) | {r['coverage_m2']:.2f} | {r['steps']:.0f} "
                     f"| {_steps(r['steps_to_90'])} ({r['reached_90']}) | {r['wall_s']:.1f} |")
    tot = overall(rows, methods)
    lines += ["", "Mean over scenes (steps to 90 %: over the scenes where every episode of every method reached it):",
              "", "| method | coverage ratio % | coverage m2 | steps | steps to 90 % (scenes) | wall s |",
              "|---|---|---|---|---|---|"]
    for m in methods:
        t = tot[m]
        lines.append(f"| {m} | {100 * t['coverage_ratio']:.1f} | {t['coverage_m2']:.2f} | {t['steps']:.0f} "
                     f"| {_steps(t['steps_to_90'])} ({t['scenes_90']}) | {t['wall_s']:.1f} |")
    if "ours" in tot and "wfd" in tot:
        d_cov = 100 * (tot["ours"]["coverage_ratio"] - tot["wfd"]["coverage_ratio"])
        fewer = 100 * (1 - tot["ours"]["steps"] / tot["wfd"]["steps"]) if tot["wfd"]["steps"] else float("nan")
        lines += ["", f"Ours vs WFD: coverage {d_cov:+.1f} points, {fewer:.1f} % fewer steps "
                      "(issue 17's target: within 1 point of the best row with >= 25 % fewer steps than WFD)."]
    if guard:
        lines += ["", guard]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_exploration_arguments(ap, quick_help=str(QUICK))
    args = ap.parse_args(argv)
    # the environment and the folders, before the first episode
    folders = {"--out": args.out, "--runs": args.runs}
    refused = env_vars.refusal("table2_exploration") or run_folder.refuse_folders("table2_exploration", folders)
    if refused:
        print(refused, file=sys.stderr)
        return 2
    host_devices.configure()   # before jax starts: a CPU's batch over two host devices
    maps = args.maps or (QUICK["maps"] if args.quick else DEFAULT_MAPS)
    starts = QUICK["starts"] if args.quick and "--starts" not in argv else args.starts
    from tqdm import tqdm
    rows, low = [], []
    try:
        for scene, map_arg in tqdm([resolve_map(m) for m in maps], desc="table2 scenes"):
            for method in args.methods:
                run_dir = run_method(method, map_arg, starts, args.seed, args.runs / scene / method, args.run_arg)
                episodes = load_episodes(run_dir)
                rows.append(summarise(scene, method, episodes))
                low += _guard.guard_lines(f"{scene} {method}", episodes)
    except (RuntimeError, FileNotFoundError) as err:
        print(f"table2_exploration: {err}", file=sys.stderr)
        return 2
    guard = _guard.report(low, len(rows))
    print(guard)
    args.out.mkdir(parents=True, exist_ok=True)
    command = ("python -m experiments.table2_exploration " + shlex.join(argv)).strip()
    (args.out / "table2_exploration.md").write_text(markdown(rows, args.methods, command, args.seed, starts, guard))
    write_csv(rows, args.out / "table2_exploration.csv")
    print(f"wrote {args.out / 'table2_exploration.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
