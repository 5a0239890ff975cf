"""Shared fixtures. Compiled functions are shared through module-scoped fixtures (fixed shapes)."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from roomseg_jax import shared_data


@pytest.fixture(scope="session")
def ipa_maps_dir():
    """The real ipa maps directory; skips the test with a clear message where it is absent."""
    d = shared_data.ipa_maps_dir()
    if d is None:
        pytest.skip(shared_data.missing_message())
    return d


@pytest.fixture
def rng(request):
    """A fresh, reproducible generator per test (seeded from the test's name)."""
    seed = zlib.crc32(request.node.nodeid.encode())
    return np.random.default_rng(seed)
