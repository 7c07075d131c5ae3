"""Static checks of an FMU file: everything that would make ``run`` fail at load time,
found without unpacking, loading or instantiating anything.

``validate`` and ``run`` both call ``problems(model)`` on every FMU of a scenario (through
``Resolved``), so there is one truth: what ``run`` would refuse, ``validate`` refuses first,
and ``run`` checks all of it before instantiating anything. The checks:

* the zip itself: entry names that would escape or be rewritten on extraction (absolute,
  ``..``, backslashes, drive letters), duplicate names with different contents (a duplicate
  with the same bytes, as some exporters write, is a warning: extraction gives the same
  file either way), symbolic links, the unpacked size and entry count against
  ``MAX_UNPACKED_BYTES`` / ``MAX_ENTRIES``, and data that does not decompress (CRC errors);
* fmpy's own validation of modelDescription.xml (schema and semantics): an error, or with
  ``strict=False`` (an instance's ``validate = false``, ``--no-strict``) a warning per
  problem, for FMUs of other exporters that break rules the master does not rely on; unique
  variable names (fmpy's reader keeps the last of two variables with one name) stay an
  error in both modes;
* the shared library for this platform exists and exports every function fmpy binds when it
  loads it (an ELF's dynamic symbol table, read with pyelftools; other formats: presence only);
* on Linux, the library is an ELF shared object of this machine's class (32/64-bit) and
  architecture, not an empty or a text file, and it loads: ``dlopen`` in a child process (a
  library that fails to load, or whose constructor crashes, takes only the child), so the
  reason is the loader's own (an unresolved dependency, a wrong architecture) rather than
  fmpy's "does not exist" at run time;
* the GUID (FMI 1, 2) / instantiationToken (FMI 3) appears in the library when the library
  holds GUID-like strings at all (as every FMU built here does): a mismatch would make
  instantiate return NULL;
* what the master cannot run (``interface_problems``, not cached: it reads only the
  modelDescription already in memory): the clocks of an FMI 3 Co-Simulation FMU it cannot
  honour (``clocks.unsupported``: clocks without Event Mode would leave every clocked output
  frozen), each refused naming the clocks.

Results are cached per file content (sha256), fmpy version and platform under
``$XDG_CACHE_HOME/cyclo-cosim/fmu-checks``: a file checked once need not be parsed again.
"""
from __future__ import annotations

import inspect
import json
import os
import re
import zipfile
from pathlib import PurePosixPath

from ..atomic import atomic_path

MAX_UNPACKED_BYTES = 1 << 30  # 1 GiB: what one FMU may take on disk once unpacked
MAX_ENTRIES = 100_000
CHECK_VERSION = 5  # bump when the checks change: invalidates the cache (5: ELF, dlopen, FMI 1)

_GUID_RE = re.compile(rb"\{?[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-"
                      rb"[0-9a-fA-F]{12}\}?")


def required_functions(fmi: int, interface: str = "cs", identifier: str = "") -> list[str]:
    """The C functions fmpy resolves when it loads the library (all of them, or it fails).
    FMI 1.0 names carry the model identifier: ``ID_fmiDoStep`` for fmpy's ``fmi1DoStep``."""
    from fmpy.fmi1 import FMU1Model, FMU1Slave
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    cls = {(1, "cs"): FMU1Slave, (1, "me"): FMU1Model, (2, "cs"): FMU2Slave,
           (2, "me"): FMU2Model, (3, "cs"): FMU3Slave, (3, "me"): FMU3Model}[(fmi, interface)]
    prefix = f"fmi{fmi}"
    names = sorted(n for n, _ in inspect.getmembers(cls) if n.startswith(prefix))
    if fmi == 1:
        names = [f"{identifier}_fmi{n[len(prefix):]}" for n in names]
    return names


