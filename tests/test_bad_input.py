"""The bad-input corpus (issue 18): every case is refused before any work with exit code 2, exactly
one line on stderr that names the problem, no traceback anywhere, and an existing output folder left
byte-identical. Most cases call ``roomseg_jax.cli.main`` in-process (``capfd`` sees what C code
writes to the file descriptors too); a few run in a subprocess to check that the rejection comes
before jax / torch are imported and takes about a second. No episode runs here."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from roomseg_jax import cli
from roomseg_jax.commands import _validate as V

ROOT = Path(__file__).resolve().parents[1]
WEIGHTS = ROOT / "detector" / "weights"


# ----------------------------------------------------------------------------- inputs
def _png(path: Path, img) -> str:
    assert cv2.imwrite(str(path), img), path
    return str(path)


def _png_header(path: Path, w: int, h: int) -> str:
    """A PNG whose header says w x h (8-bit gray) and holds no pixel data: a size check must refuse
    it from the header, before any decoding."""
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    chunk = struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk)
    return str(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Small good and bad input files (the good map: 60 x 80 px, one 2.5 x 3.5 m room)."""
    d = tmp_path_factory.mktemp("inputs")
    good = np.zeros((60, 80), np.uint8)
    good[5:-5, 5:-5] = 255
    f = {"dir": d, "good": _png(d / "good.png", good), "gt": _png(d / "good_gt.png", good)}
    f["furniture"] = _png(d / "good_furn.png", good)
    f["small"] = _png(d / "small.png", good[:30, :30])
    f["black"] = _png(d / "black.png", np.zeros((60, 80), np.uint8))
    gt_off = np.zeros((60, 80), np.uint8)
    gt_off[0:4, :] = 255                       # a 320 px "room" where the map has walls only
    f["gt_off"] = _png(d / "gt_off.png", gt_off)
    one = np.zeros((60, 80), np.uint8)
    one[30, 40] = 255
    f["one_pixel"] = _png(d / "one_pixel.png", one)
    pockets = np.zeros((60, 80), np.uint8)
    pockets[10:14, 10:14] = 255
    pockets[30:34, 40:44] = 255
    f["pockets"] = _png(d / "pockets.png", pockets)
    f["sixteen"] = _png(d / "sixteen.png", good.astype(np.uint16))
    f["white_rgb"] = _png(d / "white_rgb.png", np.full((60, 80, 3), 255, np.uint8))   # a colour GT, no room
    broken = d / "broken"                          # an ipa map whose GT beside it is not an image
    broken.mkdir()
    f["broken"] = _png(broken / "m.png", good)
    (broken / "m_gt_segmentation.png").write_text("not an image")
    (d / "zero.png").write_bytes(b"")
    f["zero"] = str(d / "zero.png")
    (d / "text.png").write_text("this is not an image\n")
    f["text"] = str(d / "text.png")
    f["huge"] = _png_header(d / "huge.png", 8000, 8000)
    (d / "folder.png").mkdir()
    f["folder"] = str(d / "folder.png")
    yamls = {"bad": "image: good.png\nresolution: [0.05\n",
             "noimage": "image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
             "nores": "image: good.png\norigin: [0, 0, 0]\n",
             "negres": "image: good.png\nresolution: -1\norigin: [0, 0, 0]\n",
             "good": "image: good.png\nresolution: 0.05\norigin: [0, 0, 0]\n"}
    for name, text in yamls.items():
        (d / f"{name}.yaml").write_text(text)
        f[f"yaml_{name}"] = str(d / f"{name}.yaml")
    (d / "cfg_bad.yaml").write_text("frontier:\n  eps_cells: [1, 2\n")
    f["cfg_bad"] = str(d / "cfg_bad.yaml")
    (d / "cfg_typo.yaml").write_text("frontier:\n  eps_cell: 7\n")
    f["cfg_typo"] = str(d / "cfg_typo.yaml")
    (d / "cfg_old.yaml").write_text("passages:\n  window_cells: 7\n")   # a key renamed by issue 38
    f["cfg_old"] = str(d / "cfg_old.yaml")
    (d / "a_file").write_text("a file, not a folder\n")
    f["a_file"] = str(d / "a_file")
    # detector weights: a tampered copy (one flipped byte) and a copy without its manifest
    tampered = d / "tampered"
    tampered.mkdir()
    data = bytearray((WEIGHTS / "door_detector.pt").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (tampered / "door_detector.pt").write_bytes(bytes(data))
    shutil.copy(WEIGHTS / "manifest.json", tampered / "manifest.json")
    f["tampered"] = str(tampered / "door_detector.pt")
    bare = d / "bare"
    bare.mkdir()
    shutil.copy(WEIGHTS / "door_detector.pt", bare / "door_detector.pt")
    f["no_manifest"] = str(bare / "door_detector.pt")
    return f


@pytest.fixture
def existing(tmp_path):
    """An output folder that already holds things: a sentinel, a previous run's episode, its run files
    (with a fingerprint of another run), a render output and a detector-eval JSON."""
    out = tmp_path / "existing"
    (out / "episode_0").mkdir(parents=True)
    (out / "sentinel.txt").write_text("keep me\n")
    (out / "episode_0" / "metrics.json").write_text(json.dumps({"precision": 0.5}))
    np.save(out / "episode_0" / "labels.npy", np.arange(12, dtype=np.int32).reshape(3, 4))
    (out / "summary.json").write_text("{}\n")
    (out / V.FINGERPRINT).write_text(json.dumps({"parts": {"seed": 99}}))
    (out / "panel.png").write_bytes(b"an earlier panel")
    (out / "figures.json").write_text("{}\n")
    return out


def snapshot(folder: Path) -> dict:
    """{relative path: sha256 of the bytes, or 'dir'} of everything under ``folder``."""
    return {str(p.relative_to(folder)): "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*"))}


