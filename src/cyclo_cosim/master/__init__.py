"""Generic fixed-step FMI 2.0/3.0 co-simulation master (knows nothing about cyclocopters).

Modules, in the order data flows through them:

* ``fmu_instance`` -- an FMU file's variables (``FmuModel``) and a live slave (``FmuInstance``)
* ``graph``        -- connection checks, Gauss-Seidel order, one-step delays, algebraic loops
* ``program``      -- the per-step call sequence, executed by a small C kernel (or Python)
* ``observer``     -- which signals are recorded, and the buffer they go into
* ``algorithm``    -- ``simulate(System) -> SimResult``: initialize, step, terminate

Entry points for other code: ``simulate`` (a ``System`` in memory) and
``cyclo_cosim.master.run_scenario`` (a scenario file, with ``--set``/``--swap`` style overrides).
"""
from .algorithm import ExternalInputs, InstanceSpec, SimResult, System, simulate
from .graph import Connection, parse_connection


def run_scenario(path, sets=(), swaps=(), output=None, progress=False, kernel="auto",
                 maps=(), **run_overrides):
    """Load a scenario file (.toml/.ssp/.ssd), apply overrides, run it, and optionally write
    ``output`` (CSV + ``.json`` sidecar). ``run_overrides``: start, stop, step, algorithm.
    Returns the ``SimResult``. Bad input raises a ``cyclo_cosim.errors.CosimError`` (``ScenarioError``,
    ``MasterError``)."""
    from .. import results, scenario

    sc = scenario.load(path, sets=sets, swaps=swaps, maps=maps, **run_overrides)
    result = simulate(sc.system, progress=progress, kernel=kernel)
    if output is not None:
        results.write(output, result, sc)
    return result


__all__ = ["Connection", "ExternalInputs", "InstanceSpec", "SimResult", "System", "simulate",
           "parse_connection", "run_scenario"]
