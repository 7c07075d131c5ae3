"""Build FMUs from ``models_src/``: discover, hash, generate, compile, zip — incrementally.

Two hashes, with two jobs:

* the **source key** decides whether to look again: it covers the model's file and every
  ``models_src`` module it imports (found from its import statements, transitively), the
  non-Python files in ``models_src`` (parameter tables, ``units.toml``, hand-written C), this
  package's own sources and templates, the FMI version, the compiler and CasADi versions and
  the FMI headers' contents — never a path. It is kept beside the FMU (``NAME.fmu.key``).
* the **content digest** names the FMU: it covers exactly what the FMU is made of — the
  generated C, the rendered wrapper and model description (with the GUID left out), the FMI
  version, compiler, flags and headers. It is the FMU's GUID / instantiation token and the
  zip comment.

So an edit that changes no generated text (an error message of the toolchain, a unit added
to the registry or to a project's ``units.toml`` that this model does not use) re-keys the FMU
without recompiling it and leaves its bytes — and every golden file that records its sha256 —
unchanged. A model that does use the new unit gets it in its ``<UnitDefinitions>`` and so a
new digest.

Zips are written with fixed timestamps in sorted order (same sources, same bytes) to a temp
file and renamed into place: a failed build leaves no partial ``.fmu`` behind.
"""
from __future__ import annotations

import hashlib
import importlib
import platform
import sys
import tempfile
import uuid
import zipfile
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .. import paths
from ..atomic import atomic_path, write_atomic
from ..errors import BuildError
from . import codegen, render
from . import units as _units
from .compile import CFLAGS, CompileError, compile_shared, compiler_version, fmi_headers
from .model import Model, ModelError
# the staleness check (light: no CasADi, no jinja2), re-exported
from .staleness import (_imports, check_current, discover, fmu_digest, is_current,  # noqa: F401
                        key_path, model_sources_hash, source_files, source_key,
                        toolchain_model)

PLATFORM = {2: "linux64", 3: "x86_64-linux"} if platform.machine() == "x86_64" else \
    {2: "linux64", 3: f"{platform.machine()}-linux"}


@dataclass
class BuildResult:
    name: str
    fmi: int
    path: Path
    built: bool  # False: was up to date
    seconds: float = 0.0


