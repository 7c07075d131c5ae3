"""Model API: per-project units, the time symbol, and model-definition errors that say what to do.

Built from small purpose-built models in a temporary models_src (seconds each); the time model is
checked against its closed-form solution through fmpy's own simulate_fmu.
"""
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cyclo_cosim.toolchain import build as B
from cyclo_cosim.toolchain.model import ModelError

MOTOR = '''
from cyclo_cosim.toolchain.model import Model

def define():
    m = Model("motor")
    R = m.parameter("R", 1.0, "Ohm")
    L = m.parameter("L", 0.5, "H")
    K = m.parameter("K", 0.01, "N.m/A")
    J = m.parameter("J", 0.01, "kg.m2")
    v = m.input("v", 0.0, "V")
    i = m.state("i", unit="A")
    w = m.state("w", unit="rad/s")
    m.derivative("i", (v - R * i - K * w) / L)
    m.derivative("w", K * i / J)
    m.output("w", w, "{w_unit}")
    m.output("i", i, "A")
    return m
'''

PLAIN = '''
from cyclo_cosim.toolchain.model import Model

def define():
    m = Model("plain")
    u = m.input("u", 0.0, "m")
    x = m.state("x", unit="m")
    m.derivative("x", u - x)
    m.output("x", x, "m")
    return m
'''


def models(root: Path, **files) -> Path:
    d = root / "models_src"
    d.mkdir(parents=True, exist_ok=True)
    (d / "__init__.py").write_text("")
    for name, text in files.items():
        if name == "units_toml":
            (d / "units.toml").write_text(textwrap.dedent(text))
        else:
            (d / f"{name}.py").write_text(textwrap.dedent(text))
    return d


def build(root, names):
    return B.build(names, (2,), models_dir=root / "models_src", fmu_dir=root / "fmus")


def fmu(root, name):
    return root / "fmus" / "fmi2" / f"{name}.fmu"


def test_si_derived_units_are_built_in_and_declared_in_the_fmu(tmp_path):
    models(tmp_path, motor=MOTOR.replace("{w_unit}", "rad/s"))
    build(tmp_path, ["motor"])
    assert validate_fmu(str(fmu(tmp_path, "motor"))) == []
    md = read_model_description(str(fmu(tmp_path, "motor")))
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert set(units) == {"Ohm", "H", "N.m/A", "kg.m2", "V", "A", "rad/s", "s"}  # used only
    ohm = units["Ohm"]
    assert (ohm.kg, ohm.m, ohm.s, ohm.A) == (1, 2, -3, -2)


def test_every_unknown_unit_is_listed_with_the_closest_known_and_how_to_define_one(tmp_path):
    text = MOTOR.replace('"Ohm"', '"ohm"').replace('"H")', '"henry")') \
        .replace("{w_unit}", "furlong/s")
    models(tmp_path, motor=text)
    with pytest.raises(ModelError) as err:
        build(tmp_path, ["motor"])
    msg = str(err.value)
    for part in ("variable 'R' has unknown unit 'ohm' (closest known: Ohm",
                 "variable 'L' has unknown unit 'henry'",
                 "variable 'w' has unknown unit 'furlong/s'", "models_src/units.toml",
                 "m.unit("):
        assert part in msg, msg
    assert not (tmp_path / "fmus").exists() or not any((tmp_path / "fmus").rglob("*.fmu"))


