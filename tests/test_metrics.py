"""Metric functions against signals whose answers are known in closed form."""
import math

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim.results import metrics

T = np.linspace(0, 20, 20001)


def first_order(tau=1.0, y0=0.0, y1=1.0):
    return y0 + (y1 - y0) * (1 - np.exp(-T / tau))


def second_order(zeta=0.5, wn=2.0):
    wd = wn * math.sqrt(1 - zeta ** 2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * T) * np.sin(wd * T + phi) / math.sqrt(1 - zeta ** 2)


def test_rmse_and_max_error():
    e = np.sin(np.linspace(0, 2 * np.pi, 100001))
    assert metrics.rmse(e) == pytest.approx(1 / math.sqrt(2), rel=1e-4)
    assert metrics.max_error([-3.0, 1.0, 2.0]) == 3.0
    assert math.isnan(metrics.rmse([]))


def test_first_order_rise_and_settling():
    y = first_order(tau=0.5)
    assert metrics.overshoot(T, y, 0, 1) == 0.0
    assert metrics.rise_time(T, y, 0, 1) == pytest.approx(0.5 * math.log(9), abs=2e-3)
    assert metrics.settling_time(T, y, 0, 1) == pytest.approx(0.5 * math.log(50), abs=2e-3)


def test_second_order_overshoot_and_settling():
    zeta = 0.5
    y = second_order(zeta)
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2))
    assert metrics.overshoot(T, y, 0, 1) == pytest.approx(expected, rel=1e-3)
    ts = metrics.settling_time(T, y, 0, 1)
    assert abs(y[T >= ts] - 1).max() <= 0.02 and abs(y[T >= ts - 0.05] - 1).max() > 0.02


def test_downward_step_and_unsettled_response():
    y = first_order(tau=1.0, y0=5.0, y1=1.0)
    assert metrics.overshoot(T, y, 5, 1) == 0.0
    assert metrics.overshoot(T, y - 0.2, 5, 1) == pytest.approx(5.0, rel=1e-3)  # 0.2 of 4
    assert math.isnan(metrics.settling_time(T, np.sin(T), 0, 1))
    assert math.isnan(metrics.rise_time(T, 0.5 * np.ones_like(T), 0, 1))


def test_control_effort_and_violations():
    assert metrics.control_effort(T, 2 * np.ones_like(T)) == pytest.approx(80.0)
    t = np.arange(0, 10, 0.1)
    x = np.where((t >= 2) & (t < 3), 1.0, 0.0)
    v = metrics.constraint_violations(t, x, -0.5, 0.5)
    assert v["samples"] == 10 and v["duration"] == pytest.approx(1.0)
    assert v["max_excess"] == pytest.approx(0.5)
    assert metrics.constraint_violations(t, x, -2, 2)["samples"] == 0


def test_segments_time_per_value_and_tracking_errors():
    df = pd.DataFrame({"time": np.arange(0, 1.0, 0.1), "mode": [1, 1, 1, 2, 2, 2, 2, 3, 3, 3],
                       "x": np.arange(10.0), "xr": np.arange(10.0) + 3, "y": 0.0, "yr": 4.0})
    seg = metrics.segments(df, "mode")
    assert list(seg["value"]) == [1, 2, 3] and list(seg["first"]) == [0, 3, 7]
    tv = metrics.time_per_value(df, "mode")
    assert tv[1] == pytest.approx(0.3) and tv[2] == pytest.approx(0.4)
    e = metrics.tracking_errors(df, {"x": ("x", "xr"), "y": ("y", "yr")})
    assert np.allclose(e["x"], -3) and np.allclose(e["norm"], 5)
