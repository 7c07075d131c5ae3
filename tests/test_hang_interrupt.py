"""An FMU that hangs inside doStep (models_src/fault_hang.py: an endless loop in C) is still
ended by a SIGTERM or a second Ctrl-C within a second, without ``--timeout``: the run is
abandoned with the failed sidecar a ``--timeout`` leaves, and the unpacked FMU is removed.

Before cli/interrupts.py every signal was only noted by Python and never handled, as the
main thread never came back from the FMU call."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cyclo_cosim import paths

SCENARIO = """
[run]
stop = 1.0
step = 0.01
[instances.f]
fmu = "{fmu}"
parameters = {{ t_fault = 0.05 }}
"""


@pytest.fixture(scope="module")
def hang_fmu():
    from cyclo_cosim.toolchain.build import build

    build(["fault_hang"], (2,))
    return paths.fmu_path("fault_hang", 2)


def hung_run(tmp_path, hang_fmu):
    """A run whose main thread is inside the endless doStep (seen as a busy process)."""
    sc = tmp_path / "hang.toml"
    sc.write_text(SCENARIO.format(fmu=hang_fmu))
    out = tmp_path / "r.csv"
    out.write_text("stale result of an earlier run\n")
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    env = dict(os.environ, TMPDIR=str(tmp))

    def default_sigint():  # a background pytest would hand SIGINT on as ignored
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    proc = subprocess.Popen([sys.executable, "-m", "cyclo_cosim.cli", "run", sc, "-o", out,
                             "-q", "--no-build"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=default_sigint)
    t_end = time.monotonic() + 60
    while not any(tmp.rglob("*.so")):  # unpacked: about to step
        assert proc.poll() is None and time.monotonic() < t_end, proc.communicate()
        time.sleep(0.02)
    time.sleep(1.0)  # t_fault = 0.05 s of 1 s: long since inside the endless loop
    assert proc.poll() is None
    return proc, out, tmp


def leftovers(tmp):
    return [p for p in tmp.rglob("*") if p.is_file()]


@pytest.mark.parametrize("signals, code", [
    ([signal.SIGTERM], 128 + signal.SIGTERM),
    ([signal.SIGINT, signal.SIGINT], 130),
])
def test_hung_fmu_call_is_abandoned_within_a_second(tmp_path, hang_fmu, signals, code):
    proc, out, tmp = hung_run(tmp_path, hang_fmu)
    for s in signals[:-1]:
        proc.send_signal(s)
        time.sleep(0.3)
    t0 = time.monotonic()
    proc.send_signal(signals[-1])
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    latency = time.monotonic() - t0
    assert proc.returncode == code, err
    assert latency < 1.0, f"answered after {latency:.2f} s"
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["status"] == "failed"
    assert side["failure"]["reason"].startswith("interrupted:"), side["failure"]
    assert not out.exists()  # the stale CSV must not sit beside a sidecar of another run
    assert "abandon" in err
    assert leftovers(tmp) == []


def test_a_first_ctrl_c_says_that_a_second_one_ends_the_run(tmp_path, hang_fmu):
    proc, out, tmp = hung_run(tmp_path, hang_fmu)
    try:
        proc.send_signal(signal.SIGINT)
        time.sleep(1.6)
        assert proc.poll() is None  # one Ctrl-C alone never abandons a call that may return
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()  # a hung child must not outlive a failed test
    assert "Ctrl-C again" in err and proc.returncode == 130


def test_main_in_process_gives_back_the_callers_signal_handlers(capsys):
    """cli.main() called from Python installs its SIGTERM handler for the call only, and
    no signal watcher (that is for the program: it may end the process)."""
    from cyclo_cosim.cli import main

    def mine(signum, frame):
        pass

    old = signal.signal(signal.SIGTERM, mine)
    try:
        fd_before = signal.set_wakeup_fd(-1)
        signal.set_wakeup_fd(fd_before)
        assert main(["where"]) == 0
        assert signal.getsignal(signal.SIGTERM) is mine
        assert signal.set_wakeup_fd(fd_before) == fd_before  # the wakeup fd is ours again
    finally:
        signal.signal(signal.SIGTERM, old)
