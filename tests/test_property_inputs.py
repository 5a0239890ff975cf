"""Property test of the command line's input contract (issue 39), with ``hypothesis``.

Generated: command lines of ``roomseg segment``, ``run`` and ``demo`` (options right and wrong), small
maps (8- / 16-bit PNG, PGM with any maxval, furnished variants, ground truths), map_server YAMLs
(resolution, thresholds, mode, negate, origin), ``--config`` YAMLs (keys, typos, deep nesting,
aliases), ``--set`` values and output folders (new, empty, holding a user's files, a file, ``''``,
the current folder, a run of another command). Each runs in-process through ``cli.main`` in a fresh
sandbox folder, and must:

* end with exit code 0 or 2, never an internal error (1) or a traceback;
* on 2: print exactly one line on stderr, ``roomseg <cmd>: error: ...``, naming an option, a file
  or an environment variable, and change nothing on disk;
* on 0: create, change or remove no file outside the run folder's manifest (``run_folder``; as it
  was before the command or after it: ``--fresh`` removes what the old one listed).

The episode runner is replaced by a stub that writes nothing (an episode takes seconds to compile
and run, and its outputs are the runner's tests' business): everything before it runs for real,
from the argument parser to the scene, the starts and the run folder's fingerprint and manifest.
A fixed example count keeps it inside CI's budget (``EXAMPLES``; derandomized: the same examples
every run).
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from roomseg_jax import cli
from roomseg_jax import run_folder as RF

EXAMPLES = 80

# ----------------------------------------------------------------------------- generated inputs
sizes = st.tuples(st.integers(12, 48), st.integers(12, 48))


@st.composite
def grids(draw):
    """uint8[H, W]: walls (0) around a room the robot fits in (most maps), plus up to three free
    rectangles (255) anywhere."""
    h, w = draw(sizes)
    g = np.zeros((h, w), np.uint8)
    if draw(st.integers(0, 3)):
        g[2:-2, 2:-2] = 255
    for _ in range(draw(st.integers(0, 3))):
        r0, c0 = draw(st.integers(0, h - 2)), draw(st.integers(0, w - 2))
        r1, c1 = draw(st.integers(r0 + 1, h)), draw(st.integers(c0 + 1, w))
        g[r0:r1, c0:c1] = 255
    return g


def write_image(path: Path, g: np.ndarray, form: str) -> Path:
    if form == "png8":
        cv2.imwrite(str(path.with_suffix(".png")), g)
        return path.with_suffix(".png")
    if form == "png16":
        cv2.imwrite(str(path.with_suffix(".png")), g.astype(np.uint16) * 257)
        return path.with_suffix(".png")
    maxval = {"pgm255": 255, "pgm1023": 1023, "pgm100": 100}[form]
    samples = np.round(g.astype(np.float64) * maxval / 255).astype(">u2" if maxval > 255 else np.uint8)
    p = path.with_suffix(".pgm")
    p.write_bytes(f"P5\n{g.shape[1]} {g.shape[0]}\n{maxval}\n".encode() + samples.tobytes())
    return p


forms = st.sampled_from(["png8", "png16", "pgm255", "pgm1023", "pgm100"])
numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5), st.just("abc"),
                    st.sampled_from([0.05, 0.1, 0.196, 0.65, 1.0, 0.0, -1.0]))
map_server = st.fixed_dictionaries({}, optional={
    "resolution": numbers, "free_thresh": numbers, "occupied_thresh": numbers,
    "mode": st.sampled_from(["trinary", "scale", "raw", "bogus", 3]), "negate": st.sampled_from([0, 1, 2, "x"]),
    "origin": st.sampled_from([[0, 0, 0], [1.5, -2.0], "here", [0, float("nan"), 0], [1, 2, 3, 4]])})
config_values = st.one_of(st.integers(-3, 50), st.floats(allow_nan=True, allow_infinity=True), st.booleans(),
                          st.text("abc.", max_size=4), st.none())
config_keys = st.sampled_from(["frontier.eps_cells", "frontier.eps_cell", "policy.max_escapes", "eps_cells",
                               "runner.step_budget", "runner.door_source", "env.turn_deg", "nav.inflate_cells",
                               "nonsense", "runner.min_room_m2"])


@st.composite
def config_texts(draw):
    kind = draw(st.sampled_from(["flat", "nested", "deep", "alias", "junk"]))
    if kind == "deep":
        n = draw(st.integers(20, 200))
        return "frontier: " + "[" * n + "]" * n + "\n"
    if kind == "alias":
        n = draw(st.integers(1, 9))
        lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1]"] + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 8)}]"
                                                        for i in range(1, n)]
        return "\n".join(lines) + f"\nfrontier.eps_cells: *a{n - 1}\n"
    if kind == "junk":
        return draw(st.sampled_from(["[1, 2", "frontier: {eps_cells: ", "- a\n- b\n", "42\n", ": :\n", ""]))
    items = draw(st.dictionaries(config_keys, config_values, max_size=3))
    if kind == "flat":
        return "".join(f"{k}: {v!r}\n" if isinstance(v, str) else f"{k}: {'null' if v is None else v}\n"
                       for k, v in items.items())
    return "".join(f"{k.split('.')[0]}:\n  {k.split('.')[-1]}: {v}\n" for k, v in items.items() if "." in k)


def furnished(g: np.ndarray, r: int, c: int) -> np.ndarray:
    """``g`` with one 3 x 3 piece of furniture (dark) at (r, c) (clipped to the map)."""
    f = g.copy()
    f[r:r + 3, c:c + 3] = 0
    return f


FIELDS = ("map", "furniture", "gt", "yaml", "config", "sets", "out", "resolution", "params", "starts", "seed",
          "max_steps")


@st.composite
def cases(draw):
    """One command line. A third of the examples have every field right, the others one to three
    fields wrong, so that every stage (the checks, the scene, the folder, the writing) is reached."""
    command = draw(st.sampled_from(["segment", "segment", "run", "run", "run", "demo"]))
    bad = set() if draw(st.integers(0, 2)) == 0 else set(draw(st.lists(st.sampled_from(FIELDS), min_size=1,
                                                                         max_size=3)))

    def pick(name, good, wrong):
        return draw(wrong if name in bad else good)

    h, w = draw(sizes)
    room = np.zeros((h, w), np.uint8)
    room[2:-2, 2:-2] = 255
    g = pick("map", st.just(room), grids())
    at = st.tuples(st.integers(0, h - 1), st.integers(0, w - 1))
    return dict(command=command, map=g, form=draw(forms),
                furniture=pick("furniture", st.none() | at.map(lambda rc: furnished(g, *rc)), grids()),
                gt=pick("gt", st.none() | st.just(g), grids()),
                yaml=pick("yaml", st.none() | st.just({"resolution": 0.05, "origin": [0, 0, 0]}), map_server),
                config=pick("config", st.none() | st.just("frontier:\n  eps_cells: 6\n"), config_texts()),
                sets=pick("sets", st.sampled_from([[], ["policy.max_escapes=2"]]),
                          st.lists(st.builds(lambda k, v: f"{k}={v}", config_keys, config_values), min_size=1,
                                   max_size=2)),
                out=pick("out", st.sampled_from(["new", "empty", "nested_new", "segment_run"]),
                         st.sampled_from(["users", "file", "blank", "cwd"])),
                fresh=draw(st.booleans()),
                method=draw(st.sampled_from(["morphological", "distance", "voronoi", "passages"])),
                resolution=pick("resolution", st.sampled_from([None, "0.05"]),
                                st.sampled_from(["0", "-1", "1000", "nan", "0.1"])),
                params=pick("params", st.just([]), st.lists(st.sampled_from(
                    ["lower_m2=1", "upper_m2=-2", "lower_m2=500", "x=1", "iterations=3", "upper_m2=inf"]),
                    min_size=1, max_size=2)),
                starts=pick("starts", st.sampled_from(["1", "2"]), st.sampled_from(["0", "-3", "10001"])),
                seed=pick("seed", st.sampled_from(["0", "7"]), st.sampled_from(["-1", "x"])),
                max_steps=pick("max_steps", st.sampled_from([None, "12", "30"]),
                               st.sampled_from(["1", "11", "0"])),
                door_source=draw(st.sampled_from(["rays", "gt", "rays"])))


# ----------------------------------------------------------------------------- the sandbox
def snapshot(root: Path) -> dict:
    return {str(p.relative_to(root)): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*"))}


def build(case: dict, box: Path) -> list[str]:
    """Writes the case's files into ``box``; returns the argv."""
    m = write_image(box / "map", case["map"], case["form"])
    if case["yaml"] is not None and case["command"] == "run":
        fields = dict(case["yaml"], image=m.name)
        (box / "map.yaml").write_text("".join(f"{k}: {v!r}\n" if isinstance(v, str) else f"{k}: {v}\n"
                                              for k, v in fields.items()))
        m = box / "map.yaml"
    out = {"new": "out", "empty": "out", "users": "out", "file": "notes.txt", "blank": "", "cwd": ".",
           "nested_new": "a/b/out", "segment_run": "out"}[case["out"]]
    (box / "notes.txt").write_text("the user's notes\n")
    if case["out"] in ("empty", "users", "segment_run"):
        (box / "out").mkdir()
    if case["out"] == "users":
        (box / "out" / "episode_notes.txt").write_text("mine\n")
        (box / "out" / "labels.png").write_bytes(b"my picture")
    if case["out"] == "segment_run":
        RF.write_manifest(box / "out", ["labels.npy", "labels.png"])
        (box / "out" / "labels.npy").write_bytes(b"old")
    c = case["command"]
    argv = [c]
    if c == "segment":
        argv += ["--method", case["method"], "--map", str(m)]
        if case["gt"] is not None:
            argv += ["--gt", str(write_image(box / "gt", case["gt"], "png8"))]
        if case["resolution"] is not None:
            argv += ["--resolution", case["resolution"]]
        for p in case["params"]:
            argv += ["--param", p]
    else:
        if c == "run":
            argv += ["--map", str(m), "--starts", case["starts"], "--seed", case["seed"], "--quiet"]
            if case["furniture"] is not None and m.suffix != ".yaml":
                argv += ["--furniture", str(write_image(box / "furn", case["furniture"], "png8"))]
            if case["gt"] is not None:
                argv += ["--gt", str(write_image(box / "gt", case["gt"], "png8"))]
        else:
            argv += ["--scenes", "1", "--starts", "1" if case["starts"] == "2" else case["starts"]]
        argv += ["--door-source", case["door_source"]]
        if case["max_steps"] is not None:
            argv += ["--max-steps", case["max_steps"]]
        if case["config"] is not None:
            (box / "cfg.yaml").write_text(case["config"])
            argv += ["--config", str(box / "cfg.yaml")]
        for s in case["sets"]:
            argv += ["--set", s]
        if case["fresh"]:
            argv += ["--fresh"]
    return argv + ["--out", out]


