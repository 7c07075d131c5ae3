"""Where the project's models, FMUs and scenarios live.

The package is installed editable from the repository, so the repository root is found from this
file; ``CYCLO_COSIM_ROOT`` points elsewhere (for example a copy of the models).
"""
import os
from pathlib import Path

ROOT = Path(os.environ.get("CYCLO_COSIM_ROOT", Path(__file__).resolve().parents[2]))
MODELS_DIR = ROOT / "models_src"
FMU_DIR = ROOT / "fmus"
SCENARIO_DIR = ROOT / "scenarios"


def fmu_path(name: str, fmi: int = 2, fmu_dir: Path | None = None) -> Path:
    """The built FMU of model ``name`` for FMI version ``fmi`` (2 or 3)."""
    return Path(fmu_dir or FMU_DIR) / f"fmi{fmi}" / f"{name}.fmu"
