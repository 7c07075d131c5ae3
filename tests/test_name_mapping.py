"""Name mapping (--map inst.their_name=our_name, or a ``map`` table under an instance) for FMUs
from other tools: checked like a swap, closest names suggested, units must agree.

The mission test swaps in the aerial PID rebuilt under another tool's names
(tests/other_tool/pid_renamed.py: meas_px, sp_x, F_cmd, ...): with the mapping it flies the
mission and passes every criterion; without it the swap is refused naming each variable."""
import shutil

import pandas as pd
import pytest

from _master_fixtures import chain, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.vehicle import criteria
from cyclo_cosim.vehicle.columns import mission_columns
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate
from cyclo_cosim.scenario import run_scenario

OTHER = paths.ROOT / "tests" / "other_tool"


def run(path, **kw):
    sc = scenario.load(path, **kw)
    return sc, simulate(sc.system, models=sc.resolved.models)


MAPPED = """
    connections = ["osc.x -> g.inp", "g.out -> lag.u"]
    [run]
    stop = 0.2
    step = 0.01
    [instances.osc]
    fmu = "{fmus}/fmi2/demo_oscillator.fmu"
    [instances.g]
    fmu = "{fmus}/fmi3/demo_gain.fmu"
    parameters = { gain = 2.0 }
    map = { u = "inp", y = "out", k = "gain" }
    [instances.lag]
    fmu = "{fmus}/fmi2/demo_lag.fmu"
"""


def test_map_table_renames_an_instances_variables(demo, tmp_path):
    _, r = run(write_scenario(tmp_path, MAPPED))
    assert r.status == "ok"
    assert "g.out" in r.columns and "g.y" not in r.columns
    assert (r.column("g.out") == 2.0 * r.column("osc.x")).all()
    # the same through --map on the command line form
    text = MAPPED.replace('    map = { u = "inp", y = "out", k = "gain" }\n', "")
    _, r2 = run(write_scenario(tmp_path, text, "b.toml"),
                maps=["g.u=inp", "g.y=out", "g.k=gain"])
    assert r2.data.tobytes() == r.data.tobytes()


@pytest.mark.parametrize("mapping, message", [
    ('{ uu = "inp", y = "out", k = "gain" }', "has no variable 'uu' (closest: u)"),
    ('{ u = "inp", y = "inp", k = "gain" }', "'y' and 'u' are both mapped to 'inp'"),
    ('{ y = "out", k = "u" }', "already has a variable 'u'"),
])
def test_bad_mappings_are_errors_naming_the_names(demo, tmp_path, mapping, message):
    text = MAPPED.replace('{ u = "inp", y = "out", k = "gain" }', mapping)
    with pytest.raises(CliError, match="instances.g.map") as err:
        run(write_scenario(tmp_path, text))
    assert message in str(err.value)


def test_swap_error_suggests_closest_names_and_map_fixes_it(demo, tmp_path):
    p = chain(tmp_path)  # osc -> gain -> lag -> integ, gain has k = 2
    swap = f"lag={paths.fmu_path('demo_integrator')}"  # inputs u, outputs y, steps; no tau
    sc, base = run(p)
    with pytest.raises(CliError) as err:
        run(p, swaps=[f"gain={paths.fmu_path('demo_oscillator')}"])
    text = str(err.value)
    assert "u: missing (input Real)" in text and "--map gain.their_name=our_name" in text
    # --map with --swap renames the new FMU's names (here an extra output)
    sc2, r = run(p, swaps=[swap], maps=["lag.steps=count"])
    assert r.status == "ok" and "lag.count" in r.columns


def test_mapping_with_incompatible_units_is_an_error(demo, tmp_path):
    # the oscillator's v [1/s] mapped as x feeds gain.u [1]: refused, not silently passed
    p = chain(tmp_path)
    for kw in ({}, {"swaps": [f"osc={paths.fmu_path('demo_oscillator', 3)}"]}):
        with pytest.raises(CliError, match=r"\(osc.x -> gain.u\): incompatible units"):
            run(p, maps=["osc.x=pos", "osc.v=x"], **kw)


@pytest.fixture(scope="module")
def renamed_pid(tmp_path_factory):
    from cyclo_cosim.toolchain.build import build

    root = tmp_path_factory.mktemp("other")
    shutil.copytree(OTHER, root / "other_tool")
    (res,) = build(["pid_renamed"], (2,), models_dir=root / "other_tool",
                   fmu_dir=root / "fmus")
    from other_tool.pid_renamed import RENAME  # noqa: E402  (tests/ is on sys.path)
    return res.path, RENAME


def test_controller_with_other_names_swapped_into_the_mission_passes(renamed_pid, tmp_path):
    fmu, rename = renamed_pid
    mission = paths.SCENARIO_DIR / "mission.toml"
    with pytest.raises(CliError, match="does not fit instance 'ctrl_aerial'") as err:
        scenario.load(mission, swaps=[f"ctrl_aerial={fmu}"])
    assert "thrust: missing (output Real)" in str(err.value)
    maps = [f"ctrl_aerial.{theirs}={ours}" for ours, theirs in rename.items()]
    out = tmp_path / "m.csv"
    result = run_scenario(mission, swaps=[f"ctrl_aerial={fmu}"], maps=maps, output=out)
    assert result.status == "ok", result.failure
    assert result.fmus["ctrl_aerial"]["path"] == str(fmu)
    table = criteria.check(pd.read_csv(out), mission_columns())
    failed = table[~table["passed"]]
    assert failed.empty, failed.to_string()
    # its attitude inputs are in degrees: the mapped connections convert rad -> deg
    sc = scenario.load(mission, swaps=[f"ctrl_aerial={fmu}"], maps=maps)
    converted = {str(c.connection) for c in sc.resolved.conversions}
    assert "bus.yaw -> ctrl_aerial.yaw" in converted and "fsm.yaw_ref -> ctrl_aerial.yaw_ref" \
        in converted
