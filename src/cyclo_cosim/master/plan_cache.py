"""Check and plan a system once per structure, for callers that run it many times with other
parameter and start values (the sweep runner: 10 000 Monte Carlo runs of one scenario).

What ``simulate`` decides before the first step -- the FMU checks, the connection checks,
unit conversions, the step order, one-step delays and loop blocks (the plan), the recorded
signals and the per-step program -- depends on the system's structure, not on its values:
the FMUs (their files and model objects), the instances and their interface, Model Exchange
settings, step multiples and name maps, the connections with their transforms, run.start,
run.stop and run.step (tick counts, the step multiples' divisibility, the recording's size),
the algorithm, loop settings, record patterns and decimation, the external input table and
the rest of ``System``. Values reach the plan nowhere: a structural parameter (the one kind
of FMI variable that could change the structure) is refused by the master, in every run.

So the key is the whole ``System`` but its instances' ``values``, taken field by field (a
field added to ``System`` or ``InstanceSpec`` joins the key without anyone remembering to add
it), plus the identity of the model objects passed in; a run with a hit only re-checks its
values (``Resolved.bind``) and gets its own copy of the program's per-run state.
"""
from __future__ import annotations

import copy
import dataclasses
from collections import OrderedDict

from .algorithm import Resolved, System
from .program import build_program

LIMIT = 16  # structures kept (a sweep over run.step has one per step value)


def structure_key(system: System, models=None) -> tuple:
    """Everything of ``system`` the check and the plan can depend on: all but the values."""
    models = models or {}
    parts = []
    for f in dataclasses.fields(system):
        v = getattr(system, f.name)
        if f.name == "instances":
            v = tuple(
                tuple((g.name, repr(getattr(s, g.name))) for g in dataclasses.fields(s)
                      if g.name != "values") + (("model", id(models.get(s.name))),)
                for s in v)
        elif f.name == "external":
            v = None if v is None else ("external", id(v))  # numpy columns: by identity
        else:
            v = repr(v)
        parts.append((f.name, v))
    return tuple(parts)


class PlanCache:
    """``resolve(system, models)`` -> (Resolved, Program) for one run, from a structure seen
    before when there is one. Objects in a key (the external table, the models) are kept
    referenced by the entry, so their ids cannot be reused by other objects meanwhile."""

    def __init__(self, limit=LIMIT):
        self.limit = limit
        self._entries = OrderedDict()
        self.hits = self.misses = 0

    def resolve(self, system: System, models=None):
        key = structure_key(system, models)
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
            r = Resolved(system, models)  # raises for bad input: nothing is cached then
            prog = build_program(r.plan, r.models, r.connections, r.record, r.ext_keys,
                                 r.periods)
            self._entries[key] = (r, prog, (system.external, dict(models or {})))
            while len(self._entries) > self.limit:
                self._entries.popitem(last=False)
            return _for_run(r, system, prog, bind=False)
        self.hits += 1
        self._entries.move_to_end(key)
        return _for_run(entry[0], system, entry[1], bind=True)


def _for_run(r, system, prog, bind):
    """A run's own Resolved (its values) and Program (what a run writes into it: the start
    values, the String table), sharing the rest (plan, models, op arrays) with the cache."""
    run = copy.copy(r)
    run.warnings = list(r.warnings)
    if bind:
        run.bind(system)
    p = copy.copy(prog)
    p.strings, p._string_ids = list(prog.strings), dict(prog._string_ids)
    p.__dict__.pop("init_vals", None)
    return run, p
