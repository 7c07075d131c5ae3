"""The cyclocopter application on top of the engine: everything that knows this vehicle.

* ``columns``  -- which CSV columns hold time, mode, position, reference, attitude, actuators
* ``criteria`` -- the mission's pass criteria (docs/mission.md); ``run_criteria`` over sweeps
* ``report``, ``plots`` -- per-phase tables and figures of a mission result
* ``study``, ``mission_compare``, ``tradeoff``, ``limits`` -- the PID-vs-NMPC study
* ``robustness``, ``robust_mission``, ``estimation`` -- success rates and estimator checks
* ``nmpc_exact`` -- the NMPC's OCP solved exactly by IPOPT, the reference for its solver

May import: the engine (``toolchain``, ``master``, ``results``, ``scenario``, ``sweep``) and the
foundation. The engine never imports this package (tests/test_engine_layers.py).
"""
