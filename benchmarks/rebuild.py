"""What an edit costs the build: cold build, no-op check, re-key, forced rebuild.

Copies the project's models_src into a temporary directory and builds MODELS (FMI 2) there:

* cold: nothing built yet (CasADi C generation + gcc);
* no change: the source keys match (only files are hashed);
* re-key: a unit appended to units.toml changes every model's source key but no generated
  text: the texts are regenerated, their digest equals the FMU's, nothing is compiled and the
  FMU bytes stay the same (checked);
* forced: ``--force`` (compile everything again).

Prints a Markdown table (seconds, one run each; the machine is noisy).

    python benchmarks/rebuild.py [MODEL ...]
"""
import argparse
import shutil
import tempfile
import time
from pathlib import Path

from cyclo_cosim import paths
from cyclo_cosim.toolchain.build import build

MODELS = ["aerial", "pid_aerial", "mixer_aerial", "fsm", "terrestrial", "pid_terrestrial"]


def timed(**kw):
    t0 = time.perf_counter()
    res = build(fmi_versions=(2,), **kw)
    return time.perf_counter() - t0, sum(r.built for r in res)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="*", default=MODELS)
    names = ap.parse_args().models
    with tempfile.TemporaryDirectory() as tmp:
        models = Path(tmp) / "models_src"
        shutil.copytree(paths.MODELS_DIR, models, ignore=shutil.ignore_patterns("__pycache__"))
        fmus = Path(tmp) / "fmus"
        kw = dict(names=names, models_dir=models, fmu_dir=fmus)
        rows = [("cold build", *timed(**kw))]
        before = {f.name: f.read_bytes() for f in (fmus / "fmi2").glob("*.fmu")}
        rows.append(("no change", *timed(**kw)))
        with open(models / "units.toml", "a") as f:
            f.write('\nbench_unit = { m = 1, factor = 0.3048 }\n')
        rows.append(("re-key (unit added to units.toml)", *timed(**kw)))
        same = before == {f.name: f.read_bytes() for f in (fmus / "fmi2").glob("*.fmu")}
        rows.append(("forced rebuild", *timed(force=True, **kw)))
    print(f"{len(names)} models (FMI 2): {', '.join(names)}\n")
    print("| build | seconds | FMUs compiled |\n|---|---|---|")
    for what, s, n in rows:
        print(f"| {what} | {s:.2f} | {n} |")
    print(f"\nFMU bytes unchanged by the re-key: {same}")


if __name__ == "__main__":
    main()