def library_path(fmi: int, identifier: str) -> str:
    """The zip entry fmpy loads on this platform."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension

    plat = platform if fmi < 3 else platform_tuple
    return f"binaries/{plat}/{identifier}{sharedLibraryExtension}"


def zip_problems(zf: zipfile.ZipFile, warnings=None) -> list[str]:
    """Problems of the archive; a duplicate entry with identical bytes goes to ``warnings``
    (a list) when one is given, else it is a problem too."""
    out, seen, total = [], {}, 0
    infos = zf.infolist()
    if len(infos) > MAX_ENTRIES:
        out.append(f"{len(infos)} zip entries, more than the limit of {MAX_ENTRIES}")
    for info in infos:
        name = info.filename
        parts = PurePosixPath(name).parts
        if (name.startswith("/") or "\\" in name or ".." in parts
                or re.match(r"^[A-Za-z]:", name)):
            out.append(f"illegal zip entry '{name}' (absolute, '..', backslash or drive: it "
                       "would be rewritten or escape the unpack directory)")
        if name in seen:
            if warnings is not None and _same_bytes(zf, seen[name], info):
                warnings.append(f"duplicate zip entry '{name}' (same contents: one is used)")
            else:
                out.append(f"duplicate zip entry '{name}'" + (
                    " with different contents (which one is meant?)"
                    if warnings is not None else ""))
        seen[name] = info
        if (info.external_attr >> 16) & 0o170000 == 0o120000:
            out.append(f"zip entry '{name}' is a symbolic link")
        total += info.file_size
    if total > MAX_UNPACKED_BYTES:
        out.append(f"unpacks to {total} bytes, more than the limit of {MAX_UNPACKED_BYTES}")
    elif not out:
        for info in infos:  # reads every entry: what extraction would trip over
            try:
                with zf.open(info) as f:
                    while f.read(1 << 20):
                        pass
            except zipfile.BadZipFile as err:  # a CRC that does not match
                out.append(f"corrupt zip entry '{info.filename}' ({err}): cannot unpack")
            except Exception as err:  # zlib.error, EOFError, NotImplementedError
                out.append(f"corrupt zip entry '{info.filename}' ({type(err).__name__}: "
                           f"{err}): cannot unpack")
    return out


def _same_bytes(zf, a, b) -> bool:
    if (a.file_size, a.CRC) != (b.file_size, b.CRC) or a.file_size > MAX_UNPACKED_BYTES:
        return False
    try:
        return zf.read(a) == zf.read(b)
    except Exception:  # corrupt data: not the same, and reported as a problem
        return False


def _exported_symbols(data: bytes):
    """Names in an ELF's dynamic symbol table that are defined there; None = not ELF."""
    import io

    try:
        from elftools.common.exceptions import ELFError
        from elftools.elf.elffile import ELFFile
    except ImportError:
        from .fmu_instance import FmuError
        raise FmuError("the FMU check needs pyelftools (a dependency in pyproject.toml): "
                       "pip install -e . (or pip install pyelftools)") from None

    if not data.startswith(b"\x7fELF"):
        return None
    try:
        elf = ELFFile(io.BytesIO(data))
        dynsym = elf.get_section_by_name(".dynsym")
        if dynsym is None:
            return set()
        return {s.name for s in dynsym.iter_symbols()
                if s["st_shndx"] != "SHN_UNDEF" and s["st_info"]["type"] in ("STT_FUNC",
                                                                              "STT_GNU_IFUNC")}
    except ELFError:
        return set()


# pyelftools' e_machine names of the machines Python reports (platform.machine())
_MACHINES = {"x86_64": "EM_X86_64", "amd64": "EM_X86_64", "aarch64": "EM_AARCH64",
             "arm64": "EM_AARCH64", "i386": "EM_386", "i686": "EM_386", "armv7l": "EM_ARM",
             "ppc64le": "EM_PPC64", "s390x": "EM_S390", "riscv64": "EM_RISCV"}


