"""``cyclo-cosim build [--fmi 2|3|both] [NAME ...]``: models_src/NAME.py -> fmus/fmiN/NAME.fmu."""


def register(sub):
    p = sub.add_parser("build", help="build FMUs from models_src/ (only what changed)",
                       description=__doc__)
    p.add_argument("names", nargs="*", metavar="NAME", help="models to build (default: all)")
    p.add_argument("--fmi", choices=["2", "3", "both"], default="both",
                   help="FMI version(s) to build (default: both)")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.add_argument("-j", "--jobs", type=int, default=2, help="parallel compiler jobs")
    p.set_defaults(func=run)


def run(args):
    from ..errors import CliError
    from ..toolchain.build import BuildError, CompileError, ModelError, build
    versions = (2, 3) if args.fmi == "both" else (int(args.fmi),)
    try:
        results = build(args.names or None, versions, force=args.force, jobs=args.jobs)
    except (BuildError, ModelError, CompileError) as err:
        raise CliError(str(err)) from None
    for r in results if not getattr(args, "quiet", 0) else ():  # -q: errors only
        what = f"built in {r.seconds:.2f} s" if r.built else "up to date"
        print(f"{r.path}  {what}")
    return 0
