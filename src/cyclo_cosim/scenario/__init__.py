"""Scenario files in, a ``System`` for the master out; and running them.

* ``loader``    -- ``load(path, sets, swaps, ...) -> Scenario``: the TOML reader, overrides
  (``--set``/``--swap``/``--map``), FMU paths (built when missing or stale)
* ``extends``   -- ``extends = "base.toml"``: a scenario as the changes to another one
* ``formats``   -- which reader a file needs (TOML, ``.ssp``/``.ssd``, ``OspSystemStructure.xml``,
  a bare ``.fmu``)
* ``ssp/``, ``osp/`` -- the SSP 1.0/2.0 and libcosim OSP readers (and the SSP writer)
* ``table_fmu`` -- CSV input tables as a generated FMU
* ``overrides`` -- ``--params FILE.toml``: a parameter file as ``--set`` items
* ``run``       -- ``run_scenario``: load, simulate, write results
* ``golden``    -- golden references: a scenario with its expected result, checked in tolerance

May import: the foundation (``errors``, ``paths``, ``atomic``, ``log``), ``toolchain``,
``master``, ``results``. Never the sweep, the vehicle analysis or the CLI.
"""
from .loader import Scenario, load, read_file, read_input_table, scenario_hash
from .run import run_scenario

__all__ = ["Scenario", "load", "read_file", "read_input_table", "run_scenario", "scenario_hash"]
