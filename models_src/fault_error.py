"""Faulty test FMU (mode 3, see fault_common): error."""
from models_src.fault_common import make


def define():
    return make("fault_error", 3, "test FMU: first-order lag with an injected fault (mode 3: error)")
