"""The installed tool: a wheel in a fresh venv, run from an empty directory outside the checkout.

The wheel is built from this checkout (``pip wheel``) and installed without dependencies into a
new venv whose ``.pth`` file points at this venv's site-packages for casadi, fmpy, numpy, ...
(only the dependencies: the editable install's finder is not activated that way). Per-user
caches (C kernel, FMUs of the bundled project) go to a temporary ``XDG_CACHE_HOME``.
"""
import hashlib
import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)

REPO = Path(__file__).resolve().parents[1]
CHAIN = ["demo_oscillator", "demo_gain", "demo_lag", "demo_integrator"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w",
                           str(out), str(REPO)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    (whl,) = out.glob("cyclo_cosim-*.whl")
    return whl


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory):
    """(run(args, cwd, **env) -> CompletedProcess, cache dir) of the wheel in a fresh venv."""
    root = tmp_path_factory.mktemp("venv")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; "
                                "print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-deps", str(wheel)], check=True, timeout=120)
    cache = root / "cache"

    def run(*args, cwd, **env):
        e = {k: v for k, v in os.environ.items() if k not in ("CYCLO_COSIM_ROOT", "PYTHONPATH")}
        e.update(XDG_CACHE_HOME=str(cache), **env)
        return subprocess.run([str(venv / "bin" / "cyclo-cosim"), *map(str, args)], cwd=cwd,
                              env=e, capture_output=True, text=True, timeout=300)

    return run, cache / "cyclo-cosim"


def test_wheel_carries_the_kernel_source_and_the_default_project(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "cyclo_cosim/master/kernel.c" in names
    for f in ("models_src/fsm.py", "models_src/parameters.toml", "scenarios/mission.toml",
              "scenarios/examples/demo_chain.toml", "tests/golden/mission.json"):
        assert f"cyclo_cosim/default_project/{f}" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    tracked = subprocess.run(["git", "ls-files", "models_src", "scenarios", "tests/golden"],
                             cwd=REPO, capture_output=True, text=True).stdout.split()
    assert {f"cyclo_cosim/default_project/{f}" for f in tracked} <= names
    data = subprocess.run(["git", "ls-files", "src/cyclo_cosim"], cwd=REPO, capture_output=True,
                          text=True).stdout.split()  # templates, kernel.c, SSP schemas, ...
    assert {f[len("src/"):] for f in data} <= names


def test_installed_tool_runs_a_copied_scenario_from_an_empty_directory(installed, tmp_path,
                                                                      demo):
    run, cache = installed
    cwd = tmp_path / "empty"
    cwd.mkdir()
    v = run("--version", cwd=cwd)
    assert v.returncode == 0 and v.stdout.startswith("cyclo-cosim ")
    where = run("where", cwd=cwd)
    assert "(bundled)" in where.stdout and str(REPO) not in where.stdout
    fmus = Path(run("where", "fmus", cwd=cwd).stdout.strip())
    scen = Path(run("where", "scenarios", cwd=cwd).stdout.strip())
    assert fmus.is_relative_to(cache)
    text = (scen / "examples" / "demo_chain.toml").read_text().replace("../../fmus", str(fmus))
    (cwd / "chain.toml").write_text(text.replace("stop = 2.0", "stop = 0.2"))
    proc = run("run", "chain.toml", "-o", "out/chain.csv", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    side = json.loads((cwd / "out" / "chain.json").read_text())
    assert side["status"] == "ok" and side["executor"]["name"] == "c"
    assert list(cache.glob("kernel-*.so")), "the C kernel is compiled from the packaged source"
    # FMUs built from the installed package are the checkout's, byte for byte
    for name in CHAIN:
        built = fmus / "fmi2" / f"{name}.fmu"
        assert hashlib.sha256(built.read_bytes()).hexdigest() == \
            hashlib.sha256(demo(name).read_bytes()).hexdigest(), name
    assert sorted(os.listdir(cwd)) == ["chain.toml", "out"]  # nothing else written here
    golden = run("golden", "list", cwd=cwd)  # the bundled references are found
    assert golden.returncode == 0 and "mission" in golden.stdout and "stored" in golden.stdout


def test_installed_tool_with_a_project_directory(installed, tmp_path):
    run, _ = installed
    proj = tmp_path / "proj"
    (proj / "models_src").mkdir(parents=True)
    (proj / "scenarios").mkdir()
    (proj / "models_src" / "__init__.py").write_text("")
    (proj / "models_src" / "twice.py").write_text(
        (REPO / "models_src" / "demo_gain.py").read_text().replace('"demo_gain"', '"twice"'))
    (proj / "scenarios" / "s.toml").write_text(
        '[run]\nstop = 0.1\nstep = 0.01\n[instances.g]\nfmu = "../fmus/fmi2/twice.fmu"\n'
        'parameters = { k = 2.0 }\n')
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    proc = run("--project", proj, "run", proj / "scenarios" / "s.toml", "-o", "r.csv", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    assert (proj / "fmus" / "fmi2" / "twice.fmu").is_file()
    env = run("where", "models", cwd=cwd, CYCLO_COSIM_ROOT=str(proj))
    assert env.stdout.strip() == str(proj / "models_src")
    bad = run("--project", tmp_path / "nothing", "where", cwd=cwd)
    assert bad.returncode == 2 and "no such directory" in bad.stderr
