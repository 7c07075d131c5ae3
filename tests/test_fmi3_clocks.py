"""FMI 3 Co-Simulation FMUs with clocks, on a hand-written FMU (tests/cfmus/clocks3.c).

clocks3 has a periodic input clock ``tick`` (0.25 s, shift 0.1 s), a countdown clock ``echo``
the FMU schedules ``delay`` after every tick, and a triggered output clock ``alarm`` (every 4th
tick), with a clocked output each (ticks, echo_time, alarms). Run without Event Mode, every
clocked output would stay at its start value while the run reports ok: such an FMU is refused
before anything is instantiated, naming its clocks. An FMU that offers only Scheduled
Execution (the Clocks.fmu Reference FMU pattern) is refused saying so.
"""
import zipfile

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
    """Clocks without hasEventMode can never tick in Co-Simulation: refused (also when the
    master supports Event Mode), by run and validate alike, before anything is written."""
    no_em = rewritten(clocks3, tmp_path / "noem.fmu", b'hasEventMode="true"',
                      b'hasEventMode="false"')
    out = tmp_path / "r.csv"
    for cmd in (["run", str(no_em), "-o", str(out)], ["validate", str(no_em)]):
        assert main(cmd) == 2
        err = capsys.readouterr().err
        assert "clock" in err and CLOCKS in err, err
    assert not out.exists()


def test_refused_with_event_mode_naming_the_clocks(clocks3, tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["run", str(clocks3), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"clock(s) {CLOCKS} (hasEventMode)" in err, err
    assert not out.exists()
    with pytest.raises(FmuError, match="FMI 3 Co-Simulation with clocks is not supported"):
        simulate(System([InstanceSpec("c", clocks3, {})], [], 0.0, 1.0, 0.05))
