"""Where the project's models, scenarios, FMUs and golden references live.

A *project* is a directory with the repository's layout::

    models_src/      model definitions (``define() -> Model``) and their shared code
    scenarios/       scenario files
    fmus/fmi2|fmi3/  build output
    tests/golden/    golden reference tables

The active project is, in this order of precedence:

1. ``--project DIR`` on the command line, or the ``CYCLO_COSIM_ROOT`` environment variable;
2. the source checkout this package runs from (an editable install: the checkout holds
   ``pyproject.toml`` and ``models_src/`` two levels above this file);
3. the default project bundled in the installed package (``cyclo_cosim/default_project``,
   found through ``importlib.resources``). It is read-only in principle, so its FMUs are
   built into a per-user cache (``$XDG_CACHE_HOME/cyclo-cosim/fmus/<version>``) and a
   scenario's reference to ``<project>/fmus/...`` is read as that cache (``Project.fmu_file``).

Nothing here depends on the current directory. The module-level names (``ROOT``,
``MODELS_DIR``, ``FMU_DIR``, ``SCENARIO_DIR``, ``GOLDEN_DIR``) follow ``use()``; read them at
call time (``paths.FMU_DIR``), not at import time (``from .paths import FMU_DIR``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from . import __version__

ENV_ROOT = "CYCLO_COSIM_ROOT"
_SOURCE_ROOT = Path(__file__).resolve().parents[2]


def user_cache() -> Path:
    """Per-user cache of built artefacts (C kernel, FMUs of the bundled project)."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "cyclo-cosim"


@dataclass(frozen=True)
class Project:
    root: Path
    kind: str  # "explicit" (--project / CYCLO_COSIM_ROOT) | "checkout" | "bundled"
    fmu_dir: Path

    @property
    def models_dir(self) -> Path:
        return self.root / "models_src"

    @property
    def scenario_dir(self) -> Path:
        return self.root / "scenarios"

    @property
    def golden_dir(self) -> Path:
        return self.root / "tests" / "golden"

    def fmu_file(self, path) -> Path:
        """``path`` with ``<root>/fmus/...`` read as this project's FMU directory.

        Scenarios name FMUs relative to themselves (``../fmus/fmi2/x.fmu``); for the bundled
        project that lands inside the installed package, whose FMUs live in the user cache.
        """
        path = Path(path)
        if self.fmu_dir == self.root / "fmus":
            return path
        try:
            rel = path.resolve().relative_to((self.root / "fmus").resolve())
        except ValueError:
            return path
        return self.fmu_dir / rel

    def problems(self) -> list[str]:
        """Why ``root`` is not usable as a project (empty when it is)."""
        if not self.root.is_dir():
            return [f"{self.root}: no such directory"]
        if not any((self.root / d).is_dir() for d in ("models_src", "scenarios", "fmus")):
            return [f"{self.root}: not a cyclo-cosim project (it has none of models_src/, "
                    "scenarios/, fmus/)"]
        return []


def bundled_root() -> Path:
    return Path(str(resources.files("cyclo_cosim") / "default_project"))


def _is_checkout(root: Path) -> bool:
    return (root / "pyproject.toml").is_file() and (root / "models_src").is_dir()


def find(root=None) -> Project:
    """The project for ``root`` (None: environment, then checkout, then bundled)."""
    root = root or os.environ.get(ENV_ROOT)
    if root:
        root = Path(root).expanduser().resolve()
        return Project(root, "explicit", root / "fmus")
    if _is_checkout(_SOURCE_ROOT):
        return Project(_SOURCE_ROOT, "checkout", _SOURCE_ROOT / "fmus")
    return Project(bundled_root(), "bundled", user_cache() / "fmus" / __version__)


def use(root=None) -> Project:
    """Make the project at ``root`` the active one (also for child processes)."""
    global _PROJECT, ROOT, MODELS_DIR, FMU_DIR, SCENARIO_DIR, GOLDEN_DIR
    _PROJECT = find(root)
    if root:
        os.environ[ENV_ROOT] = str(_PROJECT.root)
    ROOT, MODELS_DIR, FMU_DIR = _PROJECT.root, _PROJECT.models_dir, _PROJECT.fmu_dir
    SCENARIO_DIR, GOLDEN_DIR = _PROJECT.scenario_dir, _PROJECT.golden_dir
    return _PROJECT


def project() -> Project:
    """The active project."""
    return _PROJECT


def fmu_path(name: str, fmi: int = 2, fmu_dir: Path | None = None) -> Path:
    """The built FMU of model ``name`` for FMI version ``fmi`` (2 or 3)."""
    return Path(fmu_dir or FMU_DIR) / f"fmi{fmi}" / f"{name}.fmu"


_PROJECT: Project
ROOT: Path
MODELS_DIR: Path
FMU_DIR: Path
SCENARIO_DIR: Path
GOLDEN_DIR: Path
use()