def rejected(capfd, argv: list[str], want: str, folder: Path | None = None, command: str | None = None) -> str:
    """Runs ``roomseg argv`` in-process and checks the rejection contract; returns the line."""
    before = snapshot(folder) if folder is not None else None
    try:
        rc = cli.main(argv)
    except SystemExit as e:                    # argparse
        rc = e.code
    out, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2, (rc, out, err)
    assert len(lines) == 1, err
    assert "Traceback" not in out + err
    assert lines[0].startswith(f"roomseg {command or argv[0]}: error: "), lines[0]
    assert want in lines[0], lines[0]
    if folder is not None:
        assert snapshot(folder) == before, "the output folder changed"
    return lines[0]


# ----------------------------------------------------------------------------- roomseg run
# (case, argv after "run", expected text). {name} is a file of the `files` fixture; OUT the folder.
RUN_CASES = [
    ("map_missing", ["--map", "{dir}/nope.png"], "--map {dir}/nope.png: no such file"),
    ("map_folder", ["--map", "{folder}"], "is a folder, expected an image or YAML file"),
    ("map_zero_bytes", ["--map", "{zero}"], "not a readable image"),
    ("map_text_as_png", ["--map", "{text}"], "not a readable image"),
    ("map_all_black", ["--map", "{black}"], "no free pixel"),
    ("map_8000x8000", ["--map", "{huge}"], "over the cap of 8,000,000 (raise it with --max-pixels N"),
    ("map_over_max_pixels", ["--map", "{good}", "--max-pixels", "1000"], "over the cap of 1,000"),
    ("max_pixels_zero", ["--map", "{good}", "--max-pixels", "0"], "--max-pixels 0: expected at least 1"),
    ("furniture_size", ["--map", "{good}", "--furniture", "{small}"], "must be the same size"),
    ("furniture_missing", ["--map", "{good}", "--furniture", "{dir}/nope.png"], "--furniture"),
    ("gt_size", ["--map", "{good}", "--gt", "{small}"], "must be the same size"),
    ("gt_no_rooms", ["--map", "{good}", "--gt", "{black}"], "--gt {black}: holds no room"),
    ("gt_rooms_off_the_map", ["--map", "{good}", "--gt", "{gt_off}"], "no room of the ground truth lies on"),
    ("gt_text", ["--map", "{good}", "--gt", "{text}"], "--gt {text}: not a readable image"),
    ("starts_zero", ["--map", "{good}", "--starts", "0"], "--starts must be at least 1"),
    ("starts_huge", ["--map", "{good}", "--starts", "100000"], "--starts 100000: expected 1..10000"),
    ("starts_not_int", ["--map", "{good}", "--starts", "many"], "argument --starts: invalid int value"),
    ("seed_negative", ["--map", "{good}", "--seed", "-1"], "--seed -1: expected 0..2147483647"),
    ("batch_zero", ["--map", "{good}", "--batch", "0"], "--batch must be at least 1"),
    ("budget_zero", ["--map", "{good}", "--max-steps", "0"], "step budget"),
    ("start_text", ["--map", "{good}", "--start", "north"], "--start 'north': expected X,Y"),
    ("start_nan", ["--map", "{good}", "--start", "nan,1"], "expected X,Y or X,Y,THETA"),
    ("method_unknown", ["--map", "{good}", "--method", "nbv"], "argument --method: invalid choice"),
    ("procedural_seed_abc", ["--map", "procedural:apartment:seed=abc"], "field seed='abc': expected an integer"),
    ("procedural_kind", ["--map", "procedural:castle"], "kind must be one of apartment, office"),
    ("procedural_clutter", ["--map", "procedural:office:clutter=2"], "field clutter='2': expected a number in [0, 1]"),
    ("procedural_field", ["--map", "procedural:apartment:colour=red"], "unknown field 'colour=red'"),
    ("procedural_with_gt", ["--map", "procedural:apartment", "--gt", "{gt}"], "do not apply to a procedural"),
    ("yaml_syntax", ["--map", "{yaml_bad}"], "not valid YAML (line 3, column 1"),
    ("yaml_missing_image", ["--map", "{yaml_noimage}"], "image {dir}/missing.pgm: no such file"),
    ("yaml_no_resolution", ["--map", "{yaml_nores}"], "missing required field 'resolution'"),
    ("yaml_negative_resolution", ["--map", "{yaml_negres}"], "field resolution=-1: expected a positive number"),
    ("yaml_with_furniture", ["--map", "{yaml_good}", "--furniture", "{good}"], "applies to ipa PNG maps only"),
    ("yaml_gt_no_rooms", ["--map", "{yaml_good}", "--gt", "{white_rgb}"], "--gt {white_rgb}: holds no room"),
    ("yaml_gt_size", ["--map", "{yaml_good}", "--gt", "{small}"], "must be the same size"),
    ("config_missing", ["--map", "{good}", "--config", "{dir}/nope.yaml"], "--config {dir}/nope.yaml: no such file"),
    ("config_syntax", ["--map", "{good}", "--config", "{cfg_bad}"], "not valid YAML (line 3, column 1"),
    ("set_no_value", ["--map", "{good}", "--set", "frontier.eps_cells"], "expected KEY=VALUE"),
    ("baseline_with_doors", ["--map", "{good}", "--method", "wfd", "--door-source", "gt"],
     "does not apply to --method wfd"),
    # configuration keys, types and ranges (checked without jax, as the tree checks them)
    ("config_key_typo", ["--map", "{good}", "--config", "{cfg_typo}"], "closest: frontier.eps_cells"),
    ("set_key_typo", ["--map", "{good}", "--set", "frontier.eps=5"], "closest: frontier.eps_cells"),
    ("set_bad_value", ["--map", "{good}", "--set", "runner.door_source=radar"], "door_source"),
    ("set_wrong_type", ["--map", "{good}", "--set", "frontier.eps_cells=abc"], "expected a number, got 'abc'"),
    ("set_bool_as_int", ["--map", "{good}", "--set", "runner.compact_min=yes"], "expected an integer"),
    ("set_out_of_range", ["--map", "{good}", "--set", "runner.min_room_m2=-1"],
     "--set runner.min_room_m2=-1: config section runner: min_room_m2 must be in [0, 1e+06], got -1.0"),
    ("set_not_finite", ["--map", "{good}", "--set", "runner.min_room_m2=.inf"],
     "--set runner.min_room_m2=.inf: config section runner: min_room_m2 must be a finite number in [0, 1e+06], "
     "got inf"),
    ("set_not_finite_pair", ["--map", "{good}", "--set", "env.tall_band_m=[2.35, .inf]"],
     "tall_band_m must be (lo, hi) finite metres"),
    ("set_relation", ["--map", "{good}", "--set", "doors.min_door_width_m=2"],
     "--set doors.min_door_width_m=2: config section doors: door widths: need min_door_width_m < max_door_width_m"),
    ("set_old_key", ["--map", "{good}", "--set", "nav.window_cells=100"],
     "--set 'nav.window_cells=100': config key 'nav.window_cells' was renamed: use nav.plan_window_cells"),
    ("config_old_key", ["--map", "{good}", "--config", "{cfg_old}"],
     "--config {cfg_old}: config key 'passages.window_cells' was renamed: use passages.axis_window_cells"),
    ("set_removed_key", ["--map", "{good}", "--set", "doors.vision_min_points=2"],
     "config key 'doors.vision_min_points' was removed"),
    ("devices_more_than_jax_sees", ["--map", "{good}", "--devices", "64"], "runner.devices=64, but jax sees"),
    # refused once the scene is built (the robot's size against the map)
    ("one_free_pixel", ["--map", "{one_pixel}"], "no place where the robot (radius 0.18 m) fits"),
    ("pockets_smaller_than_the_robot", ["--map", "{pockets}", "--starts", "3"],
     "no place where the robot (radius 0.18 m) fits"),
    ("start_in_wall", ["--map", "{good}", "--start", "0.1,0.1"], "--start 0.1,0.1: the start at cell"),
    ("start_off_the_map", ["--map", "{good}", "--start", "50,50"], "is off the 60x80 map"),
]


