"""Robustness over a sweep: the per-run criteria metrics (sweep hook) and the report.

The criteria metrics are checked on synthetic paths whose values are known by construction
(and against vehicle/criteria.py's own verdict); the report on a real two-run sweep of the
gust hover, against the run CSVs recomputed here and scipy's Wilson interval."""
import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from cyclo_cosim import paths
from cyclo_cosim.vehicle import criteria, robustness as R
from cyclo_cosim.cli import main

WAYPOINTS = [(0, 0, 0), (100, 0, 0), (100, 0, 100), (200, 100, 150), (150, 80, 100),
             (200, 0, 0), (300, 100, 0)]   # models_src/fsm.py, checked below


def mission_path(v_touch=0.3, roll_aerial=0.2, roll_ground=0.0, touch=True, done=1.0):
    """Straight segments through every waypoint at 2 m/s (each waypoint is a sample), 0.01 s
    samples; terrestrial to wp1, aerial to the landing wp5, aquatic to wp6. The last second
    before touchdown descends at ``v_touch``."""
    pts, modes = [], []
    wps = np.asarray(WAYPOINTS, float)
    for k in range(len(wps) - 1):
        a, b = wps[k], wps[k + 1]
        n = max(2, int(np.linalg.norm(b - a) / 0.02))
        seg = a + (b - a) * np.linspace(0, 1, n, endpoint=False)[:, None]
        pts.append(seg)
        modes += [1 if k < 1 else 2 if k < 5 else 3] * n
    pts.append(wps[-1:])
    modes.append(3)
    p = np.vstack(pts)
    t = np.arange(len(p)) * 0.01
    vz = np.gradient(p[:, 2], t)
    land = len(np.concatenate(pts[:5]))            # index of the landing waypoint sample
    vz[land - 10:land] = -v_touch
    if not touch:
        p[land - 50:, 2] = np.maximum(p[land - 50:, 2], 0.5)
    modes = np.array(modes)
    roll = np.where(modes == 2, roll_aerial, roll_ground)
    return pd.DataFrame({"time": t, "fsm.mode": modes, "bus.x": p[:, 0], "bus.y": p[:, 1],
                         "bus.z": p[:, 2], "bus.vx": 0.0, "bus.vy": 0.0, "bus.vz": vz,
                         "bus.roll": roll, "bus.pitch": -0.5 * roll, "bus.yaw": 0.0,
                         "fsm.x_ref": p[:, 0], "fsm.y_ref": p[:, 1], "fsm.z_ref": p[:, 2],
                         "fsm.done": np.r_[np.zeros(len(p) - 1), done]})


def test_the_waypoints_are_the_fsm_s():
    assert criteria.mission_waypoints() == ([tuple(map(float, w)) for w in WAYPOINTS], 5)


def test_mission_criteria_of_a_path_through_every_waypoint():
    df = mission_path()
    m = R.mission_criteria(df)
    assert m["pass.all"] == 1.0 and criteria.passed(criteria.check(df))
    for k in range(7):
        assert m[f"crit.wp{k}"] == pytest.approx(0.0, abs=1e-9)
    assert m["crit.landing"] == pytest.approx(0.0, abs=1e-9)
    assert m["crit.touchdown_speed"] == pytest.approx(0.3)
    assert m["crit.tilt"] == pytest.approx(0.2) and m["crit.z_min"] == 0.0
    assert m["crit.end"] == pytest.approx(0.0, abs=1e-9)
    assert {k for k in m if k.startswith("pass.")} == {
        "pass.waypoints", "pass.landing", "pass.touchdown_speed", "pass.tilt", "pass.z_min",
        "pass.end", "pass.all"}
    assert all(math.isfinite(v) for v in m.values())      # the sweep hook's contract
    # the aerial part: the same up to the landing, no aquatic waypoint, no end
    a = R.aerial_part_criteria(df)
    assert a["pass.all"] == 1.0 and "crit.wp6" not in a and "pass.end" not in a


def test_each_criterion_fails_on_its_own():
    hard = R.mission_criteria(mission_path(v_touch=0.8))
    assert hard["crit.touchdown_speed"] == pytest.approx(0.8)
    assert hard["pass.touchdown_speed"] == 0.0 and hard["pass.all"] == 0.0
    assert hard["pass.landing"] == 1.0 and hard["pass.tilt"] == 1.0
    tilted = R.mission_criteria(mission_path(roll_aerial=0.6, roll_ground=0.9))
    assert tilted["crit.tilt"] == pytest.approx(0.6)      # ground roll does not count
    assert tilted["pass.tilt"] == 0.0 and tilted["pass.waypoints"] == 1.0
    unfinished = R.mission_criteria(mission_path(done=0.0))
    assert unfinished["pass.end"] == 0.0 and unfinished["crit.end"] == pytest.approx(0.0,
                                                                                      abs=1e-9)
    never = R.mission_criteria(mission_path(touch=False))
    # no touchdown: neither its distance nor its speed exist; both flags fail
    assert "crit.landing" not in never and "crit.touchdown_speed" not in never
    assert never["pass.landing"] == never["pass.touchdown_speed"] == never["pass.all"] == 0.0
    assert never["crit.wp5"] == pytest.approx(0.5, abs=1e-9) and never["pass.waypoints"] == 1


