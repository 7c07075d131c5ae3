"""How a flight lives with its limits: tilt (paper eq. 10), thrust (eq. 9 and the rotors).

Why separate from the violation counts: a controller that never crosses pi/6 may still spend
half the flight pinned at its limits, and the comparison of the PID and the NMPC on an
aggressive reference (scenarios/aerial_aggressive.toml) is about exactly that. Per result, over
the samples given (the study passes those with the aerial controller engaged):

- peak tilt max(|roll|, |pitch|) as a fraction of pi/6, and the time above pi/6;
- time with at least one rotor command at omega_max, and with all four there (then no
  differential thrust is left for roll/pitch torque);
- time with thrust/mass at its effective upper bound min(acc_max, 4 k_T omega_max^2 / m)
  (eq. 9 read as thrust/mass, 15 m/s2, is above what the four rotors give, 13.97 m/s2) and at
  the lower bound max(acc_min, 0) (-5 cannot bind: the thrust is >= 0), and with it at >= 90 %
  of the upper bound (the PID's own vertical clamp acc_max cos(tilt_max) = 13.2 m/s2 sits at
  94.6 % of 13.97: "at the bound" alone would miss that it is saturated);
- the most negative and the largest net vertical acceleration dvz/dt flown (airborne: both
  samples above ``Z_AIR``, so ground contact, where the plant zeroes vz, does not count), which
  shows how far the other reading of eq. 9 (net vertical acceleration >= -5 m/s2) is from
  binding.
"""
from __future__ import annotations

import math

import numpy as np

TILT_MAX = math.pi / 6
ACC = (-5.0, 15.0)   # eq. 9, thrust/mass (m/s2)
AT_LIMIT = 1e-3      # relative closeness counted as "at the limit"
Z_AIR = 0.05         # m: airborne for the net vertical acceleration


def vehicle_params() -> dict:
    """The parameter table's [vehicle] values (mass, g, k_T, k_P, omega_max, ...)."""
    import tomllib

    from .. import paths
    with open(paths.MODELS_DIR / "parameters.toml", "rb") as f:
        return {k: e["value"] for k, e in tomllib.load(f)["vehicle"].items()}


def thrust_bounds(v: dict) -> tuple[float, float]:
    """Effective thrust/mass bounds (m/s2): eq. 9 intersected with what the rotors can do."""
    return max(ACC[0], 0.0), min(ACC[1], 4 * v["k_T"] * v["omega_max"] ** 2 / v["mass"])


def handling(t, z, roll, pitch, vz, thrust, omegas, v: dict) -> dict:
    """The limit rows above; ``omegas`` = the four rotor commands (4 x n), ``v`` the vehicle."""
    t, z, vz, thrust = (np.asarray(a, float) for a in (t, z, vz, thrust))
    if t.size < 2:
        return {}
    dt = np.r_[np.diff(t), 0.0]
    tilt = np.maximum(np.abs(np.asarray(roll, float)), np.abs(np.asarray(pitch, float)))
    om = np.abs(np.asarray(omegas, float))
    top = v["omega_max"] * (1 - AT_LIMIT)
    lo, hi = thrust_bounds(v)
    acc = thrust / v["mass"]
    air = (z[1:] > Z_AIR) & (z[:-1] > Z_AIR) & (np.diff(t) > 0)
    net = np.diff(vz)[air] / np.diff(t)[air] if air.any() else np.array([math.nan])
    return {
        "peak tilt / (pi/6)": float(tilt.max() / TILT_MAX),
        "time tilt > pi/6 [s]": float(dt[tilt > TILT_MAX + 1e-9].sum()),
        "time a rotor at omega_max [s]": float(dt[om.max(axis=0) >= top].sum()),
        "time all rotors at omega_max [s]": float(dt[om.min(axis=0) >= top].sum()),
        f"time thrust/m at its upper bound {hi:.4g} [s]": float(
            dt[acc >= hi * (1 - AT_LIMIT)].sum()),
        "time thrust/m >= 90 % of it [s]": float(dt[acc >= 0.9 * hi].sum()),
        "thrust/m max [m/s2]": float(acc.max()),
        f"time thrust/m at its lower bound {lo:.4g} [s]": float(
            dt[acc <= lo + hi * AT_LIMIT].sum()),
        "net vertical acceleration min [m/s2]": float(net.min()),
        "net vertical acceleration max [m/s2]": float(net.max()),
    }