@pytest.mark.parametrize("case,argv,want", RUN_CASES, ids=[c[0] for c in RUN_CASES])
def test_run_refuses(case, argv, want, files, existing, capfd):
    argv = [a.format(**files) for a in argv]
    doors = [] if {"--method", "--door-source"} & set(argv) else ["--door-source", "rays"]
    # --fresh: the folder's other run must not hide the problem, and must not be cleared before it is found
    line = rejected(capfd, ["run", *argv, *doors, "--out", str(existing), "--fresh"], want.format(**files), existing)
    assert not re.search(r"\bstart [0-9]+ at\b", line)     # no index of a start the user never gave


def test_run_tampered_or_missing_detector_weights(files, existing, capfd, monkeypatch):
    """The default door source loads the detector: its weights are verified before the first episode."""
    monkeypatch.setenv(V.WEIGHTS_ENV, files["tampered"])
    rejected(capfd, ["run", "--map", files["good"], "--out", str(existing), "--fresh"],
             f"{V.WEIGHTS_ENV} {files['tampered']}: fails verification: sha256", existing)
    monkeypatch.setenv(V.WEIGHTS_ENV, str(Path(files["dir"]) / "gone.pt"))
    rejected(capfd, ["run", "--map", files["good"], "--out", str(existing), "--fresh"], "gone.pt: no such file",
             existing)