def test_a_project_unit_changes_only_the_fmus_that_use_it(tmp_path):
    """units.toml enters every model's source key, but only a model that uses a unit gets it
    in its model description: the other FMUs keep their bytes."""
    models(tmp_path, motor=MOTOR.replace("{w_unit}", "rad/s"), plain=PLAIN)
    build(tmp_path, ["motor", "plain"])
    before = {n: fmu(tmp_path, n).read_bytes() for n in ("motor", "plain")}
    models(tmp_path, units_toml='''
        # project units
        furlong = { m = 1, factor = 201.168 }
        "rev/min" = { rad = 1, s = -1, factor = 0.10471975511965977 }
        ''')
    assert {r.name: r.built for r in build(tmp_path, ["motor", "plain"])} == \
        {"motor": False, "plain": False}
    assert {n: fmu(tmp_path, n).read_bytes() for n in before} == before
    models(tmp_path, motor=MOTOR.replace("{w_unit}", "rev/min"))
    assert {r.name: r.built for r in build(tmp_path, ["motor", "plain"])} == \
        {"motor": True, "plain": False}
    assert fmu(tmp_path, "plain").read_bytes() == before["plain"]
    md = read_model_description(str(fmu(tmp_path, "motor")))
    rpm = {u.name: u.baseUnit for u in md.unitDefinitions}["rev/min"]
    assert (rpm.rad, rpm.s, rpm.factor) == (1, -1, 0.10471975511965977)
    assert validate_fmu(str(fmu(tmp_path, "motor"))) == []


@pytest.mark.parametrize("toml, message", [
    ('V = { m = 1 }\n', "unit(s) 'V' already defined differently"),
    ('furlong = { metre = 1 }\n', "unit 'furlong': unknown key(s) 'metre'"),
    ('furlong = { m = 1.5 }\n', "exponent m = 1.5 is not an integer"),
    ('furlong = { m = 1, factor = -2 }\n', "factor = -2 is not a positive finite number"),
])
def test_bad_project_units_are_refused_naming_file_and_unit(tmp_path, toml, message):
    models(tmp_path, plain=PLAIN, units_toml=toml)
    with pytest.raises((B.BuildError, ModelError), match=re.escape(message)) as err:
        build(tmp_path, ["plain"])
    assert "units.toml" in str(err.value)


def test_model_unit_defines_a_unit_for_one_model(tmp_path):
    text = MOTOR.replace("{w_unit}", "krpm").replace(
        '    m.output("w"', '    m.unit("krpm", rad=1, s=-1, factor=104.71975511965977)\n'
                           '    m.output("w"')
    models(tmp_path, motor=text)
    build(tmp_path, ["motor"])
    md = read_model_description(str(fmu(tmp_path, "motor")))
    assert {u.name: u.baseUnit.factor for u in md.unitDefinitions}["krpm"] == 104.71975511965977


CLOCKED = '''
import casadi as ca
from cyclo_cosim.toolchain.model import Model

def define():
    m = Model("clocked", solver_step=1e-3)
    t = m.time
    x = m.state("x", unit="1")
    k = m.state("t_last", unit="s", discrete=True)
    m.derivative("x", ca.cos(t))        # x(t) = sin(t) (RK4 stages at the stage times)
    m.update("t_last", t)               # the step's start time, held for one step
    m.output("x", x, "1")
    m.output("sin_t", ca.sin(t), "1")   # the time of the communication point
    m.output("t_last", k, "s")
    return m
'''


@pytest.mark.parametrize("fmi", [2, 3])
def test_time_symbol_in_derivatives_updates_and_outputs_matches_closed_form(tmp_path, fmi):
    models(tmp_path, clocked=CLOCKED, plain=PLAIN)
    B.build(["clocked", "plain"], (fmi,), models_dir=tmp_path / "models_src",
            fmu_dir=tmp_path / "fmus")
    path = tmp_path / "fmus" / f"fmi{fmi}" / "clocked.fmu"
    assert validate_fmu(str(path)) == []
    res = simulate_fmu(str(path), start_time=0.5, stop_time=2.5,
                       output_interval=0.1, output=["x", "sin_t", "t_last"])
    t = res["time"]
    np.testing.assert_allclose(res["x"], np.sin(t) - np.sin(0.5), atol=1e-12)
    np.testing.assert_allclose(res["sin_t"], np.sin(t), atol=1e-15)
    np.testing.assert_allclose(res["t_last"][1:], t[:-1], atol=1e-12)
    if fmi == 3:
        return
    # a model that does not read time keeps the old function signatures
    src = (tmp_path / "models_src").parent / "fmus" / "fmi2" / "plain.fmu"
    import zipfile
    with zipfile.ZipFile(src) as z:
        assert "arg[5]" not in z.read("sources/plain_fmi2.c").decode()


