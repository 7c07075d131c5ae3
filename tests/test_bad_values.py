"""Bad values are refused before anything is instantiated: non-finite parameters and start
values, malformed external input tables, integers outside int32; a non-finite recorded input
is reported as an input."""
import numpy as np
import pytest

from _master_fixtures import chain, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import ExternalInputs, InstanceSpec, System, simulate
from cyclo_cosim.master.fmu_instance import FmuInstance


@pytest.fixture
def no_instantiate(monkeypatch):
    def refuse(self):
        raise AssertionError(f"{self.name} was instantiated")
    monkeypatch.setattr(FmuInstance, "instantiate", refuse)


def run_cli(capsys, *argv):
    code = main(list(map(str, argv)))
    return code, capsys.readouterr().err


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "1e400", "-1e400"])
@pytest.mark.parametrize("target", ["gain.k", "gain.u"])  # a parameter, an input's start value
def test_set_non_finite_is_refused(demo, tmp_path, capsys, no_instantiate, text, target):
    out = tmp_path / "o.csv"
    code, err = run_cli(capsys, "run", chain(tmp_path), "--set", f"{target}={text}", "-o", out)
    assert code == 2
    assert f"--set {target}={text}" in err and "not a finite number" in err
    assert not out.exists()


@pytest.mark.parametrize("text", ["nan", "inf", "-inf", "1e400"])
def test_toml_non_finite_parameter_is_refused(demo, tmp_path, capsys, no_instantiate, text):
    p = write_scenario(tmp_path, f"""
        [instances.g]
        fmu = "{{fmus}}/fmi2/demo_gain.fmu"
        parameters = {{ k = {text} }}
        """)
    code, err = run_cli(capsys, "validate", p)
    assert code == 2 and "instances.g.parameters.k" in err and "not a finite number" in err
    code, err = run_cli(capsys, "run", p, "-o", tmp_path / "o.csv")
    assert code == 2 and "instances.g.parameters.k" in err


def test_run_settings_non_finite_are_refused(demo, tmp_path, capsys, no_instantiate):
    for text in ("nan", "inf", "1e400"):
        code, err = run_cli(capsys, "run", chain(tmp_path), "--set", f"run.stop={text}")
        assert code == 2 and "not a finite number" in err


def test_explicit_opt_in_lets_nan_through(demo):
    """A Python caller testing an FMU's own NaN handling may opt in."""
    spec = InstanceSpec("g", paths.fmu_path("demo_gain", 2), {"k": float("nan")})
    with pytest.raises(CliError, match="not a finite number"):
        simulate(System([spec], [], stop=0.02, step=0.01))
    r = simulate(System([spec], [], stop=0.02, step=0.01, allow_nonfinite=True))
    # the NaN reaches the FMU, whose own handling (core.c.j2) is to refuse it: Error at set
    assert r.status == "failed" and "setReal failed" in r.failure["reason"]


# -- external input tables ---------------------------------------------------------------------
def inputs_scenario(tmp_path, table: bytes, interp="hold", inst="g", fmu="demo_gain",
                    record='["g.y"]'):
    (tmp_path / "in.csv").write_bytes(table)
    return write_scenario(tmp_path, f"""
        [run]
        stop = 0.2
        step = 0.05
        [instances.{inst}]
        fmu = "{{fmus}}/fmi2/{fmu}.fmu"
        [record]
        signals = {record}
        [inputs]
        csv = "in.csv"
        interpolation = "{interp}"
        """)


@pytest.mark.parametrize("table, where", [
    (b"time,g.u\n0.0,1.0\n0.1,nan\n", "line 3, column 2 (g.u): 'nan' is not a finite"),
    (b"time,g.u\n0.0,1.0\n0.1,inf\n", "line 3, column 2 (g.u): 'inf' is not a finite"),
    (b"time,g.u\n0.0,1.0\n0.1,1e400\n", "line 3, column 2 (g.u): '1e400' is not a finite"),
    (b"time,g.u\n0.0,1.0\nnan,2.0\n", "line 3, column 1 (time): 'nan' is not a finite"),
    (b"time,g.u\n0.0,1.0\n,2.0\n", "line 3, column 1 (time): empty value"),
    (b"time,g.u\n0.0,\n", "line 2, column 2 (g.u): empty value"),
    (b"time,g.u,g.u\n0.0,1.0,2.0\n", "line 1, column 3: duplicate column 'g.u' (also column 2)"),
    (b"time,g.u\n0.0,1.0\n0.1,2.0,3.0\n", "line 3: 3 values, the header has 2 columns"),
    (b"time,g.u\n0.0,1.0\n0.1\n", "line 3: 1 values, the header has 2 columns"),
    (b"\xef\xbb\xbftime,g.u\n0.0,1.0\n", "line 1: starts with a UTF-8 byte-order mark"),
    (b"time,g.u\n0.0,1.0\n0.0,2.0\n", "line 3, column 1 (time): 0.0 after 0.0"),
    (b"time,g.u\n0.0,x\n", "line 2, column 2 (g.u): 'x' is not a number"),
])
def test_bad_input_table_names_file_line_column(demo, tmp_path, capsys, no_instantiate,
                                                table, where):
    p = inputs_scenario(tmp_path, table)
    code, err = run_cli(capsys, "run", p, "-o", tmp_path / "o.csv")
    assert code == 2
    assert f"{tmp_path / 'in.csv'}: {where}" in err
    assert not (tmp_path / "o.csv").exists()
    code, err2 = run_cli(capsys, "validate", p)
    assert code == 2 and where in err2