def test_run_refuses_an_output_that_cannot_be_a_folder(files, tmp_path, capfd):
    rejected(capfd, ["run", "--map", files["good"], "--out", files["a_file"]], "is a file, expected a folder")
    rejected(capfd, ["run", "--map", files["good"], "--out", files["a_file"] + "/sub"],
             f"cannot be created: {files['a_file']} is a file")
    rejected(capfd, ["run", "--map", files["good"], "--out", "/proc/sys/roomseg_out"],
             "cannot be created: /proc/sys is not writable")
    rejected(capfd, ["run", "--map", files["good"], "--out", "/proc/sys"], "folder is not writable")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only-mode folder")
def test_run_refuses_a_folder_without_write_permission(files, tmp_path, capfd):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        rejected(capfd, ["run", "--map", files["good"], "--out", str(ro)], "folder is not writable", ro)
    finally:
        ro.chmod(0o755)


# ----------------------------------------------------------------------------- run folders
def _args(argv):
    return cli.build_parser("run").parse_args(["run", *argv])


def _start_run(out: Path, argv) -> None:
    """What ``roomseg run`` writes before its first episode: the fingerprint (and, here, an episode)."""
    from roomseg_jax.commands import run
    args = _args(argv + ["--out", str(out)])
    V.write_fingerprint(out, run.fingerprint(run.validate(args), run.config_of(args)))
    (out / "episode_0").mkdir()
    (out / "episode_0" / "metrics.json").write_text("{}")


