"""Multi-rate: an instance stepping every m base steps (``step_multiple = m`` or
``step = m * run.step``), its outputs held in between; checked against a closed form."""
import numpy as np
import pytest

from _master_fixtures import SLOW, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate



def run(path, kernel="auto", **kw):
    sc = scenario.load(path, **kw)
    return sc, simulate(sc.system, kernel=kernel, models=sc.resolved.models)


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_slow_instance_steps_every_m_base_steps_with_outputs_held(demo, tmp_path, kernel):
    m, h = 4, 0.01
    _, r = run(write_scenario(tmp_path, SLOW.replace("RATE", f"step_multiple = {m}")), kernel)
    assert r.status == "ok" and r.schedule == {"integ": m}
    x, y, steps = r.column("osc.x"), r.column("integ.y"), r.column("integ.steps")
    j = np.arange(len(x))
    # integ steps at t_k (k = 0, m, 2m, ...) over m*h with u = x(t_k+1) (Gauss-Seidel: osc
    # stepped first); its output changes only at its own points t_k+m and is held between
    assert np.array_equal(steps, j // m)
    increments = m * h * x[1::m][: len(x) // m]
    expected = np.concatenate([[0.0], np.cumsum(increments)])[j // m]
    assert np.allclose(y, expected, rtol=1e-12, atol=1e-14)
    assert np.all(y[1:m] == 0.0) and y[m] != 0.0


def test_instance_step_in_seconds_equals_step_multiple(demo, tmp_path):
    _, a = run(write_scenario(tmp_path, SLOW.replace("RATE", "step_multiple = 4"), "a.toml"))
    _, b = run(write_scenario(tmp_path, SLOW.replace("RATE", "step = 0.04"), "b.toml"))
    assert a.data.tobytes() == b.data.tobytes()
    _, one = run(write_scenario(tmp_path, SLOW.replace("RATE", ""), "c.toml"))
    assert one.column("integ.steps")[-1] == 100 and a.column("integ.steps")[-1] == 25


@pytest.mark.parametrize("rate, message", [
    ("step = 0.025", "0.025 s is not a whole multiple of run.step"),
    ("step_multiple = 3", "3 base steps do not divide the run (100 steps"),
    ("step_multiple = 0", "expected a positive integer, got 0"),
    ("step = 0.04\n    step_multiple = 4", "give step or step_multiple, not both"),
])
def test_bad_rates_are_errors_naming_the_instance(demo, tmp_path, rate, message):
    with pytest.raises(CliError, match="instances.integ") as err:
        run(write_scenario(tmp_path, SLOW.replace("RATE", rate)))
    assert message in str(err.value)


def test_plan_prints_the_schedule(demo, tmp_path, capsys):
    p = write_scenario(tmp_path, SLOW.replace("RATE", "step_multiple = 4"))
    assert main(["plan", str(p)]) == 0
    out = capsys.readouterr().out
    assert "multi-rate schedule (base step 0.01 s" in out
    assert "integ: every 4 base steps = 0.04 s" in out


def test_export_ssp_refuses_what_ssp_cannot_carry(demo, tmp_path):
    from cyclo_cosim.scenario.ssp.writer import export

    sc = scenario.load(write_scenario(tmp_path, SLOW.replace("RATE", "step_multiple = 4")))
    with pytest.raises(CliError, match="SSP cannot carry a per-instance step"):
        export(sc, tmp_path / "x.ssp")
    sc = scenario.load(write_scenario(tmp_path, SLOW.replace("RATE", ""), "b.toml"),
                       maps=["integ.y0=y_start"])
    with pytest.raises(CliError, match="SSP cannot carry a name mapping"):
        export(sc, tmp_path / "y.ssp")
