"""One FMU file (``FmuModel``) and its running instances (``FmuInstance``), through fmpy.

The master never touches XML or value references after loading: ``FmuModel`` reads the
modelDescription once into a flat ``Var`` table with normalised types (FMI 3 Float64/Int32 are
called Real/Integer here, as in FMI 2) and the declared output dependencies, which is all the
connection graph needs. ``FmuInstance`` wraps fmpy's ``FMU2Slave``/``FMU3Slave`` for the
once-per-run calls (instantiate, parameters, initialization, terminate); the per-step calls go
through the raw C function pointers that ``fn_pointers`` hands to the stepping kernel.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import CliError

# FMI 3 type names -> the FMI 2 names used throughout the master.
_TYPE_NAMES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
               "Boolean": "Boolean"}
TYPES = ("Real", "Integer", "Boolean")
TYPE_CODE = {"Real": 0, "Integer": 1, "Boolean": 2}


class FmuError(CliError):
    """A missing, corrupt or unsupported FMU file (bad input: exit 2)."""


class FmuCallError(Exception):
    """An FMI call returned Error/Fatal/Discard, or an output was not finite."""

    def __init__(self, instance, reason, fatal=False):
        super().__init__(f"{instance}: {reason}")
        self.instance = instance
        self.reason = reason
        self.fatal = fatal


@dataclass(frozen=True)
class Var:
    """A scalar variable as the master sees it."""

    name: str
    vr: int
    type: str  # Real | Integer | Boolean | <unsupported FMI 3 type name>
    causality: str  # parameter | calculatedParameter | input | output | local | independent
    variability: str
    unit: str | None
    start: object
    # Inputs an output depends on (direct feedthrough); None = not declared = all inputs.
    depends: tuple[str, ...] | None = None
    description: str = ""

    @property
    def supported(self):
        return self.type in TYPES


def sha256_file(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class FmuModel:
    """The static description of one FMU file: variables, dependencies, version, hash."""

    def __init__(self, path, interface="cs"):
        from fmpy import read_model_description

        self.path = Path(path)
        if not self.path.is_file():
            raise FmuError(f"{self.path}: FMU file not found")
        if not zipfile.is_zipfile(self.path):
            raise FmuError(f"{self.path}: not an FMU (not a zip archive)")
        try:
            md = read_model_description(str(self.path), validate=False)
        except Exception as err:  # fmpy raises plain Exceptions for bad XML
            raise FmuError(f"{self.path}: cannot read modelDescription.xml ({err})") from None
        self.interface = interface  # cs | me (model_exchange.MeInstance runs "me")
        if interface == "me" and md.modelExchange is None:
            raise FmuError(f"{self.path}: has no Model Exchange interface (interface = \"me\")")
        if interface != "me" and md.coSimulation is None:
            raise FmuError(f"{self.path}: not a co-simulation FMU" + (
                " (it has Model Exchange: set interface = \"me\")" if md.modelExchange else ""))
        self.md = md
        self.fmi = int(md.fmiVersion.split(".")[0])
        if self.fmi not in (2, 3):
            raise FmuError(f"{self.path}: FMI {md.fmiVersion} is not supported (2.0 or 3.0)")
        self.model_name = md.modelName
        self.identifier = (md.modelExchange if interface == "me" else
                           md.coSimulation).modelIdentifier
        self.sha256 = sha256_file(self.path)
        self._unzipdir = None
        self.variables: dict[str, Var] = {}
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        deps = {}
        for unknown in md.outputs:
            if unknown.dependencies is not None:
                deps[unknown.variable.name] = tuple(
                    d.name for d in unknown.dependencies if d.causality == "input")
        for v in md.modelVariables:
            if getattr(v, "dimensions", None):
                continue  # FMI 3 arrays are out of scope; they cannot be connected here
            vtype = _TYPE_NAMES.get(v.type, v.type)
            unit = getattr(v, "unit", None)
            if unit is None and getattr(v, "declaredType", None) is not None:
                unit = getattr(v.declaredType, "unit", None)
            depends = None
            if v.causality == "output":
                depends = deps.get(v.name, tuple(inputs))
            self.variables[v.name] = Var(v.name, int(v.valueReference), vtype, v.causality,
                                         v.variability or "continuous", unit, v.start,
                                         depends, v.description or "")

    def of(self, causality):
        return [v for v in self.variables.values() if v.causality == causality]

    @property
    def unzipdir(self):
        """Extracted once per model and shared by its instances (one shared library)."""
        if self._unzipdir is None:
            from fmpy import extract

            from . import scratch

            target = scratch.make_dir(f"{self.identifier}-")
            try:
                self._unzipdir = extract(str(self.path), str(target))
            except Exception as err:
                shutil.rmtree(target, ignore_errors=True)  # nothing half-extracted stays
                raise FmuError(f"{self.path}: cannot extract ({err})") from None
        return self._unzipdir

    def cleanup(self):
        if self._unzipdir is not None:
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None


def convert(var: Var, value, where=""):
    """Python value for ``var`` from a scenario value; TypeError-free, message names ``where``."""
    if var.type == "Real":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise CliError(f"{where}: {var.name} is Real, got {value!r}")
        return float(value)
    if var.type == "Integer":
        if isinstance(value, bool) or not (isinstance(value, int) or
                                           (isinstance(value, float) and value.is_integer())):
            raise CliError(f"{where}: {var.name} is Integer, got {value!r}")
        return int(value)
    if var.type == "Boolean":
        if isinstance(value, bool) or value in (0, 1):
            return bool(value)
        raise CliError(f"{where}: {var.name} is Boolean, got {value!r}")
    raise CliError(f"{where}: {var.name} has unsupported type {var.type}")


class FmuInstance:
    """One instantiated slave. Every FMI status above Warning becomes ``FmuCallError``."""

    def __init__(self, name: str, model: FmuModel):
        self.name = name
        self.model = model
        self.slave = None
        self.state = "new"  # new | instantiated | initializing | stepping | terminated | error

    # -- lifecycle -----------------------------------------------------------------------------
    def instantiate(self):
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        m = self.model
        cls = FMU2Slave if m.fmi == 2 else FMU3Slave
        try:
            self.slave = cls(guid=m.md.guid if m.fmi == 2 else m.md.instantiationToken,
                             unzipDirectory=m.unzipdir, modelIdentifier=m.identifier,
                             instanceName=self.name)
        except Exception as err:
            raise FmuError(f"{m.path}: cannot load the shared library ({err})") from None
        self._call("instantiate", self.slave.instantiate)
        self.state = "instantiated"

    def enter_initialization(self, start: float, stop: float):
        if self.model.fmi == 2:
            self._call("setupExperiment", self.slave.setupExperiment, startTime=start,
                       stopTime=stop)
        self._call("enterInitializationMode", self.slave.enterInitializationMode,
                   **({} if self.model.fmi == 2 else {"startTime": start, "stopTime": stop}))
        self.state = "initializing"

    def exit_initialization(self):
        self._call("exitInitializationMode", self.slave.exitInitializationMode)
        self.state = "stepping"

    def close(self):
        """Terminate (if legal in the current state) and free; safe to call on every path.

        fmpy's ``freeInstance()`` calls fmiXFreeInstance and then unloads the library itself
        (one ``dlclose`` for the one ``dlopen`` of this slave): unloading it again here would
        drop a reference held by another instance of the same FMU, or close a freed handle."""
        if self.slave is None:
            return
        s, self.slave = self.slave, None
        if self.state == "fatal":
            return  # FMI: no further calls to any function of a fatal instance
        try:
            # FMI 2/3: Terminate only after exitInitializationMode (an instance still in
            # Initialization Mode, or in error, is freed without it)
            if self.state == "stepping":
                s.terminate()
        except Exception:
            pass
        try:
            if getattr(s, "component", None):
                s.freeInstance()
            else:  # instantiate returned NULL: nothing to free but the library
                s.freeLibrary()
        except Exception:
            pass

    def discard_status(self):
        """After an FMI 2 doStep Discard: (fmi2Terminated, fmi2LastSuccessfulTime or None)."""
        from fmpy.fmi2 import fmi2LastSuccessfulTime, fmi2Terminated

        try:
            terminated = bool(self.slave.getBooleanStatus(fmi2Terminated))
        except Exception:
            return False, None
        try:
            last = float(self.slave.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:
            last = None
        return terminated, last

    # -- values (once-per-run path; the stepping kernel uses raw pointers) ----------------------
    def set_values(self, pairs):
        """Set ``[(Var, python value)]``, batched by type."""
        for t in TYPES:
            sel = [(v, x) for v, x in pairs if v.type == t]
            if sel:
                fn = getattr(self.slave, "set" + self._api(t))
                vrs = [v.vr for v, _ in sel]
                vals = [x for _, x in sel]
                self._call(f"set{self._api(t)}", fn, vrs, vals)

    def get_values(self, vars_):
        """Values of ``vars_`` as floats (Integer/Boolean exactly representable)."""
        out = {}
        for t in TYPES:
            sel = [v for v in vars_ if v.type == t]
            if sel:
                fn = getattr(self.slave, "get" + self._api(t))
                vals = self._call(f"get{self._api(t)}", fn, [v.vr for v in sel])
                for v, x in zip(sel, vals):
                    out[v.name] = float(x)
        return [out[v.name] for v in vars_]

    def _api(self, t):
        if self.model.fmi == 2:
            return t
        return {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}[t]

    def fn_pointers(self):
        """Addresses of the C functions the kernel calls: doStep, get/set per type."""
        prefix = "fmi2" if self.model.fmi == 2 else "fmi3"
        funcs = self.slave._functions

        def addr(name):
            f = funcs.get(prefix + name)
            return ctypes.cast(f, ctypes.c_void_p).value if f is not None else 0

        return {
            "component": ctypes.cast(self.slave.component, ctypes.c_void_p).value or 0,
            "doStep": addr("DoStep"),
            "get": [addr("Get" + self._api(t)) for t in TYPES],
            "set": [addr("Set" + self._api(t)) for t in TYPES],
        }

    def _call(self, what, fn, *args, **kwargs):
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args, **kwargs)
        except FMICallException as err:
            status = getattr(err, "status", 3)
            self.state = "fatal" if status == 4 else "error"
            raise FmuCallError(self.name, f"{what} failed ({err})", fatal=status == 4) from None
        except Exception as err:
            self.state = "error"
            raise FmuCallError(self.name, f"{what} failed ({err})") from None


def is_finite(x) -> bool:
    return math.isfinite(x)
