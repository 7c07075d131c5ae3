"""The per-step work as a flat op list, and its two executors (C kernel, Python).

Everything that can be decided once is decided here: which value references each instance
sets and gets, in which order, batched per instance and type, and where each value lives in one
float64 slot vector. One step of the program is then a fixed sequence of FMI calls:

* Gauss-Seidel: ``EXT`` (external inputs at t), then per instance in plan order
  ``SET inputs; STEP; GET outputs``; a consumer after its producer sees the value at t+h.
* Jacobi: ``EXT``, every ``SET``, every ``STEP``, every ``GET``: all inputs come from t.

``run_c`` hands the program to ``kernel.c`` (compiled once with gcc and cached); ``run_py``
interprets the same program with ctypes calls. Both write identical bits; the Python executor
exists for platforms without a C compiler and as the reference the kernel is tested against.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from .fmu_instance import TYPE_CODE, TYPES, FmuCallError

OP_SET, OP_GET, OP_STEP, OP_EXT = 1, 2, 3, 4
# Connection transforms (master/transform.py), only emitted for connections that have one:
# OP_LIN: n entries of (src, dst, factor, offset) slots, vals[dst] = vals[src]*vals[f] + vals[o];
# OP_MAP: one connection, (src, dst) then n (from, to) slot pairs; no match -> failure kind 6.
OP_LIN, OP_MAP = 5, 6
OPW = 6
TICKS_PER_SECOND = 10**9


@dataclass
class Program:
    ops: list = field(default_factory=list)  # [code, inst, type, n, off_vr, off_idx]
    vrs: list = field(default_factory=list)
    idx: list = field(default_factory=list)
    slots: dict = field(default_factory=dict)  # "inst.var" -> slot index
    op_vars: list = field(default_factory=list)  # per op: list of "inst.var" (for messages)
    constants: dict = field(default_factory=dict)  # slot -> value (transform factors, maps)
    transform_of: dict = field(default_factory=dict)  # "inst.var" input -> its Transform

    def slot(self, key):
        if key not in self.slots:
            self.slots[key] = len(self.slots)
        return self.slots[key]

    def add(self, code, inst, type_code, vrs, idx, names):
        self.ops.append([code, inst, type_code, len(idx), len(self.vrs), len(self.idx)])
        self.vrs.extend(vrs)
        self.idx.extend(idx)
        self.op_vars.append(names)

    def arrays(self):
        ops = np.array(self.ops, dtype=np.int64).reshape(-1, OPW)
        return (ops, np.array(self.vrs or [0], dtype=np.uint32),
                np.array(self.idx or [0], dtype=np.int64))

    def constant(self, value):
        s = len(self.slots)
        self.slots[f"const:{s}"] = s
        self.constants[s] = float(value)
        return s

    def input_value(self, target, vals):
        """The value a connected input gets from ``vals`` (its source, transformed)."""
        x = vals[self.slots[self.source_of[target]]]
        xf = self.transform_of.get(target)
        return x if xf is None else xf.apply(x)

    @property
    def maxn(self):
        return max([op[3] for op in self.ops] or [1])


def build_program(plan, models, connections, record, external):
    """``models``: {instance -> FmuModel} in instance-index order; ``record``: ["inst.var"];
    ``external``: ["inst.var"] inputs fed from the external table (column order)."""
    names = list(models)
    index = {n: i for i, n in enumerate(names)}
    prog = Program()
    source_of = {c.target: c.source for c in connections}
    ext_targets = list(external)
    # slots: outputs that are read (connected or recorded), external columns, recorded inputs
    gets = {n: [] for n in names}
    for key in [c.source for c in connections] + list(record):
        inst, var = key.split(".", 1)
        if var not in gets[inst]:
            gets[inst].append(var)
    for key in ext_targets:
        prog.slot("ext:" + key)
    for key in record:
        prog.slot(key)
    for c in connections:
        prog.slot(c.source)
    sets = {n: [] for n in names}  # (var, slot)
    transformed = {n: [] for n in names}  # connections into n that carry a transform
    for c in connections:
        if c.transform is None:
            sets[c.dst].append((c.dst_var, prog.slot(c.source)))
        else:
            sets[c.dst].append((c.dst_var, prog.slot("xf:" + c.target)))
            transformed[c.dst].append(c)
            prog.transform_of[c.target] = c.transform
    for key in ext_targets:
        inst, var = key.split(".", 1)
        sets[inst].append((var, prog.slot("ext:" + key)))
    if ext_targets:
        prog.add(OP_EXT, -1, 0, [], [prog.slot("ext:" + k) for k in ext_targets], ext_targets)
        prog.ops[-1][4] = 0  # column offset into the external table row

    def typed(inst, pairs):
        variables = models[inst].variables
        for t in TYPES:
            sel = [(variables[v], s) for v, s in pairs if variables[v].type == t]
            if sel:
                yield TYPE_CODE[t], [v.vr for v, _ in sel], [s for _, s in sel], \
                    [f"{inst}.{v.name}" for v, _ in sel]

    def emit_transforms(inst):
        from .transform import Linear
        lin = [c for c in transformed[inst] if isinstance(c.transform, Linear)]
        if lin:
            idx = []
            for c in lin:
                idx += [prog.slots[c.source], prog.slots["xf:" + c.target],
                        prog.constant(c.transform.factor), prog.constant(c.transform.offset)]
            prog.add(OP_LIN, -1, 0, [], idx, [str(c) for c in lin])
            prog.ops[-1][3] = len(lin)
        for c in transformed[inst]:
            if not isinstance(c.transform, Linear):
                idx = [prog.slots[c.source], prog.slots["xf:" + c.target]]
                for a, b in c.transform.pairs:
                    idx += [prog.constant(a), prog.constant(b)]
                prog.add(OP_MAP, -1, 0, [], idx, [str(c)])
                prog.ops[-1][3] = len(c.transform.pairs)

    def emit_set(inst):
        emit_transforms(inst)
        for t, vrs, idx, nm in typed(inst, sets[inst]):
            prog.add(OP_SET, index[inst], t, vrs, idx, nm)

    def emit_get(inst):
        pairs = [(v, prog.slot(f"{inst}.{v}")) for v in gets[inst]]
        for t, vrs, idx, nm in typed(inst, pairs):
            prog.add(OP_GET, index[inst], t, vrs, idx, nm)

    def emit_step(inst):
        prog.add(OP_STEP, index[inst], 0, [], [], [inst])

    if plan.algorithm == "jacobi":
        for inst in plan.order:  # every transform reads values at t, before any SET
            emit_set(inst)
        for inst in plan.order:
            emit_step(inst)
        for inst in plan.order:
            emit_get(inst)
    else:
        for inst in plan.order:
            emit_set(inst)
            emit_step(inst)
            emit_get(inst)
    prog.gets = gets
    prog.sets = sets
    prog.source_of = source_of
    return prog


# -- executors ---------------------------------------------------------------------------------
@dataclass
class Failure:
    step: int  # index k of the step t_k -> t_k+1 that failed
    op: int
    detail: int
    kind: int  # 1 status, 2 non-finite, 3 terminate requested, 4 FMI 2 doStep Discard,
    # 5 a Model Exchange instance failed (``message``), 6 value without map entry
    # (kinds 3, 4: the step was completed by every other instance; detail = its row was kept)
    message: str = ""


def _ptr(a, ctype):
    return a.ctypes.data_as(ctypes.POINTER(ctype))


class Kernel:
    """The compiled ``kernel.c`` (cached per source hash)."""

    _lib = None

    @classmethod
    def load(cls):
        if cls._lib is None:
            src = Path(__file__).with_name("kernel.c")
            digest = hashlib.sha256(src.read_bytes()).hexdigest()[:16]
            cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "cyclo-cosim"
            so = cache / f"kernel-{digest}.so"
            if not so.exists():
                with atomic_path(so) as tmp:
                    subprocess.run(["gcc", "-O2", "-fPIC", "-shared", "-o", str(tmp), str(src),
                                    "-lm"], check=True, capture_output=True)
            lib = ctypes.CDLL(str(so))
            lib.cosim_run.restype = ctypes.c_int64
            cls._lib = lib
        return cls._lib

    @classmethod
    def available(cls):
        try:
            cls.load()
            return True
        except Exception:
            return False


class Executor:
    """Runs steps [k0, k1) of a program over live instances, recording into ``recorder``."""

    def __init__(self, prog, instances, start_tick, step_tick, ext_table, recorder, decimation,
                 use_c=True):
        self.prog = prog
        self.instances = instances
        self.ops, self.vrs, self.idx = prog.arrays()
        self.vals = np.zeros(max(len(prog.slots), 1))
        self.start_tick, self.step_tick = start_tick, step_tick
        self.ext = np.ascontiguousarray(ext_table if ext_table is not None
                                        else np.zeros((1, 1)), dtype=np.float64)
        self.next = self.ext.shape[1] if ext_table is not None else 0
        self.recorder = recorder
        self.rec_idx = np.array([prog.slots[k] for k in recorder.columns], dtype=np.int64)
        self.decimation = decimation
        self.use_c = use_c
        ptrs = [i.fn_pointers() for i in instances]
        self.comp = np.array([p["component"] for p in ptrs], dtype=np.uint64)
        self.fmi = np.array([i.model.fmi for i in instances], dtype=np.int64)
        self.dostep = np.array([p["doStep"] for p in ptrs], dtype=np.uint64)
        self.getf = np.array([a for p in ptrs for a in p["get"]], dtype=np.uint64)
        self.setf = np.array([a for p in ptrs for a in p["set"]], dtype=np.uint64)
        if not use_c:
            self._prepare_py()

    def run(self, k0, k1):
        """Returns None or a Failure."""
        return self._run_c(k0, k1) if self.use_c else self._run_py(k0, k1)

    # -- C ------------------------------------------------------------------------------------
    def _run_c(self, k0, k1):
        lib = Kernel.load()
        row = np.array([self.recorder.rows], dtype=np.int64)
        fail = np.zeros(3, dtype=np.int64)
        rec = self.recorder.data
        u64, i64, f64 = ctypes.c_uint64, ctypes.c_int64, ctypes.c_double
        rc = lib.cosim_run(
            _ptr(self.comp, u64), _ptr(self.fmi, i64), _ptr(self.dostep, u64),
            _ptr(self.getf, u64), _ptr(self.setf, u64), _ptr(self.ops, i64),
            i64(len(self.ops)), _ptr(self.vrs, ctypes.c_uint32), _ptr(self.idx, i64),
            _ptr(self.vals, f64), i64(self.prog.maxn), i64(self.start_tick),
            i64(self.step_tick), f64(float(TICKS_PER_SECOND)), i64(k0), i64(k1),
            _ptr(self.ext, f64), i64(self.next), _ptr(self.rec_idx, i64),
            i64(len(self.recorder.columns)), i64(self.decimation), _ptr(rec, f64),
            _ptr(row, i64), _ptr(fail, i64))
        self.recorder.rows = int(row[0])
        if rc:
            return Failure(int(fail[0]), int(fail[1]), int(fail[2]), int(rc))
        return None

    # -- Python ---------------------------------------------------------------------------------
    def _prepare_py(self):
        from fmpy.fmi2 import fmi2True
        self._calls = []
        watched = {}
        for code, inst, ty, n, off_vr, off_idx in self.ops.tolist():
            idx = self.idx[off_idx:off_idx + n].copy()
            if code == OP_EXT:
                self._calls.append((code, None, None, None, idx, off_vr, None))
                continue
            if code in (OP_LIN, OP_MAP):
                m = 4 * n if code == OP_LIN else 2 + 2 * n
                self._calls.append((code, None, None, None,
                                    self.idx[off_idx:off_idx + m].tolist(), None, None))
                continue
            slave = self.instances[inst].slave
            fmi = self.instances[inst].model.fmi
            me = hasattr(self.instances[inst], "do_step")  # model_exchange.MeInstance
            if code == OP_STEP and me:  # fmi 0: the master's solver steps it
                self._calls.append((code, self.instances[inst].do_step, None, 0, None, None,
                                    None))
                continue
            api = self.instances[inst]._api(TYPES[ty])
            prefix = "fmi2" if fmi == 2 else "fmi3"
            if code == OP_STEP:
                fn = slave._functions[prefix + "DoStep"]
                self._calls.append((code, fn, slave.component, fmi, None, None, None))
                continue
            ctype = {0: ctypes.c_double, 1: ctypes.c_int32,
                     2: ctypes.c_int32 if fmi == 2 else ctypes.c_bool}[ty]
            vr = (ctypes.c_uint32 * n)(*self.vrs[off_vr:off_vr + n].tolist())
            buf = (ctype * n)()
            fn = slave._functions[prefix + ("Set" if code == OP_SET else "Get") + api]
            self._calls.append((code, fn, slave.component, fmi, idx, (vr, buf, n), ty))
            if me and code == OP_SET:
                watched.setdefault(inst, []).append(buf)
        for inst, bufs in watched.items():
            self.instances[inst].watch_inputs(bufs)
        self._fmi2True = fmi2True

    def _run_py(self, k0, k1):
        vals, ext, rec = self.vals, self.ext, self.recorder
        h = self.step_tick / TICKS_PER_SECOND
        evt, term, early, last = (ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(),
                                  ctypes.c_double())
        refs = [ctypes.byref(x) for x in (evt, term, early, last)]
        for k in range(k0, k1):
            t = (self.start_tick + k * self.step_tick) / TICKS_PER_SECOND
            stop = None  # (kind, op) of the first instance asking to stop (see kernel.c)
            for o, (code, fn, comp, fmi, idx, extra, ty) in enumerate(self._calls):
                if code == OP_EXT:
                    vals[idx] = ext[k, extra:extra + len(idx)]
                    continue
                if code == OP_LIN:
                    for j in range(0, len(idx), 4):
                        vals[idx[j + 1]] = vals[idx[j]] * vals[idx[j + 2]] + vals[idx[j + 3]]
                    continue
                if code == OP_MAP:
                    x = vals[idx[0]]
                    for j in range(2, len(idx), 2):
                        if vals[idx[j]] == x:
                            vals[idx[1]] = vals[idx[j + 1]]
                            break
                    else:
                        return Failure(k, o, int(x), 6)
                    continue
                if code == OP_STEP:
                    if fmi == 0:  # Model Exchange (model_exchange.MeInstance.do_step)
                        t1 = (self.start_tick + (k + 1) * self.step_tick) / TICKS_PER_SECOND
                        try:
                            if fn(t, t1):
                                stop = stop or (3, o)
                        except FmuCallError as err:
                            return Failure(k, o, 0, 5, err.reason)
                        continue
                    if fmi == 2:
                        st = fn(comp, t, h, 1)
                        if st == 2:
                            stop = stop or (4, o)
                            continue
                    else:
                        term.value = False
                        st = fn(comp, t, h, True, *refs)
                        if st <= 1 and term.value:
                            stop = stop or (3, o)
                elif code == OP_SET:
                    vr, buf, n = extra
                    src = vals[idx]
                    if ty == 0:
                        buf[:] = src.tolist()
                    else:
                        buf[:] = [int(x) if ty == 1 else x != 0.0 for x in src.tolist()]
                    st = fn(comp, vr, n, buf) if fmi == 2 else fn(comp, vr, n, buf, n)
                else:
                    vr, buf, n = extra
                    st = fn(comp, vr, n, buf) if fmi == 2 else fn(comp, vr, n, buf, n)
                    if st <= 1:
                        got = [float(x) for x in buf]
                        if ty == 0:
                            for i, x in enumerate(got):
                                if not math.isfinite(x):
                                    return Failure(k, o, i, 2)
                        elif ty == 2:
                            got = [float(x != 0) for x in got]
                        vals[idx] = got
                if st > 1:
                    return Failure(k, o, st, 1)
            recorded = (k + 1) % self.decimation == 0
            if recorded:
                rec.data[rec.rows] = vals[self.rec_idx]
                rec.rows += 1
            if stop is not None:
                return Failure(k, stop[1], int(recorded), stop[0])
        return None
