"""Host-side controller: door extraction, frontiers, topology map, policy, batch runner.

``roomseg_jax.explore`` is also the API's ``explore(map, starts=..., config=...)`` (``roomseg_jax.api``):
this package shares the name, and Python sets ``roomseg_jax.explore`` to the package once any of its
modules is imported, so the package is callable and a call runs ``api.explore``.
"""

import sys
import types


class _CallablePackage(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from roomseg_jax.api import explore
        return explore(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
