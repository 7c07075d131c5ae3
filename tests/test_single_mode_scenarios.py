"""The single-mode example scenarios run through the master and do what their headers say."""
import numpy as np
import pytest

from cyclo_cosim import paths
from cyclo_cosim.scenario import run_scenario


def test_aerial_step_settles_on_the_new_set_point(built_fmus):
    r = run_scenario(paths.SCENARIO_DIR / "aerial_step.toml")
    assert r.status == "ok"
    t = r.times
    final = t >= 8.0
    for axis, target in (("x", 2.0), ("y", 1.0), ("z", 3.0), ("yaw", 0.3)):
        y = r.column(f"aerial.{axis}")
        assert np.all(np.abs(y[final] - target) < 0.05), axis
        assert np.max(y[t >= 1.0]) < target * 1.10 + 0.02, f"{axis} overshoots by > 10 %"
    tilt = np.maximum(np.abs(r.column("aerial.roll")), np.abs(r.column("aerial.pitch")))
    assert tilt.max() <= np.pi / 6


@pytest.mark.parametrize("name, plant, end", [
    ("terrestrial_drive", "terrestrial", (20.0, 20.0)),
    ("aquatic_drive", "aquatic", (16.0, 16.0)),
])
def test_surface_route_ends_at_its_last_waypoint(built_fmus, name, plant, end):
    r = run_scenario(paths.SCENARIO_DIR / f"{name}.toml")
    assert r.status == "ok"
    x, y = r.column(f"{plant}.x"), r.column(f"{plant}.y")
    assert np.hypot(x[-1] - end[0], y[-1] - end[1]) < 0.5
    # Heading along +y; line-of-sight steering is still correcting the last ~0.2 m of lateral
    # offset when the vehicle stops, which leaves it pointing up to ~0.15 rad inward.
    assert abs(np.unwrap(r.column(f"{plant}.yaw"))[-1] - np.pi / 2) < 0.2
