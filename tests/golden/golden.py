"""Episode hashes that a behaviour-preserving change must keep (issue 15's check).

``python tests/golden/golden.py record FILE.json [--cases NAME ...]`` runs each case through the
``roomseg`` command line into a scratch folder and records the sha256 of every episode's
``labels.npy``, ``topology.json`` and ``trajectory.json``; ``check FILE.json`` runs them again and
lists every file whose hash changed. The command line is the stable interface, so the same script
works before and after a restructure. ``FULL`` is the whole set (about 10 minutes on 2 cores);
``CI`` is the subset that ``tests/test_golden.py`` checks on every run.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import tempfile
from pathlib import Path

HASHED = ("labels.npy", "topology.json", "trajectory.json")


def _run(spec: str, starts: int, seed: int, *extra: str) -> list[str]:
    return ["run", "--map", f"procedural:{spec}", "--starts", str(starts), "--seed", str(seed), *extra]


# name -> roomseg argv (without --out). Development scenes only (apartments / offices 101-109).
CASES = {
    "demo": ["demo"],
    "office101_detector": _run("office:seed=101", 2, 0, "--door-source", "detector"),
    "office102_detector": _run("office:seed=102", 2, 1, "--door-source", "detector"),
    "apartment103_wfd": _run("apartment:seed=103", 1, 2, "--method", "wfd"),
    "apartment103_ffd": _run("apartment:seed=103", 1, 2, "--method", "ffd"),
    "apartment104_gt": _run("apartment:seed=104", 2, 3, "--door-source", "gt"),
    "apartment104_rays": _run("apartment:seed=104", 1, 3, "--door-source", "rays"),
    # the CI subset: short budgets, one small scene
    "ci_rays": _run("apartment:seed=105", 2, 4, "--door-source", "rays", "--max-steps", "120"),
    "ci_gt": _run("apartment:seed=105", 1, 4, "--door-source", "gt", "--max-steps", "120"),
    "ci_wfd": _run("apartment:seed=105", 1, 4, "--method", "wfd", "--max-steps", "120"),
}
FULL = [k for k in CASES if not k.startswith("ci_")] + [k for k in CASES if k.startswith("ci_")]
CI = [k for k in CASES if k.startswith("ci_")]


def hashes_of(run_dir: Path) -> dict[str, str]:
    """{"episode_<k>/<file>": sha256} of every hashed file of a run folder."""
    out = {}
    for f in sorted(run_dir.glob("episode_*/*")):
        if f.name in HASHED:
            out[f"{f.parent.name}/{f.name}"] = hashlib.sha256(f.read_bytes()).hexdigest()
    return out


def run_case(name: str, scratch: Path) -> dict[str, str]:
    from roomseg_jax.cli import main as roomseg
    out = scratch / name
    argv = CASES[name] + ["--out", str(out)]
    if roomseg(argv) != 0:
        raise RuntimeError(f"roomseg {' '.join(argv)} failed")
    got = hashes_of(out)
    if not got:
        raise RuntimeError(f"roomseg {' '.join(argv)} wrote no episode")
    return got


def compare(expected: dict, got: dict) -> list[str]:
    """The differences, one line each (empty: identical)."""
    lines = []
    for case in expected:
        e, g = expected[case], got.get(case, {})
        for key in sorted(set(e) | set(g)):
            if e.get(key) != g.get(key):
                lines.append(f"{case}/{key}: {e.get(key, 'missing')[:12]} -> {g.get(key, 'missing')[:12]}")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["record", "check"])
    ap.add_argument("file", type=Path)
    ap.add_argument("--cases", nargs="+", choices=list(CASES))
    ap.add_argument("--scratch", type=Path, help="keep the runs here (default: a temporary folder)")
    a = ap.parse_args(argv)
    expected = json.loads(a.file.read_text()) if a.action == "check" else {}
    names = a.cases or (list(expected) if expected else FULL)
    with tempfile.TemporaryDirectory() as tmp:
        scratch = a.scratch or Path(tmp)
        got = {n: run_case(n, scratch) for n in names}
    if a.action == "record":
        a.file.parent.mkdir(parents=True, exist_ok=True)
        a.file.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
        print(f"recorded {sum(map(len, got.values()))} hashes of {len(got)} cases in {a.file}")
        return 0
    diff = compare({n: expected[n] for n in names}, got)
    print("\n".join(diff) if diff else f"identical: {sum(map(len, got.values()))} hashes of {len(got)} cases")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
