"""Faulty test FMU (mode 4, see fault_common): hang."""
from models_src.fault_common import make


def define():
    return make("fault_hang", 4, "test FMU: first-order lag with an injected fault (mode 4: hang)")