def elf_problems(data: bytes, lib: str) -> list[str]:
    """What keeps ``data`` from being this machine's shared library (Linux only): empty,
    not ELF, another class (32/64-bit) or architecture, not a shared object."""
    import io
    import platform
    import struct
    import sys

    if not sys.platform.startswith("linux"):
        return []
    if not data:
        return [f"{lib} is empty (0 bytes), not a shared library"]
    if not data.startswith(b"\x7fELF"):
        head = data[:16]
        kind = "a text file" if all(32 <= b < 127 or b in b"\t\r\n" for b in head) \
            else f"a file starting with {head[:8]!r}"
        return [f"{lib} is not an ELF shared library but {kind}"]
    from elftools.common.exceptions import ELFError
    from elftools.elf.elffile import ELFFile

    try:
        elf = ELFFile(io.BytesIO(data))
        bits, machine, etype = elf.elfclass, elf["e_machine"], elf["e_type"]
    except (ELFError, struct.error, ValueError) as err:
        return [f"{lib} is not a readable ELF file ({err})"]
    out = []
    ours = struct.calcsize("P") * 8
    if bits != ours:
        out.append(f"{lib} is a {bits}-bit library; this Python is {ours}-bit")
    here = platform.machine().lower()
    want = _MACHINES.get(here)
    if want is not None and machine != want:
        out.append(f"{lib} is built for another architecture ({machine}); this machine is "
                   f"{here} ({want})")
    if etype != "ET_DYN":
        out.append(f"{lib} is not a shared object (ELF type {etype})")
    return out


_DLOPEN = ("import ctypes, sys\n"
           "try:\n    ctypes.CDLL(sys.argv[1])\n"
           "except OSError as e:\n    sys.stderr.write(str(e)); sys.exit(3)\n")


