"""``roomseg render --scene SPEC --out FILE.png``: one scan's RGB, depth and surface-id views + the top-down scene.

Scene SPEC grammar (``roomseg_jax.sim.maps_io.scene_from_spec``):
  ``procedural:apartment|office[:seed=N][:clutter=X]``  a generated scene (defaults seed=0, clutter=0.3)
  ``PATH.png``   an ipa-style map; ``NAME_furnitures.png`` and ``NAME_gt_segmentation.png`` beside it are used
  ``PATH.yaml``  a ROS map_server map (YAML + image)
  ``rose2:PATH.png[:gt=GT.png]``  a ROSE2-style map with an optional colour-per-room ground truth
The pose defaults to the most open free cell, heading 0 (along +col); ``--pose ROW,COL,HEADING_DEG``
sets it (cells, degrees).
"""

from __future__ import annotations

import argparse
import math

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", required=True, help="scene spec, e.g. procedural:apartment:seed=3:clutter=0.3 or a map PNG")
    parser.add_argument("--out", required=True, help="output PNG")
    parser.add_argument("--pose", default=None, help="ROW,COL,HEADING_DEG (cells, degrees); default: most open cell")
    parser.add_argument("--size", type=int, default=128, help="image width and height in pixels")
    parser.add_argument("--seed", type=int, default=0, help="seed of map extrusion (furniture heights, colours)")


def _default_pose(scene) -> np.ndarray:
    from scipy import ndimage

    from roomseg_jax.sim.scene import passable
    clearance = ndimage.distance_transform_edt(np.asarray(passable(scene)))
    r, c = np.unravel_index(np.argmax(clearance), clearance.shape)
    return np.array([r + 0.5, c + 0.5, 0.0], np.float32)


def _parse_pose(text: str) -> np.ndarray:
    try:
        r, c, h = (float(v) for v in text.split(","))
    except ValueError as e:
        raise SystemExit(f"--pose must be ROW,COL,HEADING_DEG, got {text!r}") from e
    return np.array([r, c, math.radians(h)], np.float32)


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
    import sys

    from roomseg_jax.sim.maps_io import scene_from_spec
    try:
        scene = scene_from_spec(args.scene, seed=args.seed)
    except (ValueError, FileNotFoundError) as e:
        print(f"roomseg render: {e}", file=sys.stderr)
        return 2
    pose = _parse_pose(args.pose) if args.pose else _default_pose(scene)
    render_panel(scene, pose, args.out, args.size)
    print(f"wrote {args.out} (pose row {pose[0]:.1f}, col {pose[1]:.1f}, heading {math.degrees(pose[2]):.0f} deg)")
    return 0
