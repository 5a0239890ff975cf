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
from roomseg_jax import run_folder as RF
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
    (out / RF.FINGERPRINT).write_text(json.dumps({"parts": {"seed": 99}}))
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
    RF.write_fingerprint(out, run.fingerprint(run.validate(args), run.config_of(args)), entries=run.entries(args))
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
    RF.check_run_folder(out, run.fingerprint(run.validate(args), run.config_of(args)), fresh=False)
    other = _args(["--map", str(d / "a.png"), "--starts", "2", "--door-source", "rays", "--seed", "5",
                   "--out", str(out)])
    with pytest.raises(V.UsageError, match="seed differ"):
        run.validate(other)
    (out / "notes.txt").write_text("mine")
    assert sorted(RF.clear_run(out)) == ["episode_0", RF.FINGERPRINT, RF.MANIFEST]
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
    (damaged / RF.FINGERPRINT).write_text("{not json")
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
    ("resolution_zero", ["--map", "{good}", "--resolution", "0"], "--resolution 0.0: expected metres per pixel in [0.005, 1.0]"),
    ("resolution_nan", ["--map", "{good}", "--resolution", "nan"], "--resolution nan: expected metres per pixel"),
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
    np.testing.assert_array_equal(ran.map.gray >= 250, seg.map.free)   # segment keeps the map (maps.GridMap)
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


# ============================================================================= issue 39
# Never lose a user's file, never report old episodes as new, refuse every bad input before work.
# ----------------------------------------------------------------------------- environment variables
ENV_CASES = [
    ("host_devices_word", {"ROOMSEG_HOST_DEVICES": "two"}, "ROOMSEG_HOST_DEVICES 'two': expected a whole number"),
    ("host_devices_negative", {"ROOMSEG_HOST_DEVICES": "-1"}, "ROOMSEG_HOST_DEVICES '-1': expected a whole number"),
    ("max_pixels_word", {"ROOMSEG_MAX_PIXELS": "lots"}, "ROOMSEG_MAX_PIXELS 'lots': expected a positive integer"),
    ("max_pixels_zero", {"ROOMSEG_MAX_PIXELS": "0"}, "ROOMSEG_MAX_PIXELS '0': expected a positive integer"),
    ("no_cache_word", {"ROOMSEG_NO_CACHE": "perhaps"}, "ROOMSEG_NO_CACHE 'perhaps': expected 0 or 1"),
    ("traceback_word", {"ROOMSEG_TRACEBACK": "please"}, "ROOMSEG_TRACEBACK 'please': expected 0 or 1"),
    ("cache_dir_a_file", {"ROOMSEG_CACHE_DIR": "{a_file}"}, "is a file, expected a folder (the compilation cache)"),
    ("jax_platforms_unknown", {"JAX_PLATFORMS": "quantum"}, "JAX_PLATFORMS 'quantum': unknown platform 'quantum'"),
    ("jax_platforms_cuda", {"JAX_PLATFORMS": "cuda"}, "JAX_PLATFORMS 'cuda': no jax CUDA plugin is installed"),
    ("xla_flags_not_a_flag", {"XLA_FLAGS": "garbage"}, "XLA_FLAGS 'garbage': expected flags of the form --name"),
    ("xla_flags_device_count", {"XLA_FLAGS": "--xla_force_host_platform_device_count=many"},
     "expected a whole number of host devices"),
]


@pytest.mark.parametrize("case,env,want", ENV_CASES, ids=[c[0] for c in ENV_CASES])
def test_environment_variables_are_checked_first(case, env, want, files, existing, capfd, monkeypatch):
    """Each was an internal error, a native abort or silently ignored (issue 39)."""
    if case == "jax_platforms_cuda":
        from roomseg_jax import env_vars
        if env_vars._installed("jax-cuda"):
            pytest.skip("a jax CUDA plugin is installed here")
    for k, v in env.items():
        monkeypatch.setenv(k, v.format(**files))
    rejected(capfd, ["run", "--map", files["good"], "--door-source", "rays", "--out", str(existing), "--fresh"],
             want.format(**files), existing)


