"""Pure device kernels on grids and images: jit- and vmap-safe, static shapes, no host state.

Every kernel works on ONE item (one map, one pose, one image); batch it with ``jax.vmap``.
Names are re-exported lazily (PEP 562) so that importing one kernel does not import them all.

Conventions: grids are ``[row, col]``; poses are ``(row, col, heading)`` in cells and radians, where
heading 0 points along +col and a positive angle turns toward +row (clockwise on a map drawn with
row 0 at the top); a direction ``a`` is the unit step ``(sin a, cos a)`` in ``(row, col)``.
"""

import importlib

# name -> module inside roomseg_jax.kernels
_EXPORTS = {
    # camera.py: pinhole camera shared by render and projection
    "CameraIntrinsics": "camera",

    # distance.py: geodesic distance fields
    "geodesic_distance": "distance",

    # planner.py: short-term goals and steering actions on a distance field
    "inflate": "planner",
    "short_term_goal": "planner",
    "steer_action": "planner",

    # raycast.py: 2-D rays on grids
    "raycast": "raycast",

    # door_candidates.py: paper Sec. III-A-1, ray-gap door candidates
    "door_candidates": "door_candidates",
    "ray_angles": "door_candidates",

    # wavefront.py: bounded wavefront expansion (paper Sec. III-B) and frontiers
    "bounded_wavefront": "wavefront",

    # labels.py: connected components
    "label_components": "labels",
    "relabel_consecutive": "labels",

    # projection.py: depth -> per-agent map (and the masked variant of paper Eq. 2)
    "AgentMap": "projection",
    "init_agent_map": "projection",
    "obstacle_map": "projection",
    "explored_map": "projection",
    "free_map": "projection",
    "project_depth": "projection",
    "project_masked_depth": "projection",

    # render.py: 2.5-D egocentric RGB-D + surface-id renderer
    "RenderArrays": "render",
    "render_rgbd": "render",
    "render_batch": "render",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'roomseg_jax.kernels' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