def load_problems(zf: zipfile.ZipFile, lib: str) -> list[str]:
    """``dlopen`` the library in a child process, with the other files of its binaries
    folder beside it (libraries it needs through $ORIGIN); [] when it loads."""
    import subprocess
    import sys
    import tempfile

    folder = lib.rsplit("/", 1)[0] + "/"
    with tempfile.TemporaryDirectory(prefix="cyclo-cosim-dlopen-") as tmp:
        for info in zf.infolist():
            if info.filename.startswith(folder) and not info.is_dir():
                zf.extract(info, tmp)
        path = os.path.join(tmp, lib)
        try:
            proc = subprocess.run([sys.executable, "-S", "-I", "-c", _DLOPEN, path],
                                  capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            return [f"{lib} did not finish loading within 60 s (its initialisers hang)"]
    if proc.returncode == 0:
        return []
    if proc.returncode < 0:
        import signal
        return [f"{lib} crashes when loaded (its initialisers died of "
                f"{signal.Signals(-proc.returncode).name})"]
    reason = proc.stderr.strip().replace(path, lib).replace(tmp + "/", "")
    return [f"{lib} cannot be loaded: {reason or f'exit {proc.returncode}'}"]


def binary_problems(zf: zipfile.ZipFile, fmi: int, identifier: str, token: str,
                    interface: str) -> list[str]:
    lib = library_path(fmi, identifier)
    if lib not in zf.namelist():
        return [f"no binary for this platform: {lib} is missing (the FMU has "
                f"{sorted({n.split('/')[1] for n in zf.namelist() if n.startswith('binaries/') and n.count('/') > 1}) or 'no binaries'})"]
    data = zf.read(lib)
    out = elf_problems(data, lib)
    if out:
        return out  # its symbols, GUID and loading would only repeat the one reason
    symbols = _exported_symbols(data)
    if symbols is not None:
        missing = [f for f in required_functions(fmi, interface, identifier)
                   if f not in symbols]
        if missing:
            out.append(f"{lib} does not export {', '.join(missing)}")
    guids = {g.strip(b"{}").lower() for g in _GUID_RE.findall(data)}
    want = token.strip("{}").lower().encode()
    if guids and want not in guids:
        what = "guid" if fmi < 3 else "instantiationToken"
        out.append(f"{lib} was built for another modelDescription: its {what} "
                   f"'{token}' is not in the binary, which holds "
                   f"{', '.join(sorted(g.decode() for g in guids))}")
    if not out and symbols is not None:
        out += load_problems(zf, lib)
    return out


def description_problems(model) -> list[str]:
    """fmpy's validation of the modelDescription (the rules of the standard)."""
    from fmpy.validation import validate_fmu

    return [str(p) for p in validate_fmu(str(model.path))]


def name_problems(model) -> list[str]:
    """Variable names given twice: the master addresses variables by name, so this is an
    error in every mode."""
    out, names, dup = [], set(), []
    for v in model.md.modelVariables:
        if v.name in names and v.name not in dup:
            dup.append(v.name)
        names.add(v.name)
    out += [f"variable name '{n}' is used more than once" for n in dup]
    return out


def _cache_file(model):
    import fmpy
    from fmpy import platform_tuple

    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    key = (f"{model.sha256}-{model.interface}-{platform_tuple}-fmpy{fmpy.__version__}-"
           f"v{CHECK_VERSION}-{MAX_UNPACKED_BYTES}-{MAX_ENTRIES}")
    return os.path.join(base, "cyclo-cosim", "fmu-checks", key + ".json")


def interface_problems(model) -> list[str]:
    """What the master cannot run for the FMI version and interface of ``model``: the clocks
    of an FMI 3 Co-Simulation FMU that ``clocks.ClockedSlave`` cannot honour (no Event Mode,
    tunable/changing/triggered input clocks, clocked inputs or arrays), each naming them."""
    from . import clocks as clock_support

    if getattr(model, "fmi", None) == 3 and getattr(model, "interface", "cs") == "me":
        clock_vars, clocked = clock_support.clocks_of(model.md)
        if clock_vars or clocked:
            names = [v.name for v in clock_vars] or sorted({c.name for cs in clocked.values()
                                                            for c in cs})
            return [f"FMI 3 Model Exchange with clocks is not supported: clock(s) "
                    f"{', '.join(names)} (run its Co-Simulation interface if it has one)"]
    if not clock_support.uses_clocks(model):
        return []
    return clock_support.unsupported(model)


def problems(model) -> list[str]:
    """Every static problem of ``model`` (an ``FmuModel``), as one line each; [] = fine."""
    return check(model)[0]


def check(model, strict=True) -> tuple[list[str], list[str]]:
    """(problems, warnings) of ``model``. ``strict=False`` turns the modelDescription's
    validation problems into warnings; the archive, the binary, its exported functions, the
    GUID/instantiationToken, the variable names and what the master cannot run
    (``interface_problems``) are checked in both modes (and the variables a scenario uses are
    checked against its connections by ``graph``)."""
    found = _found(model)
    errors = interface_problems(model) + list(found["errors"])
    warnings = list(found["warnings"])
    if strict:
        errors += found["description"]
    else:
        warnings += [f"modelDescription.xml breaks a rule (run anyway, validate = false): "
                     f"{p.splitlines()[0]}" for p in found["description"]]
    return errors, warnings


def _found(model) -> dict:
    """The problems of the file (zip, binary, modelDescription), cached per content."""
    cache = _cache_file(model)
    try:
        with open(cache) as f:
            found = json.load(f)
        if isinstance(found, dict) and {"errors", "warnings", "description"} <= set(found):
            return found  # else written by another version of the checks: check again
    except (OSError, ValueError):
        pass
    warnings = []
    with zipfile.ZipFile(model.path) as zf:
        errors = zip_problems(zf, warnings)
        if not errors:  # the binary's bytes can be trusted only in a sound zip
            token = model.md.guid if model.fmi < 3 else model.md.instantiationToken
            errors += binary_problems(zf, model.fmi, model.identifier, token or "",
                                      model.interface)
    errors += name_problems(model)
    found = {"errors": errors, "warnings": warnings,
             "description": description_problems(model)}
    try:
        os.makedirs(os.path.dirname(cache), exist_ok=True)
        with atomic_path(cache) as tmp:
            with open(tmp, "w") as f:
                json.dump(found, f)
    except OSError:
        pass  # a read-only cache only costs the time of checking again
    return found