@pytest.mark.parametrize("case,change,want", [
    ("seed", ["--seed", "1"], "(seed differ)"),
    ("map", ["--map", "procedural:office:seed=4"], "(map differ)"),
    ("starts", ["--starts", "2"], "(starts differ)"),
    ("method", ["--method", "wfd"], "(method differ)"),
    ("config", ["--set", "frontier.eps_cells=5"], "(config differ)"),
    ("door_source", ["--door-source", "gt"], "(config, door_source differ)"),
])
def test_a_folder_holding_a_run_with_other_arguments_is_refused(case, change, want, tmp_path, capfd):
    out = tmp_path / "A"
    base = ["--map", "procedural:apartment:seed=3", "--starts", "1", "--door-source", "rays"]
    _start_run(out, base)
    argv = base + change
    if case == "method":
        argv = [a for a in argv if a not in ("--door-source", "rays")]
    line = rejected(capfd, ["run", *argv, "--out", str(out)], want, out)
    assert "--fresh" in line and "new folder" in line


def test_a_folder_holding_the_same_run_resumes_whatever_the_batch(tmp_path):
    """Same arguments (another --batch, the map given by another path) -> accepted; --fresh clears
    the run and nothing else."""
    from roomseg_jax.commands import run
    d = tmp_path / "maps"
    d.mkdir()
    good = np.zeros((60, 80), np.uint8)
    good[5:-5, 5:-5] = 255
    _png(d / "a.png", good)
    _png(d / "b.png", good)                       # the same content under another name
    out = tmp_path / "R"
    _start_run(out, ["--map", str(d / "a.png"), "--starts", "2", "--door-source", "rays"])
    args = _args(["--map", str(d / "b.png"), "--starts", "2", "--door-source", "rays", "--batch", "1",
                  "--out", str(out)])
    V.check_run_folder(out, run.fingerprint(run.validate(args), run.config_of(args)), fresh=False)
    other = _args(["--map", str(d / "a.png"), "--starts", "2", "--door-source", "rays", "--seed", "5",
                   "--out", str(out)])
    with pytest.raises(V.UsageError, match="seed differ"):
        run.validate(other)
    (out / "notes.txt").write_text("mine")
    assert sorted(V.clear_run(out)) == ["episode_0", V.FINGERPRINT]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]   # not a run's: kept
    (out / "notes.txt").unlink()
    run.validate(other)                            # nothing of a run is left to differ from


