"""Navigation-state selector FMU: what the controllers and the FSM are fed, truth or estimate.

Why: the realistic mission (scenarios/mission_realistic.toml) must run the same system in two
modes, ``truth`` (controllers read the plant's exact state, as in the paper's mission) and
``estimated`` (they read the EKF of models_src/estimator.py), switchable by one parameter:
``--set nav.use_estimate=0`` is truth, 1 (default) the estimate. Everything else (sensors,
estimator, disturbances, recorded columns) is the same in both modes, so their results compare
directly. Inputs ``est_X`` (connect est.X) and ``truth_X`` (connect bus.X) for the 16
vehicle-bus signals; outputs ``X``. Pure direct feedthrough, no state.
"""
import casadi as ca

from cyclo_cosim.toolchain.model import Model
from models_src.vehicle_bus import SIGNALS


def define():
    m = Model("estimator_select", description="navigation state for the controllers: the "
              "estimate (use_estimate = 1) or the truth (0)")
    use = m.parameter("use_estimate", 1.0, "1", "1: outputs = est_* inputs (estimated mode); "
                      "0: outputs = truth_* inputs (truth mode); other values are refused")
    bad = m.state("use_estimate_not_0_or_1", 0.0, "1",
                  "NaN (doStep fails) unless use_estimate is 0 or 1")
    m.derivative("use_estimate_not_0_or_1", 0)
    m.update("use_estimate_not_0_or_1",
             ca.if_else(ca.logic_or(use == 0, use == 1), 0.0, float("nan")))
    m.hold_while(bad == 0)
    for name, unit in SIGNALS:
        start = 1.0 if name == "qw" else 0.0
        est = m.input(f"est_{name}", start, unit, f"estimated {name} (connect est.{name})")
        truth = m.input(f"truth_{name}", start, unit, f"true {name} (connect bus.{name})")
        m.output(name, ca.if_else(use > 0.5, est, truth), unit, f"navigation {name}")
    return m
