"""Bad input on the command line ends in a message that says what is wrong, exit 2, and
nothing written: each case below ended in a traceback, or in a message that named the wrong
cause ("not found", '?', "mxstep steps taken"), or wrote a file first (issue 23).

Every case runs ``cyclo-cosim`` in-process (``cli.main``) on real files: the demo FMUs, the
bundled sweep scenario, copies of a built FMU with one defect.
"""
import os
import sys
import zipfile
from pathlib import Path

import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim import paths
from cyclo_cosim.cli import main

SWEEP = paths.ROOT / "scenarios" / "sweeps" / "faults.toml"
ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0
GOLDEN_NAME = "cli_messages_probe"


def unwritable(tmp_path):
    """A directory path nothing can be written below: a read-only directory, or for root
    (who may write in any directory) a path below /proc."""
    if ROOT_USER:
        return Path("/proc/cyclo-cosim-test/out")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    return d / "out"


def gain_scenario(tmp_path, demo, fmu=None):  # noqa: F811
    return write_scenario(tmp_path, f"""
        [run]
        stop = 0.1
        step = 0.01
        [instances.gain]
        fmu = "{fmu or demo('demo_gain')}"
        """)


def corrupt_fmu(demo, tmp_path):  # noqa: F811
    """demo_gain with bytes of its library's compressed data flipped (tests/test_lifetimes)."""
    bad = tmp_path / "corrupt.fmu"
    with zipfile.ZipFile(demo("demo_gain")) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            zout.writestr(info, zin.read(info))
    raw = bytearray(bad.read_bytes())
    with zipfile.ZipFile(bad) as z:
        so = next(i for i in z.infolist() if i.filename.endswith(".so"))
    pos = so.header_offset + 30 + len(so.filename.encode()) + 100
    raw[pos:pos + 16] = bytes(b ^ 0xFF for b in raw[pos:pos + 16])
    bad.write_bytes(bytes(raw))
    return bad, so.filename


# name -> make(tmp_path, demo) -> (argv, words of the message, paths that must not exist)
def _sweep_out(out):
    return lambda t, d: (["sweep", str(SWEEP), "--param", "fault.gain=1,2", "-q", "-o",
                          str(out(t))], None, [])


def _deep_toml(t, d):
    p = t / "deep.toml"
    p.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    return ["run", str(p), "-o", str(t / "r.csv")], "nested too deeply", [t / "r.csv"]


def _golden(*extra):
    def make(t, d):
        sc = paths.ROOT / "scenarios" / "aerial_step.toml"
        return (["golden", "add", GOLDEN_NAME, str(sc), *extra], None,
                [paths.GOLDEN_DIR / f"{GOLDEN_NAME}.toml", paths.GOLDEN_DIR /
                 f"{GOLDEN_NAME}.csv"])
    return make


def _fmu_as(kind):
    def make(t, d):
        target = "/dev/zero" if kind == "device" else str(t)
        sc = gain_scenario(t, d, target)
        return ["run", str(sc), "-o", str(t / "r.csv")], None, [t / "r.csv"]
    return make


def _log_file(which):
    def make(t, d):
        sc = gain_scenario(t, d)
        log = {"csv": t / "r.csv", "sidecar": t / "r.json", "directory": t,
               "device": Path("/dev/null")}[which]
        return (["run", str(sc), "-o", str(t / "r.csv"), "--log-file", str(log)], None,
                [t / "r.csv"] if which != "csv" else [t / "r.json"])
    return make


def _corrupt(t, d):
    bad, entry = corrupt_fmu(d, t)
    sc = gain_scenario(t, d, bad)
    return ["run", str(sc), "-o", str(t / "r.csv")], f"corrupt zip entry '{entry}'", \
        [t / "r.csv"]


def _robustness_misfit(t, d):
    return (["robustness", str(SWEEP), "--criteria", "mission", "--param", "fault.gain=1,2",
             "-o", str(t / "sw")], None, [t / "sw"])


