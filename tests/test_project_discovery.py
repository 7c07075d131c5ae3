"""A project of one's own is found from the working directory upward (its cyclo-cosim.toml), and
an edited model never runs with its old FMU: rebuilt before the run, or refused with --no-build
naming the model (issue 23, "Stale FMUs in a user's own project")."""
import os
import sys

import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main


@pytest.fixture
def own_project(tmp_path, monkeypatch):
    """A project made by `cyclo-cosim init`, with the current directory inside it (scenarios/)
    and no --project / CYCLO_COSIM_ROOT; the active project is put back afterwards."""
    saved = os.environ.pop(paths.ENV_ROOT, None)  # `--project` in-process sets it: restore
    root = tmp_path / "proj"
    assert main(["init", str(root)]) == 0
    monkeypatch.chdir(root / "scenarios")
    yield root
    monkeypatch.undo()
    os.environ.pop(paths.ENV_ROOT, None)
    if saved is not None:
        os.environ[paths.ENV_ROOT] = saved
    paths.use()
    # the build imported this project's models_src as the active project's: forget it, so
    # later tests import the checkout's
    for name in [m for m in sys.modules if m == "models_src" or m.startswith("models_src.")]:
        where = getattr(sys.modules[name], "__file__", None) or ""
        if str(root) in where or str(root.resolve()) in where:
            del sys.modules[name]
    for entry in {str(root), str(root.resolve())}:
        while entry in sys.path:
            sys.path.remove(entry)


def test_where_names_the_project_found_by_its_marker(own_project, capsys):
    assert (own_project / paths.MARKER).is_file()
    capsys.readouterr()
    assert main(["where"]) == 0
    out = capsys.readouterr().out
    assert f"project    {own_project.resolve()} (marker)" in out
    assert f"marker cyclo-cosim.toml found at {own_project.resolve()}" in out
    assert main(["where", "models"]) == 0
    assert capsys.readouterr().out.strip() == str(own_project.resolve() / "models_src")


def test_explicit_project_beats_the_marker(own_project, tmp_path, capsys, monkeypatch):
    other = tmp_path / "other"
    (other / "models_src").mkdir(parents=True)
    capsys.readouterr()
    assert main(["--project", str(other), "where"]) == 0
    out = capsys.readouterr().out
    assert f"project    {other.resolve()} (explicit)" in out and "found by   --project" in out


def test_a_marker_with_an_unknown_key_is_refused(own_project, capsys):
    (own_project / paths.MARKER).write_text('[project]\nname = "p"\nmodels = "elsewhere"\n')
    assert main(["where"]) == 2
    err = capsys.readouterr().err
    assert "cyclo-cosim.toml: unknown key 'project.models'" in err


def test_an_edited_model_is_rebuilt_before_the_run_or_refused_with_no_build(own_project,
                                                                             capsys):
    out1, out2 = own_project / "r1.csv", own_project / "r2.csv"
    assert main(["run", "step.toml", "-o", str(out1), "-q"]) == 0
    assert (own_project / "fmus" / "fmi2" / "first_order.fmu").is_file()  # built in the project
    model = own_project / "models_src" / "first_order.py"
    text = model.read_text()
    assert 'm.parameter("K", 2.0,' in text
    model.write_text(text.replace('m.parameter("K", 2.0,', 'm.parameter("K", 3.0,'))

    capsys.readouterr()
    assert main(["run", "step.toml", "-o", str(out2), "-q", "--no-build"]) == 2
    err = capsys.readouterr().err
    assert "model 'first_order'" in err and "first_order.py" in err and "--no-build" in err
    assert not out2.exists()

    assert main(["run", "step.toml", "-o", str(out2), "-q"]) == 0
    a, b = pd.read_csv(out1), pd.read_csv(out2)
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    # gain 2 -> 3: the plant's response to the same command changes
    assert (a["plant.y"] - b["plant.y"]).abs().max() > 1e-3
    assert main(["run", "step.toml", "-o", str(out2), "-q", "--no-build"]) == 0  # now current


def test_an_fmu_of_another_project_is_checked_against_its_own_model(own_project, tmp_path,
                                                                    capsys):
    """The scenario of project P run while another project is active: P's FMUs are still
    checked against P's models_src (an FMU is not trusted because its project is not the
    active one)."""
    other = tmp_path / "other"
    (other / "models_src").mkdir(parents=True)
    sc = own_project / "scenarios" / "step.toml"
    assert main(["run", str(sc), "-o", str(own_project / "r1.csv"), "-q"]) == 0
    model = own_project / "models_src" / "pi.py"
    model.write_text(model.read_text().replace('m.parameter("kp", 2.0,',
                                               'm.parameter("kp", 2.5,'))
    capsys.readouterr()
    assert main(["--project", str(other), "run", str(sc), "-o", str(own_project / "r2.csv"),
                 "-q", "--no-build"]) == 2
    assert "model 'pi'" in capsys.readouterr().err


def test_a_run_that_builds_says_so_unless_quiet(tmp_path):
    """First use of a project: the run builds its FMUs and prints one line per model first
    (it used to be silent for the seconds that takes); -q keeps it quiet. (A child process:
    building another project's models in this one would leave them imported.)"""
    import subprocess
    import sys

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", *args],
                              cwd=tmp_path / "p", capture_output=True, text=True, timeout=300)

    (tmp_path / "p").mkdir()
    assert cli("init", ".", "-q").returncode == 0
    quiet = cli("run", "scenarios/step.toml", "-o", str(tmp_path / "a.csv"), "-q")
    assert quiet.returncode == 0 and "building" not in quiet.stderr, quiet.stderr
    model = tmp_path / "p" / "models_src" / "first_order.py"
    model.write_text(model.read_text() + "\n# edited\n")   # a changed source: built again
    loud = cli("run", "scenarios/step.toml", "-o", str(tmp_path / "b.csv"))
    assert loud.returncode == 0, loud.stderr
    assert "building" in loud.stderr and "first_order.py" in loud.stderr
    assert "pi.py" not in loud.stderr