def test_folders_that_are_not_a_resumable_run_are_refused(files, tmp_path, capfd):
    legacy = tmp_path / "legacy"                   # episodes but no fingerprint
    (legacy / "episode_0").mkdir(parents=True)
    (legacy / "episode_0" / "metrics.json").write_text("{}")
    rejected(capfd, ["run", "--map", files["good"], "--out", str(legacy)], "without run_fingerprint.json", legacy)
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / V.FINGERPRINT).write_text("{not json")
    rejected(capfd, ["run", "--map", files["good"], "--out", str(damaged)], "run_fingerprint.json is damaged", damaged)
    other = tmp_path / "other"                     # somebody's files, no run
    other.mkdir()
    (other / "thesis.tex").write_text("\\begin{document}")
    rejected(capfd, ["run", "--map", files["good"], "--out", str(other)], "is not empty and holds no roomseg run",
             other)


# ----------------------------------------------------------------------------- roomseg segment
SEGMENT_CASES = [
    ("map_missing", ["--map", "{dir}/nope.png"], "--map {dir}/nope.png: no such file"),
    ("map_folder", ["--map", "{folder}"], "is a folder, expected an image"),
    ("map_zero_bytes", ["--map", "{zero}"], "not a readable image"),
    ("map_text_as_png", ["--map", "{text}"], "not a readable image"),
    ("map_all_black", ["--map", "{black}"], "no free pixel"),
    ("map_8000x8000", ["--map", "{huge}"], "over the cap of 8,000,000"),
    ("gt_no_rooms", ["--map", "{good}", "--gt", "{black}"], "holds no room"),
    ("gt_size", ["--map", "{good}", "--gt", "{small}"], "must be the same size"),
    ("gt_missing", ["--map", "{good}", "--gt", "{dir}/nope.png"], "--gt {dir}/nope.png: no such file"),
    ("resolution_zero", ["--map", "{good}", "--resolution", "0"], "--resolution 0.0: expected a positive number"),
    ("resolution_nan", ["--map", "{good}", "--resolution", "nan"], "expected a positive number"),
    ("param_form", ["--map", "{good}", "--param", "x"], "NAME=VALUE"),
    ("param_value", ["--map", "{good}", "--param", "upper_m2=big"], "expected a number, got 'big'"),
    ("param_unknown", ["--map", "{good}", "--param", "upper=5"], "--param upper: not a parameter of voronoi"),
    ("method_unknown", ["--map", "{good}", "--method", "kmeans"], "argument --method: invalid choice"),
]


@pytest.mark.parametrize("case,argv,want", SEGMENT_CASES, ids=[c[0] for c in SEGMENT_CASES])
def test_segment_refuses(case, argv, want, files, existing, capfd):
    argv = [a.format(**files) for a in argv]
    method = [] if "--method" in argv else ["--method", "voronoi"]
    rejected(capfd, ["segment", *method, *argv, "--out", str(existing)], want.format(**files), existing)


def test_segment_refuses_a_file_as_out(files, capfd):
    rejected(capfd, ["segment", "--method", "voronoi", "--map", files["good"], "--out", files["a_file"]],
             "is a file, expected a folder")


# ----------------------------------------------------------------------------- roomseg render
RENDER_CASES = [
    ("size_zero", ["--size", "0"], "--size 0: expected 8..2048 pixels a side"),
    ("size_huge", ["--size", "100000"], "--size 100000: expected 8..2048"),
    ("pose_form", ["--pose", "north"], "--pose 'north': expected ROW,COL,HEADING_DEG"),
    ("pose_off_the_map", ["--pose", "9999,9999,0"], "--pose 9999,9999,0: row 9999, col 9999 is off the 60x80 map"),
    ("pose_in_a_wall", ["--pose", "1,1,0"], "--pose 1,1,0: cell (1, 1) is inside a wall"),
    ("out_no_extension", ["--out", "{out}/panel"], "expected a file name ending .png"),
    ("out_is_a_folder", ["--out", "{out}"], "is a folder, expected a file name"),
    ("out_unwritable", ["--out", "/proc/sys/panel.png"], "cannot be written: /proc/sys is not writable"),
    ("scene_missing", ["--scene", "{dir}/nope.png"], "--scene {dir}/nope.png: no such file"),
    ("scene_seed_abc", ["--scene", "procedural:apartment:seed=abc"], "field seed='abc'"),
    ("scene_yaml_syntax", ["--scene", "{yaml_bad}"], "not valid YAML"),
    ("scene_text_as_png", ["--scene", "{text}"], "not a readable image"),
    ("seed_negative", ["--seed", "-3"], "--seed -3: expected 0.."),
    ("scene_gt_beside_broken", ["--scene", "{broken}"], "its ground truth {dir}/broken/m_gt_segmentation.png: "
                                                       "not a readable image"),
]


