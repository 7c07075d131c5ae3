"""export-ssp of a scenario with external CSV inputs: the generated table FMU gives the consumers
exactly the values the master would have set, so the exported SSP's run equals the TOML run, row
for row and bit for bit (hold and linear, Gauss-Seidel and Jacobi, irregular table times, a
step-like pair of rows, a start time between rows)."""
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from cyclo_cosim.scenario import loader as S
from cyclo_cosim.scenario import ssp
from cyclo_cosim.toolchain import build as B
from cyclo_cosim.scenario import run_scenario
from cyclo_cosim.project import init


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    root = tmp_path_factory.mktemp("table")
    init(root / "p", "dc_motor", "pi")
    root = root / "p"
    B.build(["dc_motor", "pi"], (2,), models_dir=root / "models_src", fmu_dir=root / "fmus")
    rng = np.random.default_rng(7)
    t = [0.0, 0.1234567, 0.25, 0.5, 0.5004, 0.6180339887, 0.9, 1.2]
    ref = rng.uniform(-1, 2, len(t))
    load = rng.uniform(0, 0.01, len(t))
    (root / "scenarios/table.csv").write_text("time,ctrl.ref,plant.load\n" + "".join(
        f"{a!r},{float(b)!r},{float(c)!r}\n" for a, b, c in zip(t, ref, load)))
    return root


@pytest.mark.parametrize("algorithm, interpolation, record", [
    ("gauss-seidel", "hold", True), ("gauss-seidel", "linear", True),
    ("jacobi", "hold", True), ("jacobi", "linear", True), ("gauss-seidel", "linear", False)])
def test_exported_ssp_run_equals_toml_run_with_csv_inputs(project, tmp_path, algorithm,
                                                          interpolation, record):
    text = (project / "scenarios/step.toml").read_text()
    text = text.replace('csv = "step.ref.csv"', 'csv = "table.csv"') \
        .replace('interpolation = "hold"', f'interpolation = "{interpolation}"') \
        .replace('algorithm = "gauss-seidel"', f'algorithm = "{algorithm}"') \
        .replace("start = 0.0", "start = 0.05").replace("stop = 3.0", "stop = 1.5") \
        .replace('"ctrl.u", "ctrl.ref"]', '"ctrl.u", "ctrl.ref", "plant.load", "plant.v"]')
    if not record:  # every output: the table's outputs must not join the recording
        text = text.split("[record]")[0]
    toml = project / "scenarios" / f"t_{algorithm}_{interpolation}_{record}.toml"
    toml.write_text(text)
    a = run_scenario(toml, output=tmp_path / "toml.csv")
    archive = ssp.export(S.load(toml), tmp_path / "t.ssp")
    b = run_scenario(archive, output=tmp_path / "ssp.csv")
    assert a.status == b.status == "ok"
    ta, tb = (tmp_path / "toml.csv").read_text(), (tmp_path / "ssp.csv").read_text()
    if ta != tb:
        import difflib
        pytest.fail("".join(list(difflib.unified_diff(ta.splitlines(True), tb.splitlines(True)))[:12]))
    # the inputs did vary (the test would be empty with a constant table)
    varied = "ctrl.u" if not record else "ctrl.ref"
    assert len(set(a.column(varied))) > 5
    if record:
        assert len(set(a.column("plant.load"))) > 5
    with zipfile.ZipFile(archive) as z:
        assert "resources/csv_inputs.fmu" in z.namelist()
        (tmp_path / "csv_inputs.fmu").write_bytes(z.read("resources/csv_inputs.fmu"))
    assert validate_fmu(str(tmp_path / "csv_inputs.fmu")) == []
