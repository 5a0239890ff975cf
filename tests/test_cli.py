import pytest

from roomseg_jax import cli


def test_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for name in cli.COMMANDS:
        assert name in out


def test_unknown_command_is_an_error(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["no-such-command"])
    assert e.value.code == 2


def test_argument_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "--map", "m.png", "--out", "o", "--starts", "many"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and len(err.strip().splitlines()) == 1, err
    assert err.startswith("roomseg run: error: argument --starts: invalid int value: 'many'")


def test_run_help_lists_every_method(capsys):
    from roomseg_jax.methods import METHODS
    with pytest.raises(SystemExit) as e:
        cli.main(["run", "--help"])
    assert e.value.code == 0
    assert "--method {" + ",".join(METHODS) + "}" in capsys.readouterr().out


def test_the_lists_kept_apart_from_jax_match_their_sources():
    """The procedural kinds are copied into the commands so that --help and the
    input checks need no jax; the copies must agree with their sources."""
    from roomseg_jax.commands import _validate
    from roomseg_jax.sim.generator import KINDS
    assert _validate.PROCEDURAL_KINDS == KINDS
    from roomseg_jax.baselines._maps import FREE_MIN_GRAY
    assert _validate.FREE_GRAY == FREE_MIN_GRAY
    src = (cli.Path(__file__).resolve().parents[1] / "detector" / "__init__.py").read_text()
    assert f'WEIGHTS_ENV = "{_validate.WEIGHTS_ENV}"' in src    # no torch import for this


def test_run_help_imports_no_jax():
    import subprocess
    import sys
    code = ("import sys; from roomseg_jax.cli import main\ntry: main(['run', '--help'])\nexcept SystemExit: pass\n"
            "print('jax' in sys.modules, 'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "--fresh" in proc.stdout and "--max-pixels" in proc.stdout, proc.stderr
    assert proc.stdout.strip().splitlines()[-1] == "False False"
