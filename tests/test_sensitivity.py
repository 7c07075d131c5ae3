"""Sensitivity studies on sweeps: explicit sweep points, Sobol / Morris analysis, and the
closed-form check on a real FMU computing the Ishigami function."""
from pathlib import Path

import pytest

from cyclo_cosim.errors import CliError
from cyclo_cosim.sweep import Sweep, parse_params


def test_explicit_points_are_the_runs_and_are_checked():
    params = parse_params(["a.x=0:1", "b.y=-1:1"])
    pts = [{"a.x": 0.25, "b.y": -0.5}, {"a.x": 1, "b.y": 0.0}]
    sweep = Sweep(Path("s.toml"), params, points=pts)
    assert sweep.run_points() == [{"a.x": 0.25, "b.y": -0.5}, {"a.x": 1.0, "b.y": 0.0}]
    assert sweep.points is pts                       # the argument is kept as given
    for bad, message in [
        ([{"a.x": 0.5}], r"point 0 has keys \['a.x'\], expected \['a.x', 'b.y'\]"),
        ([{"a.x": 0.5, "b.y": 0, "c.z": 1}], "point 0 has keys"),
        ([pts[0], {"a.x": float("nan"), "b.y": 0}], r"point 1: a.x = nan is not a finite"),
        ([{"a.x": "1", "b.y": 0}], "a.x = '1' is not a finite number"),
        ([], "empty"),
    ]:
        with pytest.raises(CliError, match=message):
            Sweep(Path("s.toml"), params, points=bad).run_points()
    with pytest.raises(CliError, match="not both"):
        Sweep(Path("s.toml"), params, points=pts, samples=4).run_points()
