"""Faulty test FMU (mode 1, see fault_common): crash."""
from models_src.fault_common import make


def define():
    return make("fault_crash", 1, "test FMU: first-order lag with an injected fault (mode 1: crash)")
