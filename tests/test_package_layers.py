"""The folders are the layers: every import in ``src/cyclo_cosim`` (module level or inside a
function) points from a package to itself or to one below it, so the package graph has no
circle and the engine never reaches the vehicle or the CLI. Read from the source (ast), so an
import added inside a function counts as much as one at the top."""
import ast
from pathlib import Path

import cyclo_cosim

PKG = Path(cyclo_cosim.__file__).parent
# lowest first; a package may import its own modules and those of any package before it
LAYERS = ["foundation", "toolchain", "master", "results", "scenario", "sweep", "vehicle", "cli"]
FOUNDATION = {"errors", "log", "paths", "atomic", "project", "__init__"}


def layer_of(module: str) -> str:
    """'cyclo_cosim.sweep.driver' -> 'sweep'; the top-level modules are the foundation."""
    parts = module.split(".")[1:]
    if not parts or parts[0] in FOUNDATION or parts[0] == "__version__":
        return "foundation"
    if parts[0] == "__main__":
        return "cli"
    return parts[0]


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path):
    """(line, imported module) for every import of cyclo_cosim in the file."""
    mod = module_name(path)
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("cyclo_cosim"):
                for alias in node.names:  # 'from .. import sweep' names a package
                    yield node.lineno, (f"{target}.{alias.name}" if target == "cyclo_cosim"
                                        else target)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("cyclo_cosim"):
                    yield node.lineno, alias.name


def test_every_import_points_down_the_layers():
    assert {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()} \
        == set(LAYERS[1:]), "a new package needs its place in LAYERS"
    upward = []
    for path in sorted(PKG.rglob("*.py")):
        here = layer_of(module_name(path))
        for line, target in imports(path):
            there = layer_of(target)
            if LAYERS.index(there) > LAYERS.index(here):
                upward.append(f"{path.relative_to(PKG)}:{line}: {here} imports {target} ({there})")
    assert not upward, "\n".join(upward)


def test_top_level_holds_only_the_foundation():
    modules = {p.stem for p in PKG.glob("*.py")}
    assert modules == FOUNDATION | {"__main__"}, modules - FOUNDATION


def test_the_master_runs_a_system_without_any_scenario_reader():
    """Importing the master loads nothing of the layers above it (a subprocess: this test
    process has imported everything already)."""
    import subprocess
    import sys
    code = ("import sys, cyclo_cosim.master; "
            "print(sorted({m.split('.')[1] for m in sys.modules "
            "if m.startswith('cyclo_cosim.') and m.count('.') >= 1}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    loaded = set(ast.literal_eval(out))
    assert loaded <= {"master", "errors", "paths", "atomic", "log", "__version__"}, \
        loaded
