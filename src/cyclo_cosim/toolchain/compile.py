"""Compile an FMU's C sources into its shared library with the system C compiler.

Only the FMI functions are exported: the wrapper is built with ``-fvisibility=hidden`` and
CasADi's ``CASADI_SYMBOL_EXPORT`` is defined empty, so the generated ``casadi_*`` helpers of
two FMUs loaded into one process can never collide.
"""
from __future__ import annotations

import os
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

from ..errors import BuildError

CC = os.environ.get("CC", "gcc")
CFLAGS = ["-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=",
          "-Wall", "-Wno-unused-variable", "-Wno-unused-function", "-Wno-unused-but-set-variable"]


class CompileError(BuildError):
    """The C compiler failed; the message carries its full output."""


@lru_cache(maxsize=1)
def fmi_headers() -> Path:
    """FMI 2/3 headers shipped in the fmpy wheel."""
    import fmpy
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").exists():
        raise CompileError(f"FMI headers not found in {path}")
    return path


@lru_cache(maxsize=1)
def compiler_version() -> str:
    if not shutil.which(CC):
        raise CompileError(f"C compiler '{CC}' not found (install gcc, or set CC)")
    return subprocess.run([CC, "--version"], capture_output=True, text=True).stdout.split("\n")[0]


def compile_shared(sources: list[Path], include: list[Path], output: Path, what: str) -> None:
    """gcc ... -o output; raises CompileError with the compiler's output on failure."""
    compiler_version()
    cmd = [CC, *CFLAGS, *[f"-I{p}" for p in include], *map(str, sources), "-lm",
           "-o", str(output)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CompileError(f"{what}: C compilation failed (exit {proc.returncode}):\n"
                           f"$ {' '.join(cmd)}\n{proc.stderr.strip()}")
