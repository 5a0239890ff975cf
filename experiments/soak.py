"""Soak test (issue 18 item 4): hundreds of `roomseg run` episodes, some killed and resumed, and the books checked.

    python -m experiments.soak [--episodes 500] [--minutes M] [--out DIR] [--seed S] [--results DIR]

Not run in CI (it takes an hour or more on a 2-core machine); ``tests/test_soak.py`` checks its
bookkeeping functions on synthetic run folders.

Design
------
* **Jobs.** The plan is a cycle of five job templates, repeated until ``--episodes`` episodes are
  planned: apartment / office at ``--batch 16`` (32 starts), apartment / office at ``--batch 4`` (16
  starts), and one ``--batch 1`` job (4 starts, apartment and office in turn). Every job is one
  ``roomseg run`` SUBPROCESS on a procedural scene (``procedural:<kind>:seed=N:clutter=0.7``: closed
  doors, door-like furniture, windows and dark panels come with the generator), with odometry and
  depth noise (``env.motion_noise_m``, ``env.turn_noise_deg``, ``env.depth_noise``), the default door
  source (the detector) and a short step budget (``--max-steps``). Development scene seeds: apartments
  2036 / 2043 / 2056, offices 2100 / 2111 / 2130 / 2133 (disjoint from the figure sets: demo 11-15, suite
  300-309, Table II 700s, dev 101-112); they share one size bucket per kind, so that the programs
  compiled by the first job of each batch size are loaded from the compilation cache by the others.
* **Kills.** A seeded fraction of the jobs (``--kill-fraction``) is killed with SIGKILL (the process
  group) at a seeded random moment of the attempt (uniform over 10-90 % of its expected duration,
  learnt from the attempts that ran without a kill, so it may land in start-up, compilation, a
  rollout or an episode write), then resumed with the very same command; a job may be killed up to
  three times and is resumed until it exits 0. A kill planned after the attempt's end does not happen.
* **Watching.** Every 0.5 s the subprocess tree's resident memory (``VmRSS`` of ``/proc/<pid>/status``,
  the process and its descendants) and the number of finished episode folders are sampled.
* **Checks per job** (:func:`check_run`): a non-zero exit other than our kills is a crash (the log
  tail is kept); an attempt past 2.5 x its expected time + 2 min is a hang (its stack dumped with
  py-spy where it is on PATH, then killed; the job is not resumed, not even by a resumed soak: its
  episodes left are missing); every episode folder exactly once (``episode_<k>`` for k < starts, no
  duplicate id, no extra, no ``*.tmp`` leftover, ``metrics.json`` episode ids unique and equal to the
  folder's);
  episodes finished before a kill are not written again by the resume (same inode and mtime);
  ``summary.json`` counts every episode; NaN anywhere in the JSON files and float arrays of the
  episodes (metrics, labels, topology, rooms, trajectory, coverage) and the summary; terminations
  (``stuck`` counted apart, and listed with the episode ids).
* **Memory over time.** Per job the peak RSS; per configuration (kind, batch, starts) a linear fit of
  the peak RSS over the job order (growth over the soak), and per attempt a fit of RSS against the
  episodes finished after the first one (growth within one process).
* **Resume exactness.** For up to ``--exact`` killed-and-resumed jobs (one per batch size first), the
  same command runs uninterrupted at another batch size into another folder, and ``labels.npy``,
  ``topology.json`` and ``trajectory.json`` of every episode must be byte-identical (the batch
  invariance promise); ``metrics.json`` is compared without ``wall_s``.
* **Outputs.** ``RESULTS/soak.md`` (tables, the command, machine, date) and ``RESULTS/soak.json`` (every
  job's record). Run folders and logs stay under ``--out``; the soak's own state
  (``OUT/soak_state.json``) lets the same command resume an interrupted soak: finished jobs are kept,
  the job it was in runs again from the start; once every job is done the command only rewrites the
  report.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

APARTMENT_SEEDS = (2036, 2043, 2056)
OFFICE_SEEDS = (2100, 2111, 2130, 2133)
CLUTTER = 0.7
NOISE = {"env.motion_noise_m": 0.02, "env.turn_noise_deg": 1.0, "env.depth_noise": 0.01}
# (kind, batch, starts); kind None: apartment and office in turn
TEMPLATES = (("apartment", 16, 32), ("office", 16, 32), ("apartment", 4, 16), ("office", 4, 16), (None, 1, 4))
COMPARED = ("labels.npy", "topology.json", "trajectory.json")
MAX_KILLS = 3
HANG_FACTOR, HANG_SLACK_S = 2.5, 120.0   # an attempt past 2.5 x its expected time + 2 min is a hang
POLL_S = 0.5
EPISODE_RE = re.compile(r"^episode_(\d+)$")


# ----------------------------------------------------------------------------- the plan

@dataclass
class JobSpec:
    """One ``roomseg run`` job of the soak."""

    name: str
    kind: str
    scene_seed: int
    starts: int
    batch: int
    seed: int
    max_steps: int
    kills: int = 0            # planned SIGKILLs before the job is let finish

    @property
    def map_spec(self) -> str:
        return f"procedural:{self.kind}:seed={self.scene_seed}:clutter={CLUTTER}"

    @property
    def group(self) -> str:
        """The configuration the memory trend is fitted over."""
        return f"{self.kind} b{self.batch} x{self.starts}"


def plan_jobs(episodes: int, seed: int, max_steps: tuple[int, int], kill_fraction: float) -> list[JobSpec]:
    """The job list: :data:`TEMPLATES` in turn until ``episodes`` episodes are planned (the last job
    is cut to fit); scene seeds, step budgets and kills drawn from ``seed``."""
    rng = np.random.default_rng([seed, 18])
    jobs, total, counters = [], 0, {"apartment": 0, "office": 0}
    i = 0
    while total < episodes:
        kind, batch, starts = TEMPLATES[i % len(TEMPLATES)]
        if kind is None:
            kind = ("apartment", "office")[(i // len(TEMPLATES)) % 2]
        seeds = APARTMENT_SEEDS if kind == "apartment" else OFFICE_SEEDS
        scene_seed = seeds[counters[kind] % len(seeds)]
        counters[kind] += 1
        starts = min(starts, episodes - total)
        kills = 0
        if rng.random() < kill_fraction:
            kills = 1
            while kills < MAX_KILLS and rng.random() < 0.4:
                kills += 1
        jobs.append(JobSpec(name=f"job{i:03d}", kind=kind, scene_seed=scene_seed, starts=starts, batch=batch,
                            seed=int(seed) * 1000 + i, max_steps=int(rng.integers(max_steps[0], max_steps[1] + 1)),
                            kills=kills))
        total += starts
        i += 1
    return jobs


def run_argv(spec: JobSpec, out: Path, batch: int | None = None) -> list[str]:
    """The ``roomseg run`` arguments of a job (``batch``: another batch size, for the exactness check)."""
    argv = ["run", "--map", spec.map_spec, "--starts", str(spec.starts), "--seed", str(spec.seed),
            "--max-steps", str(spec.max_steps), "--batch", str(batch or spec.batch), "--out", str(out), "--quiet"]
    for k, v in NOISE.items():
        argv += ["--set", f"{k}={v}"]
    return argv


# ----------------------------------------------------------------------------- watching a subprocess

def tree_rss_kb(pid: int) -> int:
    """Resident memory (kB) of a process and its descendants, from ``/proc``; 0 once it is gone."""
    total, todo, seen = 0, [pid], set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
                    break
            for task in Path(f"/proc/{p}/task").iterdir():
                todo += [int(c) for c in (task / "children").read_text().split()]
        except (OSError, ValueError):
            continue
    return total


def count_finished(run_dir: Path) -> int:
    """Episode folders already renamed into place (the temporary ones do not count)."""
    try:
        return sum(1 for e in os.scandir(run_dir) if EPISODE_RE.match(e.name) and e.is_dir())
    except OSError:
        return 0


def episode_stamps(run_dir: Path) -> dict[str, list[int]]:
    """{episode folder: [inode, mtime_ns]} of the finished episodes (to show a resume leaves them alone)."""
    out = {}
    if run_dir.is_dir():
        for e in os.scandir(run_dir):
            if EPISODE_RE.match(e.name) and e.is_dir():
                st = e.stat()
                out[e.name] = [st.st_ino, st.st_mtime_ns]
    return out


def run_attempt(argv: list[str], run_dir: Path, log: Path, kill_at_s: float | None, on_poll=None,
                timeout_s: float | None = None) -> dict:
    """One subprocess ``python -m roomseg_jax.cli ARGV``; SIGKILL to its process group at ``kill_at_s``
    seconds (None: never). Samples RSS and finished episodes every :data:`POLL_S`; returns the record.
    An attempt still running after ``timeout_s`` is a hang: its Python stack is dumped beside the log
    (``py-spy dump``, where py-spy is on PATH), then it is killed."""
    log.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.pop("ROOMSEG_TRACEBACK", None)
    before = count_finished(run_dir)
    t0 = time.monotonic()
    samples, killed, hung = [], False, False
    with open(log, "wb") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "roomseg_jax.cli", *argv], stdout=fh, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
        try:
            while proc.poll() is None:
                t = time.monotonic() - t0
                done = count_finished(run_dir)
                samples.append([round(t, 2), tree_rss_kb(proc.pid), done])
                if on_poll is not None:
                    on_poll(done)
                if kill_at_s is not None and t >= kill_at_s and not killed:
                    killed = _killpg(proc.pid)
                if timeout_s is not None and t >= timeout_s and not (killed or hung):
                    dump_stack(proc.pid, log.with_suffix(".hang.txt"))
                    hung = _killpg(proc.pid)
                time.sleep(POLL_S)
        finally:                                   # the soak itself interrupted: take the job down with it
            if proc.poll() is None and not (killed or hung):
                _killpg(proc.pid)
        rc = proc.wait()
    wall = time.monotonic() - t0
    tail = log.read_text(errors="replace").splitlines()[-15:]
    return dict(rc=rc, killed=killed, hung=hung, kill_at_s=round(kill_at_s, 2) if killed else None, wall_s=round(wall, 2),
                episodes_before=before, episodes_after=count_finished(run_dir),
                peak_rss_mb=round(max((s[1] for s in samples), default=0) / 1024, 1),
                rss_per_episode_mb=rss_episode_slope(samples), samples=downsample(samples, 2.0),
                log=str(log), log_tail=tail if rc != 0 and not (killed or hung) else [])


def dump_stack(pid: int, path: Path):
    """``py-spy dump --pid PID`` into ``path`` (nothing where py-spy is not on PATH)."""
    exe = shutil.which("py-spy")
    if exe:
        try:
            res = subprocess.run([exe, "dump", "--pid", str(pid)], capture_output=True, text=True, timeout=60)
            path.write_text(res.stdout + res.stderr)
        except (OSError, subprocess.SubprocessError) as e:
            path.write_text(f"py-spy failed: {e!r}\n")


def _killpg(pid: int) -> bool:
    """SIGKILL to the process group of ``pid`` (a job started in its own session); False if it is gone."""
    try:
        os.killpg(pid, signal.SIGKILL)
        return True
    except ProcessLookupError:
        return False


def downsample(samples: list, every_s: float) -> list:
    """Samples [t, rss_kb, episodes] thinned to one per ``every_s`` (rss in MB), the last one kept."""
    out, next_t = [], -1.0
    for i, (t, kb, done) in enumerate(samples):
        if t >= next_t or i == len(samples) - 1:
            out.append([t, round(kb / 1024, 1), done])
            next_t = t + every_s
    return out


def rss_episode_slope(samples: list) -> float | None:
    """MB of RSS per finished episode, fitted over the samples after the first episode of the attempt
    was written (growth within one process); None with fewer than three episodes in that span."""
    if not samples:
        return None
    first = samples[0][2]
    tail = [s for s in samples if s[2] > first and s[1] > 0]
    if len(tail) < 3 or tail[-1][2] - tail[0][2] < 3:
        return None
    x = np.array([s[2] for s in tail], float)
    y = np.array([s[1] for s in tail], float) / 1024
    return round(float(np.polyfit(x, y, 1)[0]), 3)


# ----------------------------------------------------------------------------- the books

def check_exactly_once(run_dir: Path, expected: int) -> dict:
    """Every episode of a finished run written exactly once: ``episode_<k>`` for each k < expected, no
    two folders of one id (``episode_3`` and ``episode_03``), none beyond, no ``*.tmp`` left anywhere,
    and each ``metrics.json`` holding its own folder's episode id, no id twice."""
    ids, names, tmp, bad_ids, metric_ids = {}, [], [], [], []
    for p in sorted(run_dir.rglob("*")):
        if ".tmp" in p.name:
            tmp.append(str(p.relative_to(run_dir)))
    for p in sorted(run_dir.iterdir()):
        m = EPISODE_RE.match(p.name)
        if not (m and p.is_dir()):
            continue
        k = int(m.group(1))
        ids.setdefault(k, []).append(p.name)
        names.append(p.name)
        try:
            mid = json.loads((p / "metrics.json").read_text()).get("episode")
        except (OSError, ValueError):
            bad_ids.append(f"{p.name}: no readable metrics.json")
            continue
        metric_ids.append(mid)
        if mid != k:
            bad_ids.append(f"{p.name}: metrics episode {mid}")
    duplicates = sorted(v for k, v in ids.items() if len(v) > 1)
    dup_metric = sorted({i for i in metric_ids if metric_ids.count(i) > 1}, key=str)
    missing = [k for k in range(expected) if k not in ids]
    extra = sorted(k for k in ids if k >= expected)
    ok = not (duplicates or dup_metric or missing or extra or tmp or bad_ids)
    return dict(ok=ok, folders=len(names), expected=expected, missing=missing, extra=extra,
                duplicates=duplicates, duplicate_metric_ids=dup_metric, bad_ids=bad_ids, tmp=tmp)


