"""Generic fixed-step FMI 1.0/2.0/3.0 co-simulation master (knows nothing about cyclocopters).

Modules, in the order data flows through them:

* ``fmu_instance`` -- an FMU file's variables (``FmuModel``) and a live slave (``FmuInstance``);
  ``fmi1`` the FMI 1.0 slave and model, ``model_exchange`` ME FMUs under the master's solver
* ``fmu_check``    -- what is checked of an FMU file before anything runs (zip, binary, XML)
* ``clocks``       -- FMI 3 Co-Simulation with Event Mode and clocks
* ``graph``        -- connection checks, Gauss-Seidel order, one-step delays, algebraic loops
* ``program``      -- the per-step call sequence, executed by a small C kernel (or Python)
* ``observer``     -- which signals are recorded, and the buffer they go into
* ``algorithm``    -- ``simulate(System) -> SimResult``: initialize, step, terminate

Entry point for other code: ``simulate`` (a ``System`` in memory). Scenario files are read one
layer up: ``cyclo_cosim.scenario.run_scenario`` (a file, with ``--set``/``--swap`` overrides).

May import: the foundation (``errors``, ``paths``, ``atomic``, ``log``). Never a scenario
reader, the results files, the sweep or the vehicle.
"""
from .algorithm import ExternalInputs, InstanceSpec, SimResult, System, simulate
from .graph import Connection, parse_connection


def __getattr__(name):
    # run_scenario reads a file, so it moved up to the scenario layer; say where, not just "no".
    if name == "run_scenario":
        raise AttributeError("cyclo_cosim.master.run_scenario moved: use "
                             "'from cyclo_cosim.scenario import run_scenario'")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Connection", "ExternalInputs", "InstanceSpec", "SimResult", "System", "simulate",
           "parse_connection"]
