"""Report tables, plots, pass criteria and the `report` command on synthetic results."""
import math

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim.vehicle import criteria, plots, report
from cyclo_cosim.vehicle.columns import Columns
from cyclo_cosim.cli import main

WPS = [(0, 0, 0), (10, 0, 0), (10, 0, 10), (20, 0, 0), (30, 0, 0)]


def synthetic(err=0.0, tilt=0.1, v_land=0.3):
    """Drive 0-10 s, climb 10-20 s, fly over and descend 20-40 s, swim 40-50 s; the vehicle sits
    ``err`` m beside the reference (y); lands at t = 40 s descending at ``v_land``."""
    t = np.round(np.arange(0, 50.0 + 1e-9, 0.1), 10)
    x = np.interp(t, [0, 10, 20, 30, 40, 50], [0, 10, 10, 15, 20, 30])
    z = np.interp(t, [0, 10, 20, 30, 40 - 1 / v_land, 40, 50], [0, 0, 10, 5, 1, 0, 0])
    mode = np.where(t < 10, 1, np.where(t < 40, 2, 3))
    phase = np.where(t < 10, 1, np.where(t < 20, 3, np.where(t < 40, 4, 12)))
    df = pd.DataFrame({"time": t, "fsm.mode": mode, "fsm.phase": phase, "fsm.done": 0,
                       "fsm.x_ref": x, "fsm.y_ref": 0.0, "fsm.z_ref": z, "fsm.yaw_ref": 0.0,
                       "bus.x": x, "bus.y": err, "bus.z": z,
                       "bus.vx": np.gradient(x, t), "bus.vy": 0.0, "bus.vz": np.gradient(z, t),
                       "bus.roll": np.where(mode == 2, tilt, 0.0), "bus.pitch": 0.0,
                       "bus.yaw": 0.0, "switch.omega1": 100.0, "switch.omega2": 100.0,
                       "switch.omega3": 100.0, "switch.omega4": 100.0, "switch.servo": 0.0,
                       "ctrl_aerial.thrust": 0.7})
    df.loc[df.index[-1], "fsm.done"] = 1
    return df


COLS = Columns(phase_names={1: "drive", 3: "climb", 4: "fly", 12: "swim"})


def check(df):
    return criteria.check(df, COLS, waypoints=WPS, landing_index=3)


def test_phase_and_mode_tables():
    ph = report.phase_table(synthetic(err=0.2), COLS)
    assert list(ph["phase"]) == ["drive", "climb", "fly", "swim"]
    assert np.allclose(ph["rmse_y"], 0.2) and np.allclose(ph["max_error"], 0.2)
    assert np.allclose(ph["rmse_x"], 0.0)
    climb = ph.set_index("phase").loc["climb"]
    assert climb["axis"] == "z" and climb["step"] == pytest.approx(9.9)  # to its last sample
    assert climb["overshoot_pct"] == 0.0
    assert math.isnan(ph.set_index("phase").loc["drive", "effort_thrust"])
    modes = report.mode_table(synthetic(), COLS)
    assert list(modes["mode"]) == ["terrestrial", "aerial", "aquatic"]
    assert np.allclose(modes["time"], [10.0, 30.0, 10.0])


def test_criteria_pass_on_a_good_run():
    table = check(synthetic(err=0.3))
    assert criteria.passed(table), table.to_string()


@pytest.mark.parametrize("kwargs,bad", [
    (dict(err=1.5), "waypoint"),
    (dict(tilt=0.6), "roll"),
    (dict(v_land=1.0), "touchdown vertical speed"),
])
def test_criteria_catch_failures(kwargs, bad):
    table = check(synthetic(**kwargs))
    failed = table[~table["passed"]]["criterion"]
    assert not failed.empty and all(bad in c for c in failed if "touchdown at" not in c)


def test_criteria_catch_below_ground_and_unfinished():
    df = synthetic()
    df.loc[5, "bus.z"] = -0.01
    df["fsm.done"] = 0
    failed = " ".join(check(df)[lambda d: ~d["passed"]]["criterion"])
    assert "min altitude" in failed and "reached the end" in failed


def test_write_report_and_plots(tmp_path):
    df = synthetic()
    paths = report.write_report(df, tmp_path, COLS, "T", check(df))
    md = paths["report"].read_text()
    assert "Pass criteria: PASS" in md and "| climb | aerial |" in md
    assert len(pd.read_csv(paths["phases"])) == 4
    pngs = plots.plot_all(df, COLS, tmp_path, WPS)
    for p in pngs.values():
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_report_command(tmp_path, capsys):
    csv = tmp_path / "r.csv"
    synthetic().to_csv(csv, index=False)
    assert main(["report", str(csv), "-o", str(tmp_path / "out"), "--no-plots"]) == 0
    assert (tmp_path / "out" / "report.md").is_file()
    assert "phases.csv" in capsys.readouterr().out
    synthetic().drop(columns=["bus.z"]).to_csv(csv, index=False)
    assert main(["report", str(csv)]) == 2
    assert "bus.z" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "nope.csv")]) == 2
