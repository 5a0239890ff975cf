"""Shared fixtures. Compiled functions are shared through module-scoped fixtures (fixed shapes)."""

from __future__ import annotations

import os
import zlib

import numpy as np
import pytest

from roomseg_jax import shared_data

# no persistent compilation cache under pytest (in-process commands and subprocesses alike), and never
# the user's own cache folder: a test that wants the cache sets ROOMSEG_NO_CACHE=0 and its own
# ROOMSEG_CACHE_DIR (tests/test_compile_cache.py)
os.environ["ROOMSEG_NO_CACHE"] = "1"
# one CPU device in every process the tests start (the command line would split a CPU in two,
# roomseg_jax.host_devices): the sharded runner has its own tests (test_sharding, test_host_devices)
# and the suite's compile times stay those of one device
os.environ.setdefault("ROOMSEG_HOST_DEVICES", "1")


@pytest.fixture(scope="session", autouse=True)
def _scratch_compile_cache_dir(tmp_path_factory):
    """ROOMSEG_CACHE_DIR inside pytest's temporary folder, should a test turn the cache on."""
    os.environ["ROOMSEG_CACHE_DIR"] = str(tmp_path_factory.mktemp("xla_cache"))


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