def _nan_paths(obj, where: str):
    """JSON paths holding NaN (a float, or a string 'nan')."""
    if isinstance(obj, float) and math.isnan(obj):
        yield where
    elif isinstance(obj, str) and obj.strip().lower() == "nan":
        yield where
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield from _nan_paths(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _nan_paths(v, f"{where}[{i}]")


def find_nans(run_dir: Path) -> list[str]:
    """'file: where' for each NaN in the episodes' JSON files and float ``.npy`` arrays and in the run's
    summary.json (``labels.npy`` is int32: a float dtype there is reported too)."""
    found = []
    files = [run_dir / "summary.json"] if (run_dir / "summary.json").is_file() else []
    for d in sorted(run_dir.iterdir()):
        if EPISODE_RE.match(d.name) and d.is_dir():
            files += sorted(d.glob("*.json")) + sorted(d.glob("*.npy"))
    for f in files:
        rel = str(f.relative_to(run_dir))
        try:
            if f.suffix == ".json":
                found += [f"{rel}: {w}" for w in _nan_paths(json.loads(f.read_text()), "$")]
                continue
            a = np.load(f, allow_pickle=False)
        except (OSError, ValueError) as e:
            found.append(f"{rel}: unreadable ({e})")
            continue
        if f.name == "labels.npy" and a.dtype != np.int32:
            found.append(f"{rel}: dtype {a.dtype}, expected int32")
        if np.issubdtype(a.dtype, np.floating) and np.isnan(a).any():
            found.append(f"{rel}: {int(np.isnan(a).sum())} NaN of {a.size}")
    return found


def stuck_episodes(run_dir: Path) -> list[dict]:
    """The episodes that ended "stuck": id, steps, coverage ratio, rooms found."""
    out = []
    for f in sorted(run_dir.glob("episode_*/metrics.json"), key=lambda f: int(f.parent.name.split("_")[1])):
        try:
            m = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if m.get("termination") == "stuck":
            out.append(dict(episode=m.get("episode"), steps=m.get("steps"),
                            coverage=round(m.get("coverage_ratio", float("nan")), 3), rooms=m.get("n_rooms_found")))
    return out


def terminations(run_dir: Path) -> dict[str, int]:
    """{termination reason: episodes} over the run's metrics.json files."""
    out = {}
    for f in sorted(run_dir.glob("episode_*/metrics.json")):
        try:
            t = json.loads(f.read_text()).get("termination", "?")
        except (OSError, ValueError):
            t = "unreadable metrics.json"
        out[t] = out.get(t, 0) + 1
    return out


def check_rewrites(stamps: list[dict], final: dict) -> list[str]:
    """Episodes finished before a kill whose folder changed afterwards (recomputed or rewritten)."""
    changed = set()
    for snap in stamps:
        changed |= {name for name, st in snap.items() if final.get(name) != st}
    return sorted(changed)


def summary_count(run_dir: Path) -> int | None:
    """``summary.json``'s episode count (None where it is missing or unreadable)."""
    try:
        return int(json.loads((run_dir / "summary.json").read_text())["episodes"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_run(run_dir: Path, expected: int, stamps: list[dict]) -> dict:
    """The books of one finished run folder (see the module docstring)."""
    once = check_exactly_once(run_dir, expected)
    rewritten = check_rewrites(stamps, episode_stamps(run_dir))
    return dict(exactly_once=once, rewritten_after_kill=rewritten, summary_episodes=summary_count(run_dir),
                nan=find_nans(run_dir), terminations=terminations(run_dir))


def compare_runs(a: Path, b: Path, expected: int, files=COMPARED) -> dict:
    """Byte comparison of ``files`` of every episode of two runs; ``metrics.json`` without ``wall_s``."""
    diff, metric_diff = [], []
    for k in range(expected):
        ea, eb = a / f"episode_{k}", b / f"episode_{k}"
        for name in files:
            fa, fb = ea / name, eb / name
            if not (fa.is_file() and fb.is_file()) or fa.read_bytes() != fb.read_bytes():
                diff.append(f"episode_{k}/{name}")
        try:
            ma, mb = (json.loads((e / "metrics.json").read_text()) for e in (ea, eb))
            ma.pop("wall_s", None), mb.pop("wall_s", None)
            if ma != mb:
                metric_diff.append(f"episode_{k}: " + ", ".join(sorted(k2 for k2 in set(ma) | set(mb)
                                                                       if ma.get(k2) != mb.get(k2))))
        except (OSError, ValueError):
            metric_diff.append(f"episode_{k}: metrics.json missing")
    return dict(identical=not diff, differing=diff, metrics_identical=not metric_diff, metrics_differing=metric_diff)


def memory_trend(jobs: list[dict]) -> dict:
    """Per configuration group: the peak RSS of its jobs in soak order and a linear fit (MB per job,
    and the growth over the group's jobs as % of the mean peak)."""
    groups = {}
    for j in jobs:
        if j.get("peak_rss_mb"):
            groups.setdefault(j["group"], []).append(j["peak_rss_mb"])
    out = {}
    for g, peaks in groups.items():
        y = np.asarray(peaks, float)
        slope = float(np.polyfit(np.arange(len(y)), y, 1)[0]) if len(y) >= 2 else None
        growth = None if slope is None else slope * (len(y) - 1) / y.mean() * 100
        out[g] = dict(jobs=len(y), peaks_mb=peaks, mean_mb=round(float(y.mean()), 1),
                      slope_mb_per_job=None if slope is None else round(slope, 2),
                      growth_pct=None if growth is None else round(growth, 1))
    return out


# ----------------------------------------------------------------------------- running the soak

class Estimates:
    """Expected duration of an attempt per batch size: seconds per episode of the whole attempt
    (start-up and compilation included), the mean over the attempts that ran a job from its first
    episode to its end without a kill; before one ran, figures measured on 2 shared cores."""

    DEFAULT_S_PER_EPISODE = {1: 17.0, 4: 7.0, 16: 10.0}

    def __init__(self):
        self.seen = {}

    def attempt_s(self, spec: JobSpec, remaining: int) -> float:
        seen = self.seen.get(spec.batch)
        per = float(np.mean(seen)) if seen else self.DEFAULT_S_PER_EPISODE.get(spec.batch, 10.0)
        return 20.0 + per * remaining

    def learn(self, rec: dict):
        """Learns from a finished job's record (its clean attempts from episode 0)."""
        for a in rec["attempts"]:
            if a["rc"] == 0 and not a["killed"] and a["episodes_before"] == 0 and a["episodes_after"]:
                self.seen.setdefault(rec["batch"], []).append(a["wall_s"] / a["episodes_after"])


def run_job(spec: JobSpec, out: Path, est: Estimates, on_poll=None) -> dict:
    """Runs one job to completion (kills and resumes as planned); returns its record with the checks."""
    run_dir = out / "runs" / spec.name
    argv = run_argv(spec, run_dir)
    rng = np.random.default_rng([spec.seed, 9])
    attempts, stamps, kills_left, crashes = [], [], spec.kills, 0
    while True:
        remaining = spec.starts - count_finished(run_dir)
        expect = est.attempt_s(spec, remaining)
        kill_at = float(rng.uniform(0.1, 0.9) * expect) if kills_left else None
        a = run_attempt(argv, run_dir, out / "logs" / f"{spec.name}_a{len(attempts)}.log", kill_at, on_poll,
                        timeout_s=HANG_FACTOR * expect + HANG_SLACK_S)
        attempts.append(a)
        if a["hung"]:           # deterministic episodes: a resume would hang again
            break
        if a["killed"]:
            kills_left -= 1
            stamps.append(episode_stamps(run_dir))
            continue
        if a["rc"] == 0:
            break
        crashes += 1
        stamps.append(episode_stamps(run_dir))
        if crashes >= 3:
            break
    rec = dict(asdict(spec), map=spec.map_spec, group=spec.group, command="roomseg " + shlex.join(argv),
               attempts=attempts, kills_done=sum(a["killed"] for a in attempts), crashes=crashes,
               hangs=sum(a["hung"] for a in attempts),
               completed=attempts[-1]["rc"] == 0 and not attempts[-1]["killed"],
               wall_s=round(sum(a["wall_s"] for a in attempts), 1),
               peak_rss_mb=max(a["peak_rss_mb"] for a in attempts))
    rec.update(check_run(run_dir, spec.starts, stamps))
    est.learn(rec)
    return rec


def run_exactness(rec: dict, out: Path) -> dict:
    """The killed-and-resumed job ``rec`` again, uninterrupted, at another batch size; byte comparison."""
    spec = JobSpec(**{k: rec[k] for k in JobSpec.__dataclass_fields__})
    batch = 4 if spec.batch != 4 else 16
    ref_dir = out / "runs" / f"{spec.name}_ref_b{batch}"
    shutil.rmtree(ref_dir, ignore_errors=True)        # left by an interrupted soak: the reference must run whole
    argv = run_argv(spec, ref_dir, batch=batch)
    a = run_attempt(argv, ref_dir, out / "logs" / f"{spec.name}_ref_b{batch}.log", None)
    res = dict(job=spec.name, batch=spec.batch, ref_batch=batch, kills=rec["kills_done"], rc=a["rc"],
               wall_s=a["wall_s"], command="roomseg " + shlex.join(argv))
    res.update(compare_runs(out / "runs" / spec.name, ref_dir, spec.starts) if a["rc"] == 0 else
               dict(identical=False, differing=["reference run failed"], log_tail=a["log_tail"]))
    return res


def pick_exactness(rec: dict, done: list[dict], limit: int) -> bool:
    """Whether the job ``rec`` gets a reference run: killed, complete, and (one per batch size first)
    within ``limit`` reference runs."""
    if not (rec["completed"] and rec["kills_done"] and len(done) < limit):
        return False
    batches = {d["batch"] for d in done}
    return rec["batch"] not in batches or len(batches) >= 3


def load_state(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {"jobs": {}, "exactness": []}


def save_state(path: Path, state: dict):
    tmp = path.with_name(path.name + ".part")
    tmp.write_text(json.dumps(state, indent=1))
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- the report

def machine() -> dict:
    """CPU, cores, memory, load, Python and git revision of the machine the soak ran on."""
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else "?"
    mem = next((ln.split()[1] for ln in Path("/proc/meminfo").read_text().splitlines() if ln.startswith("MemTotal")), 0)
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "-uno"], capture_output=True, text=True).stdout)
    except OSError:
        rev, dirty = "?", False
    return dict(cpu=cpu, cores=os.cpu_count(), mem_gb=round(int(mem) / 2**20, 1), load=os.getloadavg(),
                python=platform.python_version(), platform=platform.platform(), git=rev + (" (dirty tree)" if dirty else ""))


def totals(jobs: list[dict], exact: list[dict]) -> dict:
    """The soak's figures over all jobs."""
    term = {}
    for j in jobs:
        for t, n in j["terminations"].items():
            term[t] = term.get(t, 0) + n
    return dict(
        jobs=len(jobs), episodes=sum(j["exactly_once"]["folders"] for j in jobs),
        episodes_requested=sum(j["starts"] for j in jobs), completed_jobs=sum(j["completed"] for j in jobs),
        kills=sum(j["kills_done"] for j in jobs), killed_jobs=sum(bool(j["kills_done"]) for j in jobs),
        attempts=sum(len(j["attempts"]) for j in jobs), crashes=sum(j["crashes"] for j in jobs),
        hangs=sum(j.get("hangs", 0) for j in jobs),
        nan=sum(len(j["nan"]) for j in jobs), stuck=term.get("stuck", 0), terminations=term,
        exactly_once_ok=sum(j["exactly_once"]["ok"] for j in jobs),
        rewritten_after_kill=sum(len(j["rewritten_after_kill"]) for j in jobs),
        summary_ok=sum(j["summary_episodes"] == j["starts"] for j in jobs),
        exactness_runs=len(exact), exactness_identical=sum(e["identical"] for e in exact),
        exactness_episodes=sum(e.get("episodes", 0) for e in exact),
        max_peak_rss_mb=max((j["peak_rss_mb"] for j in jobs), default=0),
        wall_s=round(sum(j["wall_s"] for j in jobs) + sum(e["wall_s"] for e in exact), 1))


def markdown(report: dict) -> str:
    t, m = report["totals"], report["machine"]
    per_ep = {}
    for j in report["jobs"]:
        per_ep.setdefault(j["batch"], []).extend(a["rss_per_episode_mb"] for a in j["attempts"]
                                                 if a["rss_per_episode_mb"] is not None)
    lines = [
        "# Soak: `roomseg run` under kills, resumes, noise and several batch sizes (issue 18 item 4)", "",
        f"Command: `{report['command']}`" + (
            f" (this soak ran in {len(report['invocations'])} invocations of the command, each resuming the "
            "last; see soak.json)" if len(report["invocations"]) > 1 else ""), "",
        f"Date: {report['date']} (finished {report['finished']}); soak wall time {report['soak_wall_s'] / 60:.1f} min.", "",
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['mem_gb']} GB, load average at start "
        f"{report['load_start'][0]:.1f} (shared with other work), Python {m['python']}, git {m['git']}.", "",
        f"Scenes: procedural apartments seeds {', '.join(map(str, APARTMENT_SEEDS))} and offices seeds "
        f"{', '.join(map(str, OFFICE_SEEDS))}, clutter {CLUTTER}; noise "
        + ", ".join(f"`{k}={v}`" for k, v in NOISE.items()) + "; door source: the detector (default); "
        f"step budgets {report['args']['max_steps']}.", "",
        "| figure | value |", "|---|---:|",
        f"| episodes written / requested | {t['episodes']} / {t['episodes_requested']} |",
        f"| jobs (completed) | {t['jobs']} ({t['completed_jobs']}) |",
        f"| subprocess attempts | {t['attempts']} |",
        f"| kill -9 (jobs killed) | {t['kills']} ({t['killed_jobs']}) |",
        f"| crashes (non-zero exits other than the kills) | {t['crashes']} |",
        f"| hangs (attempts past 2.5 x their expected time + 2 min, killed) | {t['hangs']} |",
        f"| NaN found (metrics, labels, topology, rooms, trajectory, coverage, summary) | {t['nan']} |",
        f"| stuck episodes | {t['stuck']} |",
        "| terminations | " + ", ".join(f"{k}: {v}" for k, v in sorted(t["terminations"].items())) + " |",
        f"| runs with every episode exactly once (no missing / duplicate / extra / .tmp) | {t['exactly_once_ok']} / {t['jobs']} |",
        f"| episodes rewritten by a resume | {t['rewritten_after_kill']} |",
        f"| summary.json counts every episode | {t['summary_ok']} / {t['jobs']} |",
        f"| resume exactness: killed runs byte-identical to an uninterrupted run at another batch | "
        f"{t['exactness_identical']} / {t['exactness_runs']} runs ({t['exactness_episodes']} episodes) |",
        f"| peak RSS, largest job | {t['max_peak_rss_mb']:.0f} MB |",
    ]
    for b, v in sorted(per_ep.items()):
        if v:
            lines.append(f"| RSS growth within a process, batch {b} (fit per attempt, MB per finished episode) | "
                         f"median {np.median(v):+.2f}, range {min(v):+.2f} .. {max(v):+.2f} ({len(v)} attempts) |")
    lines += ["", "## Memory over the soak (peak RSS per job, by configuration)", "",
              "| configuration | jobs | mean peak MB | slope MB / job | growth over the soak | peaks MB |",
              "|---|---:|---:|---:|---:|---|"]
    for g, r in report["memory"].items():
        lines.append(f"| {g} | {r['jobs']} | {r['mean_mb']:.0f} | {_fmt(r['slope_mb_per_job'])} | "
                     f"{_fmt(r['growth_pct'], '%')} | {', '.join(f'{p:.0f}' for p in r['peaks_mb'])} |")
    lines += ["", "## Resume exactness", "", "| job | batch (killed run) | kills | reference batch | episodes | "
              "labels / topology / trajectory identical | metrics identical (w/o wall_s) |", "|---|---:|---:|---:|---:|---|---|"]
    for e in report["exactness"]:
        lines.append(f"| {e['job']} | {e['batch']} | {e['kills']} | {e['ref_batch']} | {e.get('episodes', 0)} | "
                     f"{'yes' if e['identical'] else 'NO: ' + ', '.join(e['differing'][:5])} | "
                     f"{'yes' if e.get('metrics_identical') else 'NO'} |")
    lines += ["", "## Jobs", "", "| job | scene | batch | starts | max steps | kills | attempts | wall s | peak RSS MB | "
              "exactly once | NaN | terminations |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---|"]
    for j in report["jobs"]:
        lines.append(f"| {j['name']} | {j['kind']} {j['scene_seed']} | {j['batch']} | {j['starts']} | {j['max_steps']} | "
                     f"{j['kills_done']} | {len(j['attempts'])} | {j['wall_s']:.0f} | {j['peak_rss_mb']:.0f} | "
                     f"{'yes' if j['exactly_once']['ok'] else 'NO'} | {len(j['nan'])} | "
                     + ", ".join(f"{k}: {v}" for k, v in sorted(j["terminations"].items())) + " |")
    lines += ["", "## Stuck episodes (termination \"stuck\": runner.max_idle / runner.max_unmoved goals in a row without a move)", "",
              "| job | command | episodes (steps, coverage) |", "|---|---|---|"]
    for j in report["jobs"]:
        if j.get("stuck"):
            lines.append(f"| {j['name']} | `{j['command']}` | " + ", ".join(
                f"{e['episode']} ({e['steps']}, {e['coverage']:.0%})" for e in j["stuck"]) + " |")
    problems = [f"- {j['name']}: {p}" for j in report["jobs"] for p in _problems(j)]
    lines += ["", "## Problems", ""] + (problems or ["none"])
    if report.get("unfinished"):
        lines += ["", f"Stopped at the time limit with {report['unfinished']} planned jobs not run; the same "
                  "command resumes the soak (finished jobs are kept)."]
    lines += ["", f"Every job's record (attempts, kill moments, RSS samples, checks): `{report['json']}`."]
    return "\n".join(lines) + "\n"


