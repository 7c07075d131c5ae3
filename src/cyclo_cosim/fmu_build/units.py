"""Units the toolchain knows, with their SI base-unit exponents for ``<UnitDefinitions>``.

A variable whose unit is not listed here fails the build: an FMU with an undefined unit is
refused by ``fmpy.read_model_description``, so the error is raised where it can be fixed.
"""

# name -> (exponents of kg, m, s, A, K, mol, cd, rad), factor
UNITS = {
    "1": {},
    "s": {"s": 1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.s2/m2": {"kg": 1, "m": -1},
    "N.s2": {"kg": 1, "m": 1},
    "N.m.s": {"kg": 1, "m": 2, "s": -1},
    "m/s2/N": {"kg": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
    "ms": {"s": 1},
    "N.s2/rad2": {"kg": 1, "m": 1, "rad": -2},  # rotor thrust coefficient k_T
    "N.m.s2/rad2": {"kg": 1, "m": 2, "rad": -2},  # rotor torque coefficient
}

# FMI <BaseUnit> takes a factor for non-SI units.
FACTORS = {"ms": 1e-3}
