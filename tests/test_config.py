"""The configuration tree: dotted keys, one default per fact, overrides from the command line, a
file and the sweep, and the resolved tree recorded in config.json."""

import dataclasses
import json

import pytest

from roomseg_jax.config import (REMOVED, RENAMED, Config, ConfigError, leaf_keys, load_file, parse_assignment,
                                resolve_key)


def test_round_trip_and_hash():
    c = Config()
    again = Config.from_dict(json.loads(json.dumps(c.to_dict())))
    assert again == c and hash(again) == hash(c)   # the same compiled programs (static arguments)


def test_every_section_is_reachable():
    keys = set(leaf_keys())
    for key in ("env.forward_m", "env.camera.width", "nav.plan_inflate_cells", "frontier.wave_inflate_cells",
                "policy.max_escapes", "policy.min_progress_cells", "policy.min_room_cells",
                "passages.axis_window_cells",
                "doors.min_door_width_m", "evidence.strip_frac", "runner.step_budget", "runner.door_source"):
        assert key in keys, key


def test_one_default_per_fact():
    """Derived values follow the one setting they come from; no fact is set twice."""
    c = Config()
    assert c.forward_cells == 5.0 and c.scan_views == 12
    c2 = c.replace({"env.forward_m": 0.3, "env.turn_deg": 45})
    assert c2.forward_cells == pytest.approx(6.0) and c2.scan_views == 8
    names = [k.rsplit(".", 1)[1] for k in leaf_keys()]
    for fact in ("forward_cells", "scan_steps", "sensor_range_m", "cell_m", "max_steps"):
        assert names.count(fact) <= 1, fact
    with pytest.raises(ConfigError, match="turn_deg"):
        c.replace({"env.turn_deg": 7})


def test_no_two_sections_share_a_key_name():
    """A bare key names one key (issue 38: nav / passages ``window_cells``, nav / frontier
    ``inflate_cells`` and doors / passages ``min_width_m`` were renamed apart)."""
    names = [k.rsplit(".", 1)[1] for k in leaf_keys()]
    assert sorted(n for n in set(names) if names.count(n) > 1) == []


def test_dotted_and_bare_keys():
    c = Config().replace({"frontier.eps_cells": 5, "max_escapes": 1, "plan_inflate_cells": 4})
    assert (c.frontier.eps_cells, c.policy.max_escapes, c.nav.plan_inflate_cells, c.frontier.wave_inflate_cells) == \
        (5.0, 1, 4, 1)
    assert isinstance(c.frontier.eps_cells, float)   # an int given for a float field is converted
    assert resolve_key("eps_cells") == ("frontier", "eps_cells")


@pytest.mark.parametrize("key, message", [
    ("frontier.eps", "unknown config key 'frontier.eps'; closest: frontier.eps_cells"),
    ("polcy.max_escapes", "closest: policy.max_escapes"),
])
def test_unknown_or_ambiguous_keys_name_the_closest(key, message):
    with pytest.raises(ConfigError, match=message):
        Config().replace({key: 1})


@pytest.mark.parametrize("text, message", [
    ("frontier.eps_cells=abc", "frontier.eps_cells: expected a number, got 'abc'"),
    ("policy.skip_seen_rooms=maybe", "policy.skip_seen_rooms: expected true or false"),
    ("policy.max_escapes=1.5", "policy.max_escapes: expected an integer"),
    ("policy.next_room_order=tsp", "next_room_order must be one of"),
])
def test_bad_values_name_the_key(text, message):
    with pytest.raises(ConfigError, match=message):
        Config().replace(dict([parse_assignment(text)]))


def test_assignments_read_yaml_scalars():
    assert parse_assignment("runner.step_budget=null") == ("runner.step_budget", None)
    assert parse_assignment("policy.skip_seen_rooms=false") == ("policy.skip_seen_rooms", False)
    assert parse_assignment("frontier.w_size=0.5") == ("frontier.w_size", 0.5)
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_assignment("frontier.w_size")


