"""``cyclo-cosim golden update|check|list [NAME ...]``: golden reference tables (tests/golden/).

update  rerun the references' scenarios and rewrite tests/golden/NAME.csv + NAME.json (review the
        diff and commit it: a deliberate change of the expected outputs);
check   rerun and compare against the stored references (exit 1 when one fails);
list    the references, their scenarios, signals and tolerances.
"""


def register(sub):
    p = sub.add_parser("golden", help="regenerate / check the golden reference tables",
                       description=__doc__)
    p.add_argument("action", choices=["update", "check", "list"])
    p.add_argument("names", nargs="*", metavar="NAME", help="references (default: all)")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="check: where reruns and reports go (default: results/golden_check)")
    p.set_defaults(func=run)


def run(args):
    from pathlib import Path

    from .. import golden
    names = golden.names(args.names)
    if args.action == "list":
        for n in names:
            r = golden.REFERENCES[n]
            have = "stored" if golden.golden_csv(n).is_file() else "missing"
            print(f"{n:12s} {have:8s} {r.scenario}  rtol={r.rtol:g} atol={r.atol:g}  "
                  f"{' '.join(r.sets + ['--swap ' + s for s in r.swaps])}\n"
                  f"{'':12s} {r.description}; signals: {', '.join(r.signals)}")
        return 0
    if args.action == "update":
        golden.update(names)
        return 0
    out = Path(args.output or "results/golden_check")
    failed = 0
    for n in names:
        cmp = golden.check(n, out)
        w = cmp.worst
        print(f"{n}: {'PASS' if cmp.passed else 'FAIL'} (worst {w.signal}: max dev/band "
              f"{w.max_ratio:.3g}) report: {out / (n + '.compare') / 'report.md'}")
        failed += not cmp.passed
    return 1 if failed else 0
