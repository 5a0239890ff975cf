"""``roomseg render --scene SPEC --out FILE.png``: one scan's RGB, depth and surface-id views + the top-down scene.

Scene SPEC grammar (``roomseg_jax.sim.maps_io.scene_from_spec``):
  ``procedural:apartment|office[:seed=N][:clutter=X]``  a generated scene (defaults seed=0, clutter=0.3)
  ``PATH.png``   an ipa-style map; ``NAME_furnitures.png`` and ``NAME_gt_segmentation.png`` beside it are used
  ``PATH.yaml``  a ROS map_server map (YAML + image)
  ``rose2:PATH.png[:gt=GT.png]``  a ROSE2-style map with an optional colour-per-room ground truth
The pose defaults to the most open free cell, heading 0 (along +col); ``--pose ROW,COL,HEADING_DEG``
sets it (cells, degrees).

Inputs are checked first (``commands._validate``; files, ``--out`` and ``--size`` before jax is
imported): the scene spec and its files, ``--size`` in 8..2048, ``--out`` an image name (.png, .jpg,
.pdf, .svg, ...) that can be written, and ``--pose`` on a free cell of the map (a pose in a wall or
off the map would render blank views). Each problem is one line, exit code 2.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from roomseg_jax.commands import _validate as V
from roomseg_jax.commands._validate import UsageError

SIZE_RANGE = (8, 2048)   # view pixels a side: smaller shows nothing, larger takes minutes and GBs


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", required=True, help="scene spec, e.g. procedural:apartment:seed=3:clutter=0.3 or a map PNG")
    parser.add_argument("--out", required=True, help="output PNG")
    parser.add_argument("--pose", default=None, help="ROW,COL,HEADING_DEG (cells, degrees); default: most open cell")
    parser.add_argument("--size", type=int, default=128, help="image width and height in pixels")
    parser.add_argument("--seed", type=int, default=0, help="seed of map extrusion (furniture heights, colours)")
    parser.add_argument("--max-pixels", type=int, default=None,
                        help=f"refuse maps larger than this many pixels (default {V.DEFAULT_MAX_PIXELS:,}, "
                             f"or ${V.MAX_PIXELS_ENV})")


def _default_pose(scene) -> np.ndarray:
    from scipy import ndimage

    from roomseg_jax.sim.scene import passable
    clearance = ndimage.distance_transform_edt(np.asarray(passable(scene)))
    r, c = np.unravel_index(np.argmax(clearance), clearance.shape)
    return np.array([r + 0.5, c + 0.5, 0.0], np.float32)


def _parse_pose(text: str) -> np.ndarray:
    try:
        r, c, h = (float(v) for v in text.split(","))
    except ValueError:
        r = c = h = float("nan")
    if not all(math.isfinite(v) for v in (r, c, h)):
        V.fail("--pose", repr(text), "expected ROW,COL,HEADING_DEG (finite numbers: cells, degrees)")
    return np.array([r, c, math.radians(h)], np.float32)


def _check_pose(text: str, pose: np.ndarray, shape, free=None) -> None:
    """The pose on the map (``shape`` (H, W)) and, given ``free`` bool[H, W], on a free cell."""
    H, W = shape
    r, c = float(pose[0]), float(pose[1])
    if not (0 <= r < H and 0 <= c < W):
        V.fail("--pose", text, f"row {r:g}, col {c:g} is off the {H}x{W} map (expected 0 <= row < {H}, "
                               f"0 <= col < {W})")
    if free is not None and not free[int(r), int(c)]:
        V.fail("--pose", text, f"cell ({int(r)}, {int(c)}) is inside a wall or furniture; expected a free cell")


@dataclass
class Checked:
    scene: V.MapInput
    pose: np.ndarray | None


def validate(args) -> Checked:
    """Everything that needs no scene: the spec and its files, --size, --seed, --out, --pose's form
    (and its range where the map's size is known from its image)."""
    V.int_in("--size", args.size, *SIZE_RANGE, "pixels a side")
    V.int_in("--seed", args.seed, 0, V.MAX_SEED)
    cap = V.max_pixels(args.max_pixels)
    spec = V.scene_spec("--scene", args.scene, args.seed, cap)
    V.out_file("--out", args.out, V.RENDER_EXTS)
    pose = _parse_pose(args.pose) if args.pose else None
    if pose is not None and spec.kind in ("ipa", "rose2"):
        _check_pose(args.pose, pose, spec.shape, spec.gray >= V.FREE_GRAY)
    return Checked(spec, pose)


def _surface_colours(n: int) -> np.ndarray:
    rgb = np.random.default_rng(7).uniform(0.15, 1.0, (max(n, 2), 3))
    rgb[0] = 0.0
    return rgb


def _top_down(ax, scene, pose, camera) -> None:
    rgb = np.asarray(scene.surface_rgb)[np.asarray(scene.surface)].copy()
    free = np.asarray(scene.top_m) <= 0
    rgb[free] = 1.0
    room = np.asarray(scene.room)
    tint = np.random.default_rng(3).uniform(0.75, 1.0, (room.max() + 1, 3))
    rgb[room > 0] = tint[room[room > 0]]
    ax.imshow(rgb, interpolation="nearest")
    ax.set_xlim(-0.5, rgb.shape[1] - 0.5), ax.set_ylim(rgb.shape[0] - 0.5, -0.5)
    for (r0, c0, r1, c1), is_open in zip(np.asarray(scene.doors), np.asarray(scene.door_open)):
        ax.plot([c0, c1], [r0, r1], color="lime" if is_open else "red", lw=2)
    r, c, h = pose
    half = math.radians(camera.hfov_deg) / 2
    reach = 2.0 / 0.05                                      # draw the field of view 2 m long
    for a in (h - half, h + half):
        ax.plot([c, c + reach * math.cos(a)], [r, r + reach * math.sin(a)], color="orange", lw=1)
    ax.plot([c], [r], "o", color="orange", ms=6)
    ax.set_title("scene (rooms tinted; doors: green open, red closed) and pose", fontsize=9)
    ax.axis("off")


def render_panel(scene, pose: np.ndarray, out: str, size: int = 128) -> None:
    """Writes the 12-view panel of a scan at ``pose`` plus the top-down scene to ``out``."""
    import jax.numpy as jnp
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from roomseg_jax.kernels.camera import CameraIntrinsics
    from roomseg_jax.kernels.render import render_batch

    camera = CameraIntrinsics(width=size, height=size)
    headings = pose[2] + np.arange(12) * math.radians(30.0)
    poses = np.stack([np.full(12, pose[0]), np.full(12, pose[1]), headings], 1).astype(np.float32)
    arrays = scene.render_arrays()
    rgb, depth, surface = (np.asarray(v) for v in render_batch(arrays._replace(**{
        k: jnp.asarray(v) for k, v in arrays._asdict().items()}), jnp.asarray(poses), camera))
    colours = _surface_colours(len(np.asarray(scene.surface_kind)))
    fig = plt.figure(figsize=(22, 9.5), dpi=60)
    grid = fig.add_gridspec(6, 9)
    for v in range(12):
        block, col = divmod(v, 6)
        for row, (img, kw) in enumerate(((rgb[v], {}), (depth[v], dict(cmap="viridis", vmin=0, vmax=float(depth.max()))),
                                         (colours[surface[v]], {}))):
            ax = fig.add_subplot(grid[block * 3 + row, col])
            ax.imshow(img, interpolation="nearest", **kw)
            ax.set_xticks([]), ax.set_yticks([])
            if col == 0:
                ax.set_ylabel(("RGB", "depth", "surface id")[row], fontsize=9)
            if row == 0:
                ax.set_title(f"view {v}: {math.degrees(headings[v]) % 360:.0f} deg", fontsize=9)
    _top_down(fig.add_subplot(grid[:, 6:]), scene, pose, camera)
    fig.tight_layout()
    fig.savefig(out, dpi=60)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    from pathlib import Path

    from roomseg_jax.sim.maps_io import scene_from_spec
    from roomseg_jax.sim.scene import passable
    try:
        checked = getattr(args, "_checked", None) or validate(args)
        try:
            scene = scene_from_spec(args.scene, seed=args.seed)
        except (ValueError, OSError) as e:
            raise UsageError(f"--scene {args.scene}: {V.one_line(e)}") from e
        pose = checked.pose
        if pose is not None:
            _check_pose(args.pose, pose, scene.shape, np.asarray(passable(scene)))
    except UsageError as e:
        return V.report("render", e)
    pose = pose if pose is not None else _default_pose(scene)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    render_panel(scene, pose, args.out, args.size)
    print(f"wrote {args.out} (pose row {pose[0]:.1f}, col {pose[1]:.1f}, heading {math.degrees(pose[2]):.0f} deg)")
    return 0