def test_config_file_nested_or_dotted(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("frontier:\n  eps_cells: 7\npolicy.max_escapes: 2\nenv:\n  camera:\n    width: 64\n")
    c = Config().replace(load_file(f))
    assert (c.frontier.eps_cells, c.policy.max_escapes, c.env.camera.width) == (7.0, 2, 64)
    bad = tmp_path / "bad.yaml"
    bad.write_text("frontier:\n  eps_cells: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: not valid YAML \(line"):
        load_file(bad)
    typo = tmp_path / "typo.yaml"
    typo.write_text("frontier:\n  eps_cell: 7\n")
    with pytest.raises(ConfigError, match="closest: frontier.eps_cells"):
        load_file(typo)


def test_cli_rejects_a_misspelt_key_before_any_work(tmp_path, capsys):
    from roomseg_jax import cli
    out = tmp_path / "out"
    rc = cli.main(["run", "--map", "procedural:apartment:seed=3", "--starts", "1", "--out", str(out),
                   "--set", "frontier.eps=5"])
    err = capsys.readouterr().err
    assert rc == 2 and "closest: frontier.eps_cells" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_sweep_rejects_a_misspelt_key_before_any_episode(tmp_path, capsys):
    from experiments import sweep
    rc = sweep.main(["--method", "ours", "--grid", "policy.max_escape=1,3", "--runs", str(tmp_path / "runs"),
                     "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == 2 and "closest: policy.max_escapes" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()


@pytest.mark.slow
def test_a_sweep_over_a_policy_and_a_planner_knob_changes_the_episodes(tmp_path):
    """--grid over the frontier cost's size weight and the planner's obstacle inflation: each knob
    alone changes the episode from the defaults (before the tree, a bare inflate_cells reached the frontier section,
    never the planner); config.json records the resolved values. 320 steps: the size weight first
    picks another goal after about 90 forward moves here (with sliding, 80 steps no longer reach it)."""
    from experiments import sweep
    runs = tmp_path / "runs"
    rc = sweep.main(["--method", "ours", "--grid", "frontier.w_size=2,0", "--grid", "nav.plan_inflate_cells=3,5",
                     "--maps", "procedural:apartment:seed=105", "--starts", "1", "--seed", "4",
                     "--run-arg=--door-source", "--run-arg=gt", "--run-arg=--max-steps", "--run-arg=320",
                     "--runs", str(runs), "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == 0
    traj = {}
    for f in ("2", "0"):
        for n in ("3", "5"):
            d = runs / "ours" / f"frontier.w_size={f}_nav.plan_inflate_cells={n}" / "procedural_apartment_seed=105"
            traj[f, n] = (d / "episode_0" / "trajectory.json").read_text()
            tree = json.loads((d / "config.json").read_text())["config"]["tree"]
            assert tree["frontier"]["w_size"] == float(f) and tree["nav"]["plan_inflate_cells"] == int(n)
            assert tree["frontier"]["wave_inflate_cells"] == 1   # the planner's inflation went to nav only
    # from the defaults (w_size 2, inflation 3), each knob alone changes the episode
    assert traj["2", "3"] != traj["0", "3"]   # the explorer's knob
    assert traj["2", "3"] != traj["2", "5"]   # the planner's knob




# ------------------------------------------------------------------ one source (issue 38)
def _float_keys() -> list[str]:
    from roomseg_jax.config.tree import leaf_fields
    return [k for k, t, _ in leaf_fields() if t is float]


def test_every_key_is_defined_once_with_a_doc_and_its_allowed_values():
    """Each key is one field of one section class with its doc (and, for a number, its range); no
    class of the same name is written anywhere else in the package."""
    import ast
    from pathlib import Path

    from roomseg_jax.config.tree import leaf_fields
    owners = {}
    for key, t, f in leaf_fields():
        assert f.metadata.get("doc"), f"{key}: no doc"
        if t in (int, float) or str(t) == "int | None":
            assert "lo" in f.metadata, f"{key}: no range"
        if t is float:
            assert "hi" in f.metadata or "inf" in f.metadata, f"{key}: no finite range and no meaning of inf"
        owners.setdefault(key.rsplit(".", 1)[0], set())
    classes = {type(getattr(Config(), s)).__name__ for s in (f.name for f in dataclasses.fields(Config))}
    classes |= {"CameraIntrinsics", "Config"}
    root = Path(__file__).resolve().parents[1] / "roomseg_jax"
    where = {}
    for path in root.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.name in classes:
                where.setdefault(node.name, []).append(path.relative_to(root).as_posix())
    assert where.pop("CameraIntrinsics") == ["kernels/camera.py"]
    assert {name: paths for name, paths in where.items() if len(paths) != 1 or not paths[0].startswith("config/")} == {}
    assert set(where) == classes - {"CameraIntrinsics"}


@pytest.mark.parametrize("key", _float_keys())
@pytest.mark.parametrize("value", [float("inf"), float("-inf"), float("nan")])
def test_every_float_key_refuses_non_finite_values(key, value):
    with pytest.raises(ConfigError, match=rf"{key.rsplit('.', 1)[1]} must be a finite number"):
        Config().replace({key: value})


@pytest.mark.parametrize("key, value", [
    ("runner.min_room_m2", -1), ("runner.wake_fraction", 0), ("env.turn_deg", 25), ("env.camera.hfov_deg", 180),
    ("doors.min_door_width_m", 2.0), ("passages.max_ratio", 1.5), ("policy.next_room_order", "random"),
    ("frontier.eps_cells", 0), ("nav.replan_every", 0), ("evidence.rows", [0.7, 0.3]), ("env.stride", 0),
    ("runner.step_budget", -5), ("policy.max_escapes", -1), ("env.tall_band_m", [2.35, float("inf")])])
def test_out_of_range_values_name_the_key(key, value):
    with pytest.raises(ConfigError, match=f"config section {key.rsplit('.', 1)[0]}: .*{key.rsplit('.', 1)[1]}"):
        Config().replace({key: value})


def test_the_defaults_and_their_edges_are_accepted():
    edges = {"runner.min_room_m2": 0, "runner.wake_fraction": 1.0, "env.turn_deg": 90, "frontier.w_size": 0,
             "runner.step_budget": None, "nav.plan_inflate_cells": 0, "passages.max_ratio": 1.0}
    assert Config().replace(edges).runner.wake_fraction == 1.0


@pytest.mark.parametrize("old", sorted(RENAMED))
def test_an_old_key_name_is_refused_naming_the_new_one(old, tmp_path):
    new = RENAMED[old]
    with pytest.raises(ConfigError, match=f"config key '{old}' was renamed: use {new}"):
        Config().replace({old: 1})
    with pytest.raises(ConfigError, match=f"use {new}"):
        parse_assignment(f"{old}=1")
    section, leaf = old.split(".")
    f = tmp_path / "old.yaml"
    f.write_text(f"{section}:\n  {leaf}: 1\n")
    with pytest.raises(ConfigError, match=f"use {new}"):
        load_file(f)
    with pytest.raises(ConfigError, match=f"use {new}"):   # a run's config.json written before the rename
        Config.from_dict({section: {leaf: 1}})


def test_a_bare_old_name_names_every_successor_and_a_removed_key_says_why():
    with pytest.raises(ConfigError, match="use nav.plan_window_cells or passages.axis_window_cells"):
        resolve_key("window_cells")
    for key in list(REMOVED) + [k.rsplit(".", 1)[1] for k in REMOVED]:
        with pytest.raises(ConfigError, match="was removed: it was read nowhere"):
            resolve_key(key)
    assert not hasattr(Config(), "door_source")   # one knob: runner.door_source


def test_importing_the_configuration_does_not_import_jax():
    """The command line builds the tree before jax loads (a bad --set is refused in about a second)."""
    import subprocess
    import sys
    code = ("import sys, roomseg_jax.config as c; c.Config().replace({'runner.min_room_m2': 2}); "
            "c.load_file; print(sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxlib', 'torch')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_the_readme_key_table_is_the_sections_own():
    """README.md's "Configuration keys" table is ``python -m roomseg_jax.config`` (write it again with
    that command after changing a key)."""
    from pathlib import Path

    from roomseg_jax.config.table import key_table
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert key_table() in readme, "README.md's key table is stale: python -m roomseg_jax.config"


def test_the_architecture_table_names_every_section_and_its_class():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md").read_text()
    table = text[text.index("## The configuration tree"):]
    for f in dataclasses.fields(Config):
        cls = type(getattr(Config(), f.name))
        row = f"| `{f.name}` | `{cls.__name__}` | `{cls.__module__.replace('.', '/')}.py` |"
        assert row in table, row


def test_a_key_may_take_inf_only_where_it_says_what_inf_means():
    from roomseg_jax.config.key import check, key

    @dataclasses.dataclass(frozen=True)
    class Toy:
        reach: float = key(1.0, "how far (m)", lo=0.0, inf="no limit")
        share: float = key(0.5, "a share", lo=0.0, hi=1.0)

    check(Toy(reach=float("inf")))
    for bad in (Toy(reach=float("nan")), Toy(reach=float("-inf")), Toy(share=float("inf"))):
        with pytest.raises(ValueError, match="must be a finite number"):
            check(bad)
    with pytest.raises(ValueError, match=r"share must be in \[0, 1\], got 1.5"):
        check(Toy(share=1.5))
