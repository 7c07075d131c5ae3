"""Ctrl-C latency: seconds from SIGINT to the exit of ``cyclo-cosim run`` (mission, C kernel).

    .venv/bin/python benchmarks/interrupt_latency.py [--repeat N]

A long mission is started; SIGINT is sent at several moments into its stepping loop; each row
is the time until the process has exited (exit code 130), including the teardown of every
FMU and the removal of the unpacked files. Goal: <= 0.2 s. The C stepping loop cannot see a
signal, so this measures how long one call into it (a chunk of steps) lasts.
"""
import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cyclo_cosim import paths


def one(delay, out):
    cmd = [sys.executable, "-m", "cyclo_cosim.cli", "run", str(paths.SCENARIO_DIR / "mission.toml"),
           "--set", "run.stop=14400", "--no-build", "-q", "-o", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(delay)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    return time.perf_counter() - t0, proc.returncode


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3, help="interrupts per delay")
    args = ap.parse_args()
    print(f"| {'SIGINT after (s)':>16s} | {'latency (s)':>11s} | {'exit':>4s} |")
    print(f"|{'-' * 18}|{'-' * 13}|{'-' * 6}|")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for delay in (3.0, 6.0, 9.0):
            for _ in range(args.repeat):
                lat, rc = one(delay, Path(tmp) / "r.csv")
                worst = max(worst, lat)
                print(f"| {delay:16.1f} | {lat:11.3f} | {rc:4d} |")
    print(f"\nworst latency {worst:.3f} s (goal <= 0.2 s: {'met' if worst <= 0.2 else 'NOT met'})")


if __name__ == "__main__":
    main()
