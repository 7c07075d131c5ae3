"""The paper's mission (scenarios/mission.toml) on the real FMUs passes its criteria.

One run at the scenario's default communication step (20 ms; well under a minute) is shared by
the tests. The criteria are those of docs/mission.md (vehicle/criteria.py).
"""
import math

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.vehicle import criteria
from cyclo_cosim.vehicle.columns import mission_columns
from cyclo_cosim.scenario import run_scenario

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
    assert set(np.unique(phases)) == set(range(14))   # A_GOAROUND (14) only when aborted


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


def test_mode_hardware_acts_in_the_mission(mission):
    """The gear is retracted and the ESCs reversed while driving, open and in the lift
    direction before the vehicle lifts off, and stays open on the water (paper III-A)."""
    _, df = mission
    drive = df["fsm.mode"] == 1
    assert (df.loc[drive, "hw.gear_pos"] == 0).all() and (df.loc[drive, "hw.rotor_dir"] == -1).all()
    airborne = np.flatnonzero(df["bus.z"].to_numpy() > 0)[0]
    assert df["hw.gear_pos"].iloc[airborne - 1] == 1 and df["hw.rotor_dir"].iloc[airborne - 1] == 1
    # the gear travel takes t_gear: A_STATIC lasts at least that long, the take-off waits
    static = df["fsm.phase"] == 2
    assert np.ptp(df.loc[static, "time"]) >= 1.0 - 1e-9
    moving = df.loc[static, "hw.gear_pos"]
    assert moving.iloc[0] == 0 and 0 < moving.iloc[len(moving) // 2] < 1
    water = df["fsm.mode"] == 3
    assert (df.loc[water, "hw.gear_pos"] == 1).all() and (df.loc[water, "hw.rotor_dir"] == 1).all()


def test_aquatic_leg_uses_two_rotors_with_thrust_turned_forward(mission):
    """Paper III-A: on water only the servo-equipped rear rotors are powered and the servo turns
    their thrust towards the direction of motion (rotor 4 reversed: mirrored linkage)."""
    _, df = mission
    drive = df["fsm.phase"] == 12
    assert (df.loc[drive, ["switch.omega1", "switch.omega2"]] == 0).all().all()
    assert (df.loc[drive, "switch.servo"] > 1.5).all()
    assert (df.loc[drive, "switch.omega3"] > 0).mean() > 0.9
    assert (df.loc[drive, "switch.omega4"] < 0).mean() > 0.9


def test_scenario_with_gust_aborts_the_landing_and_retries(tmp_path):
    """scenarios/mission_abort.toml: the mission's system plus a side gust during the first
    landing. Landing -> Hovering (A_GOAROUND) -> Landing -> Landed, and still every mission
    criterion passes."""
    from cyclo_cosim.scenario import read_file  # resolved: the file extends mission.toml
    base = read_file(paths.SCENARIO_DIR / "mission.toml")
    abort = read_file(paths.SCENARIO_DIR / "mission_abort.toml")
    assert set(base["connections"]) <= set(abort["connections"])   # the same system + gust
    assert {k: v for k, v in abort["instances"].items() if k != "gust"} == base["instances"]
    result = run_scenario(paths.SCENARIO_DIR / "mission_abort.toml", output=tmp_path / "a.csv")
    assert result.status == "ok", result.failure
    df = pd.read_csv(tmp_path / "a.csv")
    names = mission_columns().phase_names
    ph = df["fsm.phase"].to_numpy()
    order = [names[int(p)] for p in ph[np.r_[True, ph[1:] != ph[:-1]]]]
    i = order.index("A_LANDING")
    assert order[i:i + 4] == ["A_LANDING", "A_GOAROUND", "A_LANDING", "A_LANDED"]
    table = criteria.check(df, mission_columns())
    assert table["passed"].all(), table[~table["passed"]].to_string()


def test_study_scenario_is_the_mission_system():
    """aerial_pid_vs_nmpc.toml must fly the mission's system (mode hardware included): an FSM
    without the hardware connected waits in A_STATIC for a gear that never opens."""
    from cyclo_cosim.scenario import read_file  # resolved: the file extends mission.toml
    base = read_file(paths.SCENARIO_DIR / "mission.toml")
    study = read_file(paths.SCENARIO_DIR / "aerial_pid_vs_nmpc.toml")
    assert set(study["connections"]) == set(base["connections"])
    assert study["instances"] == base["instances"]


def test_report_gives_energy_per_mode(mission):
    """The mission report's mode table carries each mode's rotor energy (the plants' power
    outputs, P = k_P Omega^3, summed over time); flight costs most, roughly 4 k_P Omega_h^3
    (~15 W) over the aerial time."""
    from cyclo_cosim.vehicle.report import mode_table
    _, df = mission
    modes = mode_table(df, mission_columns()).set_index("mode")
    assert (modes["energy_J"] > 0).all()
    assert modes["energy_J"].idxmax() == "aerial"
    from models_src.parameters import operating_point, params
    hover_w = 4 * params("vehicle")["k_P"] * operating_point()["omega_hover"] ** 3
    mean_w = modes.loc["aerial", "energy_J"] / modes.loc["aerial", "time"]
    assert 0.8 * hover_w < mean_w < 1.3 * hover_w


def test_aquatic_two_rotors_cost_half_of_four_for_the_same_path(tmp_path):
    """Paper III-A: on water only the two servo rotors are powered "to save energy". Powering
    the front pair too (ctrl.powered_rotors = 4, same speeds as the rear rotors of their side)
    doubles the energy and changes nothing of the motion: without a servo their thrust points
    along body z."""
    sc = paths.SCENARIO_DIR / "aquatic_drive.toml"
    two = run_scenario(sc, output=tmp_path / "two.csv", stop=20.0)
    four = run_scenario(sc, sets=["ctrl.powered_rotors=4"], output=tmp_path / "four.csv",
                        stop=20.0)
    e = {}
    for name, res in (("two", two), ("four", four)):
        t, p = res.times, res.column("aquatic.power")
        e[name] = float(np.sum(p[:-1] * np.diff(t)))
    np.testing.assert_array_equal(two.column("aquatic.x"), four.column("aquatic.x"))
    assert e["two"] > 1.0 and abs(e["four"] / e["two"] - 2.0) < 1e-9


def test_ideal_mission_is_the_mission_on_eqs_3_to_5_and_passes(tmp_path):
    """scenarios/mission_ideal.toml: the mission's system with the plants' parameter ideal = 1
    (printed eqs. 3-5: no lags, drag, slip, rolling resistance), and nothing else changed."""
    from cyclo_cosim.scenario import read_file  # resolved: the file extends mission.toml
    base = read_file(paths.SCENARIO_DIR / "mission.toml")
    ideal = read_file(paths.SCENARIO_DIR / "mission_ideal.toml")
    assert ideal["connections"] == base["connections"] and ideal["record"] == base["record"]
    for name, inst in ideal["instances"].items():
        extra = {"ideal": 1} if name in ("terrestrial", "aerial", "aquatic") else {}
        assert inst.get("parameters", {}) == dict(base["instances"][name].get("parameters", {}),
                                                  **extra), name
    result = run_scenario(paths.SCENARIO_DIR / "mission_ideal.toml", output=tmp_path / "i.csv")
    assert result.status == "ok", result.failure
    df = pd.read_csv(tmp_path / "i.csv")
    table = criteria.check(df, mission_columns())
    assert table["passed"].all(), table[~table["passed"]].to_string()


def test_the_docs_criteria_table_is_the_missions(mission):
    """docs/mission.md's table of the default run, number by number, to the digits it shows."""
    import re

    from cyclo_cosim.vehicle import criteria
    from cyclo_cosim.vehicle.columns import mission_columns

    _, df = mission
    checks = criteria.check(df, mission_columns()).set_index("criterion")["value"]
    text = (paths.ROOT / "docs" / "mission.md").read_text()
    table = text.split("## Result at the default settings")[1].split("Time per mode")[0]
    cells = [re.split(r"(?<!\\)\|", r) for r in table.splitlines()
             if r.startswith("| ") and not r.startswith("| criterion")]  # '\|' is in a cell
    rows = {c[1].strip(): c[2] for c in cells}

    def numbers(cell):
        return [(float(x), len(x.split(".")[1]) if "." in x else 0)
                for x in re.findall(r"\d+\.\d+|\d+", cell)]

    def same(doc, value):
        (shown, digits), = doc if isinstance(doc, list) else [doc]
        assert round(value, digits) == pytest.approx(shown), (shown, value)

    by_start = lambda prefix: [v for k, v in checks.items() if k.startswith(prefix)]
    for doc, value in zip(numbers(rows["waypoint errors wp1..wp6 (m)"]),
                          by_start("waypoint ")[1:]):
        same(doc, value)
    same(numbers(rows["touchdown distance to (200,0,0)"])[:1], by_start("touchdown at")[0])
    same(numbers(rows["touchdown vertical speed"])[:1], by_start("touchdown vertical")[0])
    same(numbers(rows[r"max \|roll\|, \|pitch\| in flight"])[:1], by_start("max |roll|")[0])
    end = numbers(rows["end reached at"])
    same(end[1], by_start("reached the end")[0])
    assert df.loc[df["fsm.done"] > 0.5, "time"].iloc[0] == pytest.approx(end[0][0], abs=0.05)