# -- integers: int32, no wrap; both executors agree -------------------------------------------
@pytest.fixture(scope="module")
def switch():
    from cyclo_cosim.toolchain.build import build
    build(["mode_switch"], (2,))
    return paths.fmu_path("mode_switch", 2)


@pytest.mark.parametrize("value", [2**31, -2**31 - 1, 1e10])
def test_integer_parameter_out_of_int32_is_refused(switch, tmp_path, capsys, no_instantiate,
                                                   value):
    p = write_scenario(tmp_path, """
        [instances.sw]
        fmu = "{fmus}/fmi2/mode_switch.fmu"
        """)
    code, err = run_cli(capsys, "run", p, "--set", f"sw.mode={value}", "-o", tmp_path / "o")
    assert code == 2 and "outside the Integer (int32) range" in err and "sw.mode" in err.replace(
        "instances.sw.parameters.mode", "sw.mode")


@pytest.mark.parametrize("cell, message", [
    ("2147483648", "expected a whole number within int32"),
    ("-2147483649", "expected a whole number within int32"),
    ("1.5", "expected a whole number within int32"),
])
def test_integer_input_column_is_range_checked(switch, tmp_path, capsys, no_instantiate, cell,
                                               message):
    p = inputs_scenario(tmp_path, f"time,sw.mode\n0.0,1\n0.1,{cell}\n".encode(), inst="sw",
                        fmu="mode_switch", record='["sw.mode"]')
    code, err = run_cli(capsys, "run", p, "-o", tmp_path / "o.csv")
    assert code == 2 and "row 2" in err and message in err and "sw.mode" in err


def test_linear_interpolation_onto_an_integer_input_is_refused(switch, tmp_path, capsys):
    p = inputs_scenario(tmp_path, b"time,sw.mode\n0.0,1\n0.1,3\n", interp="linear", inst="sw",
                        fmu="mode_switch", record='["sw.mode"]')
    code, err = run_cli(capsys, "run", p, "-o", tmp_path / "o.csv")
    assert code == 2 and "linear interpolation" in err


def test_int32_limits_pass_exactly_in_both_executors(switch, tmp_path):
    p = inputs_scenario(tmp_path, b"time,sw.mode\n0.0,2147483647\n0.1,-2147483648\n",
                        inst="sw", fmu="mode_switch", record='["sw.mode"]')
    got = {}
    for kernel in ("c", "python"):
        sc = scenario.load(p)
        r = simulate(sc.system, models=sc.resolved.models, kernel=kernel)
        got[kernel] = r.column("sw.mode").tolist()
    assert got["c"] == got["python"]
    assert got["c"][-1] == -2147483648 and got["c"][1] == 2147483647


# -- a non-finite recorded input is named as an input -----------------------------------------
@pytest.mark.parametrize("kernel", ["c", "python"])
def test_non_finite_recorded_input_is_named_as_input(tmp_path_factory, kernel):
    # an FMU that accepts a NaN input (the FMUs built here refuse it at set): a hand-written one
    from cfmus.build import build
    spec = InstanceSpec("g", build("lowpass", 2, tmp_path_factory.mktemp("cfmus")))
    ext = ExternalInputs(np.array([0.0, 0.05]), {"g.u": np.array([1.0, np.nan])})
    system = System([spec], [], stop=0.1, step=0.01, record=["g.u"], external=ext,
                    allow_nonfinite=True)
    r = simulate(system, kernel=kernel)
    assert r.status == "failed" and r.failure["instance"] == "g"
    assert r.failure["reason"].startswith("input u is not finite"), r.failure["reason"]


@pytest.mark.parametrize("kind", ["Real", "Float32"])
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
def test_check_value_refuses_non_finite_floats(kind, value):
    from types import SimpleNamespace

    from cyclo_cosim.master.values import check_value
    var = SimpleNamespace(type=kind, name="x")
    with pytest.raises(CliError, match="not a finite number"):
        check_value(var, value, "here")
    check_value(var, value, "here", allow_nonfinite=True)  # the explicit opt-in
    check_value(var, 1e308, "here")
