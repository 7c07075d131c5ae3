"""`cyclo-cosim init`: a new project builds and its generated tests pass as generated; the
dc_motor template against scipy's solve_ivp."""
import os
import subprocess
import sys

import numpy as np
import pytest

from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.project import init


def _env(root):
    return dict(os.environ, CYCLO_COSIM_ROOT=str(root))


@pytest.mark.parametrize("plant, controller", [("dc_motor", "pi"), ("first_order", "pid")])
def test_init_makes_a_project_that_builds_and_passes_its_tests(tmp_path, plant, controller):
    root = tmp_path / "proj"
    assert main(["init", str(root), "--plant", plant, "--controller", controller]) == 0
    assert (root / f"models_src/{plant}.py").is_file()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "tests"], cwd=root, env=_env(root), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed, 1 skipped" in proc.stdout  # the golden test waits for `golden add`
    assert (root / "fmus/fmi2" / f"{controller}.fmu").is_file()
    # the project's FMUs validate
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(root / "fmus/fmi2" / f"{plant}.fmu")) == []


def test_init_refuses_a_non_empty_directory_and_unknown_templates(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(CliError, match="not an empty directory"):
        init(tmp_path / "full")
    with pytest.raises(CliError, match="unknown plant template 'motorr'.*dc_motor"):
        init(tmp_path / "new", plant="motorr")
    assert not (tmp_path / "new").exists()


def test_dc_motor_template_matches_solve_ivp(tmp_path):
    """The generated motor FMU (RK4 inside doStep) against scipy's integrator on the same
    equations, 24 V step and a load torque."""
    from fmpy import simulate_fmu
    from scipy.integrate import solve_ivp

    from cyclo_cosim.toolchain.build import build
    root = tmp_path / "m"
    init(root, "dc_motor", "pi")
    build(["dc_motor"], (2,), models_dir=root / "models_src", fmu_dir=root / "fmus")
    R, L, Kt, Ke, J, b, v, load = 1.0, 0.5, 0.01, 0.01, 0.01, 0.1, 24.0, 0.05
    res = simulate_fmu(str(root / "fmus/fmi2/dc_motor.fmu"), stop_time=1.0,
                       output_interval=0.01, start_values={"v": v, "load": load},
                       output=["w", "i"])

    def f(t, x):
        i, w = x
        return [(v - R * i - Ke * w) / L, (Kt * i - b * w - load) / J]
    ref = solve_ivp(f, (0, 1), [0, 0], t_eval=res["time"], rtol=1e-12, atol=1e-12,
                    method="DOP853")
    np.testing.assert_allclose(res["i"], ref.y[0], atol=1e-9)
    np.testing.assert_allclose(res["w"], ref.y[1], atol=1e-9)
