"""roomseg-jax: a JAX-vectorized batch engine for active room segmentation.

Layers (dependencies point downward): ``cli`` / ``experiments`` -> ``baselines`` -> ``explore`` ->
``detector`` (inference only) -> ``sim`` -> ``kernels``. ``metrics`` and ``viz`` stand beside.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
