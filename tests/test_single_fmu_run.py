"""`cyclo-cosim run MODEL.fmu`: the default step follows fmpy.simulate_fmu's output interval,
computed from the run window after --start/--stop; an FMU with only Model Exchange runs that
interface, and --interface/--solver/--rtol choose (issue 23)."""
import re
import zipfile

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu

from cyclo_cosim import paths
from cyclo_cosim.cli import main


def _variant(src, dst, edit):
    """A copy of FMU ``src`` whose modelDescription.xml is ``edit(text)`` (the binary is the
    same, real FMU)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return dst


def _with_step(text, step):
    return text.replace("<VendorAnnotations>",
                        f'<DefaultExperiment stepSize="{step}"/>\n  <VendorAnnotations>')


def _me_only(text):
    out = re.sub(r"\s*<CoSimulation.*?</CoSimulation>", "", text, flags=re.S)
    assert "CoSimulation" not in out
    return out


@pytest.fixture
def lag(built_fmus):
    return built_fmus("demo_lag", 2)


def _run(tmp_path, fmu, *args):
    out = tmp_path / "r.csv"
    assert main(["run", str(fmu), "-q", "-o", str(out), *args]) == 0
    return pd.read_csv(out)


@pytest.mark.parametrize("stop", [10.0, 3.0, 0.25])
def test_default_step_is_fmpys_after_the_stop_override(lag, tmp_path, stop):
    """No DefaultExperiment: fmpy's auto interval of the window that is run (stop 3 -> 0.005 s,
    601 rows, not (stop - start) / 500; stop 10 -> 0.02 s, not the 0.002 s of a 1 s default)."""
    ours = _run(tmp_path, lag, "--stop", str(stop))
    ref = simulate_fmu(str(lag), stop_time=stop)
    assert len(ours) == len(ref)
    np.testing.assert_allclose(ours["time"], ref["time"], rtol=0, atol=1e-12)


def test_default_experiment_step_size_is_used_and_doubled_as_fmpy(lag, tmp_path):
    fmu = _variant(lag, tmp_path / "lag_step.fmu", lambda t: _with_step(t, 0.004))
    ours = _run(tmp_path, fmu, "--stop", "10")
    ref = simulate_fmu(str(fmu), stop_time=10)
    assert len(ours) == len(ref) == 626  # 0.004 doubled to 0.016 s (<= 1000 steps)
    assert len(_run(tmp_path, fmu, "--stop", "2")) == 501  # 0.004 s as given
    assert len(_run(tmp_path, fmu, "--stop", "2", "--step", "0.1")) == 21  # --step wins


def test_model_exchange_only_fmu_runs_its_only_interface(lag, tmp_path):
    """The master's CVODE against fmpy's ME result and the closed form y0 exp(-t / tau)."""
    fmu = _variant(lag, tmp_path / "lag_me.fmu", _me_only)
    ours = _run(tmp_path, fmu, "--stop", "2", "--set", "y0=1")
    ref = simulate_fmu(str(fmu), stop_time=2, start_values={"y0": 1.0})
    assert len(ours) == len(ref) == 1001  # fmpy's ME grid: 0.001 s doubled to 0.002 s
    np.testing.assert_allclose(ours["time"], ref["time"], atol=1e-12)
    np.testing.assert_allclose(ours["demo_lag.y"], np.exp(-ours["time"] / 0.1), atol=1e-4)
    np.testing.assert_allclose(ours["demo_lag.y"], ref["y"], atol=1e-4)
    # --solver rk4 with a fixed max_step: close to the closed form as well
    rk4 = _run(tmp_path, fmu, "--stop", "2", "--set", "y0=1", "--solver", "rk4")
    np.testing.assert_allclose(rk4["demo_lag.y"], np.exp(-rk4["time"] / 0.1), atol=1e-6)


def test_interface_option_chooses_model_exchange_of_a_two_interface_fmu(lag, tmp_path):
    """fmpy's grids differ by interface (CS: auto interval 0.002 s; ME: 0.001 s) and so do ours."""
    cs = _run(tmp_path, lag, "--stop", "1", "--set", "y0=1")
    me = _run(tmp_path, lag, "--stop", "1", "--set", "y0=1", "--interface", "me", "--rtol",
              "1e-9")
    ref = simulate_fmu(str(lag), stop_time=1, fmi_type="ModelExchange")
    assert (len(cs), len(me)) == (501, len(ref)) == (501, 1001)
    np.testing.assert_allclose(me["demo_lag.y"], np.exp(-me["time"] / 0.1), atol=1e-7)


@pytest.mark.parametrize("args, message", [
    (["--interface", "cs"], "--interface cs: .*lag_me.fmu has no Co-Simulation interface "
                            r"\(it has me\)"),
])
def test_interface_the_fmu_lacks_is_refused(lag, tmp_path, capsys, args, message):
    fmu = _variant(lag, tmp_path / "lag_me.fmu", _me_only)
    assert main(["run", str(fmu), "-o", str(tmp_path / "x.csv"), *args]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "x.csv").exists()


def test_solver_settings_need_model_exchange_and_a_single_fmu(lag, tmp_path, capsys):
    assert main(["run", str(lag), "--rtol", "1e-6", "-o", str(tmp_path / "x.csv")]) == 2
    assert "solver settings need --interface me" in capsys.readouterr().err
    chain = paths.project().scenario_dir / "examples" / "demo_chain.toml"
    assert main(["run", str(chain), "--interface", "me", "-o", str(tmp_path / "x.csv")]) == 2
    assert "--interface: applies to a single-FMU run" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
