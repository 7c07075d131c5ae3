"""FMI 3 Co-Simulation FMUs with Event Mode and clocks, on a hand-written FMU
(tests/cfmus/clocks3.c), against the closed-form schedule of its clocks.

clocks3 has a periodic input clock ``tick`` (0.25 s, shift 0.1 s), a countdown clock ``echo``
the FMU schedules ``delay`` after every tick, and a triggered output clock ``alarm`` (every 4th
tick), with a clocked output each (ticks, echo_time, alarms). The master (master/clocks.py)
enters Event Mode at the ticks, activates the input clocks, reads the output clock and keeps
the clocked outputs; a row at t holds the values after the events at t. Closed forms:
ticks(t) = #{k >= 0: 0.1 + 0.25 k <= t}, alarms = floor(ticks / 4), echo_time(t) = the last
0.1 + 0.25 k + delay <= t (or -1); flag (not clocked) turns true at the FMU's own time event
(nextEventTime) at flag_at.

What it cannot honour is refused before anything is instantiated, naming the clocks: clocks
without Event Mode (run that way, every clocked output would stay frozen while the run reports
ok), tunable or triggered input clocks. An FMU that offers only Scheduled Execution (the
Clocks.fmu Reference FMU pattern) is refused saying so.
"""
import math
import zipfile

import numpy as np
import pytest

from cfmus.build import build
from cyclo_cosim.cli import main
from cyclo_cosim.master import InstanceSpec, System, simulate
from cyclo_cosim.master.fmu_instance import FmuError

CLOCKS = "tick, echo, alarm"


@pytest.fixture(scope="module")
def clocks3(tmp_path_factory):
    return build("clocks3", 3, tmp_path_factory.mktemp("cfmus"))


def rewritten(src, dst, old, new):
    """A copy of the FMU ``src`` with ``old`` replaced by ``new`` in its modelDescription."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                assert old in data
                data = data.replace(old, new)
            zout.writestr(item.filename, data)
    return dst


def test_fmpy_validate_passes(clocks3):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(clocks3)) == []


def test_scheduled_execution_only_says_so(clocks3, tmp_path):
    se = rewritten(clocks3, tmp_path / "se.fmu",
                   b'<CoSimulation modelIdentifier="clocks3" canHandleVariableCommunicationStepSize="true"',
                   b'<ScheduledExecution modelIdentifier="clocks3"')
    se = rewritten(se, tmp_path / "se2.fmu", b'hasEventMode="true"\n    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>', b'/>')
    with pytest.raises(FmuError, match="Scheduled Execution is not supported") as err:
        simulate(System([InstanceSpec("c", se, {})], [], 0.0, 1.0, 0.05))
    assert "not a co-simulation FMU" not in str(err.value)
    assert main(["inspect", str(se)]) == 0  # inspect still reads it


def test_refused_without_event_mode_naming_the_clocks(clocks3, tmp_path, capsys):
    """Clocks without hasEventMode can never tick in Co-Simulation: refused, by run and
    validate alike, before anything is written (this ran with status ok and every clocked
    output frozen before the clock checks)."""
    no_em = rewritten(clocks3, tmp_path / "noem.fmu", b'hasEventMode="true"',
                      b'hasEventMode="false"')
    out = tmp_path / "r.csv"
    for cmd in (["run", str(no_em), "-o", str(out)], ["validate", str(no_em)]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "clock" in err and CLOCKS in err, err
    assert not out.exists()


def closed_form(times, delay=0.1, shift=0.1, interval=0.25):
    tol = 1e-9
    ticks = np.array([math.floor((t - shift) / interval + tol) + 1 if t >= shift - tol else 0
                      for t in times], dtype=float)
    echo = []
    for t in times:
        k = math.floor((t - shift - delay) / interval + tol)
        echo.append(shift + k * interval + delay if k >= 0 else -1.0)
    return ticks, np.floor(ticks / 4), np.array(echo)


@pytest.mark.parametrize("step,stop", [(0.05, 2.0), (0.07, 1.4), (0.5, 3.0), (0.25, 2.0)])
def test_clocked_outputs_follow_the_closed_form_schedule(clocks3, step, stop):
    """Steps of 0.05 s (every event on a communication point), 0.07 s (events inside the
    steps), 0.5 s (two ticks and two echoes per step), 0.25 s (events on and off the grid)."""
    r = simulate(System([InstanceSpec("c", clocks3, {})], [], 0.0, stop, step))
    assert r.status == "ok", r.failure
    assert r.executor["name"] == "python" and "clocks" in r.executor["reason"]
    ticks, alarms, echo = closed_form(r.times)
    assert np.array_equal(r.column("c.ticks"), ticks)
    assert np.array_equal(r.column("c.alarms"), alarms)
    assert np.allclose(r.column("c.echo_time"), echo, rtol=0, atol=1e-12)
    assert np.allclose(r.column("c.x"), r.times, rtol=0, atol=1e-12)  # not clocked
    # the FMU's own time event (nextEventTime 0.6), on or off the communication grid
    assert np.array_equal(r.column("c.flag"), (r.times >= 0.6 - 1e-12).astype(float))
    assert r.column("c.ticks")[-1] > 4  # the schedule was exercised, alarms included


def test_a_time_event_inside_a_step_splits_it(clocks3):
    """flag_at = 0.33 lies inside the step 0.3 -> 0.4: doStep(0.3, 0.03), the event, then
    doStep(0.33, 0.07); x (= time) shows the FMU stayed on the master's time."""
    r = simulate(System([InstanceSpec("c", clocks3, {"flag_at": 0.33})], [], 0.0, 1.0, 0.1))
    assert r.status == "ok", r.failure
    assert list(r.column("c.flag")) == [0.0] * 4 + [1.0] * 7
    assert np.allclose(r.column("c.x"), r.times, rtol=0, atol=1e-12)


