"""roomseg-jax: a JAX-vectorized batch engine for active room segmentation.

Layers (dependencies point downward): ``cli`` / ``experiments`` -> ``baselines`` -> ``explore`` ->
``detector`` (inference only) -> ``sim`` -> ``kernels``. ``metrics`` and ``viz`` stand beside.

The Python API (``roomseg_jax.api``; loaded on first use, so ``import roomseg_jax`` imports no jax):
``load_map``, ``segment``, ``explore``, ``write``, ``query`` and the result types ``GridMap``,
``Segmentation``, ``Room``, ``Boundary``.
"""

__version__ = "0.1.0"

_API = {"load_map": "roomseg_jax.api", "segment": "roomseg_jax.api", "explore": "roomseg_jax.api",
        "write": "roomseg_jax.api", "query": "roomseg_jax.api", "GridMap": "roomseg_jax.maps.grid",
        "Segmentation": "roomseg_jax.export.record", "Room": "roomseg_jax.export.record",
        "Boundary": "roomseg_jax.export.record"}
__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        import importlib
        return getattr(importlib.import_module(_API[name]), name)
    raise AttributeError(f"module 'roomseg_jax' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_API))
