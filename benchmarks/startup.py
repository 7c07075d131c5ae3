"""Start-up benchmark: whole processes of cyclo-cosim against fmpy, in alternation.

    .venv/bin/python benchmarks/startup.py [--runs 5]

Pairs of commands, each process timed from outside (wall clock from start to reaping; peak
RSS = the reaped child's ``ru_maxrss``), A and B started in turn (A B A B ...) so that a drift
of the machine's speed hits both alike; the ratio is taken pair by pair and its median shown:

* ``cyclo-cosim --version`` vs ``fmpy --version``;
* ``cyclo-cosim --help`` vs ``fmpy --help``;
* a single-FMU run, ``cyclo-cosim run demo_lag.fmu --stop 10 --step 0.02 -q --no-build``
  vs ``fmpy simulate demo_lag.fmu --stop-time 10 --output-interval 0.02`` (both write a CSV).

Goals (issue 23): ``--version`` and ``--help`` <= 0.4 s and <= 60 MB; a single-FMU run
<= 1.5x ``fmpy simulate``. The demo FMUs must be built (``cyclo-cosim build demo_lag``).
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def tool(name):
    path = BIN / name
    return str(path) if path.exists() else name


def measure(cmd):
    """(wall s, peak RSS MB) of one process running ``cmd``; exits on a failed command."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    err = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{err}")
    return wall, ru.ru_maxrss / 1024


def pairs(tmp):
    fmu = str(ROOT / "fmus" / "fmi2" / "demo_lag.fmu")
    cc, fm = tool("cyclo-cosim"), tool("fmpy")
    return [
        ("--version", [cc, "--version"], [fm, "--version"]),
        ("--help", [cc, "--help"], [fm, "--help"]),
        ("run demo_lag.fmu 10 s", [cc, "run", fmu, "--stop", "10", "--step", "0.02", "-q",
                                   "--no-build", "-o", str(tmp / "cc.csv")],
         [fm, "simulate", fmu, "--stop-time", "10", "--output-interval", "0.02",
          "--output-file", str(tmp / "fmpy.csv")]),
    ]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="pairs per command (after 1 warm-up)")
    args = ap.parse_args()
    if not (ROOT / "fmus" / "fmi2" / "demo_lag.fmu").is_file():
        raise SystemExit("build the demo FMU first: cyclo-cosim build demo_lag")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, a, b in pairs(Path(d)):
            measure(a), measure(b)  # warm-up: file cache, the FMU check cache
            ta, tb, ma, mb = [], [], [], []
            for _ in range(args.runs):
                for cmd, ts, ms in ((a, ta, ma), (b, tb, mb)):
                    t, m = measure(cmd)
                    ts.append(t)
                    ms.append(m)
            ratio = statistics.median(x / y for x, y in zip(ta, tb))
            rows.append((name, statistics.median(ta), statistics.median(ma),
                         statistics.median(tb), statistics.median(mb), ratio))
    print(f"median of {args.runs} alternating pairs (whole processes)")
    print(f"{'command':24s} {'cyclo-cosim s':>13s} {'MB':>6s} {'fmpy s':>8s} {'MB':>6s} "
          f"{'time ratio':>10s}")
    for name, t1, m1, t2, m2, r in rows:
        print(f"{name:24s} {t1:13.3f} {m1:6.1f} {t2:8.3f} {m2:6.1f} {r:10.2f}")


if __name__ == "__main__":
    main()
