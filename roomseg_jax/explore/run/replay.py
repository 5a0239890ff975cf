"""Replay of an episode (``runner.video``): one frame per scan of the agent's map, its pose and path, the
doors it knows and the rooms as they grow, written as ``episode_<k>/replay.mp4``.

:class:`Replay` renders each frame at once (``viz.map_frame``: the map's longer side ``max_side``
pixels, 320 by default) and keeps it PNG-compressed: a frame costs at most ``3 x fh x fw`` bytes
uncompressed (307 KB for 320 x 320 px), PNG-compressed about 3-15 KB (flat colours), so even a few
hundred scans hold a few MB. :meth:`Replay.write` encodes MP4 with OpenCV's ``mp4v`` codec (the pinned
``opencv-python-headless`` ships FFmpeg), or, where that cannot open, an animated GIF with imageio
beside it (``replay.gif``); no display is needed. The runner calls :func:`record` for each episode
after each of its scans; ``episode.finish`` adds a last frame with the final rooms (:meth:`Replay.closing`).

Recording only reads the episode (its maps, its selector's topology map): a run gives the same labels,
topology and trajectory with and without it.

Rooms during the episode are the topology nodes' explored regions (``region``, the Map Close List),
id = node + 1, painted in node order; the last frame shows the final labels under the same ids, and
colours stay put from frame to frame (``viz.room_colouring`` with ``keep``) while neighbours differ.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from roomseg_jax import viz

__all__ = ["Replay", "record", "rooms_so_far"]


class Replay:
    """Frames of one episode's map, ``shape`` (rows, cols) the scene's (unpadded) size; ``fps`` frames
    per second of the video, the last frame held ``hold_s`` seconds."""

    def __init__(self, shape: tuple[int, int], max_side: int = 320, fps: float = 4.0, hold_s: float = 2.0):
        self.shape = (int(shape[0]), int(shape[1]))
        self.max_side, self.fps, self.hold_s = int(max_side), float(fps), float(hold_s)
        self.frames: list[bytes] = []        # PNG-encoded BGR frames, all the same size
        self._colours: dict[int, int] = {}   # room id -> colour index, kept across frames
        self._last: tuple | None = None      # the last frame's inputs (for the closing frame)
        self.errors: list[str] = []          # frames that failed (a replay never stops a run)

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def nbytes(self) -> int:
        """Bytes the stored frames take."""
        return sum(len(f) for f in self.frames)

    def add(self, explored: np.ndarray, free: np.ndarray, obstacle: np.ndarray, pose_rc_theta,
            doors=(), labels: np.ndarray | None = None, path=None) -> None:
        """One frame: ``explored`` / ``free`` / ``obstacle`` bool[>= H, >= W] (cropped to ``shape``),
        ``pose_rc_theta`` (row, col, heading rad), ``doors`` [(end, end)] (row, col) cells, ``labels``
        int[>= H, >= W] rooms so far or None, ``path`` (row, col) points."""
        h, w = self.shape
        crop = lambda a: None if a is None else np.asarray(a)[:h, :w]
        explored, free, obstacle, labels = crop(explored), crop(free), crop(obstacle), crop(labels)
        doors = [np.asarray(d, np.float64).reshape(2, 2) for d in doors]
        pose = None if pose_rc_theta is None else np.asarray(pose_rc_theta, np.float64)
        path = None if path is None else np.asarray(path, np.float64).reshape(-1, 2)
        colouring = None
        if labels is not None and (labels > 0).any():
            colouring = viz.room_colouring(labels, keep=self._colours)
            self._colours.update(colouring)
        explored, free, obstacle = (np.asarray(a, bool) for a in (explored, free, obstacle))
        img = viz.map_frame(explored, free, obstacle, pose, doors, labels, path, self.max_side, colouring)
        ok, buf = cv2.imencode(".png", img)
        if not ok:
            raise RuntimeError("replay: could not encode a frame")
        self.frames.append(buf.tobytes())
        self._last = (explored, free, obstacle, pose, doors, path)

    def closing(self, labels: np.ndarray, topo=None) -> "Replay":
        """Adds the last frame: the last map with the final ``labels`` int[H, W] (``final.final_labels``
        ids, translated to node + 1 through the nodes' ``label`` so colours carry on) and ``topo``'s
        doors and passages; returns self (``episode.finish`` hands it to ``write_episode``)."""
        if self._last is None:
            return self
        explored, free, obstacle, pose, doors, path = self._last
        try:
            labels = np.asarray(labels)
            if topo is not None:
                lut = np.zeros(int(labels.max(initial=0)) + 1, np.int32)
                for n, d in topo.graph.nodes(data=True):
                    lab = d.get("label")
                    if lab and lab < len(lut):
                        lut[lab] = int(n) + 1
                labels = np.where(lut[labels] > 0, lut[labels], 0)
                doors = [np.stack([d.ends[0], d.ends[1]]) for _, d in sorted(topo.doors.items())]
            self.add(explored, free, obstacle, pose, doors, labels, path)
        except Exception as e:  # the episode's results come first
            self.errors.append(repr(e))
        return self

    def decoded(self) -> list[np.ndarray]:
        """The frames as BGR uint8[fh, fw, 3] arrays."""
        return [cv2.imdecode(np.frombuffer(f, np.uint8), cv2.IMREAD_COLOR) for f in self.frames]

    def write(self, path) -> Path:
        """Writes the video to ``path`` (``.mp4``; a ``.gif`` beside it where no MP4 writer opens) and
        returns the file written. Nothing is written without frames."""
        path = Path(path)
        if not self.frames:
            raise ValueError("replay: no frames to write" + (f" ({self.errors[0]})" if self.errors else ""))
        frames = self.decoded()
        hold = max(1, int(round(self.hold_s * self.fps)))
        fh, fw = frames[0].shape[:2]
        if path.suffix.lower() != ".gif":
            vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (fw, fh))
            try:
                if vw.isOpened():
                    for f in frames + [frames[-1]] * (hold - 1):
                        vw.write(f)
                    vw.release()
                    if path.is_file() and path.stat().st_size > 0:
                        return path
            finally:
                vw.release()
            path.unlink(missing_ok=True)
            path = path.with_suffix(".gif")
        import imageio.v3 as iio   # GIF through pillow (both installed with scikit-image)
        rgb = [f[:, :, ::-1] for f in frames]
        durations = [1000.0 / self.fps] * (len(rgb) - 1) + [1000.0 * max(self.hold_s, 1.0 / self.fps)]
        iio.imwrite(path, np.stack(rgb), extension=".gif", duration=durations, loop=0)
        return path


def rooms_so_far(topo, shape: tuple[int, int]) -> np.ndarray | None:
    """int32[H, W] the topology nodes' explored regions (node + 1; an earlier node wins a shared cell),
    cropped to ``shape``; None without a topology map or regions."""
    if topo is None:
        return None
    h, w = shape
    lab = np.zeros((h, w), np.int32)
    for n in sorted(topo.graph.nodes):
        reg = topo.graph.nodes[n].get("region")
        if reg is not None:
            reg = np.asarray(reg)[:h, :w]
            lab[reg & (lab == 0)] = int(n) + 1
    return lab if lab.any() else None


def record(ep, maps: dict, pose, shape: tuple[int, int]) -> None:
    """The runner's hook: adds a frame of episode ``ep`` (``episode.Episode``) after a scan, making its
    :class:`Replay` on first use. ``maps``: its free / obstacle / explored bool[H, W] (padded);
    ``pose`` (row, col, heading); ``shape``: the scene's (rows, cols)."""
    if ep.replay is None:
        ep.replay = Replay(shape)
    try:
        topo = getattr(ep.selector, "topo", None)
        doors = [] if topo is None else [np.stack([d.ends[0], d.ends[1]]) for _, d in sorted(topo.doors.items())]
        ep.replay.add(maps["explored"], maps["free"], maps["obstacle"], pose, doors,
                      rooms_so_far(topo, ep.replay.shape), ep.trajectory)
    except Exception as e:  # a replay never stops a run
        ep.replay.errors.append(repr(e))