def test_a_parameter_moves_the_countdown(clocks3):
    r = simulate(System([InstanceSpec("c", clocks3, {"delay": 0.05})], [], 0.0, 1.0, 0.05))
    assert r.status == "ok" and len(r.times) == 21, r.failure
    ticks, _, echo = closed_form(r.times, delay=0.05)
    assert np.allclose(r.column("c.echo_time"), echo, rtol=0, atol=1e-12)


def test_the_cli_runs_it_and_records_the_clocked_outputs(clocks3, tmp_path):
    import csv
    out = tmp_path / "r.csv"
    assert main(["run", str(clocks3), "--stop", "1", "--step", "0.05", "-o", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    assert rows[-1]["clocks3.ticks"] == "4" and rows[-1]["clocks3.alarms"] == "1"
    assert rows[-1]["clocks3.echo_time"] == "0.95"


def test_clocked_output_drives_another_fmu(clocks3, tmp_path):
    """ticks (Int32, clocked) -> an FMI 2 co-simulation input: the kept value crosses."""
    from cfmus.build import build as build_c
    from cyclo_cosim.master import parse_connection
    lowpass = build_c("lowpass", 2, tmp_path)
    r = simulate(System([InstanceSpec("c", clocks3, {}), InstanceSpec("f", lowpass, {})],
                        [parse_connection("c.echo_time -> f.u")], 0.0, 1.0, 0.05,
                        record=["c.echo_time", "f.u"]))
    assert r.status == "ok", r.failure
    assert np.array_equal(r.column("f.u")[1:], r.column("c.echo_time")[1:])


@pytest.mark.parametrize("old,new,what", [
    (b'intervalVariability="constant"', b'intervalVariability="tunable"',
     'input clock tick: intervalVariability="tunable" is not supported'),
    (b'intervalVariability="countdown"', b'intervalVariability="triggered"',
     "input clock echo: a triggered input clock ticks only through a clock connection"),
])
def test_clocks_the_master_cannot_drive_are_refused(clocks3, tmp_path, capsys, old, new, what):
    bad = rewritten(clocks3, tmp_path / "bad.fmu", old, new)
    assert main(["validate", str(bad)]) == 2
    assert what in capsys.readouterr().err


def test_model_exchange_with_clocks_is_refused(clocks3, tmp_path):
    me = rewritten(clocks3, tmp_path / "me.fmu", b'<CoSimulation modelIdentifier="clocks3"',
                   b'<ModelExchange modelIdentifier="clocks3"')
    me = rewritten(me, tmp_path / "me2.fmu", b' canHandleVariableCommunicationStepSize="true"\n'
                   b'    canGetAndSetFMUState="false" canSerializeFMUState="false" hasEventMode="true"\n'
                   b'    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>',
                   b"/>")
    with pytest.raises(FmuError, match="FMI 3 Model Exchange with clocks is not supported: "
                                       f"clock\\(s\\) {CLOCKS}"):
        simulate(System([InstanceSpec("c", me, {}, "me")], [], 0.0, 1.0, 0.05))


def test_inspect_lists_the_clocks(clocks3, capsys):
    assert main(["inspect", str(clocks3)]) == 0
    out = capsys.readouterr().out
    assert "tick       input        Clock" in out and "not runnable" not in out
    assert "a Clock is not a value the master connects or records" in out


def test_a_name_mapped_clocked_output_keeps_its_schedule(clocks3):
    spec = InstanceSpec("c", clocks3, {}, map={"ticks": "n_ticks"})
    r = simulate(System([spec], [], 0.0, 1.0, 0.05, record=["c.n_ticks"]))
    assert r.status == "ok", r.failure
    assert np.array_equal(r.column("c.n_ticks"), closed_form(r.times)[0])
