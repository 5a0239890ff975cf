"""``runner.video``: a replay per episode (``explore.run.replay``) that decodes, and changes no output."""

import json

import cv2
import numpy as np
import pytest
from helpers import STARTS, make_runner

from roomseg_jax.explore.run.replay import Replay


def _frames_of(path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    return frames


def test_replay_records_compact_frames_and_writes_a_video(tmp_path):
    h, w = 60, 100
    free = np.zeros((h, w), bool)
    rep = Replay((h, w), fps=4.0, hold_s=0.5)
    labels = np.zeros((h, w), np.int32)
    for k in range(4):
        free[10:50, 10:10 + 20 * (k + 1)] = True
        labels[10:50, 10 + 20 * k:30 + 20 * k] = k + 1
        rep.add(free, free, ~free & (np.arange(w) < 30 + 20 * k), (30.0, 15.0 + 20 * k, 0.3 * k),
                [((10.0, 30.0), (20.0, 30.0))], labels, [(30.0, 15.0 + 20 * j) for j in range(k + 1)])
    assert len(rep) == 4 and rep.nbytes < 4 * 20_000    # PNG-compressed frames
    out = rep.write(tmp_path / "replay.mp4")
    assert out.name == "replay.mp4" and out.stat().st_size > 0
    frames = _frames_of(out)
    assert len(frames) == 4 + 1 and frames[0].shape == (192, 320, 3)   # held last frame: 0.5 s x 4 fps = 2
    assert not np.array_equal(frames[0], frames[3])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One toy episode (ground-truth doors, 50 steps: a few scans) with and without video."""
    out = {}
    for video in (False, True):
        d = tmp_path_factory.mktemp(f"video_{video}")
        res = make_runner(d, starts=STARTS[:1], budget=50, video=video).run()
        out[video] = d, res
    return out


def test_video_writes_a_replay_that_decodes(runs):
    d, res = runs[True]
    ep = d / "episode_0"
    frames = _frames_of(ep / "replay.mp4")
    assert len(frames) > 1 and frames[0].ndim == 3
    assert not np.array_equal(frames[0], frames[-1])   # the map grows
    assert not list(ep.glob("*.error.txt"))


def test_video_off_writes_nothing_extra_and_changes_no_output(runs):
    (off, _), (on, _) = runs[False], runs[True]
    a, b = off / "episode_0", on / "episode_0"
    assert {p.name for p in b.iterdir()} - {p.name for p in a.iterdir()} == {"replay.mp4"}
    assert not list(a.glob("replay*"))
    for name in ("topology.json", "trajectory.json", "coverage.json", "rooms.json"):
        assert (a / name).read_text() == (b / name).read_text(), name
    np.testing.assert_array_equal(np.load(a / "labels.npy"), np.load(b / "labels.npy"))
    ma, mb = (json.loads((x / "metrics.json").read_text()) for x in (a, b))
    ma.pop("wall_s"), mb.pop("wall_s")
    assert ma == mb
