"""Model Exchange: the master's ME integration vs fmpy.simulate_fmu(fmi_type="ModelExchange").

    .venv/bin/python benchmarks/model_exchange.py

The hand-written test FMUs of tests/cfmus (bouncing ball: state event; stair: time events and
termination; Van der Pol: no events; ramp: step event) and the toolchain's demo_oscillator
exported as ME, FMI 2 and 3. Rows: max |ours - fmpy| per signal over the rows both have, for

  * cvode: the master with CVODE at rtol 1e-6 vs fmpy's CVODE at rtol 1e-6 (same solver);
  * rk4:   the master with fixed-step RK4 (1 ms) vs fmpy's CVODE at rtol 1e-10;

and the master's stepping-loop wall time per communication step (Python executor).
"""
import sys
import tempfile
from pathlib import Path

import fmpy
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from cfmus.build import build  # noqa: E402
from cyclo_cosim import paths  # noqa: E402
from cyclo_cosim.toolchain.build import build as build_models  # noqa: E402
from cyclo_cosim.master import InstanceSpec, System, simulate  # noqa: E402
from cyclo_cosim.master.model_exchange import MeSettings  # noqa: E402

CASES = [("bouncing_ball", 3.0, 0.01), ("stair", 12.0, 0.1), ("van_der_pol", 10.0, 0.01),
         ("ramp", 1.0, 0.1), ("demo_oscillator", 2.0, 0.01)]


def main():
    out = Path(tempfile.mkdtemp(prefix="cosim-me-bench-"))
    build_models(["demo_oscillator"], (2, 3))
    print(f"| {'FMU':<16} | FMI | solver | {'max abs error vs fmpy ME, per signal':<44} | "
          f"us/step |")
    print(f"|{'-' * 18}|-----|--------|{'-' * 46}|---------|")
    for name, stop, step in CASES:
        for fmi in (2, 3):
            fmu = (paths.fmu_path(name, fmi) if name.startswith("demo_")
                   else build(name, fmi, out))
            for solver, settings, rtol in (("cvode", MeSettings("cvode", rtol=1e-6), 1e-6),
                                           ("rk4", MeSettings("rk4", max_step=1e-3), 1e-10)):
                ref = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop,
                                        output_interval=step, record_events=False,
                                        relative_tolerance=rtol)
                r = simulate(System([InstanceSpec("m", fmu, {}, "me", settings)], [], 0.0,
                                    stop, step))
                us = r.step_time / max(r.steps, 1) * 1e6  # stepping loop only
                n = min(len(ref), len(r.times))
                devs = ", ".join(
                    f"{c.split('.')[1]} {np.max(np.abs(r.column(c)[:n] - ref[c.split('.')[1]][:n])):.1e}"
                    for c in r.columns)
                print(f"| {name:<16} | {fmi:>3} | {solver:<6} | {devs:<44} | {us:7.1f} |")


if __name__ == "__main__":
    main()