CASES = {
    "sweep -o /dev/null": (_sweep_out(lambda t: "/dev/null"),
                           "the sweep's output must be a directory"),
    "sweep -o FILE": (_sweep_out(lambda t: (t / "f.txt", (t / "f.txt").write_text("x"))[0]),
                      "f.txt: the sweep's output must be a directory, and this is a file"),
    "sweep -o read-only dir": (_sweep_out(unwritable), "cannot"),
    "sweep --timeout inf": (
        lambda t, d: (["sweep", str(SWEEP), "--param", "fault.gain=1,2", "--timeout", "inf",
                       "-o", str(t / "sw")], None, [t / "sw"]),
        "--timeout must be > 0 and finite, got inf"),
    "run --timeout inf": (
        lambda t, d: (["run", str(gain_scenario(t, d)), "--timeout", "inf", "-o",
                       str(t / "r.csv")], None, [t / "r.csv"]),
        "--timeout must be positive and finite, got inf"),
    "run --real-time 1e-300": (
        lambda t, d: (["run", str(gain_scenario(t, d)), "--real-time", "1e-300", "-o",
                       str(t / "r.csv")], None, [t / "r.csv", t / "r.json"]),
        "--real-time 1e-300: 0.1 s simulated would take 1e+299 s of wall time"),
    "deeply nested TOML": (_deep_toml, None),
    "robustness criteria that do not fit": (
        _robustness_misfit, "--criteria mission: the runs of faults.toml do not record bus.x"),
    "robustness /nonexistent": (
        lambda t, d: (["robustness", str(t / "nonexistent")], None, []),
        "nonexistent: not found"),
    "golden add --decimate -3": (_golden("--signals", "aerial.z", "--decimate", "-3"),
                                 "--decimate -3: must be a positive integer"),
    "golden add --signals time": (_golden("--signals", "time,aerial.z"),
                                  "'time' is always the first column"),
    "golden add duplicated signals": (_golden("--signals", "aerial.z,aerial.z"),
                                      "aerial.z listed more than once"),
    "golden add --rtol nan": (_golden("--signals", "aerial.z", "--rtol", "nan"),
                              "--rtol nan: must be a finite number >= 0"),
    "init on a read-only path": (
        lambda t, d: (["init", str(unwritable(t))], None, []), "cannot"),
    "--set names a variable the FMU lacks": (
        lambda t, d: (["run", str(gain_scenario(t, d)), "--set", "gain.kk=2", "-o",
                       str(t / "r.csv")], None, [t / "r.csv"]),
        "--set gain.kk=2: instance gain's FMU demo_gain.fmu has no variable 'kk' "
        "(closest: k)"),
    "/dev/zero as an FMU": (_fmu_as("device"),
                            "/dev/zero: is not a regular file (a device, FIFO or socket), "
                            "not an FMU file"),
    "a directory as an FMU": (_fmu_as("directory"), "is a directory, not an FMU file"),
    "corrupt zip entry": (_corrupt, None),
    "--log-file is the result CSV": (_log_file("csv"), "is a result file of this run"),
    "--log-file is the sidecar": (_log_file("sidecar"), "is a result file of this run"),
    "--log-file is a directory": (_log_file("directory"), "is a directory"),
    "--log-file is /dev/null": (_log_file("device"), "is not a regular file"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_is_a_message_exit_2_nothing_written(case, demo, tmp_path,  # noqa: F811
                                                       capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default output (results/...) would land here
    make, words = CASES[case]
    argv, own_words, absent = make(tmp_path, demo)
    words = words or own_words
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    assert words in err, err
    for p in absent:
        assert not Path(p).exists(), p
    assert not (tmp_path / "results").exists()


def test_a_nan_derivative_under_cvode_is_named(tmp_path, capsys):
    """CVODE reports only that its corrector failed; the derivative that is NaN is the
    cause (lowpass with tau = 0: x' = (u - x) / 0 = 0/0). An FMU failure: exit 1 with the
    partial results, as for every failed run."""
    sys.path.insert(0, str(Path(__file__).parent))
    from cfmus.build import build

    fmu = build("lowpass", 2, tmp_path / "cfmus")
    sc = write_scenario(tmp_path, f"""
        [run]
        stop = 1.0
        step = 0.1
        [instances.m]
        fmu = "{fmu}"
        interface = "me"
        parameters = {{ tau = 0.0 }}
        """)
    out = tmp_path / "r.csv"
    assert main(["run", str(sc), "-o", str(out), "-q"]) == 1
    import json
    reason = json.loads(out.with_suffix(".json").read_text())["failure"]["reason"]
    assert "the FMU's derivative(s) der(x) are NaN or infinite" in reason, reason


def test_the_summary_of_an_all_ok_large_sweep_says_so(tmp_path, capsys):
    from cyclo_cosim.cli.sweep import TABLE_MAX

    n = TABLE_MAX + 1
    values = ",".join(str(1 + i / 100) for i in range(n))
    code = main(["sweep", str(SWEEP), "--param", f"fault.gain={values}", "--stop", "0.05",
                 "--workers", "1", "-o", str(tmp_path / "sw"), "--no-keep-csv"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"({n} runs: all ok, so no table;" in out
    assert "that are not ok" not in out
