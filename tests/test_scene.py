"""Scene pytree: passability, obstacles, validation, padding and stacking of scenes of different sizes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from roomseg_jax.sim.generator import generate
from roomseg_jax.sim.scene import (CLEARANCE_M, SurfaceKind, obstacle_2d, passable, stack_scenes, unstack_scene,
                                   validate_scene)


@pytest.fixture(scope="module")
def pair():
    return generate(1, "apartment", 0.5), generate(2, "office", 0.2)


def test_passable_and_obstacles(pair):
    s = pair[0]
    free = np.asarray(passable(s))
    top, bottom = np.asarray(s.top_m), np.asarray(s.bottom_m)
    np.testing.assert_array_equal(free, (top == 0) | (bottom >= CLEARANCE_M))
    np.testing.assert_array_equal(np.asarray(obstacle_2d(s)), ~free)
    lintel = bottom > 0
    assert lintel.any() and free[lintel].all()              # open doors: walk under the lintel
    kinds = np.asarray(s.surface_kind)[np.asarray(s.surface)]
    assert not free[kinds == SurfaceKind.FURNITURE].any()
    assert not free[kinds == SurfaceKind.DOOR_CLOSED].any()


def test_stack_pads_to_the_largest(pair):
    a, b = pair
    batch = stack_scenes([a, b])
    H = max(a.shape[0], b.shape[0])
    W = max(a.shape[1], b.shape[1])
    assert batch.top_m.shape == (2, H, W)
    S = max(len(a.surface_kind), len(b.surface_kind))
    assert batch.surface_kind.shape == (2, S) and batch.surface_rgb.shape == (2, S, 3)
    assert batch.doors.shape[1] == max(len(a.doors), len(b.doors))
    for i, s in enumerate((a, b)):
        item = unstack_scene(batch, i)
        h, w = s.shape
        np.testing.assert_array_equal(np.asarray(item.top_m)[:h, :w], s.top_m)
        assert not np.asarray(item.valid)[h:].any() and not np.asarray(item.valid)[:, w:].any()
        assert not np.asarray(passable(item))[h:].any()     # padding blocks the robot
        np.testing.assert_array_equal(np.asarray(item.door_valid)[:len(s.doors)], True)
        assert not np.asarray(item.door_valid)[len(s.doors):].any()
        np.testing.assert_array_equal(np.asarray(item.room)[:h, :w], s.room)


def test_validate_rejects_floating_cells_and_bad_gt(pair):
    s = pair[0]
    top = np.asarray(s.top_m).copy()
    bottom = np.asarray(s.bottom_m).copy()
    r, c = np.argwhere(top == 0)[0]
    top[r, c], bottom[r, c] = 1.0, 0.5                        # neither standing nor hanging
    with pytest.raises(ValueError, match="floats"):
        validate_scene(dataclasses.replace(s, top_m=top, bottom_m=bottom))
    room = np.asarray(s.room).copy()
    room[r, c] = 0
    with pytest.raises(ValueError, match="room ids"):
        validate_scene(dataclasses.replace(s, room=room))
    with pytest.raises(ValueError, match="at least one"):
        stack_scenes([])
