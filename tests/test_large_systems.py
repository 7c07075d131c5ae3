"""Large systems: a chain of one oscillator feeding N instances of demo_gain.

The graph algorithms run without recursion (a 1000-instance chain plans), instances of one
FMU file share one model (one extraction, one loaded library), except for an FMU that
declares canBeInstantiatedOnlyOncePerProcess, and a few hundred instances run with the
closed-form values y_k = gain^k * x and tear down cleanly. Timings: benchmarks/large_systems.py.
"""
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)

from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.algorithm import Resolved
from cyclo_cosim.master.fmu_instance import FmuModel


def chain(gain_fmu, osc_fmu, n, k=1.0, stop=0.01, record=None):
    inst = [InstanceSpec("osc", osc_fmu)] + [InstanceSpec(f"g{i}", gain_fmu, {"k": k})
                                             for i in range(1, n + 1)]
    conns = ["osc.x -> g1.u"] + [f"g{i}.y -> g{i + 1}.u" for i in range(1, n)]
    return System(inst, [parse_connection(c) for c in conns], 0.0, stop, 1e-3,
                  "gauss-seidel", record=record or [f"g{n}.y"])


def test_thousand_instance_chain_plans_with_one_model_per_fmu(demo):  # noqa: F811
    r = Resolved(chain(demo("demo_gain"), demo("demo_oscillator"), 1000))
    assert r.plan.order == ["osc"] + [f"g{i}" for i in range(1, 1001)]
    assert r.plan.delayed == [] and r.plan.loops == []
    # initialization propagates along the whole chain, in order
    assert r.plan.init_order[:3] == ["osc.x", "g1.u", "g1.y"]
    assert r.plan.init_order[-1] == "g1000.y"
    models = {id(m) for m in r.models.values()}
    assert len(models) == 2  # the oscillator's and the gains' (one for 1000 instances)


def test_few_hundred_instance_chain_runs_gain_to_the_power_k(demo):  # noqa: F811
    n, k = 300, 1.01
    s = chain(demo("demo_gain"), demo("demo_oscillator"), n, k, stop=0.02,
              record=["osc.x", "g1.y", "g150.y", f"g{n}.y"])
    r = simulate(s, kernel="c")
    assert r.status == "ok", r.failure
    x = r.column("osc.x")
    assert np.ptp(x) > 0  # a moving signal, not a constant that any chain would keep
    for j in (1, 150, n):
        # each gain rounds once: relative error at most j ulps
        np.testing.assert_allclose(r.column(f"g{j}.y"), k ** j * x, rtol=4 * j * 2.3e-16)
    assert len({i["path"] for n_, i in r.fmus.items() if n_ != "osc"}) == 1


def test_one_shared_model_through_models_runs_twice_and_tears_down_cleanly(demo):  # noqa: F811
    # a subprocess: a crash at teardown (a library closed twice) must not take pytest down
    script = f"""
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.fmu_instance import FmuModel
import sys
sys.path.insert(0, {str(__file__.rsplit('/', 1)[0])!r})
from test_large_systems import chain
for fmi, (g, o) in {{2: ({str(demo('demo_gain'))!r}, {str(demo('demo_oscillator'))!r}),
                    3: ({str(demo('demo_gain', 3))!r}, {str(demo('demo_oscillator', 3))!r})}}.items():
    m = FmuModel(g)
    for _ in range(2):
        r = simulate(chain(g, o, 40, 1.5), kernel="c",
                     models={{f"g{{i}}": m for i in range(1, 41)}})
        assert r.status == "ok", r.failure
        assert m._unzipdir is None  # the one extraction is removed after the run
print("CLEAN-EXIT")
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "CLEAN-EXIT" in proc.stdout, proc.stderr[-3000:]


def once_only_copy(src, dst):
    """``src`` FMU with canBeInstantiatedOnlyOncePerProcess="true" in its CoSimulation."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert "<CoSimulation" in text
                text = text.replace("<CoSimulation",
                                    '<CoSimulation canBeInstantiatedOnlyOncePerProcess="true"', 1)
                data = text.encode()
            zout.writestr(item, data)
    return dst


@pytest.mark.parametrize("fmi", [2, 3])
def test_once_per_process_fmu_gets_a_model_per_instance(demo, tmp_path, fmi):  # noqa: F811
    gain = once_only_copy(demo("demo_gain", fmi), tmp_path / "gain_once.fmu")
    s = chain(gain, demo("demo_oscillator", fmi), 3, 2.0, record=["osc.x", "g3.y"])
    r = Resolved(s)
    assert len({id(r.models[f"g{i}"]) for i in (1, 2, 3)}) == 3
    try:  # each its own extraction, hence its own copy of the shared library
        assert len({r.models[f"g{i}"].unzipdir for i in (1, 2, 3)}) == 3
    finally:
        for i in (1, 2, 3):
            r.models[f"g{i}"].cleanup()
    # also when the caller passes one model object for all of them
    m = FmuModel(gain)
    r = Resolved(s, models={f"g{i}": m for i in (1, 2, 3)})
    assert len({id(r.models[f"g{i}"]) for i in (1, 2, 3)}) == 3
    res = simulate(s, kernel="c", models={f"g{i}": m for i in (1, 2, 3)})
    assert res.status == "ok", res.failure
    np.testing.assert_array_equal(res.column("g3.y"), 8.0 * res.column("osc.x"))