def _fmt(v, unit=""):
    return "-" if v is None else f"{v:+.1f}{unit}"


def _problems(j: dict) -> list[str]:
    out = [f"crash, attempt {i}: rc {a['rc']}: {' / '.join(a['log_tail'][-3:])}"
           for i, a in enumerate(j["attempts"]) if a["rc"] != 0 and not (a["killed"] or a.get("hung"))]
    out += [f"hang, attempt {i}: killed after {a['wall_s']:.0f} s with {a['episodes_after']} / {j['starts']} "
            f"episodes written (stack: {Path(a['log']).with_suffix('.hang.txt')}); command: `{j['command']}`"
            for i, a in enumerate(j["attempts"]) if a.get("hung")]
    once = j["exactly_once"]
    if not once["ok"]:
        out.append("exactly-once: " + json.dumps({k: v for k, v in once.items() if v and k not in ("ok", "folders", "expected")}))
    out += [f"NaN: {n}" for n in j["nan"][:5]]
    out += [f"rewritten after a kill: {', '.join(j['rewritten_after_kill'])}"] if j["rewritten_after_kill"] else []
    return out


# ----------------------------------------------------------------------------- main

def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--episodes", type=int, default=500, help="episodes to run (default 500)")
    p.add_argument("--minutes", type=float, default=None, help="start no new job after this many minutes")
    p.add_argument("--out", type=Path, default=Path("runs/soak"), help="run folders, logs, soak state (default runs/soak)")
    p.add_argument("--results", type=Path, default=Path("results"), help="where soak.md / soak.json go")
    p.add_argument("--seed", type=int, default=0, help="seed of the plan, the kills and the episodes")
    p.add_argument("--max-steps", type=int, nargs=2, default=(150, 200), metavar=("LO", "HI"),
                   help="step budget per job, drawn in [LO, HI] (default 150 200)")
    p.add_argument("--kill-fraction", type=float, default=0.4, help="fraction of jobs killed with SIGKILL")
    p.add_argument("--exact", type=int, default=3, help="killed jobs rerun uninterrupted at another batch size")
    return p.parse_args(argv)


