"""The generic engine works without the vehicle; errors are named for their layer; the sidecar
says which executor ran; the mission criteria read the project's FSM, not the cwd's."""
import json
import os
import subprocess
import sys
import textwrap

import pytest
from _master_fixtures import chain, demo  # noqa: F401  (fixture)

from cyclo_cosim import errors, paths
from cyclo_cosim.cli import main

ENGINE = textwrap.dedent("""
    import importlib.abc, sys

    class NoVehicle(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] == "models_src" or name.startswith("cyclo_cosim.vehicle"):
                raise ImportError(f"{name} is not importable in this test")

    sys.meta_path.insert(0, NoVehicle())
    import cyclo_cosim.master, cyclo_cosim.scenario, cyclo_cosim.results, cyclo_cosim.scenario.ssp
    import cyclo_cosim.results.compare, cyclo_cosim.sweep, cyclo_cosim.toolchain.build
    import cyclo_cosim.sweep.file, cyclo_cosim.sweep.runner, cyclo_cosim.sweep.worker
    import cyclo_cosim.sweep.output, cyclo_cosim.sweep.sensitivity, cyclo_cosim.sweep.params
    import cyclo_cosim.sweep.metrics, cyclo_cosim.sweep.cluster, cyclo_cosim.results.markdown
    from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate

    fmus = sys.argv[1]
    system = System([InstanceSpec("osc", f"{fmus}/fmi2/demo_oscillator.fmu", {"w": 2.0}),
                     InstanceSpec("gain", f"{fmus}/fmi2/demo_gain.fmu", {"k": 3.0})],
                    [parse_connection("osc.x -> gain.u")], stop=0.5, step=0.01)
    r = simulate(system)
    assert r.status == "ok", r.failure
    x, y = r.column("osc.x"), r.column("gain.y")
    assert (abs(y - 3.0 * x) < 1e-12).all() and abs(x).max() > 0.1
    bad = [m for m in sys.modules if m.startswith(("models_src", "cyclo_cosim.vehicle"))]
    assert not bad, bad
    print("engine ok", r.executor["name"], r.steps)
""")


def test_engine_runs_a_system_with_the_vehicle_not_importable(demo, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", ENGINE, str(paths.FMU_DIR)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["engine", "ok", "c", "50"]


def test_errors_are_named_for_their_layer(demo, tmp_path, capsys):
    from cyclo_cosim.scenario import loader as scenario
    from cyclo_cosim.toolchain.build import build
    from cyclo_cosim.master import InstanceSpec, System, simulate

    with pytest.raises(errors.MasterError, match="run.step must be positive"):
        simulate(System([InstanceSpec("g", demo("demo_gain"))], [], step=-1.0))
    with pytest.raises(errors.MasterError, match="FMU file not found"):
        simulate(System([InstanceSpec("g", tmp_path / "none.fmu")], []))
    with pytest.raises(errors.ScenarioError, match="unknown instance 'nope'"):
        scenario.load(chain(tmp_path), sets=["nope.k=1"])
    with pytest.raises(errors.BuildError, match="no model named no_such_model"):
        build(["no_such_model"])
    for cls in (errors.MasterError, errors.ScenarioError, errors.BuildError):
        assert issubclass(cls, errors.CosimError) and issubclass(cls, errors.CliError)
    assert main(["run", str(chain(tmp_path)), "--set", "run.step=-1", "-q"]) == 2
    assert "run.step must be positive" in capsys.readouterr().err


def test_sidecar_says_which_executor_ran(demo, tmp_path):
    assert main(["run", str(chain(tmp_path)), "-o", str(tmp_path / "c.csv"), "-q"]) == 0
    side = json.loads((tmp_path / "c.json").read_text())
    assert side["executor"] == {"name": "c", "reason": "default"}
    assert main(["run", str(chain(tmp_path)), "-o", str(tmp_path / "p.csv"), "-q",
                 "--kernel", "python"]) == 0
    side = json.loads((tmp_path / "p.json").read_text())
    assert side["executor"] == {"name": "python", "reason": "requested"}
    assert (tmp_path / "c.csv").read_bytes() == (tmp_path / "p.csv").read_bytes()


def test_no_c_kernel_is_never_silent(demo, tmp_path):
    """Without a compiler (and an empty kernel cache): auto runs Python and says so (warning,
    sidecar); --kernel c refuses with the reason (exit 2, no traceback)."""
    env = {**os.environ, "CC": "/bin/false", "XDG_CACHE_HOME": str(tmp_path / "cache")}
    sc = chain(tmp_path)

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", "run", str(sc),
                               "--no-build", *args], capture_output=True, text=True,
                              timeout=120, env=env)

    auto = cli("-o", str(tmp_path / "a.csv"))
    assert auto.returncode == 0, auto.stderr
    assert "C stepping kernel unavailable" in auto.stderr and "Python executor" in auto.stderr
    side = json.loads((tmp_path / "a.json").read_text())
    assert side["executor"]["name"] == "python"
    assert "/bin/false failed" in side["executor"]["reason"]
    forced = cli("-o", str(tmp_path / "c.csv"), "--kernel", "c")
    assert forced.returncode == 2 and "Traceback" not in forced.stderr
    assert "C stepping kernel unavailable" in forced.stderr
    assert not (tmp_path / "c.csv").exists()


def test_mission_criteria_read_the_projects_fsm_not_the_cwd(tmp_path):
    """A models_src/ in the current directory (first on sys.path) does not change the
    waypoints; a project without an FSM model is an error, not NaN criteria."""
    decoy = tmp_path / "models_src"
    decoy.mkdir()
    (decoy / "__init__.py").write_text("")
    (decoy / "fsm.py").write_text("WAYPOINTS = [(9, 9, 9)]\nPHASE_NAMES = {}\n")
    code = ("import sys; sys.path.insert(0, ''); import models_src.fsm; "
            "from cyclo_cosim.vehicle.criteria import mission_waypoints; "
            "print(mission_waypoints()[0][1])")
    env = {k: v for k, v in os.environ.items() if k != "CYCLO_COSIM_ROOT"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "(100.0, 0.0, 0.0)"
    empty = tmp_path / "proj"
    (empty / "scenarios").mkdir(parents=True)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env={**env, "CYCLO_COSIM_ROOT": str(empty)})
    assert proc.returncode != 0 and "has no models_src/fsm.py" in proc.stderr
