"""The command line splits a CPU into host devices before jax starts (roomseg_jax.host_devices)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from roomseg_jax import host_devices

PROBE = ("import os, jax; from roomseg_jax import host_devices; n = host_devices.configure(); "
         "print(n, jax.local_device_count(), os.environ.get('XLA_FLAGS', ''))")


def _probe(**env_changes) -> tuple[int, int, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("ROOMSEG_HOST_DEVICES", "XLA_FLAGS", "JAX_PLATFORMS")}
    env.update(env_changes)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True,
                         timeout=120).stdout.split(maxsplit=2)
    return int(out[0]), int(out[1]), (out[2].strip() if len(out) > 2 else "")


def test_wanted_counts():
    assert host_devices.wanted({}, cores=8) == host_devices.DEFAULT == 2
    assert host_devices.wanted({}, cores=1) == 1
    assert host_devices.wanted({"ROOMSEG_HOST_DEVICES": "4"}, cores=2) == 4
    assert host_devices.wanted({"ROOMSEG_HOST_DEVICES": "0"}, cores=8) == 1
    with pytest.raises(ValueError, match="ROOMSEG_HOST_DEVICES must be a whole number.*'two'"):
        host_devices.wanted({"ROOMSEG_HOST_DEVICES": "two"})


def test_configure_splits_the_cpu_before_jax_starts():
    n, seen, flags = _probe()
    want = host_devices.wanted({})
    assert (n, seen) == (want, want)
    assert (f"{host_devices.FLAG}={want}" in flags) == (want > 1)
    assert _probe(ROOMSEG_HOST_DEVICES="1")[:2] == (1, 1)
    # the user's own count and an explicit platform are left alone
    assert _probe(XLA_FLAGS=f"{host_devices.FLAG}=3")[:2] == (1, 3)


def test_configure_after_jax_started_changes_nothing(monkeypatch):
    import jax
    jax.local_device_count()    # the backend runs in this process: a flag set now would not be read
    monkeypatch.setenv("ROOMSEG_HOST_DEVICES", "2")
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    assert host_devices.configure() == 1
    assert "XLA_FLAGS" not in os.environ


def test_one_episode_runs_on_one_device():
    """runner.devices = 0 uses at most one device per episode (two host devices here): a single
    episode is not padded, a batch of several is split over both; a count asked for is kept."""
    probe = ("from roomseg_jax.explore.run import sharding as s; "
             "m = [s.runner_mesh(0, 1), s.runner_mesh(0, 8), s.runner_mesh(2, 1), s.runner_mesh(1, 8)]; "
             "print([None if x is None else x.size for x in m])")
    env = {k: v for k, v in os.environ.items() if k not in ("ROOMSEG_HOST_DEVICES", "JAX_PLATFORMS")}
    env["XLA_FLAGS"] = f"{host_devices.FLAG}=2"
    out = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True,
                         timeout=120).stdout.strip()
    assert out == "[None, 2, 2, None]"
