"""What every sensor FMU shares: seed, sample period, sample clock, sample counter, checks.

Why one place: the sensors (``sensor_imu``, ``sensor_gnss``, ``sensor_baro``, ``sensor_mag``,
``sensor_odometry``) and the Dryden turbulence FMU all sample at their own period ``dt`` (a
whole multiple of the communication step ``h``), hold between samples, and draw their noise
from a seeded MRG32k3a stream (models_src/noise.py). Sample semantics: a counter ``n_step``
counts doSteps; the update of the doStep that starts at ``t_k`` samples when
``n_step mod (dt / h) == 0`` (so at t = 0, dt, 2 dt, ... from the start), reads the inputs it
was given for that step and stores the measurement in discrete states; the outputs read after
that step (at t_k+1) show it until the next sample. ``<kind>_count`` counts samples (1 after the
first), so a consumer detects a new one.

A ``dt`` that is not a whole multiple of ``h`` (within 1e-9 relative) or a ``seed`` that is not
an integer in 0 .. 2^20 - 1 cannot be honoured: the first doStep then fails, the FMU's error
message naming the continuous state ``dt_not_multiple_of_step`` or ``seed_not_integer_0_to_2p20``
(they are NaN guards: derivative 0, held by ``hold_while`` so they cost nothing when valid).

Noise parameters come from ``parameters.toml`` section ``[sensors]`` / ``[dryden]``, named
``<kind>_<name>`` there and ``<name>`` in the FMU (``declare``).
"""
from __future__ import annotations

import casadi as ca

from models_src import noise
from models_src.parameters import entry, params

# Units of noise power spectral densities (squares of the data sheets' noise densities, whose
# square-root-of-Hz units FMI's integer base-unit exponents cannot express).
PSD_UNITS = {"m2/s3": dict(m=2, s=-3), "m2/s5": dict(m=2, s=-5),
             "rad2/s": dict(rad=2, s=-1), "rad2/s3": dict(rad=2, s=-3), "m2/s": dict(m=2, s=-1)}


def declare(m, section: str, prefix: str, names) -> dict:
    """FMU parameters ``name`` from table entries ``[section.<prefix>_<name>]``."""
    values = params(section)
    out = {}
    for n in names:
        key = f"{prefix}_{n}"
        e = entry(section, key)
        out[n] = m.parameter(n, values[key], e["unit"], e["description"])
    return out


class Sampler:
    """Seed, ``dt``, the sample clock, the sample counter and the configuration guards."""

    def __init__(self, m, kind: str, section: str = "sensors", count_output: bool = True):
        for name, exps in PSD_UNITS.items():
            m.unit(name, **exps)
        self.m, self.kind = m, kind
        self.seed = m.parameter("seed", 0.0, "1", "noise seed: integer 0 .. 2^20 - 1 "
                                "(MRG32k3a stream; models_src/noise.py)")
        self.dt = m.parameter("dt", params(section)[f"{kind}_dt"], "s",
                              entry(section, f"{kind}_dt")["description"])
        n = m.state("n_step", 0.0, "1", "doSteps taken", discrete=True)
        ratio = self.dt / m.h
        steps = ca.floor(ratio + 0.5)
        dt_ok = ca.logic_and(steps >= 1, ca.fabs(ratio - steps) <= 1e-9 * steps)
        self.sample = ca.fmod(n, ca.fmax(steps, 1)) == 0
        self.first = n == 0
        m.update("n_step", n + 1)
        guards = (("dt_not_multiple_of_step", dt_ok,
                   "NaN (doStep fails) when dt is not a whole multiple of the step"),
                  ("seed_not_integer_0_to_2p20", noise.seed_is_valid(self.seed),
                   "NaN (doStep fails) when seed is not an integer in 0 .. 2^20 - 1"))
        held = 1
        for name, ok, desc in guards:
            g = m.state(name, 0.0, "1", desc)
            m.derivative(name, 0)
            m.update(name, ca.if_else(ok, 0.0, float("nan")))
            held = ca.logic_and(held, g == 0)
        m.hold_while(held)
        count = m.state("count", 0.0, "1", "samples taken", discrete=True)
        m.update("count", count + ca.if_else(self.sample, 1, 0))
        self.count = count
        if count_output:
                m.output(f"{kind}_count", count, "1", f"number of {kind} samples so far "
                     "(increments at each new sample)")
        self.rng = noise.Stream(m, self.seed, kind)

    def held(self, name, value, unit, description="", start=0.0):
        """A discrete state that takes ``value`` at a sample and holds it otherwise."""
        s = self.m.state(name, start, unit, description, discrete=True)
        self.m.update(name, ca.if_else(self.sample, value, s))
        return s

    def run_constant(self, name, std, xi, unit, description):
        """An error constant over a run (an offset, a scale factor): ``std * xi`` drawn at the
        first sample and held after it. Returns (the state, its value at this sample): the
        measurement of the first sample already carries the new draw."""
        s = self.m.state(name, 0.0, unit, description, discrete=True)
        new = ca.if_else(self.first, std * xi, s)
        self.m.update(name, ca.if_else(self.sample, new, s))
        return s, new

    def finish(self):
        """Declare the stream's update (after all draws): it moves on at samples only."""
        self.rng.advance(self.m, self.sample)
