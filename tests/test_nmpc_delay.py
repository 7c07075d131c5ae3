"""NMPC delay compensation (``delay_steps`` parameter, docs/nmpc.md "Delay compensation").

The prediction over the delay is checked against a closed loop whose plant is delayed
independently (a Python FIFO in front of the prediction model): the velocity the NMPC predicts
for its next sample equals the one the delayed plant then has. The benefit is checked on the
real plants (aerial_delay.toml with the transport_delay FMU): 40 ms of delay flips the
uncompensated NMPC, the compensated one flies the same climb as without delay."""
import collections
import math

import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build
from models_src.nmpc_formulation import EXTRA_PARAMS, WEIGHTS, Config, Nmpc

from test_nmpc import _inputs


def _predicted_vs_delayed_plant(k_fmu, k_plant, steps=40):
    """Closed loop of the NMPC update (CasADi, = the FMU's C: tests/test_nmpc.py) told a
    delay of ``k_fmu`` steps on a plant whose commands are delayed by ``k_plant`` steps (a
    FIFO in front of the prediction model over each 20 ms step): the largest difference
    between the velocity a solve predicts for the next solve (``v_pred``) and the plant's
    velocity then, and the largest disturbance estimate."""
    h = 0.02
    n = Nmpc(Config())
    plant = Nmpc(Config(dt=h)).F
    upd = n.update_function()
    L, nxd = n.layout()
    p = n.params_default()
    p[len(WEIGHTS) + [e[0] for e in EXTRA_PARAMS].index("delay_steps")] = k_fmu
    x = np.r_[0, 0, 1.5, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, n.u_hover]
    xd = np.zeros(nxd)
    xd[L["w_act"]] = n.u_hover       # the actuators start at hover, like the plant
    xd[L["u_hist"]] = np.tile(n.u_hover, 8)
    fifo = collections.deque([n.u_hover] * k_plant)
    preds, worst, dist, moved = {}, 0.0, 0.0, 0.0
    for step in range(steps):
        ref = (1.0, -0.5, 2.0, 0.3) if step >= 2 else (0.0, 0.0, 1.5, 0.0)
        _, xd = upd([], xd, _inputs(x[:13], ref)[1], p, h)
        xd = np.array(xd).ravel()
        if step in preds:      # the solve 2 steps ago predicted the velocity of now
            worst = max(worst, float(np.abs(preds.pop(step) - x[3:6]).max()))
        if xd[L["solved"]][0] > 0.5:
            preds[step + 2] = xd[L["v_pred"]].copy()
            dist = max(dist, float(np.abs(xd[L["dist"]]).max()))
        fifo.append(xd[L["u_cmd"]].copy())
        x = np.array(plant(x, fifo.popleft())).ravel()      # the command of k_plant steps ago
        x[6:10] /= np.linalg.norm(x[6:10])      # the FMU normalises the measured quaternion
        moved = max(moved, float(np.linalg.norm(x[3:6])))
    assert moved > 0.5, "the vehicle manoeuvred"
    return worst, dist


@pytest.mark.parametrize("k", [1, 3])
def test_prediction_over_the_delay_matches_the_delayed_plant(k):
    """k = 1 (20 ms, shorter than the 40 ms solver period) and k = 3 (60 ms, longer): the
    velocity predicted over the pipe for the next solve equals the delayed plant's within
    1e-3 m/s (the only difference: the FMU's actuator estimate is the exact first-order
    update, the plant integrates the lag by RK4; measured 9.0e-5 m/s for both), while a
    prediction one step off (told k - 1 or k + 1; k - 1 = 0: no compensation) misses by
    > 1e-2 m/s (measured 0.034-0.054 m/s)."""
    worst, dist = _predicted_vs_delayed_plant(k, k)
    assert worst <= 1e-3 and dist <= 0.02, (worst, dist)
    for off in (k - 1, k + 1):
        if off >= 0:
            assert _predicted_vs_delayed_plant(off, k)[0] > 1e-2, off


@pytest.fixture(scope="module")
def delay_runs(tmp_path_factory):
    """aerial_delay.toml to t = 46 s (drive, take-off at 35.5 s, climb) with 40 ms of
    transport delay: the NMPC uncompensated and compensated."""
    from cyclo_cosim.vehicle import study
    build(["nmpc_aerial", "transport_delay"], (2,))
    tmp = tmp_path_factory.mktemp("nmpc_delay")
    swap = (f"ctrl_aerial={paths.fmu_path('nmpc_aerial', 2)}",)
    extra = [f"ctrl_aerial.{v}" for v in study.NMPC_EXTRA]
    out = {}
    for name, sets in (("off", ("delay.delay_steps=2",)),
                       ("comp", ("delay.delay_steps=2", "ctrl_aerial.delay_steps=2"))):
        out[name] = study._run(paths.SCENARIO_DIR / "aerial_delay.toml", swap, extra,
                               tmp / f"{name}.csv", sets + ("run.stop=46",))
    return out


def _aerial(df):
    on = df["fsm.engage_aerial"].to_numpy() > 0.5
    tilt = np.maximum(np.abs(df["bus.roll"]), np.abs(df["bus.pitch"])).to_numpy()[on]
    err = np.sqrt(sum((df[f"bus.{a}"] - df[f"fsm.{a}_ref"]) ** 2 for a in "xyz")).to_numpy()[on]
    return on.sum() * 0.02, tilt.max(), float(np.sqrt(np.mean(err ** 2)))


def test_compensation_flies_where_the_uncompensated_nmpc_flips(delay_runs):
    """40 ms of delay, take-off and climb: without compensation the NMPC flips (measured:
    tilt beyond 30 deg at 41.7 s, then 180 deg, RMSE 10 m); told the delay, it climbs as
    without delay (RMSE measured 0.062 m; 0.053 m without delay; tilt < 0.1 deg)."""
    t_on, tilt_off, e_off = _aerial(delay_runs["off"])
    _, tilt_comp, e_comp = _aerial(delay_runs["comp"])
    assert t_on > 8.0, "the NMPC was engaged for the climb"
    assert tilt_off > math.pi / 3 and e_off > 1.0, (tilt_off, e_off)
    assert tilt_comp <= 0.05 and e_comp <= 0.08, (tilt_comp, e_comp)
    assert delay_runs["comp"]["ctrl_aerial.fallback_count"].max() == 0


@pytest.mark.parametrize("k", [2.5, 9, -1])
def test_a_delay_the_compensation_cannot_honour_fails_the_first_step(k, capfd, caplog):
    """delay_steps is never rounded or clipped: fmpy's own simulation stops at the first step
    and the FMU's log names the parameter."""
    import fmpy
    build(["nmpc_aerial"], (2,))
    with pytest.raises(Exception, match="DoStep failed"):
        fmpy.simulate_fmu(str(paths.fmu_path("nmpc_aerial")), stop_time=0.04,
                          output_interval=0.02, start_values={"delay_steps": k})
    cap = capfd.readouterr()  # the FMU log: stdout, stderr or logging, by what ran before
    assert "parameter delay_steps = " in cap.out + cap.err + caplog.text