def test_wilson_interval_is_scipy_s():
    for k, n in [(0, 5), (4, 5), (5, 5), (37, 50), (1, 1)]:
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert R.wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


@pytest.fixture(scope="module")
def gust_sweep(tmp_path_factory):
    """The gust hover, 2 runs (calm, 16 m/s gust), first 3.5 s, with the hover criteria."""
    out = tmp_path_factory.mktemp("robust") / "gust"
    code = main(["robustness", str(paths.ROOT / "scenarios/aerial_gust.toml"), "--criteria",
                 "hover", "--param", "gust.amplitude=0,16", "--stop", "3.5", "--metric", "max",
                 "--metric-signals", "aerial.x", "-o", str(out), "-q"])
    assert code == 0
    return out


def test_robustness_report_of_a_real_sweep(gust_sweep):
    out = gust_sweep
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["status"]) == ["ok", "ok"]
    for i, row in summary.iterrows():   # the hook's values, recomputed from the run's CSV
        df = pd.read_csv(out / "runs" / row["csv"])
        p = df[["aerial.x", "aerial.y", "aerial.z"]].to_numpy()
        r = df[["ctrl.x_ref", "ctrl.y_ref", "ctrl.z_ref"]].to_numpy()
        assert row["crit.hold"] == pytest.approx(np.linalg.norm(p - r, axis=1).max(), rel=1e-12)
        assert row["crit.tilt"] == pytest.approx(
            np.abs(df[["aerial.roll", "aerial.pitch"]].to_numpy()).max(), rel=1e-12)
    assert summary["crit.hold"][0] < 0.01 < 1.0 < summary["crit.hold"][1]
    assert list(summary["pass.all"]) == [1.0, 0.0]
    rep = json.loads((out / "robustness.json").read_text())
    assert rep["runs"] == 2 and rep["succeeded"] == 1 and rep["failed_runs"] == [1]
    assert rep["wilson95"] == pytest.approx(R.wilson(1, 2))
    crit = {c["criterion"]: c for c in rep["criteria"]}
    assert set(crit) == {"hold", "tilt", "z_min"} and crit["hold"]["passed"] == 1
    assert crit["hold"]["max"] == pytest.approx(summary["crit.hold"].max())
    text = (out / "robustness.md").read_text()
    assert "**Success rate: 1/2 = 50.0%**" in text and "| 1 | ok | 16 | hold |" in text
    assert "aerial.x.max" in text                        # the other metrics' distributions
    for png in ("criteria", "distributions", "params"):
        assert (out / f"robustness_{png}.png").stat().st_size > 5_000


def test_report_recomputes_criteria_for_a_sweep_made_without_them(gust_sweep, tmp_path,
                                                                   capsys):
    plain = tmp_path / "plain"
    plain.mkdir()
    summary = pd.read_parquet(gust_sweep / "summary.parquet")
    keep = [c for c in summary.columns if not c.startswith(("crit.", "pass."))]
    summary[keep].to_parquet(plain / "summary.parquet")
    (plain / "sweep.json").write_text((gust_sweep / "sweep.json").read_text())
    (plain / "runs").mkdir()
    for f in (gust_sweep / "runs").glob("*.csv"):
        (plain / "runs" / f.name).write_bytes(f.read_bytes())
    assert main(["robustness", str(plain)]) == 2
    assert "no criteria metrics (pass.*)" in capsys.readouterr().err
    assert main(["robustness", str(plain), "--criteria", "hover"]) == 0
    a = json.loads((plain / "robustness.json").read_text())
    b = json.loads((gust_sweep / "robustness.json").read_text())
    assert a["criteria"] == b["criteria"] and a["succeeded"] == b["succeeded"] == 1
    for f in (plain / "runs").glob("*.csv"):   # nothing to recompute from: an error, not 0/2
        f.unlink()
    capsys.readouterr()
    assert main(["robustness", str(plain), "--criteria", "hover"]) == 2
    assert "run 0 is ok but has no per-run CSV" in capsys.readouterr().err


@pytest.mark.parametrize("name, kind", [("mass", "mission"), ("mass_kt_mc", "aerial_part"),
                                        ("wind_gust", "hover")])
def test_the_example_sweeps_carry_their_criteria_hook(name, kind):
    import tomllib

    from cyclo_cosim.cli.robustness import _kind_of
    from cyclo_cosim.sweep.driver import metric_function, parse_metrics
    sw = tomllib.loads((paths.ROOT / "scenarios/sweeps" / f"{name}.toml").read_text())["sweep"]
    metrics = parse_metrics(sw["metric"])
    assert _kind_of(metrics) == kind
    hook = next(m for m in metrics if m.startswith("call:"))
    assert metric_function(hook) is getattr(R, R.KINDS[kind])


