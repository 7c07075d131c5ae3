"""``cyclo-cosim init DIR [--plant first_order|dc_motor] [--controller pi|pid]``: a new project.

Writes DIR/models_src/PLANT.py and CONTROLLER.py, DIR/scenarios/step.toml with its reference
table step.ref.csv, DIR/tests/test_step.py (+ conftest.py), a README, a .gitignore and the
project marker DIR/cyclo-cosim.toml (the tool finds the project by it from any directory
inside); they build and pass as generated:

    cyclo-cosim init motor --plant dc_motor --controller pi
    cd motor
    cyclo-cosim run scenarios/step.toml -o results/step.csv && python -m pytest -q tests

DIR must not exist or be empty. Tutorial: docs/tutorial.md.
"""


def register(sub):
    from ..project import CONTROLLERS, PLANTS
    p = sub.add_parser("init", help="scaffold a project: plant, controller, scenario, test",
                       description=__doc__)
    p.add_argument("directory", metavar="DIR")
    p.add_argument("--plant", default="first_order", choices=list(PLANTS),
                   help="plant template (default: first_order)")
    p.add_argument("--controller", default="pi", choices=list(CONTROLLERS),
                   help="controller template (default: pi)")
    p.set_defaults(func=run)


def run(args):
    import os
    import shutil
    from pathlib import Path

    from ..errors import CliError
    from ..project import init

    root = Path(args.directory)
    existed = root.exists()
    parent = root if existed else next(p for p in root.absolute().parents if p.exists())
    if not parent.is_dir():
        raise CliError(f"{root}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise CliError(f"{root}: cannot write in {parent} (permission denied or "
                       "read-only)")
    try:
        written = init(args.directory, args.plant, args.controller)
    except OSError as err:  # a read-only file system, no space: leave no half project
        if existed:
            for child in root.iterdir() if root.is_dir() else ():
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child, ignore_errors=True)
                else:
                    child.unlink(missing_ok=True)
        else:
            shutil.rmtree(root, ignore_errors=True)
        raise CliError(f"{root}: cannot write the project ({err.strerror or err})") \
            from None
    for f in written:
        print(f)
    print(f"\nnext: cd {args.directory} && "
          "cyclo-cosim run scenarios/step.toml -o results/step.csv")
    return 0
