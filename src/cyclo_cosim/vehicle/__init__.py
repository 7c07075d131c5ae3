"""Result analysis: metrics (functions on arrays/DataFrames), per-phase report tables, plots,
and the mission's pass criteria. ``metrics`` is the reusable core; ``columns.Columns`` says which
CSV columns hold time, mode, position, reference, attitude and actuator commands."""