def test_both_reports_name_the_criteria_alike():
    """vehicle/run_criteria.short_name is the one reading of criteria.check's rows: the
    robust-mission metrics (wp3_m, touchdown_speed_mps, ...) hold the same values as the
    robustness metrics (crit.wp3, crit.touchdown_speed, ...), for a run that touched down and
    one that did not."""
    from cyclo_cosim.vehicle import robust_mission, run_criteria
    from cyclo_cosim.errors import CliError

    ours = {"touchdown_dist_m": "landing", "touchdown_speed_mps": "touchdown_speed",
            "tilt_max_rad": "tilt", "z_min_m": "z_min", "end_dist_m": "end",
            **{f"wp{k}_m": f"wp{k}" for k in range(7)}}
    for path in (mission_path(v_touch=0.4), mission_path(touch=False)):
        table = criteria.check(path)
        m = R.mission_criteria(path)
        values = {robust_mission._key(r["criterion"]): r["value"]
                  for r in table.to_dict("records") if math.isfinite(r["value"])}
        assert values and all(values[k] == m[f"crit.{ours[k]}"] for k in values)
        assert ("touchdown_dist_m" in values) == ("crit.landing" in m)
    assert set(robust_mission.LIMITS) == set(ours)
    with pytest.raises(CliError, match="unknown criterion 'wobble'"):
        run_criteria.short_name("wobble")


def test_distribution_and_success_over_runs():
    from cyclo_cosim.vehicle import run_criteria

    x = np.array([3.0, np.nan, 1.0, np.inf, 2.0, 10.0])
    d = run_criteria.distribution(x)
    ref = pd.Series([3.0, 1.0, 2.0, 10.0]).quantile([0, 0.05, 0.5, 0.95, 1]).tolist()
    assert d["n"] == 4 and [d[k] for k in ("min", "p5", "median", "p95", "max")] == ref
    assert d["mean"] == 4.0 and run_criteria.distribution([np.nan]) == {"n": 0}
    s = pd.DataFrame({"status": ["ok", "ok", "failed", "ok"], "f": [1.0, 0.0, 1.0, np.nan]})
    assert run_criteria.succeeded(s, "f").tolist() == [True, False, False, False]


def test_failed_runs_table_without_swept_parameters(tmp_path):
    """A seeds-only sweep (no swept parameter) and a failure reason with a '|': the failing
    runs' table keeps one cell per column (it had a header of 4 and a separator of 3 cells)."""
    (tmp_path / "sweep.json").write_text(json.dumps({"params": []}))
    pd.DataFrame({"run": [0, 1, 2], "status": ["ok", "ok", "error"],
                  "reason": ["", "", "doStep failed | NaN in aerial.z"],
                  "pass.all": [1.0, 0.0, np.nan], "pass.hold": [1.0, 0.0, np.nan],
                  "crit.hold": [0.01, 2.0, np.nan]}).to_parquet(tmp_path / "summary.parquet")
    text = R.report(tmp_path)
    part = text.split("## Runs that did not succeed")[1].strip().splitlines()
    rows = [line for line in part if line.startswith("|")]
    assert rows[0] == "| run | status | failed criteria |"
    cells = lambda line: len(line.replace("\\|", "").strip("|").split("|"))
    assert all(cells(line) == 3 for line in rows), rows
    assert rows[2] == "| 1 | ok | hold |"
    assert rows[3] == "| 2 | error | doStep failed \\| NaN in aerial.z |"


def test_the_heavy_mission_fails_on_the_integrator_band(built_fmus, tmp_path):
    """docs/sweeps.md's +20 % mass diagnosis, rerun: the climb stops 0.67 m below the 100 m
    waypoint, outside i_band (0.5 m), so the position integral never runs: a larger clamp
    a_int_max changes not one bit, a wider band lets the climb arrive and the mission go on."""
    sc = paths.SCENARIO_DIR / "mission.toml"
    heavy = ["--set", "aerial.mass=0.084", "--stop", "120", "-q", "--no-build"]
    out = {}
    for name, extra in (("nominal_gains", []), ("clamp_3", ["--set", "ctrl_aerial.a_int_max=3"]),
                        ("band_1m", ["--set", "ctrl_aerial.i_band=1.0"])):
        assert main(["run", str(sc), "-o", str(tmp_path / f"{name}.csv"), *heavy, *extra]) == 0
        out[name] = tmp_path / f"{name}.csv"
    assert out["nominal_gains"].read_bytes() == out["clamp_3"].read_bytes()
    stuck, freed = pd.read_csv(out["nominal_gains"]), pd.read_csv(out["band_1m"])
    assert stuck["fsm.phase"].max() == 3                       # never past A_TAKEOFF
    assert stuck["bus.z"].max() == pytest.approx(99.33, abs=0.01)
    assert 100 - stuck["bus.z"].iloc[-1] > 0.5                 # outside the band, for good
    assert freed["fsm.phase"].max() >= 5 and freed["bus.z"].max() > 140  # cruise towards wp3
