"""Faulty test FMU (mode 2, see fault_common): segv."""
from models_src.fault_common import make


def define():
    return make("fault_segv", 2, "test FMU: first-order lag with an injected fault (mode 2: segv)")
