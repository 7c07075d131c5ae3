"""Regression tests on FMU outputs against the golden tables in tests/golden/
(regenerate deliberately with `cyclo-cosim golden update [NAME...]`)."""
import json

import pandas as pd
import pytest
from regression import assert_matches_golden, compare_with_golden, run_golden

from cyclo_cosim.scenario import golden
from cyclo_cosim.cli import main


@pytest.mark.parametrize("name", ["aerial", "terrestrial", "aquatic"])
def test_plant_matches_golden(tmp_path, name):
    assert_matches_golden(run_golden(name, tmp_path), name)


def test_pid_mission_matches_golden(tmp_path):
    assert_matches_golden(run_golden("mission", tmp_path), "mission")


def test_nmpc_study_matches_golden(tmp_path):
    assert_matches_golden(run_golden("nmpc_study", tmp_path), "nmpc_study")


def test_changed_model_moves_output_out_of_band(tmp_path, capsys):
    """A heavier vehicle (+5 % mass) climbs less under the same rotor profile: the golden
    comparison must fail, first on the vertical motion, and `cyclo-cosim compare` exits 1."""
    csv = run_golden("aerial", tmp_path, sets=["aerial.mass=0.0735"])
    cmp = compare_with_golden(csv, "aerial")
    assert not cmp.passed
    by = {s.signal: s for s in cmp.signals}
    assert not by["aerial.z"].passed and not by["aerial.vz"].passed
    first = min((s for s in cmp.signals if not s.passed), key=lambda s: s.first_violation["time"])
    assert first.signal in ("aerial.vz", "aerial.z")
    assert 0 < first.first_violation["time"] < 0.2         # the climb diverges right away
    assert by["aerial.z"].first_violation["value"] < by["aerial.z"].first_violation["reference"]
    # the CLI on the same files: exit 1 and a report naming the signal
    out = tmp_path / "rep"
    assert main(["compare", str(csv), str(golden.golden_csv("aerial")), "--rtol", "1e-6",
                 "--atol", "1e-6", "-o", str(out)]) == 1
    assert "aerial.z" in (out / "report.md").read_text()
    assert json.loads((out / "summary.json").read_text())["passed"] is False
    # ...and the helper turns it into a failed test
    with pytest.raises(pytest.fail.Exception, match="does not match golden 'aerial'"):
        assert_matches_golden(csv, "aerial")


def test_golden_files_are_small_text_and_consistent():
    for name, ref in golden.REFERENCES.items():
        csv = golden.golden_csv(name)
        assert csv.is_file(), f"missing {csv}: run `cyclo-cosim golden update {name}`"
        assert csv.stat().st_size < 100_000
        df = pd.read_csv(csv)
        assert list(df.columns) == ["time"] + ref.signals
        meta = json.loads(csv.with_suffix(".json").read_text())
        assert meta["rows"] == len(df) and meta["rtol"] == ref.rtol and meta["atol"] == ref.atol


def test_golden_update_is_reproducible(tmp_path):
    """Regenerating a reference from unchanged models gives the same bytes: the CSV always,
    the sidecar too when the toolchain is the one it records (another CasADi generates other
    C, so other FMU bytes, and the sidecar says so; the results are the same)."""
    import json

    golden.update(["terrestrial"], golden_dir=tmp_path, log=lambda *a: None)
    ref = golden.golden_csv("terrestrial")
    assert (tmp_path / "terrestrial.csv").read_bytes() == ref.read_bytes()
    new, old = (json.loads(p.with_suffix(".json").read_text()) for p in (tmp_path / "terrestrial.csv", ref))
    if new["versions"] == old["versions"]:
        assert (tmp_path / "terrestrial.json").read_bytes() == ref.with_suffix(".json").read_bytes()
    else:
        assert {k: v for k, v in new.items() if k not in ("versions", "fmus")} == \
            {k: v for k, v in old.items() if k not in ("versions", "fmus")}


