"""Same scenario, same bytes, also under the default record: outputs that measure wall-clock
time (the NMPC's solve_time) carry the toolchain's wall-clock tag and are left out of the
default record and of wildcard patterns unless named."""
import numpy as np
import pytest
from fmpy import read_model_description

from cyclo_cosim import paths
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.toolchain.model import WALL_CLOCK_TAG as TOOLCHAIN_TAG
from cyclo_cosim.master import simulate
from cyclo_cosim.master.observer import WALL_CLOCK_TAG

GUST = paths.ROOT / "scenarios" / "aerial_gust.toml"


@pytest.fixture(scope="module")
def nmpc(built_fmus):
    return built_fmus("nmpc_aerial", 2)


def test_the_toolchain_tags_timer_outputs(nmpc):
    assert TOOLCHAIN_TAG == WALL_CLOCK_TAG
    md = read_model_description(str(nmpc))
    tagged = [v.name for v in md.modelVariables if WALL_CLOCK_TAG in (v.description or "")]
    assert tagged == ["solve_time"]


def test_default_record_and_wildcards_leave_wall_clock_out(nmpc, tmp_path):
    """aerial_gust.toml records "ctrl.*": with the NMPC swapped in that used to include
    solve_time, and two runs differed. Now the bytes are identical."""
    args = ["run", str(GUST), "--swap", f"ctrl={nmpc}", "--set", "run.stop=0.5", "-q",
            "--no-build"]
    for name in ("a", "b"):
        assert main(args + ["-o", str(tmp_path / f"{name}.csv")]) == 0
    header = (tmp_path / "a.csv").read_text().splitlines()[0].split(",")
    assert "ctrl.solve_time" not in header and "ctrl.thrust" in header
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_named_wall_clock_output_is_recorded(nmpc):
    sc = scenario.load(GUST, swaps=[f"ctrl={nmpc}"], stop=0.1, build=False)
    assert "ctrl.solve_time" not in sc.resolved.record
    sc.system.record = ["ctrl.solve_time", "ctrl.thrust"]
    r = simulate(sc.system)
    assert r.columns == ["ctrl.solve_time", "ctrl.thrust"]
    assert np.all(r.column("ctrl.solve_time") >= 0)
