"""The paper's mission (scenarios/mission.toml) on the real FMUs passes its criteria.

One run at the scenario's default communication step (20 ms; well under a minute) is shared by
the tests. The criteria are those of docs/mission.md (analysis/criteria.py).
"""
import math

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.analysis import criteria
from cyclo_cosim.analysis.columns import mission_columns
from cyclo_cosim.master import run_scenario

DOCUMENTED = ["time", "fsm.mode", "fsm.substate", "fsm.phase", "fsm.gear", "fsm.done",
              "fsm.x_ref", "fsm.y_ref", "fsm.z_ref", "fsm.yaw_ref", "bus.x", "bus.y", "bus.z",
              "bus.vx", "bus.vy", "bus.vz", "bus.roll", "bus.pitch", "bus.yaw",
              "switch.omega1", "switch.omega2", "switch.omega3", "switch.omega4",
              "switch.servo", "ctrl_aerial.thrust"]


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    out = tmp_path_factory.mktemp("mission") / "mission.csv"
    result = run_scenario(paths.SCENARIO_DIR / "mission.toml", output=out)
    assert result.status == "ok", result.failure
    return result, pd.read_csv(out)


def test_mission_passes_every_criterion(mission):
    _, df = mission
    table = criteria.check(df, mission_columns())
    failed = table[~table["passed"]]
    assert failed.empty, failed.to_string()
    assert len(table) == 7 + 5  # seven waypoints, touchdown place and speed, tilt, z, end


def test_mission_runs_quickly(mission):
    result, _ = mission
    assert result.wall_time < 20.0


def test_csv_has_documented_columns_and_modes_in_order(mission):
    _, df = mission
    missing = [c for c in DOCUMENTED if c not in df.columns]
    assert not missing
    modes = df["fsm.mode"].to_numpy()
    changes = modes[np.r_[True, modes[1:] != modes[:-1]]]
    assert list(changes) == [1, 2, 3]      # terrestrial -> aerial -> aquatic, no chatter
    phases = df["fsm.phase"].to_numpy()
    assert np.all(np.diff(phases) >= 0)     # every phase once, in table order
    assert set(np.unique(phases)) == set(range(14))


def test_vehicle_state_continuous_across_hand_overs(mission):
    _, df = mission
    p = df[["bus.x", "bus.y", "bus.z"]].to_numpy()
    jumps = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert jumps.max() < 0.2  # at most ~ 5 m/s * 20 ms + margin: no jump at a mode switch


def test_flight_respects_controller_limits(mission):
    _, df = mission
    aerial = df["fsm.mode"] == 2
    acc = df.loc[aerial, "ctrl_aerial.thrust"] / 0.07
    assert acc.min() >= -5.0 and acc.max() <= 15.0
    tilt = df.loc[aerial, ["bus.roll", "bus.pitch"]].abs().to_numpy().max()
    assert tilt <= math.pi / 6
