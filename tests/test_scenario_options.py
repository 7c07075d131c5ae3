"""One set of scenario options (--set, --unset, --swap, --map, --params, --start, --stop,
--step) for every command that runs a scenario; --unset drops a value the scenario sets so a
swapped-in FMU without that parameter runs; --params FILE.toml applies INST.VAR = value lines
as --set (issue 23 "Swapping in a controller with other parameters", issue 24 "Hints that lead
nowhere")."""
import json

import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main, make_parser

OPTIONS = {"--set", "--unset", "--swap", "--map", "--params", "--start", "--stop", "--step"}


def _options(command):
    sub = next(a for a in make_parser()._actions if a.dest == "command")
    return {s for a in sub.choices[command]._actions for s in a.option_strings}


@pytest.mark.parametrize("command", ["run", "plan", "validate", "export-ssp", "mission",
                                     "sweep", "sensitivity", "robustness", "study"])
def test_every_scenario_command_takes_the_same_options(command):
    assert OPTIONS <= _options(command), sorted(OPTIONS - _options(command))


@pytest.fixture
def chain(built_fmus):
    return paths.project().scenario_dir / "examples" / "demo_chain.toml"


def test_unset_lets_a_swapped_in_fmu_without_the_parameter_run(chain, tmp_path, capsys):
    """gain sets k = 2; demo_lag has no k. Without --unset the swap is refused (naming k and
    the option); with it the run equals the scenario written without that value."""
    lag = paths.fmu_path("demo_lag", 2)
    swap = ["--swap", f"gain={lag}"]
    assert main(["run", str(chain), *swap, "--stop", "0.2", "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "k: missing (set as a parameter)" in err and "--unset gain.k drops the value" in err
    assert not (tmp_path / "x.csv").exists()

    out = tmp_path / "unset.csv"
    assert main(["run", str(chain), *swap, "--unset", "gain.k", "--stop", "0.2", "-q",
                 "-o", str(out)]) == 0
    # the same system written out: gain's FMU is demo_lag and it sets nothing
    text = chain.read_text().replace("../../fmus", str(paths.project().fmu_dir))
    text = text.replace('fmu = "' + str(paths.project().fmu_dir) + '/fmi2/demo_gain.fmu"\n'
                        'parameters = { k = 2.0 }', f'fmu = "{lag}"')
    assert "demo_gain" not in text
    (tmp_path / "by_hand.toml").write_text(text)
    ref = tmp_path / "by_hand.csv"
    assert main(["run", str(tmp_path / "by_hand.toml"), "--stop", "0.2", "-q", "-o",
                 str(ref)]) == 0
    assert out.read_bytes() == ref.read_bytes()
    side, ref_side = (json.loads(f.with_suffix(".json").read_text()) for f in (out, ref))
    assert side["fmus"] == ref_side["fmus"]


@pytest.mark.parametrize("extra, message", [
    (["--unset", "gain.zz"], "--unset gain.zz: .* sets no value for 'zz' of instance 'gain' "
                             r"\(it sets: k\)"),
    (["--unset", "nope.k"], "--unset nope.k: unknown instance 'nope'"),
    (["--unset", "gain.k", "--set", "gain.k=3"], "--unset gain.k: also given with --set"),
    (["--unset", "run.stop"], "--unset run.stop: the run window cannot be unset"),
    (["--unset", "gain.k=1"], "--unset gain.k=1: expected INST.VAR"),
])
def test_unset_refuses_what_it_cannot_drop(chain, tmp_path, capsys, extra, message):
    assert main(["run", str(chain), *extra, "-o", str(tmp_path / "x.csv")]) == 2
    assert pytest.importorskip("re").search(message, capsys.readouterr().err)


def test_unset_keeps_the_error_for_every_other_mismatch(chain, tmp_path, capsys):
    """osc's output x feeds gain: swapping in demo_gain (no output x) stays an error, whatever
    is unset."""
    gain = paths.fmu_path("demo_gain", 2)
    assert main(["run", str(chain), "--swap", f"osc={gain}", "--unset", "osc.w", "-o",
                 str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "x: missing (output Real)" in err and "--map osc." in err


def test_mission_takes_map_and_unset_as_its_swap_hint_says():
    args = make_parser().parse_args(["mission", "--swap", "ctrl_aerial=x.fmu", "--map",
                                     "ctrl_aerial.a=b", "--unset", "ctrl_aerial.ki",
                                     "--params", "p.toml", "--stop", "5"])
    assert (args.maps, args.unsets, args.params_files, args.stop) == (
        ["ctrl_aerial.a=b"], ["ctrl_aerial.ki"], ["p.toml"], 5.0)


def test_params_file_is_applied_as_set(chain, tmp_path):
    params = tmp_path / "tuned.toml"
    params.write_text('# written by a tuner\ngain.k = 3.5\n[lag]\ntau = 0.02\n')
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["run", str(chain), "--params", str(params), "--stop", "0.2", "-q", "-o",
                 str(a)]) == 0
    assert main(["run", str(chain), "--set", "gain.k=3.5", "--set", "lag.tau=0.02", "--stop",
                 "0.2", "-q", "-o", str(b)]) == 0
    assert a.read_bytes() == b.read_bytes()
    # a --set after the file wins over the file's value
    c = tmp_path / "c.csv"
    assert main(["run", str(chain), "--params", str(params), "--set", "gain.k=2.0", "--set",
                 "lag.tau=0.05", "--stop", "0.2", "-q", "-o", str(c)]) == 0
    assert main(["run", str(chain), "--stop", "0.2", "-q", "-o", str(b)]) == 0
    assert c.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("text, message", [
    ("k = 3\n", "'k' = 3: expected INST.VAR = value"),
    ("gain.k = 3\nlag.tau = nan\n", "lag.tau: nan is not a finite number"),
    ("gain.k = 1979-05-27\n", "gain.k: a date"),
    ("gain.k = \n", "invalid TOML"),
    ("", "no values"),
    ("nope.k = 1\n", "unknown instance 'nope'"),
])
def test_a_bad_params_file_is_refused_naming_it(chain, tmp_path, capsys, text, message):
    params = tmp_path / "p.toml"
    params.write_text(text)
    assert main(["run", str(chain), "--params", str(params), "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert not (tmp_path / "x.csv").exists()


def test_params_round_trip_exactly():
    """Floats, strings with quotes and escapes, booleans and arrays come back as written."""
    import tomllib

    from cyclo_cosim.scenario.overrides import read_params
    values = {"a": 0.1 + 0.2, "b": 1e-300, "c": 'say "hi"\\n\u00e9', "d": True, "e": [1, 2.5],
              "f": -7}
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "p.toml"
        p.write_text("".join(f"x.{k} = {json.dumps(v) if not isinstance(v, bool) else 'true'}\n"
                             for k, v in values.items()))
        items = read_params(p)
    back = {i.partition("=")[0][2:]: tomllib.loads("v = " + i.partition("=")[2])["v"]
            for i in items}
    assert back == values


def test_sweep_passes_unset_and_params_to_every_run(chain, tmp_path):
    lag = paths.fmu_path("demo_lag", 2)
    params = tmp_path / "p.toml"
    params.write_text("lag.tau = 0.02\n")
    out = tmp_path / "sw"
    assert main(["sweep", str(chain), "--swap", f"gain={lag}", "--unset", "gain.k",
                 "--params", str(params), "--param", "gain.tau=0.05,0.1", "--stop", "0.1",
                 "--workers", "1", "-q", "-o", str(out), "--metric", "final",
                 "--metric-signals", "gain.y"]) == 0
    df = pd.read_parquet(out / "summary.parquet")
    assert list(df["status"]) == ["ok", "ok"]
    spec = json.loads((out / "sweep.json").read_text())
    assert spec["unsets"] == ["gain.k"] and "lag.tau=0.02" in spec["sets"]


def test_study_runs_both_controllers_with_the_scenario_options(built_fmus, tmp_path, capsys):
    """study --stop/--set apply to the PID and the NMPC run alike; a --swap of the instance
    the study swaps itself is refused."""
    sc = paths.project().scenario_dir / "aerial_pid_vs_nmpc.toml"
    out = tmp_path / "study"
    assert main(["study", str(sc), "--swap", "ctrl_aerial=x.fmu", "-o", str(out)]) == 2
    assert "give the NMPC FMU with --nmpc" in capsys.readouterr().err
    assert main(["study", str(sc), "--stop", "0.5", "--set", "fsm.v_air=3.5", "-o",
                 str(out)]) == 0
    for name in ("pid", "nmpc"):
        df = pd.read_csv(out / f"{name}.csv")
        assert df["time"].iloc[-1] == 0.5
        side = json.loads((out / f"{name}.json").read_text())
        assert side["stop"] == 0.5


def test_a_sweep_file_takes_unset_map_and_params(tmp_path):
    """The sweep file stands for the command line: its unset/map/params lists join the
    options' (params relative to the file)."""
    from cyclo_cosim.sweep.file import merge_sweep_file
    (tmp_path / "sw.toml").write_text(
        '[sweep]\nscenario = "s.toml"\nunset = ["gain.k"]\nmap = ["gain.a=b"]\n'
        'params = ["tuned.toml"]\n')
    args = make_parser().parse_args(["sweep", str(tmp_path / "sw.toml"), "--unset", "lag.tau"])
    merge_sweep_file(args)
    assert args.unsets == ["gain.k", "lag.tau"] and args.maps == ["gain.a=b"]
    assert args.params_files == [str(tmp_path / "tuned.toml")]
