"""libcosim's OspSystemStructure.xml as a scenario: read here, run here and in libcosim.

The configuration is written by hand after libcosim's schema; libcosimpy runs the very same
file (``CosimExecution.from_osp_config_file``) and every recorded signal agrees at every
communication point with this master's (Jacobi) run.
"""
import shutil
import textwrap

import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate

CONFIG = """<?xml version="1.0" encoding="utf-8"?>
<OspSystemStructure xmlns="http://opensimulationplatform.com/MSMI/OSPSystemStructure"
                    version="0.1">
  <StartTime>0.0</StartTime>
  <EndTime>0.5</EndTime>
  <BaseStepSize>0.01</BaseStepSize>
  <Algorithm>fixedStep</Algorithm>
  <Simulators>
    <Simulator name="lag" source="fmus/demo_lag.fmu" {lag_step}>
      <InitialValues>
        <InitialValue variable="tau"><Real value="0.1"/></InitialValue>
        <InitialValue variable="y0"><Real value="1.0"/></InitialValue>
      </InitialValues>
    </Simulator>
    <Simulator name="gain" source="fmus/demo_gain.fmu">
      <InitialValues>
        <InitialValue variable="k"><Real value="-4.0"/></InitialValue>{extra_iv}
      </InitialValues>
    </Simulator>
    <Simulator name="integ" source="fmus/demo_integrator.fmu"/>
  </Simulators>{functions}
  <Connections>
    <VariableConnection>
      <Variable simulator="lag" name="y"/>
      <Variable simulator="gain" name="u"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="lag" name="u"/>
      <Variable simulator="gain" name="y"/>
    </VariableConnection>
    <VariableConnection>
      <Variable simulator="lag" name="y"/>
      <Variable simulator="integ" name="u"/>
    </VariableConnection>{extra_conn}
  </Connections>
</OspSystemStructure>
"""


def config(tmp_path, demo, lag_step="", extra_iv="", functions="", extra_conn=""):
    (tmp_path / "fmus").mkdir(exist_ok=True)
    for name in ("demo_lag", "demo_gain", "demo_integrator"):
        shutil.copy(demo(name), tmp_path / "fmus" / f"{name}.fmu")
    p = tmp_path / "OspSystemStructure.xml"
    p.write_text(CONFIG.format(lag_step=lag_step, extra_iv=extra_iv, functions=functions,
                               extra_conn=extra_conn))
    return p


def test_osp_configuration_runs_like_libcosim(demo, tmp_path):
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from test_libcosim_crossval import compare, libcosim_run

    p = config(tmp_path, demo)
    sc = scenario.load(p)
    assert sc.system.algorithm == "jacobi"
    assert (sc.system.start, sc.system.stop, sc.system.step) == (0.0, 0.5, 0.01)
    assert [str(c) for c in sc.system.connections] == ["lag.y -> gain.u", "gain.y -> lag.u",
                                                       "lag.y -> integ.u"]
    assert sc.data["instances"]["gain"]["parameters"] == {"k": -4.0}
    ours = simulate(sc.system, models=sc.resolved.models)
    assert ours.status == "ok"
    assert all(np.ptp(ours.column(k)) > 1e-3 for k in ours.columns)
    compare(ours, libcosim_run(sc, CosimExecution.from_osp_config_file(str(p))))


def test_run_reads_the_osp_file(demo, tmp_path):
    p = config(tmp_path, demo)
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 0
    assert out.read_text().splitlines()[0].startswith("time,lag.y,gain.y,integ.y")


@pytest.mark.parametrize("kw,msg", [
    ({"lag_step": 'stepSize="0.02"'}, r"<Simulator name='lag'>: stepSize=0.02: a step of its "
                                     "own"),
    ({"extra_iv": '<InitialValue variable="k"><String value="x"/></InitialValue>'},
     r"<InitialValue variable='k'>: String value for a Real variable"),
    ({"extra_iv": '<InitialValue variable="nope"><Real value="1"/></InitialValue>'},
     r"has no such variable"),
    ({"functions": '\n  <Functions><LinearTransformation name="f" factor="2"/></Functions>'},
     r"<Functions>: not supported"),
    ({"extra_conn": '<SignalConnection><Variable simulator="lag" name="y"/>'
                    '<Signal function="f" name="in"/></SignalConnection>'},
     r"<SignalConnection>: not supported"),
    ({"extra_conn": '<VariableConnection><Variable simulator="lag" name="y"/>'
                    '<Variable simulator="gain" name="y"/></VariableConnection>'},
     r"connects lag.y \(output\) and gain.y \(output\): one output and one input"),
])
def test_unsupported_or_wrong_elements_are_errors(demo, tmp_path, kw, msg):
    with pytest.raises(CliError, match=r"OspSystemStructure.xml:\d+: .*" + msg):
        scenario.load(config(tmp_path, demo, **kw))


def test_schema_error_names_the_line(demo, tmp_path):
    p = config(tmp_path, demo)
    p.write_text(p.read_text().replace("<BaseStepSize>0.01", "<BaseStepSize>fast"))
    with pytest.raises(CliError, match=r"does not follow libcosim's OspSystemStructure schema"
                       r":\n  .*OspSystemStructure.xml:6: .*BaseStepSize"):
        scenario.load(p)


def test_other_xml_is_not_guessed(tmp_path):
    p = tmp_path / "model.xml"
    p.write_text(textwrap.dedent("""<?xml version="1.0"?><fmiModelDescription/>"""))
    with pytest.raises(CliError, match="not libcosim's OspSystemStructure"):
        scenario.load(p)
