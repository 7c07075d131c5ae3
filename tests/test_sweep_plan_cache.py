"""The runner checks and plans a scenario once per structure (``master.plan_cache``) and
reuses it for runs that change values only.

* a run served a reused plan writes the same CSV bytes and sidecar as a run planned afresh
  (aerial hover, and Strings: the per-run String table is not shared between runs);
* what changes the plan is not served a stale one: run.step (an instance's step in seconds
  becomes another step multiple), run.stop, and a structural parameter, which is refused in
  every run, also after runs of the same structure were cached;
* the key holds every field of ``System`` and ``InstanceSpec`` but the values.
These run the runner's own code (``sweep_runner.run_one``) in this process: the Dask and
process plumbing around it is covered by test_sweep_runner.py.
"""
import dataclasses

import pytest

from cfmus.build import build
from _master_fixtures import SLOW as SLOW_RATE, demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim import paths
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.master import simulate
from cyclo_cosim.master.algorithm import InstanceSpec, System
from cyclo_cosim.master.plan_cache import PlanCache, structure_key
from cyclo_cosim.sweep.runner import ModelCache, apply_point

GUST = paths.ROOT / "scenarios" / "aerial_gust.toml"
VOLATILE = ("wall_time_s", "versions")


@pytest.fixture
def cache():
    c = ModelCache()
    yield c
    c.dispose()


def _base(path, **kw):
    sc = scenario.load(path, build=False, **kw)
    return {"system": sc.system, "data": sc.data}


def _cached(cache, base, point):
    """One run as the runner makes it: the base System with the point, models kept loaded,
    the plan from the runner's cache."""
    system = apply_point(base, point)
    return simulate(system, models=cache.for_system(system), plans=cache.plans)


def _fresh(path, point, **kw):
    """The same point as ``cyclo-cosim run --set`` makes it: loaded, checked, planned anew."""
    sets = [f"{k}={v!r}" for k, v in point.items() if not k.startswith("run.")]
    run = {k[4:]: v for k, v in point.items() if k.startswith("run.")}
    sc = scenario.load(path, sets=sets, build=False, **{**kw, **run})
    return simulate(sc.system)


def _same(a, b):
    assert a.status == b.status == "ok", (a.failure, b.failure)
    assert results.csv_text(a).encode() == results.csv_text(b).encode()
    sa, sb = results.sidecar(a), results.sidecar(b)
    for meta in (sa, sb):
        for k in VOLATILE:
            meta.pop(k)
        meta["fmus"] = {n: {**i, "path": None} for n, i in meta["fmus"].items()}
    assert sa == sb


def test_reused_plan_gives_the_bytes_of_a_fresh_plan(cache):
    base = _base(GUST, stop=3.0)
    pts = [{"aerial.mass": 0.06, "gust.amplitude": 4.0},
           {"aerial.mass": 0.08, "gust.amplitude": 1.0, "gust.azimuth": 2.0},
           {"aerial.mass": 0.07, "aerial.k_T": 9e-7}]
    got = [_cached(cache, base, p) for p in pts]
    assert (cache.plans.misses, cache.plans.hits) == (1, 2)
    assert got[1].plan is got[0].plan  # served, not planned again
    for p, r in zip(pts, got):
        _same(r, _fresh(GUST, p, stop=3.0))
    assert got[0].data.tobytes() != got[1].data.tobytes()  # the values did reach the runs


@pytest.fixture(scope="module")
def cfmus(tmp_path_factory):
    d = tmp_path_factory.mktemp("cfmus")
    return {n: build(n, fmi, d) for n, fmi in (("alltypes3", 3), ("strings2", 2))}


def test_reused_plan_keeps_string_values_per_run(cache, cfmus, tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(f"""
connections = ["a.label_out -> b.label", "a.level_out -> b.level", "a.x_out -> b.x_in"]
[run]
stop = 0.3
step = 0.1
[instances.a]
fmu = "{cfmus['strings2']}"
parameters = {{ label = "one", level = "mid" }}
[instances.b]
fmu = "{cfmus['strings2']}"
""")
    base = _base(p)
    for label in ("first", "second", "first again"):
        r = _cached(cache, base, {"a.label": label})
        assert r.frame()["b.label_out"].tolist() == [f"{label}#{i}#{i}" for i in range(4)]
        _same(r, _fresh(p, {"a.label": label}))
    assert cache.plans.hits == 2


SLOW = SLOW_RATE.replace("RATE", "step = 0.04")


def test_run_step_and_stop_are_planned_again(cache, demo, tmp_path):
    """run.step changes the integrator's step multiple (0.04 s = 4 or 2 base steps) and
    run.stop the number of steps: each is its own structure, never a stale plan."""
    p = write_scenario(tmp_path, SLOW)
    base = _base(p)
    runs = [({"run.step": 0.01}, 4, 25), ({"run.step": 0.02}, 2, 25),
            ({"run.step": 0.01, "run.stop": 0.52}, 4, 13), ({"run.step": 0.02}, 2, 25)]
    for point, multiple, steps in runs:
        r = _cached(cache, base, point)
        assert r.schedule == {"integ": multiple}, point
        assert r.column("integ.steps")[-1] == steps, point
        _same(r, _fresh(p, point))
    assert (cache.plans.misses, cache.plans.hits) == (3, 1)


def test_structural_parameter_is_refused_in_every_run(cache, cfmus, tmp_path):
    from cyclo_cosim.errors import MasterError

    p = tmp_path / "a.toml"
    p.write_text(f"""
connections = []
[run]
stop = 0.3
step = 0.1
[instances.a]
fmu = "{cfmus['alltypes3']}"
""")
    base = _base(p)
    assert _cached(cache, base, {"a.f64_in": 1.5}).status == "ok"
    for _ in range(2):  # a cached structure does not let the value through
        with pytest.raises(MasterError, match="'n' is a structural parameter"):
            _cached(cache, base, {"a.n": 5})
    assert _cached(cache, base, {"a.f64_in": 2.5}).status == "ok"


def test_key_holds_every_structure_field_but_values(demo, tmp_path):
    system = _base(write_scenario(tmp_path, SLOW))["system"]
    key = structure_key(system)
    changed = {"values": {"x0": 2.0}}
    assert structure_key(dataclasses.replace(
        system, instances=[dataclasses.replace(s, **changed) for s in system.instances])) == key
    for f in dataclasses.fields(InstanceSpec):
        if f.name == "values":
            continue
        other = {"name": "other", "fmu": tmp_path / "x.fmu", "interface": "me",
                 "me": object(), "step_multiple": 3, "map": {"a": "b"}, "strict": False}[f.name]
        spec = dataclasses.replace(system.instances[0], **{f.name: other})
        assert structure_key(dataclasses.replace(
            system, instances=[spec] + system.instances[1:])) != key, f.name
    others = {"instances": system.instances[:1], "connections": [], "start": 0.5, "stop": 2.0,
              "step": 0.02, "algorithm": "jacobi", "record": None, "decimation": 2,
              "external": object(), "where": "elsewhere", "allow_nonfinite": True,
              "loops": {"max_iterations": 3}, "real_time": 1.0}
    assert set(others) == {f.name for f in dataclasses.fields(System)}  # a new field: add it
    for name, v in others.items():
        assert structure_key(dataclasses.replace(system, **{name: v})) != key, name
    models = {"osc": object()}
    assert structure_key(system, models) != key  # another model object: another structure
    assert PlanCache().limit >= 2
