"""Faulty test FMU (mode 5, see fault_common): nan."""
from models_src.fault_common import make


def define():
    return make("fault_nan", 5, "test FMU: first-order lag with an injected fault (mode 5: nan)")
