"""The FMU toolchain on small purpose-built models: validity, structure, errors, increments."""
import shutil
import subprocess
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from cyclo_cosim.toolchain import build as B
from cyclo_cosim.toolchain.model import ModelError

LAG = '''
from cyclo_cosim.toolchain.model import Model
from models_src import shared

def define():
    m = Model("lag", description="first-order lag with a feedthrough output", solver_step=1e-3)
    tau = m.parameter("tau", shared.TAU, "s", "time constant")
    x0 = m.parameter("x_init", 1.0, "m", "initial state")
    u = m.input("u", 0.0, "m", "set point")
    v = m.input("v", 0.0, "m", "second input, read by 'uv' only")
    x = m.state("x", start=x0, unit="m")
    k = m.state("k", start=0, discrete=True)
    m.derivative("x", (u - x) / tau)
    m.update("k", k + 1)
    m.output("x", x, "m", "state")
    m.output("y", 2 * u + x, "m", "direct feedthrough of u")
    m.output("uv", u * v * tau, "m", "direct feedthrough of u and v, initially of tau too")
    m.output("steps", k, type="Integer")
    m.output("moving", x > 0.5, type="Boolean")
    return m
'''


def make_models(root: Path, lag=LAG, extra=None) -> Path:
    models = root / "models_src"
    models.mkdir(parents=True, exist_ok=True)
    (models / "__init__.py").write_text("")
    (models / "shared.py").write_text("TAU = 0.2\n")
    (models / "unrelated.py").write_text("X = 1\n")
    (models / "lag.py").write_text(textwrap.dedent(lag))
    for name, text in (extra or {}).items():
        (models / f"{name}.py").write_text(textwrap.dedent(text))
    return models


@pytest.fixture(scope="module")
def lag(tmp_path_factory):
    root = tmp_path_factory.mktemp("tc")
    models = make_models(root)
    B.build(["lag"], (2, 3), models_dir=models, fmu_dir=root / "fmus")
    return root


def slave(path, fmi):
    md = read_model_description(str(path))
    unzip = str(path.parent / f"unz{fmi}_{path.stem}")
    if not Path(unzip).exists():
        from fmpy import extract
        extract(str(path), unzip)
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    fmu = cls(guid=md.guid if fmi == 2 else md.instantiationToken, unzipDirectory=unzip,
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="lag")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr


def run(fmu, vr, fmi, u=0.0, steps=50, h=0.01, tau=None):
    fmu.instantiate()
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
    if tau is not None:
        (fmu.setReal if fmi == 2 else fmu.setFloat64)([vr["tau"]], [tau])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    get = fmu.getReal if fmi == 2 else fmu.getFloat64
    set_ = fmu.setReal if fmi == 2 else fmu.setFloat64
    out = []
    for i in range(steps):
        set_([vr["u"]], [u])
        fmu.doStep(i * h, h)
        out.append(get([vr["x"], vr["y"]]))
    return np.array(out)


@pytest.mark.parametrize("fmi", [2, 3])
def test_built_fmu_validates_and_matches_exact_solution(lag, fmi):
    path = lag / "fmus" / f"fmi{fmi}" / "lag.fmu"
    assert validate_fmu(str(path)) == []
    fmu, vr = slave(path, fmi)
    out = run(fmu, vr, fmi, u=0.0, steps=50, h=0.01)
    t = 0.01 * np.arange(1, 51)
    # x' = -x / 0.2 from x = 1: RK4 with 1 ms sub-steps is accurate to ~1e-12 here.
    np.testing.assert_allclose(out[:, 0], np.exp(-t / 0.2), rtol=1e-10)
    np.testing.assert_allclose(out[:, 1], out[:, 0])  # y = 2u + x with u = 0
    fmu.terminate()
    fmu.freeInstance()


def test_fmi2_and_fmi3_builds_give_identical_outputs(lag):
    results = []
    for fmi in (2, 3):
        fmu, vr = slave(lag / "fmus" / f"fmi{fmi}" / "lag.fmu", fmi)
        results.append(run(fmu, vr, fmi, u=0.7, steps=40, tau=0.05))
        fmu.freeInstance()
    assert np.array_equal(results[0], results[1])


def test_parameter_set_in_initialization_changes_initial_state_and_dynamics(lag):
    fmu, vr = slave(lag / "fmus" / "fmi2" / "lag.fmu", 2)
    fast = run(fmu, vr, 2, steps=10, tau=0.05)
    fmu.freeInstance()
    fmu, vr = slave(lag / "fmus" / "fmi2" / "lag.fmu", 2)
    slow = run(fmu, vr, 2, steps=10, tau=0.5)
    fmu.freeInstance()
    assert fast[-1, 0] < slow[-1, 0]


