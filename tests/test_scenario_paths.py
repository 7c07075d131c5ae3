"""Files by the names the README uses (``scenarios/...``, ``fmus/fmi2/...``) work from any
directory: a relative path that does not exist in the working directory is read against the
project in use, and the log says so; otherwise the error carries the `where` hint (issue 23,
"Bundled files by the names the README uses")."""
import os

import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main


@pytest.fixture
def elsewhere(tmp_path, monkeypatch, built_fmus):
    """The current directory outside the project (no marker above it); the checkout is the
    project in use."""
    saved = os.environ.pop(paths.ENV_ROOT, None)  # `--project` in-process sets it: restore
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    monkeypatch.undo()
    os.environ.pop(paths.ENV_ROOT, None)
    if saved is not None:
        os.environ[paths.ENV_ROOT] = saved
    paths.use()


def test_relative_scenario_and_swap_are_read_against_the_project(elsewhere, capsys):
    assert not (elsewhere / "scenarios").exists()
    out = elsewhere / "chain.csv"
    assert main(["run", "scenarios/examples/demo_chain.toml", "--stop", "0.05",
                 "--swap", "gain=fmus/fmi3/demo_gain.fmu", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    root = paths.project().root
    assert (f"scenarios/examples/demo_chain.toml: not in the working directory; using "
            f"{root / 'scenarios/examples/demo_chain.toml'}") in err
    assert (f"--swap gain=fmus/fmi3/demo_gain.fmu: fmus/fmi3/demo_gain.fmu: not in the working "
            f"directory; using {root / 'fmus/fmi3/demo_gain.fmu'}") in err
    log = out.with_suffix(".log").read_text()
    assert "not in the working directory; using" in log  # the run's log says so too
    assert len(pd.read_csv(out)) == 51


def test_a_file_in_the_working_directory_wins(elsewhere, capsys):
    """A scenario of the same relative name in the working directory is the one run."""
    (elsewhere / "scenarios/examples").mkdir(parents=True)
    src = paths.project().scenario_dir / "examples/demo_chain.toml"
    text = src.read_text().replace("../../fmus", str(paths.project().fmu_dir))
    (elsewhere / "scenarios/examples/demo_chain.toml").write_text(
        text.replace("stop = 2.0", "stop = 0.02"))
    out = elsewhere / "c.csv"
    assert main(["run", "scenarios/examples/demo_chain.toml", "-o", str(out)]) == 0
    assert "not in the working directory" not in capsys.readouterr().err
    assert len(pd.read_csv(out)) == 21


@pytest.mark.parametrize("argv, message", [
    (["run", "Nope.fmu"], "Nope.fmu: FMU not found"),
    (["run", "scenarios/nope.toml"], "scenarios/nope.toml: scenario file not found"),
    (["run", "scenarios/examples/demo_chain.toml", "--swap", "gain=fmus/fmi2/nope.fmu"],
     "FMU file not found"),
])
def test_not_found_anywhere_names_the_project_and_the_where_hint(elsewhere, capsys, argv,
                                                                 message):
    assert main(argv + ["-o", str(elsewhere / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert message in err and "`cyclo-cosim where` shows the project in use" in err
    assert "scenario file not found" not in err or "nope.toml" in err
    assert not (elsewhere / "x.csv").exists()