def test_an_xla_flag_xla_does_not_know_is_one_line_not_a_native_abort(files, existing, capfd, monkeypatch):
    """XLA aborts the process on an unknown flag (a 94-line dump): a child process asks first."""
    from roomseg_jax import env_vars
    monkeypatch.setattr(env_vars, "_backend_started", lambda: False, raising=False)
    import roomseg_jax.host_devices as hd
    monkeypatch.setattr(hd, "_backend_started", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_no_such_flag_anywhere=1")
    rejected(capfd, ["run", "--map", files["good"], "--door-source", "rays", "--out", str(existing), "--fresh"],
             "XLA_FLAGS '--xla_no_such_flag_anywhere=1': XLA refuses it (Unknown flag", existing)


def test_a_valid_environment_passes_its_check(monkeypatch):
    from roomseg_jax import env_vars
    env = {"ROOMSEG_HOST_DEVICES": "2", "ROOMSEG_NO_CACHE": "off", "ROOMSEG_MAX_PIXELS": "100",
           "JAX_PLATFORMS": "cpu", "XLA_FLAGS": "--xla_force_host_platform_device_count=2", "ROOMSEG_CACHE_DIR": ""}
    env_vars.check(env)                            # no probe: nothing only jax can judge


# ----------------------------------------------------------------------------- bounded YAML
def _deep(levels: int) -> str:
    return "frontier: " + "[" * levels + "]" * levels + "\n"


def _alias_bomb() -> str:
    """360 bytes that expand to 9^9 values (the issue's 58 MB error line)."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]
    return "\n".join(lines) + "\nfrontier.eps_cells: *a8\n"


YAML_CASES = [
    ("config_deep", "--config", _deep(100_000), "nested deeper than 32 levels"),
    ("config_bomb", "--config", _alias_bomb(), "expands to more than 100,000 values once its aliases"),
    ("config_recursive_alias", "--config", "frontier: &a [*a]\n", "holds a recursive alias"),
    ("config_huge", "--config", "# " + "x" * (1 << 20) + "\n", "over the limit of 1,048,576"),
    ("map_yaml_deep", "--map", "image: good.png\nresolution: 0.05\norigin: " + "[" * 5000 + "]" * 5000 + "\n",
     "nested deeper than 32 levels"),
    ("map_yaml_bomb", "--map", "image: good.png\nresolution: 0.05\n" + _alias_bomb(), "expands to more than"),
]


@pytest.mark.parametrize("case,option,text,want", YAML_CASES, ids=[c[0] for c in YAML_CASES])
def test_yaml_input_is_bounded(case, option, text, want, files, existing, capfd):
    path = Path(files["dir"]) / f"{case}.yaml"
    path.write_text(text)
    argv = ["--map", files["good"], "--config", str(path)] if option == "--config" else ["--map", str(path)]
    line = rejected(capfd, ["run", *argv, "--door-source", "rays", "--out", str(existing), "--fresh"], want, existing)
    assert len(line) <= V.MAX_LINE + 40


def test_an_error_line_quoting_a_huge_value_is_bounded(files, existing, capfd):
    value = "[" + ", ".join(["1"] * 20_000) + "]"
    line = rejected(capfd, ["run", "--map", files["good"], "--set", f"frontier.eps_cells={value}",
                            "--out", str(existing), "--fresh"], "--set", existing)
    assert len(line) <= V.MAX_LINE + 40 and " ... " in line


# ----------------------------------------------------------------------------- the map's content
@pytest.fixture(scope="module")
def content(tmp_path_factory):
    """Maps whose content, not their form, is wrong or easy to misread."""
    d = tmp_path_factory.mktemp("content")
    good = np.zeros((60, 80), np.uint8)
    good[5:-5, 5:-5] = 255
    f = {"dir": d, "good": _png(d / "m.png", good)}
    f["covering"] = _png(d / "covering.png", np.where(good > 0, 100, 0).astype(np.uint8))   # furniture everywhere
    beside = d / "beside"
    beside.mkdir()
    f["beside"] = _png(beside / "m.png", good)
    _png(beside / "m_furnitures.png", np.zeros_like(good))
    ten = np.where(good > 0, 1023, 0).astype(">u2")                 # a 10-bit PGM: white is 1023
    (d / "ten.pgm").write_bytes(b"P5\n80 60\n1023\n" + ten.tobytes())
    f["ten"] = str(d / "ten.pgm")
    (d / "ten.yaml").write_text("image: ten.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    f["ten_yaml"] = str(d / "ten.yaml")
    (d / "zero_maxval.pgm").write_bytes(b"P5\n80 60\n0\n" + bytes(80 * 60))
    f["zero_maxval"] = str(d / "zero_maxval.pgm")
    one_room = np.zeros((60, 80), np.uint8)
    one_room[5:-5, 5:-5] = 255
    f["one_room_gt"] = _png(d / "one_room_gt.png", one_room)
    return f


def test_a_10_bit_pgm_is_read_by_its_maxval(content, tmp_path):
    """maxval 1023 was ignored: 'the brightest is 4' (issue 39); map_server scales by maxval."""
    from roomseg_jax.commands import run
    from roomseg_jax.sim.image_io import read_gray
    np.testing.assert_array_equal(read_gray(content["ten"]), read_gray(content["good"]))
    run.validate(_args(["--map", content["ten"], "--out", str(tmp_path / "a")]))
    run.validate(_args(["--map", content["ten_yaml"], "--out", str(tmp_path / "b")]))


def test_a_pgm_of_maxval_zero_is_refused(content, existing, capfd):
    rejected(capfd, ["run", "--map", content["zero_maxval"], "--door-source", "rays", "--out", str(existing),
                     "--fresh"], "not a readable image", existing)


def test_map_server_thresholds_decide_as_map_server_does():
    """A cell with p > occupied_thresh is occupied, even below free_thresh (map_server tests it first)."""
    from roomseg_jax.sim.image_io import ros_free
    img = np.array([[255, 230, 180, 0]], np.uint8)          # p = 0, 0.098, 0.294, 1
    overlap = {"free_thresh": 0.5, "occupied_thresh": 0.05}
    np.testing.assert_array_equal(ros_free(img, overlap), [[True, False, False, False]])
    np.testing.assert_array_equal(ros_free(img, {}), [[True, True, False, False]])


def test_furniture_covering_every_free_cell_is_refused(content, existing, capfd):
    rejected(capfd, ["run", "--map", content["good"], "--furniture", content["covering"], "--door-source", "rays",
                     "--out", str(existing), "--fresh"], "covers every free pixel of the map", existing)


def test_a_furnished_map_beside_a_render_scene_that_covers_every_free_cell_is_refused(content, existing, capfd):
    rejected(capfd, ["render", "--scene", content["beside"], "--out", str(existing / "panel.png")],
             "covers every free pixel of the map", existing)


def test_extrude_says_so_when_furniture_fills_the_floor():
    from roomseg_jax.sim.maps_io import extrude
    free = np.zeros((20, 20), bool)
    free[5:15, 5:15] = True
    with pytest.raises(ValueError, match="furniture covers every free cell"):
        extrude(free, furniture=free)


def test_a_ground_truth_of_one_room_is_warned(content, tmp_path, capfd):
    from roomseg_jax.commands import run
    checked = run.validate(_args(["--map", content["good"], "--gt", content["one_room_gt"], "--out",
                                  str(tmp_path / "r")]))
    _, err = capfd.readouterr()
    assert err == ""                               # printed by run.main once every check passed
    assert [w for w in checked.map.warnings() if w.startswith("--gt ") and "holds 1 room" in w]
    rc = cli.main(["segment", "--method", "morphological", "--map", content["good"], "--gt", content["one_room_gt"],
                   "--out", str(tmp_path / "s")])
    _, err = capfd.readouterr()
    assert rc == 0 and "roomseg segment: warning: --gt" in err and "holds 1 room" in err, err


# ----------------------------------------------------------------------------- parameters that read wrongly
PARAM_CASES = [
    ("run_max_steps_1", ["run", "--map", "{good}", "--max-steps", "1"],
     "--max-steps 1: expected a step budget of at least 12 steps"),
    ("run_budget_by_set", ["run", "--map", "{good}", "--set", "runner.step_budget=5"],
     "--set runner.step_budget=5: expected a step budget of at least 12"),
    ("run_budget_coarser_turns", ["run", "--map", "{good}", "--max-steps", "5", "--set", "env.turn_deg=45"],
     "at least 8 steps"),
    ("demo_max_steps_3", ["demo", "--max-steps", "3"], "--max-steps 3: expected a step budget of at least 12"),
    ("segment_resolution_huge", ["segment", "--method", "voronoi", "--map", "{good}", "--resolution", "1000"],
     "--resolution 1000.0: expected metres per pixel in [0.005, 1.0]"),
    ("segment_resolution_tiny", ["segment", "--method", "voronoi", "--map", "{good}", "--resolution", "1e-9"],
     "expected metres per pixel in [0.005, 1.0]"),
    ("segment_resolution_inf", ["segment", "--method", "voronoi", "--map", "{good}", "--resolution", "inf"],
     "--resolution inf"),
    ("segment_negative_area", ["segment", "--method", "voronoi", "--map", "{good}", "--param", "lower_m2=-5"],
     "--param 'lower_m2=-5': expected a number >= 0"),
    ("segment_negative_count", ["segment", "--method", "morphological", "--map", "{good}", "--param",
                                "iterations=-3"], "expected a number >= 0"),
    ("segment_window_inverted", ["segment", "--method", "distance", "--map", "{good}", "--param", "lower_m2=200"],
     "--param lower_m2=200: expected lower_m2 < upper_m2"),
    ("segment_param_inf", ["segment", "--method", "voronoi", "--map", "{good}", "--param", "upper_m2=inf"],
     "expected a finite number"),
]


@pytest.mark.parametrize("case,argv,want", PARAM_CASES, ids=[c[0] for c in PARAM_CASES])
def test_parameters_that_would_read_wrongly_are_refused(case, argv, want, files, existing, capfd):
    argv = [a.format(**files) for a in argv]
    extra = ["--door-source", "rays", "--fresh"] if argv[0] in ("run", "demo") else []
    rejected(capfd, [*argv, *extra, "--out", str(existing)], want, existing)


def test_segment_says_when_it_finds_no_room(files, tmp_path, capfd):
    rc = cli.main(["segment", "--method", "distance", "--map", files["good"], "--param", "lower_m2=100",
                   "--param", "upper_m2=200", "--out", str(tmp_path / "s")])
    out, err = capfd.readouterr()
    assert rc == 0 and "0 rooms" in out and "roomseg segment: warning: --method distance: no room found" in err


# ----------------------------------------------------------------------------- where a run may go
def _somebodys_folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    (path / "thesis.tex").write_text("\\begin{document}")
    (path / "data").mkdir(exist_ok=True)
    (path / "data" / "x.csv").write_text("1,2\n")
    return path


PLACE_CASES = [
    ("run_empty_out", ["run", "--map", "{good}", "--door-source", "rays", "--fresh", "--out", ""],
     "--out '': an empty path"),
    ("demo_empty_out_fresh", ["demo", "--fresh", "--out", ""], "--out '': an empty path"),
    ("segment_empty_out", ["segment", "--method", "voronoi", "--map", "{good}", "--out", ""], "--out '': an empty"),
    ("run_current_folder", ["run", "--map", "{good}", "--door-source", "rays", "--fresh", "--out", "."],
     "is the current folder and holds"),
    ("demo_current_folder", ["demo", "--fresh", "--out", "."], "is the current folder and holds"),
    ("segment_current_folder", ["segment", "--method", "voronoi", "--map", "{good}", "--out", "."],
     "is the current folder"),
    ("run_home_folder", ["run", "--map", "{good}", "--door-source", "rays", "--fresh", "--out", "{home}"],
     "is your home folder and holds"),
    ("demo_home_folder", ["demo", "--out", "~"], "is your home folder"),
]


@pytest.mark.parametrize("case,argv,want", PLACE_CASES, ids=[c[0] for c in PLACE_CASES])
def test_an_empty_current_or_home_folder_is_no_place_for_a_run(case, argv, want, files, tmp_path, capfd,
                                                               monkeypatch):
    """``roomseg demo --fresh --out ''`` deleted every file of the current folder (issue 39)."""
    here = _somebodys_folder(tmp_path / "work")
    home = _somebodys_folder(tmp_path / "home")
    monkeypatch.chdir(here)
    monkeypatch.setenv("HOME", str(home))
    argv = [os.path.expanduser(a.format(home=home, **files)) if a != "" else a for a in argv]
    rejected(capfd, argv, want, here)
    assert snapshot(home) == snapshot(_somebodys_folder(tmp_path / "ref_home")) | {}


def test_an_empty_current_folder_may_hold_a_run_and_resume_it(tmp_path, monkeypatch):
    from roomseg_jax.commands import run
    monkeypatch.chdir(tmp_path)
    args = _args(["--map", "procedural:apartment:seed=3", "--door-source", "rays", "--out", "."])
    RF.write_fingerprint(".", run.fingerprint(run.validate(args), run.config_of(args)), entries=run.entries(args))
    run.validate(args)                              # it holds this run now: resumable


# ----------------------------------------------------------------------------- --fresh removes only ours
def test_fresh_removes_exactly_the_files_the_run_wrote(tmp_path):
    """A user's ``episode_notes.txt`` and ``episode_9`` folder (not the run's) stay (issue 39)."""
    from roomseg_jax.commands import run
    out = tmp_path / "R"
    args = _args(["--map", "procedural:apartment:seed=3", "--starts", "2", "--door-source", "rays",
                  "--out", str(out), "--fresh"])
    RF.write_fingerprint(out, run.fingerprint(run.validate(args), run.config_of(args)), entries=run.entries(args))
    (out / "episode_9").mkdir(parents=True)      # the user's, added to the run folder later
    (out / "episode_9" / "mine.txt").write_text("mine")
    (out / "episode_notes.txt").write_text("mine")
    for k in (0, 1):
        (out / f"episode_{k}").mkdir()
        (out / f"episode_{k}" / "metrics.json").write_text("{}")
    (out / "summary.json").write_text("{}")
    gone = RF.clear_run(out)
    assert sorted(gone) == ["episode_0", "episode_1", RF.FINGERPRINT, RF.MANIFEST, "summary.json"]
    assert sorted(p.name for p in out.iterdir()) == ["episode_9", "episode_notes.txt"]


def test_fresh_in_a_folder_of_an_older_version_removes_only_episode_folders(tmp_path):
    out = tmp_path / "old"
    (out / "episode_0").mkdir(parents=True)
    (out / "episode_0" / "metrics.json").write_text("{}")
    (out / "episode_diary.md").write_text("mine")
    (out / "episode_3").write_text("a file, not an episode folder")
    (out / RF.FINGERPRINT).write_text(json.dumps({"parts": {}}))
    assert sorted(RF.clear_run(out)) == ["episode_0", RF.FINGERPRINT]
    assert sorted(p.name for p in out.iterdir()) == ["episode_3", "episode_diary.md"]


def test_a_run_that_would_write_over_a_users_file_is_refused(files, tmp_path, capfd):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "episode_0").write_text("my notes on episode 0")
    rejected(capfd, ["run", "--map", files["good"], "--door-source", "rays", "--out", str(out), "--fresh"],
             "holds 'episode_0', which this command would write over and no roomseg command wrote", out)
    seg = tmp_path / "seg"
    seg.mkdir()
    (seg / "labels.png").write_bytes(b"my picture")
    rejected(capfd, ["segment", "--method", "voronoi", "--map", files["good"], "--out", str(seg)],
             "holds 'labels.png', which this command would write over", seg)


def test_segment_lists_its_files_and_runs_again_into_its_folder(files, tmp_path, capfd):
    out = tmp_path / "seg"
    for _ in range(2):
        assert cli.main(["segment", "--method", "morphological", "--map", files["good"], "--out", str(out)]) == 0
    assert set(json.loads((out / RF.MANIFEST).read_text())["entries"]) >= {"labels.npy", "labels.png"}


# ----------------------------------------------------------------------------- the demo's fingerprint
def _demo_folder(out: Path, argv: list[str]) -> None:
    """What ``roomseg demo`` writes before its first episode."""
    from roomseg_jax.commands import demo
    from roomseg_jax.commands._config_args import config_from_args
    from roomseg_jax.commands.run import config_fingerprint
    args = cli.build_parser("demo").parse_args(["demo", *argv, "--out", str(out)])
    config, _ = config_from_args(args, demo._shorthand(args))
    RF.write_fingerprint(out, dict(demo.parts(args), **config_fingerprint(config)), entries=demo.entries(args))
    (out / "episode_0").mkdir()
    (out / "episode_0" / "metrics.json").write_text("{}")


@pytest.mark.parametrize("change,want", [
    (["--door-source", "gt"], "(config, door_source differ)"),
    (["--max-steps", "40"], "(config differ)"),
    (["--set", "frontier.eps_cells=5"], "(config differ)"),
    (["--starts", "3"], "(starts differ)"),
    (["--seed0", "7"], "(seed0 differ)"),
])
def test_a_demo_with_other_options_is_refused_not_reported_as_new(change, want, tmp_path, capfd):
    """The demo printed '0 to run' and rewrote config.json over the old episodes (issue 39)."""
    out = tmp_path / "D"
    base = ["--scenes", "1", "--starts", "2", "--door-source", "rays"]
    _demo_folder(out, base)
    rejected(capfd, ["demo", *base, *change, "--out", str(out)], want, out)


# ----------------------------------------------------------------------------- damaged run folders
@pytest.mark.parametrize("damage", ["truncated_metrics", "metrics_a_list", "truncated_labels", "rooms_garbage"])
def test_a_damaged_episode_is_named_and_removed_so_it_runs_again(damage, tmp_path):
    out = tmp_path / "R"
    RF.write_manifest(out, RF.planned(3))
    for k in range(3):
        ep = out / f"episode_{k}"
        ep.mkdir()
        (ep / "metrics.json").write_text(json.dumps({"episode": k, "coverage_ratio": 1.0}))
        (ep / "rooms.json").write_text("{}")
        np.save(ep / "labels.npy", np.zeros((4, 4), np.int32))
    bad = out / "episode_1"
    file = {"truncated_metrics": "metrics.json", "metrics_a_list": "metrics.json", "truncated_labels": "labels.npy",
            "rooms_garbage": "rooms.json"}[damage]
    if damage == "metrics_a_list":
        (bad / file).write_text("[1, 2]")
    else:
        data = (bad / file).read_bytes()
        (bad / file).write_bytes(data[: len(data) // 2] if damage != "rooms_garbage" else b"\x00\xff{")
    said = []
    assert RF.drop_damaged(out, 3, say=said.append) == [str(bad / file)]
    assert len(said) == 1 and str(bad / file) in said[0] and "episode 1 runs again" in said[0]
    assert not bad.exists() and (out / "episode_0").is_dir() and (out / "episode_2").is_dir()


def test_a_resume_over_a_truncated_metrics_file_recomputes_that_episode(tmp_path, capfd):
    """End to end: the issue's internal error. One short episode, rays doors, a tiny budget."""
    argv = ["run", "--map", "procedural:apartment:seed=3", "--starts", "1", "--door-source", "rays",
            "--max-steps", "24", "--quiet", "--out", str(tmp_path / "R")]
    assert cli.main(argv) == 0
    metrics = tmp_path / "R" / "episode_0" / "metrics.json"
    whole = metrics.read_bytes()
    labels = (tmp_path / "R" / "episode_0" / "labels.npy").read_bytes()
    metrics.write_bytes(whole[:10])
    capfd.readouterr()
    assert cli.main(argv) == 0
    _, err = capfd.readouterr()
    assert f"{metrics} is damaged" in err and "episode 0 runs again" in err, err
    assert json.loads(metrics.read_text())["steps"] == json.loads(whole)["steps"]
    assert (tmp_path / "R" / "episode_0" / "labels.npy").read_bytes() == labels     # deterministic