def main(argv=None) -> int:
    from tqdm import tqdm
    args = parse_args(argv)
    signal.signal(signal.SIGINT, signal.default_int_handler)      # also when started in the background
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))       # unwinds: the running job is killed too
    command = "python -m experiments.soak " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    state_path = out / "soak_state.json"
    state = load_state(state_path)
    state.setdefault("date", datetime.datetime.now().isoformat(timespec="seconds"))
    state.setdefault("load_start", os.getloadavg())
    state.setdefault("invocations", []).append(dict(command=command, start=datetime.datetime.now().isoformat(timespec="seconds")))
    jobs = plan_jobs(args.episodes, args.seed, tuple(args.max_steps), args.kill_fraction)
    t0, est = time.monotonic(), Estimates()
    done_eps = sum(state["jobs"][j.name]["starts"] for j in jobs if j.name in state["jobs"])
    bar = tqdm(total=sum(j.starts for j in jobs), initial=done_eps, unit="ep", desc="soak", mininterval=2.0)
    unfinished = 0
    for spec in jobs:
        old = state["jobs"].get(spec.name)
        if old is not None and {k: old[k] for k in JobSpec.__dataclass_fields__} == asdict(spec) and (
                old["completed"] or old.get("hangs")):       # a hang would come back: deterministic episodes
            est.learn(old)
            continue
        if args.minutes is not None and time.monotonic() - t0 > args.minutes * 60:
            unfinished += 1
            continue
        shutil.rmtree(out / "runs" / spec.name, ignore_errors=True)   # left by an interrupted soak: run it whole
        base = bar.n
        bar.set_postfix_str(f"{spec.name} {spec.kind} b{spec.batch} x{spec.starts}" + (" kill" if spec.kills else ""))
        rec = run_job(spec, out, est, on_poll=lambda d, base=base: bar.update(max(0, base + d - bar.n)) or None)
        bar.update(base + spec.starts - bar.n)
        state["jobs"][spec.name] = rec
        if pick_exactness(rec, state["exactness"], args.exact):
            bar.set_postfix_str(f"{spec.name} reference run")
            state["exactness"].append(dict(run_exactness(rec, out), episodes=spec.starts))
        save_state(state_path, state)
    bar.close()
    recs = [state["jobs"][j.name] for j in jobs if j.name in state["jobs"]]
    for r in recs:
        r["stuck"] = stuck_episodes(out / "runs" / r["name"])
    state["soak_wall_s"] = state.get("soak_wall_s", 0) + time.monotonic() - t0
    save_state(state_path, state)
    report = dict(command=command, invocations=state["invocations"], date=state["date"], finished=datetime.datetime.now().isoformat(timespec="seconds"),
                  soak_wall_s=state["soak_wall_s"], load_start=state["load_start"], machine=machine(),
                  args={k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
                  totals=totals(recs, state["exactness"]), memory=memory_trend(recs),
                  exactness=state["exactness"], unfinished=unfinished, json=str(args.results / "soak.json"), jobs=recs)
    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / "soak.json").write_text(json.dumps(report, indent=1))
    (args.results / "soak.md").write_text(markdown(report))
    t = report["totals"]
    print(f"soak: {t['episodes']} / {t['episodes_requested']} episodes, {t['crashes']} crashes, {t['nan']} NaN, "
          f"{t['stuck']} stuck, exactly once {t['exactly_once_ok']} / {t['jobs']} runs, exactness "
          f"{t['exactness_identical']} / {t['exactness_runs']}; {args.results / 'soak.md'}")
    bad = t["crashes"] or t["nan"] or t["exactly_once_ok"] < t["jobs"] or t["exactness_identical"] < t["exactness_runs"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