@pytest.mark.parametrize("case,argv,want", RENDER_CASES, ids=[c[0] for c in RENDER_CASES])
def test_render_refuses(case, argv, want, files, existing, capfd):
    fill = dict(files, out=str(existing))
    argv = [a.format(**fill) for a in argv]
    scene = [] if "--scene" in argv else ["--scene", files["good"]]
    out = [] if "--out" in argv else ["--out", str(existing / "panel.png")]
    rejected(capfd, ["render", *scene, *out, *argv], want.format(**fill), existing)


def test_render_refuses_a_pose_off_a_procedural_scene(existing, capfd):
    """The scene's size is known only once it is generated: checked before anything is drawn."""
    rejected(capfd, ["render", "--scene", "procedural:apartment:seed=3", "--out", str(existing / "panel.png"),
                     "--pose", "9999,9999,0", "--size", "16"], "is off the", existing)


# ----------------------------------------------------------------------------- roomseg detector-eval
DETECTOR_CASES = [
    ("weights_missing", ["--weights", "{dir}/nope.pt"], "--weights {dir}/nope.pt: no such file"),
    ("weights_tampered", ["--weights", "{tampered}"], "fails verification: sha256"),
    ("weights_no_manifest", ["--weights", "{no_manifest}"], "no manifest.json beside it"),
    ("weights_folder", ["--weights", "{dir}"], "is a folder, expected a weights file"),
    ("door_scenes_zero", ["--door-scenes", "0"], "--door-scenes 0: expected at least 1"),
    ("nothing_to_do", ["--skip-views", "--skip-doors"], "nothing left to evaluate"),
    ("json_is_a_folder", ["--json", "{out}"], "is a folder, expected a file name"),
]


@pytest.mark.parametrize("case,argv,want", DETECTOR_CASES, ids=[c[0] for c in DETECTOR_CASES])
def test_detector_eval_refuses(case, argv, want, files, existing, capfd):
    fill = dict(files, out=str(existing))
    argv = [a.format(**fill) for a in argv]
    rejected(capfd, ["detector-eval", *argv, "--json", str(existing / "figures.json")] if "--json" not in argv
             else ["detector-eval", *argv], want.format(**fill), existing)


def test_detector_eval_takes_the_weights_override_from_the_environment(files, existing, capfd, monkeypatch):
    monkeypatch.setenv(V.WEIGHTS_ENV, files["tampered"])
    rejected(capfd, ["detector-eval", "--skip-views"], f"{V.WEIGHTS_ENV} {files['tampered']}: fails verification",
             existing)


# ----------------------------------------------------------------------------- one reader, no traceback
def test_a_16_bit_map_reads_the_same_for_run_and_segment(files):
    """The one reader: a 16-bit PNG holding 0..255 is the 8-bit map for every command."""
    from roomseg_jax.commands import run, segment
    from roomseg_jax.sim.image_io import read_gray
    eight, sixteen = read_gray(files["good"]), read_gray(files["sixteen"])
    assert cv2.imread(files["sixteen"], cv2.IMREAD_UNCHANGED).dtype == np.uint16
    np.testing.assert_array_equal(sixteen, eight)
    ran = run.validate(_args(["--map", files["sixteen"], "--out", str(Path(files["dir"]) / "o16")]))
    seg = segment.validate(cli.build_parser("segment").parse_args(
        ["segment", "--method", "voronoi", "--map", files["sixteen"], "--out", str(Path(files["dir"]) / "s16")]))
    np.testing.assert_array_equal(ran.map.gray, seg.gray)
    full = (eight.astype(np.uint16) * 257)                     # the same map using the 16-bit range
    np.testing.assert_array_equal(read_gray(_png(Path(files["dir"]) / "full16.png", full)), eight)