# ----------------------------------------------------------------------------- experiments' folders
@pytest.mark.parametrize("script,option", [("table2_exploration", "--out"), ("table2_exploration", "--runs"),
                                           ("sweep", "--out"), ("sweep", "--runs"), ("fig4_coverage", "--out"),
                                           ("table1_segmentation", "--out")])
def test_experiments_check_their_folders_before_the_first_episode(script, option, files, capfd, monkeypatch):
    """``--out`` naming a file ran every episode, then printed a traceback (issue 39)."""
    import importlib
    mod = importlib.import_module(f"experiments.{script}")
    ran = []
    for name in ("run_method", "active_rows", "evaluate"):
        if hasattr(mod, name):
            monkeypatch.setattr(mod, name, lambda *a, **k: ran.append(a) or [])
    argv = {"sweep": ["--method", "ours", "--grid", "frontier.eps_cells=5"]}.get(script, [])
    rc = mod.main([*argv, option, files["a_file"]])
    _, err = capfd.readouterr()
    assert rc == 2 and not ran, (rc, err)
    assert err.strip() == f"{script}: error: {option} {files['a_file']}: is a file, expected a folder (created if missing)"


def test_experiments_check_the_environment_before_jax(files, capfd, monkeypatch):
    """An experiment script starts jax itself: a bad ROOMSEG_HOST_DEVICES was a traceback there."""
    from experiments import table2_exploration
    monkeypatch.setenv("ROOMSEG_HOST_DEVICES", "two")
    monkeypatch.setattr(table2_exploration, "run_method", lambda *a, **k: pytest.fail("an episode ran"))
    rc = table2_exploration.main(["--out", str(Path(files["dir"]) / "res")])
    _, err = capfd.readouterr()
    assert rc == 2 and err.strip().startswith("table2_exploration: error: ROOMSEG_HOST_DEVICES 'two'"), err


def test_an_episode_entry_that_is_no_folder_is_named_and_replaced(tmp_path):
    """The runner renames its temporary folder onto ``episode_<k>``: a file there made that fail."""
    out = tmp_path / "R"
    RF.write_manifest(out, RF.planned(2))
    (out / "episode_1").write_text("half a folder")
    said = []
    assert RF.drop_damaged(out, 2, say=said.append) == [str(out / "episode_1")]
    assert "not a folder" in said[0] and not (out / "episode_1").exists()
