"""Faulty test FMU (mode 0, see fault_common): inject."""
from models_src.fault_common import make


def define():
    return make("fault_inject", 0, "test FMU: first-order lag with an injected fault (mode parameter, default 0: healthy)")
