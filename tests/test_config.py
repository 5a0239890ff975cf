"""The configuration tree: dotted keys, one default per fact, overrides from the command line, a
file and the sweep, and the resolved tree recorded in config.json."""

import dataclasses
import json

import pytest

from roomseg_jax.explore.config import Config, ConfigError, leaf_keys, load_file, parse_assignment, resolve_key


def test_round_trip_and_hash():
    c = Config()
    again = Config.from_dict(json.loads(json.dumps(c.to_dict())))
    assert again == c and hash(again) == hash(c)   # the same compiled programs (static arguments)


def test_every_section_is_reachable():
    keys = set(leaf_keys())
    for key in ("env.forward_m", "env.camera.width", "nav.inflate_cells", "frontier.inflate_cells",
                "policy.max_escapes", "policy.min_progress_cells", "policy.min_room_cells",
                "doors.min_width_m", "evidence.strip_frac", "runner.step_budget", "runner.door_source"):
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


def test_dotted_and_bare_keys():
    c = Config().replace({"frontier.eps_cells": 5, "max_escapes": 1, "nav.inflate_cells": 4})
    assert (c.frontier.eps_cells, c.policy.max_escapes, c.nav.inflate_cells, c.frontier.inflate_cells) == (5.0, 1, 4, 1)
    assert isinstance(c.frontier.eps_cells, float)   # an int given for a float field is converted
    assert resolve_key("eps_cells") == ("frontier", "eps_cells")


@pytest.mark.parametrize("key, message", [
    ("inflate_cells", "ambiguous config key 'inflate_cells'.*nav.inflate_cells.*frontier.inflate_cells"),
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
    rc = sweep.main(["--method", "ours", "--grid", "frontier.w_size=2,0", "--grid", "nav.inflate_cells=3,5",
                     "--maps", "procedural:apartment:seed=105", "--starts", "1", "--seed", "4",
                     "--run-arg=--door-source", "--run-arg=gt", "--run-arg=--max-steps", "--run-arg=320",
                     "--runs", str(runs), "--out", str(tmp_path / "out"), "--no-progress"])
    assert rc == 0
    traj = {}
    for f in ("2", "0"):
        for n in ("3", "5"):
            d = runs / "ours" / f"frontier.w_size={f}_nav.inflate_cells={n}" / "procedural_apartment_seed=105"
            traj[f, n] = (d / "episode_0" / "trajectory.json").read_text()
            tree = json.loads((d / "config.json").read_text())["config"]["tree"]
            assert tree["frontier"]["w_size"] == float(f) and tree["nav"]["inflate_cells"] == int(n)
            assert tree["frontier"]["inflate_cells"] == 1   # the planner's inflation went to nav only
    # from the defaults (w_size 2, inflation 3), each knob alone changes the episode
    assert traj["2", "3"] != traj["0", "3"]   # the explorer's knob
    assert traj["2", "3"] != traj["2", "5"]   # the planner's knob


def test_the_jax_free_key_list_matches_the_tree():
    """``roomseg_jax.config_keys.KEYS`` (the CLI's key check before jax loads) is the tree's key list;
    after adding a field: ``python -m roomseg_jax.explore.config --write-keys``."""
    from roomseg_jax import config_keys
    from roomseg_jax.explore.config import leaf_keys
    assert list(config_keys.KEYS) == leaf_keys()
    from roomseg_jax.explore.config import _field_type, _kind
    assert list(config_keys.TYPES) == [_kind(_field_type(tuple(k.split(".")))) for k in leaf_keys()]
    assert config_keys.check("eps_cells", 5) == 5.0 and config_keys.check("runner.step_budget", "none") is None
    with pytest.raises(ConfigError, match="expected an integer"):
        config_keys.check("runner.compact_min", 2.5)
    assert config_keys.SECTIONS == tuple(f.name for f in dataclasses.fields(Config))
    flat = config_keys.resolved_values({})
    assert Config.from_dict(_nest(flat)) == Config() and list(flat) == leaf_keys()


def _nest(flat: dict) -> dict:
    tree: dict = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = tree
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return tree


@pytest.mark.parametrize("key, value", [
    ("runner.min_room_m2", -1), ("runner.wake_fraction", 0), ("env.turn_deg", 25), ("env.camera.hfov_deg", 180),
    ("doors.min_width_m", 2.0), ("passages.max_ratio", 1.5), ("policy.next_room_order", "random"),
    ("frontier.eps_cells", 0), ("nav.replan_every", 0), ("evidence.rows", [0.7, 0.3]), ("env.stride", 0),
    ("runner.step_budget", -5), ("policy.max_escapes", -1)])
def test_the_jax_free_rules_refuse_what_the_tree_refuses(key, value):
    """``config_rules.check_values`` on the flat keys (the CLI's range check before jax loads) gives
    the tree's own message: one rule set, used by both."""
    from roomseg_jax import config_keys, config_rules
    with pytest.raises(ConfigError) as tree_error:
        Config().replace({key: value})
    with pytest.raises(ValueError) as flat_error:
        config_rules.check_values(config_keys.resolved_values({key: value}))
    assert str(flat_error.value) in str(tree_error.value)
    assert key.rsplit(".", 1)[-1] in str(flat_error.value)


def test_the_jax_free_rules_accept_the_defaults_and_their_edges():
    from roomseg_jax import config_keys, config_rules
    config_rules.check_values(config_keys.resolved_values({}))
    edges = {"runner.min_room_m2": 0, "runner.wake_fraction": 1.0, "env.turn_deg": 90, "frontier.w_size": 0,
             "runner.step_budget": None, "nav.inflate_cells": 0, "passages.max_ratio": 1.0}
    config_rules.check_values(config_keys.resolved_values(edges))
    Config().replace(edges)