@pytest.mark.parametrize("body, message", [
    # a stray symbol in a derivative: named, with its role and the closest declared name
    ('J2 = ca.SX.sym("J2")\n    m.derivative("x", (u - x) / J2)',
     re.escape("derivative of state 'x' uses 'J2', which is not one of the model's parameters, "
               "inputs, states or m.time (m.h only in update) (closest declared: J)")),
    # a symbol of a declared name, but not the declared one
    ('m.output("y", ca.SX.sym("u") * 2, "m")',
     "output 'y' uses 'u'.*another symbol of that name"),
    ('m.derivative("x", m.h * x)', "derivative of state 'x' uses 'h'.*exists only in update"),
    ('m.state("z", start=u, unit="m", discrete=True)\n    m.update("z", u)',
     "start of state 'z' uses 'u'.*parameters \\(initial states are computed from parameters"),
    ('m.update("xx", x)', "no state 'xx' \\(closest: x\\); declare it first"),
    ('m.output("y", ca.if_else(u > 0, u, 0) if u > 0 else u, "m")',
     "Python control flow on a symbolic value at .*plain.py:\\d+: .*Use ca.if_else"),
])
def test_model_definition_errors_say_what_to_do(tmp_path, body, message):
    text = ("import casadi as ca\n" + PLAIN).replace(
        '    m.output("x", x, "m")', '    m.output("x", x, "m")\n    J = m.parameter("J", 1, "1")\n'
                                    f'    {body}')
    text = text.replace('    m.derivative("x", u - x)\n', '') if 'derivative("x"' in body \
        else text
    models(tmp_path, plain=text)
    with pytest.raises(ModelError, match=f"model 'plain': .*{message}"):
        build(tmp_path, ["plain"])


def _arch_snippets():
    text = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    return [b for b in re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
            if "def define():" in b]


@pytest.mark.parametrize("index", [0, 1])
def test_architecture_model_snippets_run_when_pasted_and_build(tmp_path, index):
    """The Model API examples of docs/architecture.md, pasted into a models_src file as they
    are, build into FMUs that validate (and the falling mass lands and stays on the ground)."""
    snippet = _arch_snippets()[index]
    namespace = {}
    exec(compile(snippet, "architecture.md", "exec"), namespace)
    name = namespace["define"]().check().name
    models(tmp_path, **{name: snippet})
    build(tmp_path, [name])
    assert validate_fmu(str(fmu(tmp_path, name))) == []
    if name == "falling":
        res = simulate_fmu(str(fmu(tmp_path, name)), stop_time=1.0, output_interval=0.01,
                           output=["z", "steps", "clock"])
        t_hit = (2 * 2.0 / 9.81) ** 0.5
        assert res["z"][res["time"] < t_hit - 0.02].min() > 0 and res["z"][-1] == 0.0
        np.testing.assert_allclose(res["clock"], res["time"], atol=1e-12)
        assert res["steps"][-1] == 100


def test_scenario_name_typos_get_the_closest_names():
    from cyclo_cosim.master.fmu_instance import Var
    from cyclo_cosim.master.graph import check_connections, parse_connection
    interfaces = {"plant": {"w": Var("w", 1, "Real", "output", "continuous", "rad/s", None),
                            "v": Var("v", 2, "Real", "input", "continuous", "V", 0.0)},
                  "ctrl": {"u": Var("u", 1, "Real", "output", "discrete", "V", None),
                           "y": Var("y", 2, "Real", "input", "continuous", "rad/s", 0.0)}}
    errors, _ = check_connections(interfaces, [parse_connection("plant.ww -> ctrl.y"),
                                               parse_connection("ctrl.u -> plantt.v")])
    assert "instance 'plant' has no variable 'ww' (closest: w)" in errors[0]
    assert "unknown instance 'plantt' (closest: plant)" in errors[1]