def test_an_internal_error_is_one_line_naming_the_log(files, tmp_path, capfd, monkeypatch):
    from roomseg_jax.commands import segment

    def boom(args):
        raise RuntimeError("something broke\ninside")
    monkeypatch.setattr(segment, "main", boom)
    monkeypatch.delenv(cli.TRACEBACK_ENV, raising=False)
    out = tmp_path / "seg"
    out.mkdir()
    rc = cli.main(["segment", "--method", "voronoi", "--map", files["good"], "--out", str(out)])
    _, err = capfd.readouterr()
    lines = err.strip().splitlines()
    assert rc == 1 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("roomseg segment: internal error (RuntimeError: something broke inside)")
    log = Path(lines[0].rsplit("the full log is in ", 1)[1])
    assert log.parent == out and "Traceback" in log.read_text() and "boom" in log.read_text()


# ----------------------------------------------------------------------------- before jax, in a second
PROBE = ("import sys, time; t = time.perf_counter(); from roomseg_jax.cli import main; rc = main(sys.argv[1:]); "
         "print('jax' in sys.modules, 'torch' in sys.modules, round(time.perf_counter() - t, 2)); sys.exit(rc)")


@pytest.fixture(scope="module")
def huge_png(tmp_path_factory):
    """A real 8000 x 8000 PNG (64 M px, 70 kB compressed)."""
    return _png(tmp_path_factory.mktemp("huge") / "huge.png", np.zeros((8000, 8000), np.uint8))


@pytest.mark.parametrize("case", ["run_missing_map", "run_8000x8000", "segment_no_rooms", "render_size_0",
                                  "detector_tampered", "run_set_range", "run_set_inf", "demo_config_range",
                                  "run_devices"])
def test_rejection_comes_before_jax_and_torch(case, files, huge_png, tmp_path):
    """Issue 18: every rejection took 5-9 s because jax and torch were imported first. The figure the
    issue asks for is <= 2 s; the bound here is loose for a slow shared CI machine."""
    argv = {"run_missing_map": ["run", "--map", "nonexist.png", "--starts", "1", "--out", str(tmp_path / "x")],
            "run_8000x8000": ["run", "--map", huge_png, "--out", str(tmp_path / "x")],
            "segment_no_rooms": ["segment", "--method", "voronoi", "--map", files["good"], "--gt", files["black"],
                                 "--out", str(tmp_path / "x")],
            "render_size_0": ["render", "--scene", "procedural:apartment", "--out", str(tmp_path / "p.png"),
                              "--size", "0"],
            "detector_tampered": ["detector-eval", "--weights", files["tampered"]],
            "run_set_range": ["run", "--map", "procedural:apartment", "--set", "runner.min_room_m2=-1",
                              "--out", str(tmp_path / "x")],
            "run_set_inf": ["run", "--map", "procedural:apartment:seed=1", "--set", "runner.min_room_m2=.inf",
                            "--out", str(tmp_path / "x")],
            "demo_config_range": ["demo", "--set", "env.turn_deg=25", "--out", str(tmp_path / "x")],
            "run_devices": ["run", "--map", "procedural:apartment", "--devices", "64", "--out", str(tmp_path / "x")]}[case]
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=str(tmp_path), capture_output=True, text=True,
                          timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    wall = time.perf_counter() - t
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr, proc.stderr
    jax_loaded, torch_loaded, _ = proc.stdout.split()
    assert jax_loaded == "False" and torch_loaded == "False", proc.stdout
    assert wall < 5.0, (wall, proc.stdout)
    assert not (tmp_path / "x").exists()
