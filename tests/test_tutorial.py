"""docs/tutorial.md runs as written: its `sh` blocks, in order, in one shell in a temporary
directory (init, build, validate, plan, run, report, PID swap, compare-runs, golden add + the
project's own pytest, a 3-run sweep). A command that fails fails the test with its output."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

TUTORIAL = Path(__file__).resolve().parents[1] / "docs" / "tutorial.md"


def shell_blocks(text):
    return re.findall(r"^```sh\n(.*?)^```", text, flags=re.S | re.M)


def test_tutorial_commands_run_end_to_end(tmp_path):
    blocks = shell_blocks(TUTORIAL.read_text())
    assert len(blocks) >= 10
    script = "set -euo pipefail\n" + "\n".join(blocks)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    env.pop("CYCLO_COSIM_ROOT", None)
    proc = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    root = tmp_path / "motor"
    # what the tutorial says came out
    assert "ctrl.u -> plant.v  sample-and-hold" in proc.stdout
    steps = pd.read_csv(root / "results/pi_report/steps.csv")
    assert list(steps["to"]) == [1.0, 0.5] and (steps["settling_time"] < steps["window"]).all()
    cmp = pd.read_csv(root / "results/pi_vs_pid/comparison.csv", index_col="metric")
    assert list(cmp.columns) == ["PI", "PID"]
    assert (root / "tests/golden/step.csv").is_file()
    assert "2 passed" in proc.stdout  # the project's tests, golden included
    summary = pd.read_csv(root / "results/sweep_J/summary.csv")
    assert list(summary["status"]) == ["ok"] * 3
    # more inertia, slower: the speed reached after 1 s falls with J
    assert summary["plant.w.final"].is_monotonic_decreasing
