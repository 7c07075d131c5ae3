"""The PID-vs-NMPC study's step segment (src/cyclo_cosim/study.py) with the PID: trimmed start,
effort metrics, and the ideal-plant variant. (The full study with the NMPC runs for minutes:
its table is in docs/nmpc.md, made by `cyclo-cosim study ... --ideal`.)"""
import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim import study

SCENARIO = paths.SCENARIO_DIR / "aerial_pid_vs_nmpc.toml"
MASS = 0.07


@pytest.fixture(scope="module")
def steps(tmp_path_factory):
    out = tmp_path_factory.mktemp("steps")
    return {ideal: study.run_steps(SCENARIO, (), out, ideal) for ideal in (False, True)}


def test_steps_start_from_a_trimmed_settled_hover(steps):
    """Rotors at the hover speed from t = 0: the PID holds the hover point exactly until the
    step (no drop while the rotors spin up, which inflated the z overshoot before)."""
    for res in steps[False].values():
        before = res.times < study.STEP_T
        assert np.abs(res.column("aerial.z")[before] - 5.0).max() < 1e-9
        np.testing.assert_allclose(res.column("aerial.omega_act1")[0], study.hover_speed())
    table = study.step_metrics(steps[False], MASS)
    assert table["step z 2 m: pre-step error max [m]"] < 1e-9
    assert table["step z 2 m: overshoot [%]"] < 5.5


def test_effort_metrics_measure_what_the_controller_adds(steps):
    """(thrust - m g)^2 is ~0 in hover and grows with the step; torque effort is 0 for a pure
    z step; rotor energy is about 4 k_P Omega_h^3 x time."""
    from models_src.parameters import params
    t = study.step_metrics(steps[False], MASS)
    assert 0 < t["step x 2 m: effort (thrust - m g)^2 [N2 s]"] < t[
        "step xyz 20 m: effort (thrust - m g)^2 [N2 s]"]
    assert t["step z 2 m: effort torque [(N m)2 s]"] == 0
    hover_w = 4 * params("vehicle")["k_P"] * study.hover_speed() ** 3
    duration = study.STEP_STOP - study.STEP_T
    assert 0.95 < t["step z 2 m: rotor energy [J]"] / (hover_w * duration) < 1.1


def test_ideal_variant_runs_the_plant_without_lags(steps):
    """ideal = True sets the aerial plant's ideal = 1: its rotor speeds are the mixer's
    commands of the same step (no lag); the realistic plant lags them."""
    ideal = steps[True]["x 2 m"]
    real = steps[False]["x 2 m"]
    cmd, act = ideal.column("mixer.omega1"), ideal.column("aerial.omega_act1")
    assert np.ptp(cmd) > 1.0 and np.abs(act - cmd).max() == 0   # GS: same row, no lag
    lag = np.abs(real.column("aerial.omega_act1") - real.column("mixer.omega1")).max()
    assert lag > 1.0


def test_plots_of_the_comparison(tmp_path):
    """Per-axis error panels and the 3-D path overlay are written from result frames."""
    import pandas as pd
    t = np.linspace(0, 10, 101)
    df = pd.DataFrame({"time": t, "fsm.engage_aerial": (t > 2).astype(float),
                       **{f"fsm.{a}_ref": np.sin(t + k) for k, a in enumerate("xyz")},
                       **{f"bus.{a}": np.sin(t + k) + 0.01 for k, a in enumerate("xyz")}})
    study.plot_errors({"A": df, "B": df}, tmp_path / "e.png")
    study.plot_path3d({"A": df}, tmp_path / "p.png")
    for n in ("e.png", "p.png"):
        assert (tmp_path / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
