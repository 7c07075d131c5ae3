"""Run a scenario file: what ``cyclo-cosim run`` does, as one Python call.

It lives here, beside the readers, because it starts from a file: the master below it only ever
sees a ``System`` in memory (``cyclo_cosim.master.simulate``).
"""
from ..master import simulate
from ..results import files as results
from . import loader


def run_scenario(path, sets=(), swaps=(), output=None, progress=False, kernel="auto",
                 maps=(), **run_overrides):
    """Load a scenario file (.toml/.ssp/.ssd/OspSystemStructure.xml), apply overrides, run it,
    and optionally write ``output`` (CSV + ``.json`` sidecar). ``run_overrides``: start, stop,
    step, algorithm. Returns the ``SimResult``. Bad input raises a
    ``cyclo_cosim.errors.CosimError`` (``ScenarioError``, ``MasterError``)."""
    sc = loader.load(path, sets=sets, swaps=swaps, maps=maps, **run_overrides)
    result = simulate(sc.system, progress=progress, kernel=kernel)
    if output is not None:
        results.write(output, result, sc)
    return result