def content_digest(fmi: int, texts: dict[str, bytes]) -> str:
    """Hash of what an FMU is made of: its texts (GUID left out) and how they are compiled."""
    h = hashlib.sha256()
    for tag in (f"fmi{fmi}", compiler_version(), " ".join(CFLAGS)):
        h.update(tag.encode() + b"\0")
    for f in sorted(fmi_headers().glob("fmi*.h")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    for name in sorted(texts):
        h.update(name.encode() + b"\0" + texts[name] + b"\0")
    return h.hexdigest()


def _package_modules(package: str) -> dict:
    return {k: v for k, v in sys.modules.items() if k == package or k.startswith(package + ".")}


@contextmanager
def _models_package(models_dir: Path):
    """Make ``models_dir`` importable under its folder name while a model is loaded.

    The project's ``models_src`` stays imported afterwards (shared physics is imported once per
    process). Any other folder (tests build their own models) is imported in isolation and
    ``sys.path``/``sys.modules`` are put back, so later imports of ``models_src`` still find
    the project's.
    """
    package, root = models_dir.name, str(models_dir.parent)
    own = models_dir.resolve() == paths.MODELS_DIR.resolve()
    saved = _package_modules(package)
    loaded = saved.get(package)
    if not own or (loaded is not None and
                   Path(list(loaded.__path__)[0]).resolve() != models_dir.resolve()):
        for key in saved:
            del sys.modules[key]
    sys.path.insert(0, root)
    try:
        yield package
    finally:
        if own:
            if sys.path.count(root) > 1:
                sys.path.remove(root)
        else:
            sys.path.remove(root)
            for key in _package_modules(package):
                del sys.modules[key]
            sys.modules.update(saved)


_TRUTH_VALUE = "Cannot compute the truth value of a CasADi"


def _where_in_models(err: BaseException, models_dir: Path) -> str:
    """'file:line: code' of the innermost traceback frame in ``models_dir``, else ''."""
    import traceback
    here = ""
    for fr in traceback.extract_tb(err.__traceback__):
        try:
            inside = Path(fr.filename).resolve().is_relative_to(models_dir.resolve())
        except OSError:
            inside = False
        if inside:
            here = f"{fr.filename}:{fr.lineno}: {(fr.line or '').strip()}"
    return here


def load_model(name: str, models_dir: Path) -> Model:
    """Import ``models_src/NAME.py`` as ``models_src.NAME`` and call its ``define()``."""
    try:
        with _models_package(models_dir) as package:
            sys.modules.pop(f"{package}.{name}", None)  # a changed model file is re-read
            model = importlib.import_module(f"{package}.{name}").define()
    except ModelError:
        raise
    except Exception as err:
        at = _where_in_models(err, models_dir)
        if _TRUTH_VALUE in str(err):
            raise ModelError(
                f"model '{name}': Python control flow on a symbolic value"
                + (f" at {at}" if at else "") + ": an `if`, `while`, `and`/`or`/`not`, "
                "`min`/`max` or comparison chain needs a number, but a model's inputs, "
                "states and parameters are CasADi symbols evaluated later, at every step. "
                "Use ca.if_else(cond, a, b), ca.fmin/ca.fmax, ca.logic_and/ca.logic_or "
                "(or ctrl_util.clamp) instead") from None
        if isinstance(err, ModuleNotFoundError) and (err.name or "").startswith(
                "cyclo_cosim.fmu_build"):
            raise BuildError(f"model '{name}' ({models_dir / name}.py): it imports "
                             f"{err.name}, which is cyclo_cosim.toolchain now: write "
                             "'from cyclo_cosim.toolchain.model import Model'" +
                             (f" (at {at})" if at else "")) from None
        raise BuildError(f"model '{name}' ({models_dir / name}.py): {type(err).__name__}: "
                         f"{err}" + (f" (at {at})" if at else "")) from err
    try:
        model.project_units = _units.project_units(models_dir)
    except _units.UnitError as err:
        raise BuildError(str(err)) from None
    if not isinstance(model, Model):
        raise BuildError(f"model '{name}': define() returned {type(model).__name__}, not Model")
    if model.name != name:
        raise BuildError(f"model '{name}': define() returned a model named '{model.name}'; "
                         "the file name and the model name must agree")
    return model.check()


def import_module(name: str, models_dir: Path | None = None):
    """``models_src.NAME`` of the project's models folder (not whatever ``models_src`` the
    current directory or ``sys.path`` would offer); ImportError when it has no such module."""
    models_dir = Path(models_dir or paths.MODELS_DIR)
    if not (models_dir / f"{name}.py").is_file():
        raise ImportError(f"{models_dir / name}.py: no such model module")
    with _models_package(models_dir) as package:
        return importlib.import_module(f"{package}.{name}")


def _zip_atomic(files: dict[str, bytes], target: Path, comment: str) -> None:
    with atomic_path(target) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for arcname in sorted(files):
            info = zipfile.ZipInfo(arcname, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, files[arcname])
        z.comment = comment.encode()


def _texts(model: Model, gen: codegen.Generated, fmi: int, guid: str, workdir: Path) -> dict:
    """The FMU's files other than the binary: archive name -> bytes."""
    name = model.name
    wrapper = f"{name}_fmi{fmi}.c"
    sources = [wrapper, f"{name}_casadi.c"]
    ctx = render.context(model, gen, guid, sources)
    files = {"modelDescription.xml": render.render(f"modelDescription{fmi}.xml.j2",
                                                   ctx).encode(),
             f"sources/{wrapper}": render.render(f"fmi{fmi}.c.j2", ctx).encode()}
    for f in (f"{name}_casadi.c", f"{name}_casadi.h"):
        files[f"sources/{f}"] = (workdir / "casadi" / f).read_bytes()
    if fmi == 3:
        files["sources/buildDescription.xml"] = render.render("buildDescription.xml.j2",
                                                              ctx).encode()
    return files


_NO_GUID = "{00000000-0000-0000-0000-000000000000}"


def _package(model: Model, gen: codegen.Generated, fmi: int, key: str, workdir: Path,
             target: Path, force: bool = False, sources: str = "") -> bool:
    """Render, compile and zip one FMU for one FMI version; False when the FMU at ``target``
    already has exactly this content (it is only re-keyed)."""
    name = model.name
    digest = content_digest(fmi, _texts(model, gen, fmi, _NO_GUID, workdir))
    if force or fmu_digest(target) != digest:
        guid = "{" + str(uuid.UUID(digest[:32])) + "}"
        files = _texts(model, gen, fmi, guid, workdir)
        src = workdir / f"fmi{fmi}"
        src.mkdir()
        for arc, data in files.items():
            if arc.startswith("sources/"):
                (src / arc[len("sources/"):]).write_bytes(data)
        lib = src / f"{name}.so"
        compile_shared([src / f"{name}_fmi{fmi}.c", src / f"{name}_casadi.c"],
                       [fmi_headers(), src], lib, f"model '{name}' (FMI {fmi})")
        files[f"binaries/{PLATFORM[fmi]}/{name}.so"] = lib.read_bytes()
        _zip_atomic(files, target, digest)
        built = True
    else:
        built = False
    # key, content digest, and the model's own sources (what --no-build compares)
    write_atomic(key_path(target), f"{key}\n{digest}\n{sources}\n".encode() if sources else
                 f"{key}\n{digest}\n".encode())
    return built


def _timed(fn, *args):
    import time
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


def build(names: list[str] | None = None, fmi_versions=(2, 3), models_dir: Path | None = None,
          fmu_dir: Path | None = None, force: bool = False, jobs: int = 2,
          announce=None) -> list[BuildResult]:
    """Build (or keep, when current) ``fmus/fmiN/NAME.fmu`` for each name and version.
    ``announce(text)``: told before each model is generated (a run that builds on first use
    says so instead of going silent for seconds)."""
    import time
    models_dir = Path(models_dir or paths.MODELS_DIR)
    fmu_dir = Path(fmu_dir or paths.FMU_DIR)
    available = discover(models_dir)
    names = list(names) if names else available
    unknown = [n for n in names if n not in available]
    if unknown:
        raise BuildError(f"no model named {', '.join(unknown)} in {models_dir} "
                         f"(models: {', '.join(available)})")
    results, jobs_todo = [], []
    for name in names:
        todo = []
        for fmi in fmi_versions:
            target = paths.fmu_path(name, fmi, fmu_dir)
            key = source_key(name, fmi, models_dir)
            if not force and is_current(target, key):
                results.append(BuildResult(name, fmi, target, False))
            else:
                todo.append((fmi, key, target))
        if todo:
            jobs_todo.append((name, todo))

    # CasADi work (and importing models) stays in this thread; gcc runs in parallel.
    with tempfile.TemporaryDirectory(prefix="cyclo-build-") as tmp, \
            ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = []
        for name, todo in jobs_todo:
            if announce is not None:
                announce(f"building {', '.join(str(t) for _, _, t in todo)} from "
                         f"{models_dir / name}.py (new or changed model) ...")
            t0 = time.perf_counter()
            model = load_model(name, models_dir)
            fns = codegen.make_functions(model)
            gen = codegen.structure(model, fns)
            work = Path(tmp) / name
            codegen.generate_c(model, fns, work / "casadi")
            t_gen = (time.perf_counter() - t0) / len(todo)
            for fmi, key, target in todo:
                futures.append((name, fmi, target, t_gen, pool.submit(
                    _timed, _package, model, gen, fmi, key, work, target, force,
                    model_sources_hash(name, models_dir))))
        for name, fmi, target, t_gen, fut in futures:
            built, seconds = fut.result()
            results.append(BuildResult(name, fmi, target, built, t_gen + seconds))
    return results


def build_model(model: Model, fmi: int, target: Path) -> Path:
    """Build an FMU from a ``Model`` made in memory, not from ``models_src`` (for generated
    FMUs such as export-ssp's input table); same toolchain, same content digest."""
    model.check()
    fns = codegen.make_functions(model)
    gen = codegen.structure(model, fns)
    with tempfile.TemporaryDirectory(prefix="cyclo-build-") as tmp:
        codegen.generate_c(model, fns, Path(tmp) / "casadi")
        _package(model, gen, fmi, "in-memory", Path(tmp), Path(target), force=True)
    return Path(target)


def ensure_built(fmu: Path, build_stale: bool = True) -> bool:
    """Make sure a toolchain-built ``fmu`` (``toolchain_model``) is the build of its model's
    current sources: build it when missing or stale, or (``build_stale=False``, the CLI's
    ``--no-build``) refuse it with a ``BuildError`` naming the model. An edited model never
    runs with its old binary.

    Returns True when the path is a toolchain FMU (now current); False for any other FMU,
    which is used as it is.
    """
    found = toolchain_model(fmu)
    if found is None:
        return False
    name, fmi, models_dir, fmu_dir = found
    if build_stale:
        build([name], (fmi,), models_dir=models_dir, fmu_dir=fmu_dir, announce=_announce)
        return True
    check_current(name, fmi, models_dir, fmu_dir)
    return True


def _announce(text):
    """A build during a run: a line on the CLI's stderr unless -q, and INFO in the log file
    (the build command prints its own lines)."""
    import logging

    from .. import log
    logging.getLogger("cyclo_cosim.build").info(text)
    if log.console_shows(logging.WARNING):
        print(text, file=sys.stderr, flush=True)


__all__ = ["build", "build_model", "ensure_built", "toolchain_model", "discover", "BuildError", "CompileError", "ModelError"]