NAMES = re.compile(r"--[a-z]|argument |ROOMSEG_|JAX_PLATFORMS|XLA_FLAGS|/")


@pytest.fixture(scope="module")
def stubbed():
    """The episode runner of run and demo replaced by one that writes nothing."""
    import roomseg_jax.backends as backends
    import roomseg_jax.methods as methods
    mp = pytest.MonkeyPatch()
    mp.setattr(backends, "run_episodes", lambda *a, **k: ([], []))
    mp.setattr(methods, "run_batches", lambda *a, **k: ([], []))
    yield
    mp.undo()


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture])
@given(case=cases())
def test_every_input_is_run_or_refused_in_one_line(case, stubbed, capfd):
    here = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="roomseg-prop-") as tmp:
        box = Path(tmp)
        argv = build(case, box)
        before = snapshot(box)
        listed_before = RF.owned(box / argv[-1])
        os.chdir(box)
        try:
            try:
                rc = cli.main(argv)
            except SystemExit as e:              # argparse
                rc = e.code
        finally:
            os.chdir(here)
        out, err = capfd.readouterr()
        after = snapshot(box)
        event(f"{argv[0]} exit {rc}")
        assert rc in (0, 2), (argv, rc, err)
        assert "Traceback" not in out + err and "internal error" not in err, (argv, err)
        if rc == 2:
            lines = err.strip().splitlines()
            event(re.sub(r"[/'\[].*", "", lines[0])[:60] if lines else "none")
            assert len(lines) == 1, (argv, err)
            assert lines[0].startswith(f"roomseg {argv[0]}: error: "), (argv, lines)
            assert NAMES.search(lines[0]), (argv, lines)
            assert after == before, (argv, "a refused command changed files")
            return
        out_dir = Path(argv[-1])
        listed = listed_before | RF.owned(box / out_dir)     # --fresh removes what the manifest listed
        changed = {p for p in set(before) | set(after) if before.get(p) != after.get(p)}
        for p in changed:
            rel = Path(p)
            inside = rel.parts[:len(out_dir.parts)] == out_dir.parts and len(rel.parts) > len(out_dir.parts)
            parents = [str(Path(*out_dir.parts[:i])) for i in range(1, len(out_dir.parts) + 1)]
            assert inside and rel.parts[len(out_dir.parts)] in listed or p in parents, (argv, p, sorted(listed))
