"""Cross-validation against libcosim (libcosimpy 0.0.6, FMI 2, fixed-step Jacobi).

Same FMUs, same step, this master in Jacobi mode: every recorded output agrees at every
communication point to a relative difference <= 1e-12 (relative to max(|a|, |b|), floored at
1e-9 of the signal's peak so zero crossings do not divide by ~0).

Timing, as observed: libcosim's time-series observer, after ``step(N)``, holds the samples of
steps 0..N-1, i.e. t_0 (after initialization) up to t_{N-1}, not t_N; the value at t_N is in
its last-value observer. Both masters set connected inputs during initialization, so t_0 agrees
(including the gain's feedthrough output), and both are plain Jacobi afterwards: the values at
every t_k are the same. They are not all bit-identical: some differ in the last 1-2 bits after
a few steps (e.g. -0.11479055640572156 vs ...153). Every FMU here ignores t, so the difference
must come from the step size h passed to doStep; we pass exactly step_ns / 1e9, and libcosim
presumably passes a difference of two double time points (not checked in its source).

"""
import numpy as np
import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.scenario import loader as scenario, ssp
from cyclo_cosim.master import simulate

libcosim = pytest.importorskip("libcosimpy")
from libcosimpy.CosimEnums import CosimVariableType  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

log_output_level(CosimLogLevel.ERROR)

SYSTEMS = {
    # a feedback loop (lag without feedthrough, gain with) plus a consumer: 3 FMUs
    "feedback": """
        connections = ["lag.y -> gain.u", "gain.y -> lag.u", "lag.y -> integ.u"]
        [run]
        stop = 0.5
        step = 0.01
        algorithm = "jacobi"
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        parameters = { tau = 0.1, y0 = 1.0 }
        [instances.gain]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        parameters = { k = -4.0 }
        [instances.integ]
        fmu = "{fmus}/fmi2/demo_integrator.fmu"
        """,
    # an open chain of 4 FMUs, with feedthrough in the middle
    "chain": """
        connections = ["osc.x -> gain.u", "gain.y -> lag.u", "lag.y -> integ.u"]
        [run]
        stop = 0.5
        step = 0.005
        algorithm = "jacobi"
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        parameters = { w = 9.0 }
        [instances.gain]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        parameters = { k = 2.5 }
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        [instances.integ]
        fmu = "{fmus}/fmi2/demo_integrator.fmu"
        """,
}


def libcosim_run(sc, execution=None):
    """Run ``sc`` in libcosim; returns {signal: values at t_0..t_N}."""
    r, system = sc.resolved, sc.system
    n = r.nsteps
    if execution is None:
        ex = CosimExecution.from_step_size(r.step_tick)
        idx = {}
        for spec in system.instances:
            idx[spec.name] = ex.add_local_slave(CosimLocalSlave(
                fmu_path=str(spec.fmu), instance_name=spec.name))
        for spec in system.instances:
            for var, value in spec.values.items():
                ex.real_initial_value(idx[spec.name], r.models[spec.name].variables[var].vr,
                                      float(value))
        for c in system.connections:
            ex.connect_real_variables(idx[c.src], r.models[c.src].variables[c.src_var].vr,
                                      idx[c.dst], r.models[c.dst].variables[c.dst_var].vr)
    else:
        ex = execution
        idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    series, last = CosimObserver.create_time_series(), CosimObserver.create_last_value()
    ex.add_observer(series)
    ex.add_observer(last)
    for key in r.record:
        inst, var = key.split(".", 1)
        v = r.models[inst].variables[var]
        series.start_time_series(idx[inst], v.vr, CosimVariableType.REAL if v.type == "Real"
                                 else CosimVariableType.INTEGER)
    assert ex.step(n)
    out = {}
    for key in r.record:
        inst, var = key.split(".", 1)
        v = r.models[inst].variables[var]
        get = (series.time_series_real_samples if v.type == "Real"
               else series.time_series_integer_samples)
        times, steps, values = get(idx[inst], v.vr, 0, n + 1)
        assert list(steps) == list(range(n))  # t_0 .. t_{N-1}: see module docstring
        assert list(times) == [k * r.step_tick for k in range(n)]
        final = (last.last_real_values if v.type == "Real" else last.last_integer_values)(
            idx[inst], [v.vr])
        out[key] = np.array(list(values) + list(final), dtype=float)
    return out


def compare(ours, theirs):
    assert set(theirs) == set(ours.columns)
    for key, ref in theirs.items():
        mine = ours.column(key)
        assert mine.shape == ref.shape, key
        scale = np.maximum(np.maximum(np.abs(mine), np.abs(ref)), 1e-9 * np.max(np.abs(ref)))
        rel = np.abs(mine - ref) / np.where(scale > 0, scale, 1.0)
        assert np.max(rel) <= 1e-12, (key, float(np.max(rel)))
    return max(float(np.max(np.abs(ours.column(k) - v))) for k, v in theirs.items())


@pytest.mark.parametrize("name", list(SYSTEMS))
def test_jacobi_matches_libcosim_at_every_point(demo, tmp_path, name):
    sc = scenario.load(write_scenario(tmp_path, SYSTEMS[name]))
    ours = simulate(sc.system, models=sc.resolved.models)
    assert ours.status == "ok"
    assert compare(ours, libcosim_run(sc)) < 1e-14
    assert len(sc.system.instances) >= 3
    # not trivially constant: the signals move
    assert all(np.ptp(ours.column(k)) > 1e-3 for k in ours.columns)


def test_exported_ssp_runs_the_same_in_libcosim(demo, tmp_path):
    sc = scenario.load(write_scenario(tmp_path, SYSTEMS["feedback"]))
    archive = ssp.export(sc, tmp_path / "feedback.ssp")
    ours = simulate(sc.system, models=sc.resolved.models)
    # libcosim reads the archive itself: components, parameters, connections, step
    ex = CosimExecution.from_ssp_file(str(archive))
    compare(ours, libcosim_run(sc, ex))
    # and this master runs the archive back to the same numbers
    back = scenario.load(archive)
    again = simulate(back.system, models=back.resolved.models)
    assert again.data.tobytes() == ours.data.tobytes()