@pytest.mark.parametrize("fmi", [2, 3])
def test_get_set_fmu_state_reproduces_a_step(lag, fmi):
    fmu, vr = slave(lag / "fmus" / f"fmi{fmi}" / "lag.fmu", fmi)
    run(fmu, vr, fmi, u=1.5, steps=5)
    get = fmu.getReal if fmi == 2 else fmu.getFloat64
    state = fmu.getFMUstate() if fmi == 2 else fmu.getFMUState()
    fmu.doStep(0.05, 0.01)
    first = get([vr["x"], vr["y"]])
    (fmu.setFMUstate if fmi == 2 else fmu.setFMUState)(state)
    fmu.doStep(0.05, 0.01)
    assert get([vr["x"], vr["y"]]) == first
    fmu.freeInstance()


def test_model_structure_declares_direct_feedthrough_only_where_an_output_reads_an_input(lag):
    md = read_model_description(str(lag / "fmus" / "fmi2" / "lag.fmu"))
    deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
    assert deps == {"x": [], "y": ["u"], "uv": ["u", "v"], "steps": [], "moving": []}
    init = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
    # initially x = x_init and uv = u v tau: parameters count as dependencies there
    assert init["x"] == ["x_init"] and init["uv"] == ["tau", "u", "v"]
    assert init["y"] == ["u", "x_init"]
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["tau"] == "s" and units["x"] == "m"


def test_integer_and_boolean_outputs_and_type_checks(lag):
    fmu, vr = slave(lag / "fmus" / "fmi2" / "lag.fmu", 2)
    run(fmu, vr, 2, u=0.0, steps=3)
    assert fmu.getInteger([vr["steps"]]) == [3]
    assert fmu.getBoolean([vr["moving"]]) == [True]
    with pytest.raises(Exception):
        fmu.getReal([vr["steps"]])  # an Integer variable read as Real is an FMI error
    fmu.freeInstance()


def test_only_fmi_functions_are_exported(lag):
    with zipfile.ZipFile(lag / "fmus" / "fmi2" / "lag.fmu") as z:
        so = lag / "lag2.so"
        so.write_bytes(z.read("binaries/linux64/lag.so"))
    names = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True,
                           text=True, check=True).stdout.split()
    exported = [n for n in names if n[0].isalpha() and len(n) > 1 and not n.isupper()]
    assert exported and all(n.startswith("fmi2") for n in exported), exported


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_rebuilds_binary_from_shipped_sources(lag, tmp_path, fmi):
    from fmpy import extract
    from fmpy.build import build_platform_binary
    unzip = tmp_path / "src"
    extract(str(lag / "fmus" / f"fmi{fmi}" / "lag.fmu"), str(unzip))
    shutil.rmtree(unzip / "binaries")
    build_platform_binary(str(unzip))
    assert list((unzip / "binaries").rglob("lag.so"))
    # the rebuilt binary loads, steps and gives the shipped binary's outputs
    md = read_model_description(str(unzip / "modelDescription.xml"))
    cls = FMU2Slave if fmi == 2 else FMU3Slave
    rebuilt = cls(guid=md.guid if fmi == 2 else md.instantiationToken,
                  unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="lag")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    got = run(rebuilt, vr, fmi, u=0.0, steps=50, h=0.01)
    rebuilt.terminate()
    rebuilt.freeInstance()
    shipped, vr2 = slave(lag / "fmus" / f"fmi{fmi}" / "lag.fmu", fmi)
    want = run(shipped, vr2, fmi, u=0.0, steps=50, h=0.01)
    shipped.terminate()
    shipped.freeInstance()
    np.testing.assert_allclose(got[:, 0], np.exp(-0.01 * np.arange(1, 51) / 0.2), rtol=1e-10)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)


def test_incremental_rebuilds_only_on_relevant_change(tmp_path):
    models = make_models(tmp_path)
    fmus = tmp_path / "fmus"
    first = B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)
    assert [r.built for r in first] == [True]
    data = (fmus / "fmi2" / "lag.fmu").read_bytes()
    assert [r.built for r in B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)] == [False]
    (models / "unrelated.py").write_text("X = 2\n")  # not imported by lag
    assert [r.built for r in B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)] == [False]
    (models / "shared.py").write_text("TAU = 0.3\n")  # imported by lag
    assert [r.built for r in B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)] == [True]
    (models / "shared.py").write_text("TAU = 0.2\n")
    B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)
    assert (fmus / "fmi2" / "lag.fmu").read_bytes() == data  # same sources, same bytes


