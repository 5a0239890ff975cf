"""The batches' time splits summed (``outputs.split_totals``) and the ``time:`` line of ``roomseg run``."""

from roomseg_jax.explore.run.outputs import split_totals, stage_line


def _split(rollout, host, steps, wall):
    return dict(timers=dict(rollout=rollout, host=host), counts=dict(agent_steps=steps, slot_steps=steps + 1),
                wall_s=wall, compile=dict(seconds=0.0))


def test_split_totals_add_every_stage_count_and_wall_time():
    t = split_totals([_split(2.0, 0.5, 100, 3.0), _split(1.0, 0.25, 50, 1.0)])
    assert t == dict(timers=dict(rollout=3.0, host=0.75), counts=dict(agent_steps=150, slot_steps=152), wall_s=4.0)


def test_stage_line_gives_the_stages_and_the_rate():
    line = stage_line([_split(2.0, 0.5, 100, 3.0), _split(1.0, 0.25, 50, 1.0)])
    assert line == "time: rollout 3.0 s, host 0.8 s; 38 agent-steps/s"
    assert stage_line([]) == "time: no batch ran (every episode was already written)"
    assert stage_line([_split(0.0, 0.0, 0, 0.0)]) == "time: rollout 0.0 s, host 0.0 s"   # no rate without time


def test_a_resumed_run_keeps_the_earlier_time_splits(tmp_path):
    """A run folder's summary.json keeps the splits of the run that wrote its episodes when a resumed
    run finds them all written (its own batch ran no rollout), and appends the batches that did run."""
    import json

    from roomseg_jax.config import Config
    from roomseg_jax.methods import write_run_files
    first = dict(_split(2.0, 0.5, 100, 3.0), counts=dict(agent_steps=100, rollouts=4))
    idle = dict(_split(0.0, 0.0, 0, 0.0), counts=dict(agent_steps=0, rollouts=0))
    write_run_files(tmp_path, 0, {}, Config(), [first])
    write_run_files(tmp_path, 0, {}, Config(), [idle])
    assert json.loads((tmp_path / "summary.json").read_text())["time_split"] == [first]
    later = dict(first, wall_s=1.0)
    write_run_files(tmp_path, 0, {}, Config(), [idle, later])
    assert json.loads((tmp_path / "summary.json").read_text())["time_split"] == [first, later]
