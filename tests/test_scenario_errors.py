"""Bad scenario input: a message naming file and key, exit code 2, nothing written."""
import pytest

from _master_fixtures import chain, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main

BASE = """
    connections = [{conn}]
    [run]
    stop = {stop}
    step = {step}
    [instances.a]
    fmu = "{{fmus}}/fmi2/demo_gain.fmu"
    [instances.b]
    fmu = "{{fmus}}/fmi2/demo_lag.fmu"
    {extra}
"""


def scen(tmp_path, conn='"a.y -> b.u"', stop="1.0", step="0.1", extra=""):
    return write_scenario(tmp_path, BASE.format(conn=conn, stop=stop, step=step, extra=extra))


@pytest.mark.parametrize("kw, message", [
    ({"conn": '"a.y -> c.u"'}, "unknown instance 'c'"),
    ({"conn": '"a.y -> b.nope"'}, "instance 'b' has no variable 'nope'"),
    ({"conn": '"a.y -> b.u", "b.y -> b.u"'}, "input b.u is already connected"),
    ({"conn": '"a.y -> b.y"'}, "target b.y is output, not an input"),
    ({"conn": '"a.u -> b.u"'}, "source a.u is input, not an output"),
    ({"conn": '"a.y b.u"'}, "connections[0]: 'a.y b.u' is not of the form"),
    ({"step": "0.0"}, "run.step must be positive"),
    ({"step": "-0.1"}, "run.step must be positive"),
    ({"stop": "0.0"}, "run.stop (0.0) must be greater than run.start"),
    ({"step": "0.3"}, "not a whole number of steps"),
    ({"extra": "colour = 1"}, "unknown key instances.b.colour"),
    ({"extra": "[record]\nsignals = ['a.zzz']"}, "record.signals[0]: 'a.zzz' matches no variable"),
    ({"extra": "parameters = { k = 1.0 }"}, "instances.b.parameters.k: FMU demo_lag.fmu has no "
                                             "variable 'k'"),
    ({"extra": "parameters = { tau = 'fast' }"}, "tau is Real, got 'fast'"),
    ({"extra": "[runn]\nx = 1"}, "unknown key runn"),
])
def test_bad_scenario_exits_2_naming_file_and_key(demo, tmp_path, capsys, kw, message):
    p = scen(tmp_path, **kw)
    out = tmp_path / "out.csv"
    assert main(["run", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(p) in err
    assert not out.exists() and not out.with_suffix(".json").exists()
    assert main(["validate", str(p)]) == 2


def test_type_mismatch_is_refused(demo, tmp_path, capsys):
    p = write_scenario(tmp_path, """
        connections = ["t.count -> g.u"]
        [instances.t]
        fmu = "{fmus}/fmi2/demo_threshold.fmu"
        [instances.g]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        """)
    assert main(["validate", str(p)]) == 2
    assert "type mismatch, t.count is Integer but g.u is Real" in capsys.readouterr().err


def test_missing_and_corrupt_fmu(demo, tmp_path, capsys):
    (tmp_path / "broken.fmu").write_bytes(b"not a zip")
    for fmu, message in (("missing.fmu", "FMU file not found"),
                         ("broken.fmu", "not an FMU (not a zip archive)")):
        p = write_scenario(tmp_path, f'[instances.a]\nfmu = "{fmu}"\n')
        assert main(["run", str(p), "-o", str(tmp_path / "o.csv")]) == 2
        err = capsys.readouterr().err
        assert message in err and fmu in err
    assert not (tmp_path / "o.csv").exists()


def test_invalid_toml_names_the_file(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[run\nstop = 1")
    assert main(["validate", str(p)]) == 2
    assert f"{p}: invalid TOML" in capsys.readouterr().err


def test_algebraic_loop_is_refused_with_instances_and_variables(demo, tmp_path, capsys):
    p = write_scenario(tmp_path, """
        connections = ["g1.y -> g2.u", "g2.y -> g1.u"]
        [instances.g1]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        [instances.g2]
        fmu = "{fmus}/fmi3/demo_gain.fmu"
        """)
    assert main(["plan", str(p)]) == 2
    err = capsys.readouterr().err
    assert "algebraic loop" in err and "g1, g2" in err
    assert "g1.y -> g2.u -> g2.y -> g1.u -> g1.y" in err or \
        "g1.u -> g1.y -> g2.u -> g2.y -> g1.u" in err


def test_plan_prints_order_and_delays(demo, tmp_path, capsys):
    # lag (no feedthrough) and gain (feedthrough) in a feedback loop, declared gain first
    p = write_scenario(tmp_path, """
        connections = ["lag.y -> g.u", "g.y -> lag.u"]
        [instances.g]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        """)
    assert main(["plan", str(p)]) == 0
    out = capsys.readouterr().out
    assert "1. lag\n  2. g" in out
    assert "previous communication point (1; docs/timing.md):\n  g.y -> lag.u  sample-and-hold" \
        in out
    assert main(["plan", str(p), "--algorithm", "jacobi"]) == 0
    out = capsys.readouterr().out
    assert "previous communication point (2;" in out
    assert "lag.y -> g.u  one-step delay: g's outputs at t_k+1 use lag.y(t_k)" in out
    assert "g.y -> lag.u  sample-and-hold" in out


def test_set_overrides_parameters_and_run_settings(demo, tmp_path):
    p = chain(tmp_path)
    sc = scenario.load(p, sets=["gain.k=3.5", "run.stop=0.2"], step=0.05)
    assert sc.system.stop == 0.2 and sc.system.step == 0.05
    assert sc.system.instances[1].values == {"k": 3.5}
    assert sc.hash != scenario.load(p).hash
    with pytest.raises(Exception, match="--set nope.k=1: unknown instance 'nope'"):
        scenario.load(p, sets=["nope.k=1"])
    with pytest.raises(Exception, match="k is Real, got 'abc'"):
        scenario.load(p, sets=["gain.k=abc"])  # a string, refused by the type check


def test_swap_checks_the_interface(demo, tmp_path, capsys):
    p = chain(tmp_path)
    integ = str(demo("demo_integrator", 3))
    sc = scenario.load(p, swaps=[f"lag={integ}"])  # same u/y interface: accepted
    assert sc.resolved.models["lag"].identifier == "demo_integrator"
    osc = str(demo("demo_oscillator"))
    thr = str(demo("demo_threshold"))
    assert main(["run", str(p), "--swap", f"lag={osc}", "-o", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert f"--swap lag={osc}" in err and "u: missing (input Real)" in err
    assert "y: missing (output Real)" in err
    assert main(["validate", str(p), "--swap", f"gain={thr}"]) == 2
    err = capsys.readouterr().err
    assert "k: missing (set as a parameter)" in err and "y: missing (output Real)" in err
    assert not (tmp_path / "o.csv").exists()
