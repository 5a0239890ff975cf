"""The persistent compilation cache (``roomseg_jax.compile_cache``): a second run loads its programs,
``--no-cache`` / ``ROOMSEG_NO_CACHE`` write nothing, and an uncached first compile is quiet (no XLA
``slow_operation_alarm`` for constant folding)."""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# a short run on the small CI scene (tests/golden: ci_gt)
RUN = ["run", "--map", "procedural:apartment:seed=105", "--starts", "1", "--max-steps", "40",
       "--door-source", "gt"]
COMPILE_LINE = re.compile(r"^compile ([0-9.]+) s \((.*)\), run ([0-9.]+) s$", re.M)
ALARMS = ("slow_operation_alarm", "Constant folding an instruction")


def _env(cache_dir: Path, no_cache: str = "0") -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROOMSEG_NO_CACHE=no_cache, ROOMSEG_CACHE_DIR=str(cache_dir))
    env.pop("TF_CPP_MIN_LOG_LEVEL", None)   # XLA's warnings must reach stderr
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    return env


def _roomseg(argv: list[str], env: dict) -> tuple[subprocess.CompletedProcess, float]:
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "roomseg_jax.cli", *argv], env=env, cwd=str(ROOT),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc, time.perf_counter() - t


def _entries(cache_dir: Path) -> list[Path]:
    return sorted(cache_dir.glob("*")) if cache_dir.exists() else []


def _no_alarm(stderr: str) -> None:
    for alarm in ALARMS:
        assert alarm not in stderr, stderr[max(0, stderr.find(alarm) - 2000):][:4000]


def _hashes(out: Path) -> dict:
    return {f.name: hashlib.sha256(f.read_bytes()).hexdigest()
            for f in sorted((out / "episode_0").glob("*")) if f.name in ("labels.npy", "topology.json",
                                                                       "trajectory.json")}