def test_a_change_that_alters_no_generated_text_keeps_the_fmu_bytes(tmp_path):
    """The FMU is named by its content, not by the files that might have changed it: a new
    file in models_src (it enters every model's source key) makes the build look again, find
    the same generated texts and only re-key the FMU; its bytes (and so every golden sha256)
    stay the same."""
    models = make_models(tmp_path)
    fmus = tmp_path / "fmus"
    B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)
    fmu = fmus / "fmi2" / "lag.fmu"
    data, key = fmu.read_bytes(), B.key_path(fmu).read_text()
    (models / "notes.txt").write_text("a file every model's source key covers\n")
    assert [r.built for r in B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)] == [False]
    assert fmu.read_bytes() == data and B.key_path(fmu).read_text() != key
    assert B.is_current(fmu, B.source_key("lag", 2, models))
    # the GUID is the content digest, also stored as the zip comment
    md = read_model_description(str(fmu))
    assert md.guid.strip("{}").replace("-", "") == B.fmu_digest(fmu)[:32]
    # a tampered FMU (other content than its key file says) is rebuilt
    with zipfile.ZipFile(fmu, "a") as z:
        z.comment = b"0" * 64
    assert [r.built for r in B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)] == [True]
    assert fmu.read_bytes() == data


@pytest.mark.parametrize("fault, message", [
    ('m.output("x", x, "m")', "duplicate variable 'x'"),
    ('m.parameter("gain", 2.0)', "variable 'gain' has no unit"),
    ('m.input("w", 0.0, "furlong")', "variable 'w' has unknown unit 'furlong'"),
    ('m.variables.append(__import__("cyclo_cosim.toolchain.model", fromlist=["V"]).Variable('
     '"bad", "local", "Real", "m"))', "variable 'bad' has bad causality 'local'"),
    ('m.hold_while(m.h > 0)', "hold condition uses 'h'"),
])
def test_bad_model_definition_fails_naming_model_and_variable(tmp_path, fault, message):
    lag = LAG.replace("    return m\n", f"    {fault}\n    return m\n")
    models = make_models(tmp_path, lag)
    with pytest.raises(ModelError, match=f"model 'lag': {message}"):
        B.build(["lag"], (2,), models_dir=models, fmu_dir=tmp_path / "fmus")
    assert not (tmp_path / "fmus").exists() or not any((tmp_path / "fmus").rglob("*"))


def test_failed_compile_reports_compiler_error_and_leaves_no_partial_file(tmp_path):
    lag = LAG.replace("    return m\n", "    m.c_after_step = 'this_is_not_c(;'\n    return m\n")
    models = make_models(tmp_path, lag)
    fmus = tmp_path / "fmus"
    with pytest.raises(B.CompileError, match=r"model 'lag' \(FMI 2\): C compilation failed"
                                             r"(.|\n)*error"):
        B.build(["lag"], (2,), models_dir=models, fmu_dir=fmus)
    assert not any(p.is_file() for p in fmus.rglob("*")) if fmus.exists() else True


def test_unknown_model_name_is_refused(tmp_path):
    models = make_models(tmp_path)
    with pytest.raises(B.BuildError, match="no model named nosuch"):
        B.build(["nosuch"], (2,), models_dir=models, fmu_dir=tmp_path / "fmus")


def test_building_another_models_folder_leaves_the_projects_models_importable(tmp_path):
    import sys

    from cyclo_cosim import paths
    before = sys.modules.get("models_src")
    B.build(["lag"], (2,), models_dir=make_models(tmp_path), fmu_dir=tmp_path / "fmus")
    import models_src.vehicle  # the project's shared physics, not the temporary package
    assert Path(models_src.vehicle.__file__).resolve().parent == paths.MODELS_DIR.resolve()
    assert sys.modules.get("models_src") is before or before is None
    assert str(tmp_path) not in sys.path


def test_same_sources_in_another_folder_give_the_same_fmu_bytes(tmp_path):
    """No path enters an FMU or its hash: a clean clone builds what the golden files record."""
    a, b = tmp_path / "a", tmp_path / "elsewhere" / "b"
    B.build(["lag"], (2, 3), models_dir=make_models(a), fmu_dir=a / "fmus")
    B.build(["lag"], (2, 3), models_dir=make_models(b), fmu_dir=b / "fmus")
    for fmi in (2, 3):
        rel = Path(f"fmi{fmi}") / "lag.fmu"
        assert (a / "fmus" / rel).read_bytes() == (b / "fmus" / rel).read_bytes()


