"""Behaviour is pinned: the CI subset of the golden episodes (``tests/golden/golden.py``) hashes as
recorded before the explore/ restructure. A change that alters episodes on purpose records the
hashes again (``python tests/golden/golden.py record tests/golden/hashes.json``) and says so."""

import importlib.util
import json
from pathlib import Path

import pytest

GOLDEN = Path(__file__).parent / "golden"


@pytest.mark.slow
def test_ci_episodes_hash_as_recorded(tmp_path):
    spec = importlib.util.spec_from_file_location("golden", GOLDEN / "golden.py")
    golden = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(golden)
    expected = json.loads((GOLDEN / "hashes.json").read_text())
    got = {name: golden.run_case(name, tmp_path) for name in golden.CI}
    assert golden.compare({n: expected[n] for n in golden.CI}, got) == []