def test_default_dir_follows_the_environment(monkeypatch, tmp_path):
    from roomseg_jax import compile_cache
    monkeypatch.delenv("ROOMSEG_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert compile_cache.default_dir() == tmp_path / "xdg" / "roomseg-jax" / "xla"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert compile_cache.default_dir() == Path.home() / ".cache" / "roomseg-jax" / "xla"
    monkeypatch.setenv("ROOMSEG_CACHE_DIR", str(tmp_path / "mine"))
    assert compile_cache.default_dir() == tmp_path / "mine"
    for value, off in (("1", True), ("yes", True), ("0", False), ("", False), ("off", False)):
        monkeypatch.setenv("ROOMSEG_NO_CACHE", value)
        assert compile_cache.disabled_by_env() is off


def test_run_and_demo_take_no_cache():
    from roomseg_jax.cli import build_parser
    args = build_parser("run").parse_args(["run", "--map", "m.png", "--out", "o", "--no-cache"])
    assert args.no_cache
    assert not build_parser("run").parse_args(["run", "--map", "m.png", "--out", "o"]).no_cache
    assert build_parser("demo").parse_args(["demo", "--no-cache"]).no_cache


# enable() in a fresh process: ROOMSEG_NO_CACHE writes nothing; a folder set after a first compile
# still caches what compiles next; switching folders (or off) takes effect at once
ORDER_SCRIPT = textwrap.dedent("""
    import os, sys, jax, jax.numpy as jnp
    from pathlib import Path
    from roomseg_jax import compile_cache as cc
    a, b = Path(sys.argv[1]), Path(sys.argv[2])
    n = lambda p: len(list(p.glob("*"))) if p.exists() else 0
    jax.jit(lambda x: x + 1)(jnp.ones(3)).block_until_ready()            # compiled before any folder
    os.environ["ROOMSEG_NO_CACHE"] = "1"
    assert cc.enable(a) is None
    jax.jit(lambda x: x + 2)(jnp.ones(4)).block_until_ready()
    assert n(a) == 0, "ROOMSEG_NO_CACHE=1 wrote cache entries"
    os.environ["ROOMSEG_NO_CACHE"] = "0"
    assert cc.enable(a) == a
    jax.jit(lambda x: x + 3)(jnp.ones(5)).block_until_ready()
    na = n(a)
    assert na > 0, "a folder set after a first compile caches nothing"
    assert cc.enable(b) == b
    jax.jit(lambda x: x + 4)(jnp.ones(6)).block_until_ready()
    assert n(a) == na and n(b) > 0, (n(a), na, n(b))
    nb = n(b)
    assert cc.enable(off=True) is None
    jax.jit(lambda x: x + 5)(jnp.ones(7)).block_until_ready()
    assert n(a) == na and n(b) == nb, "the cache stayed on after enable(off=True)"
    print("ok")
""")


def test_enable_order_env_switch_and_off(tmp_path):
    proc = subprocess.run([sys.executable, "-c", ORDER_SCRIPT, str(tmp_path / "a"), str(tmp_path / "b")],
                          env=_env(tmp_path / "unused"), cwd=str(ROOT), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]


def test_meter_counts_nested_compiles_once():
    from roomseg_jax.compile_cache import CompileMeter
    m = CompileMeter(listen=False)   # fed by hand
    for ev, s, e in (("/jax/core/compile/jaxpr_trace_duration", 2.0, 3.0),        # inner, reported first
                     ("/jax/core/compile/jaxpr_trace_duration", 1.0, 4.0),        # outer
                     ("/jax/core/compile/backend_compile_duration", 5.0, 7.5),
                     ("/jax/somewhere/else", 0.0, 100.0)):
        m._span(ev, s, e)
    assert m.seconds() == pytest.approx(5.5)
    assert m.programs == 1


@pytest.mark.slow
def test_second_run_loads_its_programs_from_the_cache(tmp_path):
    """(a) the second run of the same map size in a fresh process compiles much less: it loads every
    program, gains no entry, is faster, and gives the same episode. The first (uncached) compile also
    prints no constant-folding alarm."""
    cache = tmp_path / "xla"
    first, wall1 = _roomseg(RUN + ["--out", str(tmp_path / "r1")], _env(cache))
    after_first = _entries(cache)
    second, wall2 = _roomseg(RUN + ["--out", str(tmp_path / "r2")], _env(cache))
    (c1, what1, _), (c2, what2, _) = (COMPILE_LINE.search(p.stdout).groups() for p in (first, second))
    assert what1.startswith("cache miss"), first.stdout
    assert after_first, "the first run wrote no cache entry"
    assert what2.startswith("cache hit"), second.stdout
    assert _entries(cache) == after_first   # nothing new to compile
    assert float(c2) < 0.5 * float(c1), (c1, c2)
    assert wall2 < wall1, (wall1, wall2)
    assert _hashes(tmp_path / "r1") == _hashes(tmp_path / "r2")
    _no_alarm(first.stderr)
    # the time per stage, summed from summary.json's time split
    from roomseg_jax.explore.run.outputs import stage_line
    split = json.loads((tmp_path / "r2" / "summary.json").read_text())["time_split"]
    assert stage_line(split) in second.stdout
    assert re.search(r"time: rollout [\d.]+ s, wavefront [\d.]+ s, .*; \d+ agent-steps/s", second.stdout)


@pytest.mark.slow
def test_no_cache_writes_nothing_and_a_first_compile_prints_no_alarm(tmp_path):
    """(b) --no-cache writes nothing (ROOMSEG_NO_CACHE=1 is checked in test_enable_order_env_switch_and_off),
    (c) an uncached first compile prints no slow_operation_alarm / constant folding to stderr (the
    planner's last fallback once dilated a constant array: explore/navigate.py::plan_field)."""
    cache = tmp_path / "xla"
    proc, _ = _roomseg(RUN + ["--out", str(tmp_path / "r"), "--no-cache"], _env(cache))
    assert _entries(cache) == []
    assert "(cache off)" in proc.stdout, proc.stdout
    _no_alarm(proc.stderr)