def test_golden_update_refuses_a_failed_run(tmp_path, monkeypatch):
    """No reference is written from a run that an FMU failed (Error status at t = 0.5)."""
    from cyclo_cosim.errors import CliError
    monkeypatch.setitem(golden.REFERENCES, "faulty", golden.Reference(
        "scenarios/sweeps/faults.toml", ["fault.y"], sets=["fault.mode=3"]))
    with pytest.raises(CliError, match=r"golden faulty: the run failed at t=0.5 in 'fault'"):
        golden.update(["faulty"], golden_dir=tmp_path, log=lambda *a: None)
    assert list(tmp_path.iterdir()) == []


def test_references_are_declared_in_data_not_in_code():
    """Every reference comes from tests/golden/NAME.toml; the package holds no table."""
    import inspect
    assert "aerial_pid_vs_nmpc" not in inspect.getsource(golden) and not hasattr(golden, "_BUS")
    tomls = sorted(p.stem for p in golden.GOLDEN_DIR.glob("*.toml"))
    assert tomls == sorted(golden.REFERENCES) and "mission" in tomls


def test_golden_add_writes_a_declaration_and_its_table(tmp_path, monkeypatch):
    monkeypatch.setattr(golden, "REFERENCES", dict(golden.REFERENCES))
    target = golden.add("terr_short", str(golden.paths.ROOT / "scenarios/golden/terrestrial.toml"),
                        ["terrestrial.x", "terrestrial.v"], decimate=10, rtol=1e-5,
                        sets=["run.stop=1"], description="first second", golden_dir=tmp_path,
                        log=lambda *a: None)
    ref = golden.parse_reference(target)
    assert ref == golden.Reference("scenarios/golden/terrestrial.toml",
                                   ["terrestrial.x", "terrestrial.v"], 10, 1e-5, 1e-6,
                                   ["run.stop=1"], [], "first second")
    df = pd.read_csv(tmp_path / "terr_short.csv")
    assert list(df.columns) == ["time", "terrestrial.x", "terrestrial.v"]
    assert df["time"].iloc[-1] == 1.0 and len(df) == 11
    assert json.loads((tmp_path / "terr_short.json").read_text())["rtol"] == 1e-5
    # a second add of the same name is refused; a signal the run lacks writes nothing
    from cyclo_cosim.errors import CliError
    with pytest.raises(CliError, match="exists"):
        golden.add("terr_short", "scenarios/golden/terrestrial.toml", ["terrestrial.x"],
                   golden_dir=tmp_path, log=lambda *a: None)
    with pytest.raises(CliError, match="no signal 'terrestrial.nosuch'"):
        golden.add("bad", str(golden.paths.ROOT / "scenarios/golden/terrestrial.toml"),
                   ["terrestrial.nosuch"], sets=["run.stop=0.1"], golden_dir=tmp_path,
                   log=lambda *a: None)
    assert not list(tmp_path.glob("bad.*")) and "bad" not in golden.REFERENCES


@pytest.mark.parametrize("text, message", [
    ('scenario = "a.toml"\nsignals = ["x"]\ntolerance = 1\n', "unknown key\\(s\\) tolerance"),
    ('scenario = "a.toml"\n', "missing signals"),
    ('scenario = "a.toml"\nsignals = ["x"]\ndecimate = 0\n', "decimate = 0 is not valid"),
    ('scenario = "a.toml"\nsignals = "x"\n', "signals = 'x' is not valid"),
])
def test_bad_reference_declaration_names_file_and_key(tmp_path, text, message):
    from cyclo_cosim.errors import CliError
    (tmp_path / "r.toml").write_text(text)
    with pytest.raises(CliError, match=f"r.toml: {message}"):
        golden.load_references(tmp_path)


def test_references_follow_the_active_project(tmp_path, monkeypatch):
    """--project after import: the references are the new project's tests/golden/*.toml."""
    from cyclo_cosim import paths
    (tmp_path / "models_src").mkdir()
    (tmp_path / "tests" / "golden").mkdir(parents=True)
    (tmp_path / "tests" / "golden" / "mine.toml").write_text(
        'scenario = "scenarios/s.toml"\nsignals = ["a.y"]\n')
    try:
        with monkeypatch.context() as mp:
            mp.setenv("CYCLO_COSIM_ROOT", str(tmp_path))  # undone on exit (use() sets it)
            paths.use(tmp_path)
            assert list(golden.references()) == ["mine"]
            assert golden.names() == ["mine"]
    finally:
        paths.use()
    assert "mission" in golden.references()