HELD = '''
from cyclo_cosim.toolchain.model import Model

def define():
    m = Model("held", description="a unit ramp whose RK4 sub-steps are skipped while held",
              solver_step=1e-3)
    hold = m.input("hold", 0.0, "1", "1: skip the continuous stage of doStep")
    x = m.state("x", 0.0, "m")
    m.derivative("x", 1 + 0 * x)  # never zero: a skipped RK4 stage shows as x not moving
    m.hold_while(hold > 0.5)
    m.output("x", x, "m", "the ramp")
    return m
'''


@pytest.mark.parametrize("fmi", [2, 3])
def test_hold_condition_skips_the_rk4_substeps_of_that_step(tmp_path, fmi):
    """Model.hold_while: while the condition is true doStep does no RK4 work at all. The
    ramp's derivative is 1 even while held (a model would declare hold only where its
    derivatives are zero; here breaking that makes the skip visible): held steps leave x
    bit for bit, free steps advance it by h (to rounding over the 250 sub-steps), and the FMU
    still validates. A model without hold_while generates no hold function."""
    models = make_models(tmp_path, extra={"held": HELD})
    fmus = tmp_path / "fmus"
    B.build(["held", "lag"], (fmi,), models_dir=models, fmu_dir=fmus)
    path = fmus / f"fmi{fmi}" / "held.fmu"
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as z:
        assert "held_hold" in z.read("sources/held_casadi.c").decode()
    with zipfile.ZipFile(fmus / f"fmi{fmi}" / "lag.fmu") as z:
        assert "_hold" not in z.read("sources/lag_casadi.c").decode()
    fmu, vr = slave(path, fmi)
    fmu.instantiate()
    if fmi == 2:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    get = fmu.getReal if fmi == 2 else fmu.getFloat64
    set_ = fmu.setReal if fmi == 2 else fmu.setFloat64
    h, t, xs = 0.25, 0.0, []
    for hold in [0] * 4 + [1] * 100 + [0] * 4:
        set_([vr["hold"]], [float(hold)])
        fmu.doStep(t, h)
        t += h
        xs.append(get([vr["x"]])[0])
    fmu.terminate()
    fmu.freeInstance()
    assert xs[:4] == pytest.approx([0.25, 0.5, 0.75, 1.0], rel=1e-12)
    assert all(x == xs[3] for x in xs[4:104])  # held: not one sub-step taken
    assert xs[104:] == pytest.approx([1.25, 1.5, 1.75, 2.0], rel=1e-12)


def test_discover_and_imports_see_every_edit(tmp_path):
    """discover() and _imports() remember each file's answer per (path, mtime, size): an edit,
    a new file and a removed define() are seen on the next call, not a stale memo."""
    import os

    from cyclo_cosim.toolchain import build as B
    models = tmp_path / "models_src"
    models.mkdir()
    a = models / "a.py"
    a.write_text("def define():\n    return None\n")
    assert B.discover(models) == ["a"]
    a.write_text("def other():\n    return None\n")          # define() gone (size changes)
    assert B.discover(models) == []
    a.write_text("def define():\n    pass\n" + "#" * 9 + "\n")
    st = a.stat()
    os.utime(a, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # same size, newer mtime
    (models / "b.py").write_text("from models_src import a\ndef define():\n    pass\n")
    assert B.discover(models) == ["a", "b"]
    assert B._imports(models / "b.py", "models_src") == {"a"}
    (models / "b.py").write_text("from models_src import a, c\ndef define():\n    pass\n")
    assert B._imports(models / "b.py", "models_src") == {"a", "c"}


def test_a_model_written_for_the_old_package_name_is_told_the_new_one(tmp_path):
    """Models of 0.1 projects import cyclo_cosim.fmu_build.model; the package is toolchain now."""
    old = LAG.replace("cyclo_cosim.toolchain.model", "cyclo_cosim.fmu_build.model")
    assert old != LAG
    with pytest.raises(B.BuildError, match=r"imports cyclo_cosim\.fmu_build.*"
                                           r"from cyclo_cosim\.toolchain\.model import Model"):
        B.build(["lag"], (2,), models_dir=make_models(tmp_path, old), fmu_dir=tmp_path / "fmus")
