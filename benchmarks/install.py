"""Mission simulate time under different installs of cyclo-cosim (e.g. wheel vs editable).

    .venv/bin/python benchmarks/install.py --venv .venv --venv /tmp/wheel-venv [--repeat 5]

For each venv, a child process of that venv's python loads the project's mission scenario
(whichever project that install finds: the checkout for an editable install, the bundled
project for a wheel; FMUs are built first if missing) and runs ``simulate`` with the C kernel
``--repeat`` times, runs of the venvs interleaved so that machine noise hits them alike. Rows:
the install (package location, project kind), the executor that ran, best and median
stepping-loop time, best whole-run time (unzip, init, teardown). The ratio row divides each
venv's best stepping time by the first venv's.
"""
import argparse
import json
import statistics
import subprocess
from pathlib import Path

CHILD = r"""
import json, os, sys
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
import cyclo_cosim
from cyclo_cosim import paths, scenario
from cyclo_cosim.master import simulate
sc = scenario.load(paths.SCENARIO_DIR / "mission.toml")
out = []
for _ in range(int(sys.argv[1])):
    r = simulate(sc.system, kernel="c", models=sc.resolved.models)
    assert r.status == "ok", r.failure
    out.append({"step_time": r.step_time, "wall_time": r.wall_time, "executor": r.executor["name"],
                "steps": r.steps})
print(json.dumps({"package": os.path.dirname(cyclo_cosim.__file__),
                  "project": paths.project().kind, "runs": out}))
"""


def run(venv, n):
    proc = subprocess.run([str(Path(venv).resolve() / "bin" / "python"), "-c", CHILD, str(n)],
                          capture_output=True, text=True, timeout=1800, cwd="/")
    if proc.returncode:
        raise SystemExit(f"{venv}: {proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--venv", action="append", required=True, help="a venv (repeatable)")
    ap.add_argument("--repeat", type=int, default=5, help="mission runs per venv per round")
    ap.add_argument("--rounds", type=int, default=2, help="interleaved rounds")
    args = ap.parse_args()
    for v in args.venv:  # warm-up: build FMUs / compile the kernel if missing
        run(v, 1)
    res = {v: None for v in args.venv}
    for _ in range(args.rounds):
        for v in args.venv:
            r = run(v, args.repeat)
            if res[v] is None:
                res[v] = r
            else:
                res[v]["runs"] += r["runs"]
    steps = res[args.venv[0]]["runs"][0]["steps"]
    print(f"mission, {steps} steps, C kernel requested, {args.rounds} x {args.repeat} runs "
          f"per venv (interleaved), one core\n")
    print(f"| {'venv':28s} | {'project':8s} | {'executor':8s} | {'best step (s)':>13s} | "
          f"{'median (s)':>10s} | {'best whole (s)':>14s} | {'ratio':>5s} |")
    print(f"|{'-' * 30}|{'-' * 10}|{'-' * 10}|{'-' * 15}|{'-' * 12}|{'-' * 16}|{'-' * 7}|")
    base = None
    for v in args.venv:
        runs = res[v]["runs"]
        best = min(r["step_time"] for r in runs)
        base = base or best
        execs = ",".join(sorted({r["executor"] for r in runs}))
        print(f"| {v[-28:]:28s} | {res[v]['project']:8s} | {execs:8s} | {best:13.3f} | "
              f"{statistics.median(r['step_time'] for r in runs):10.3f} | "
              f"{min(r['wall_time'] for r in runs):14.3f} | {best / base:5.2f} |")
    for v in args.venv:
        print(f"\n{v}: package {res[v]['package']}")


if __name__ == "__main__":
    main()
