"""CLI conventions: --version, help texts, run MODEL.fmu, other scenario formats, --set strings,
logging (levels, log file, FMU messages with instance/status/category, --fmi-logging) and
progress output."""
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from _master_fixtures import chain, demo  # noqa: F401  (fixture)

from cyclo_cosim import __version__
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cyclo_cosim.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=cwd)


def test_version_and_help_are_for_users(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"cyclo-cosim {__version__}"
    with pytest.raises(SystemExit):
        main(["--help"])
    top = capsys.readouterr().out
    assert "Co-simulation of FMI 2.0/3.0" in top and "module" not in top.split("positional")[0]
    assert "--project DIR" in top and "Exit codes" in top
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    run_help = capsys.readouterr().out
    assert "MODEL.fmu" in run_help and "--progress" in run_help and "--fmi-logging" in run_help
    assert "run.algorithm=jacobi" in run_help


def test_run_a_single_fmu_like_fmpy_simulate(demo, tmp_path):
    out = tmp_path / "osc.csv"
    proc = cli("run", demo("demo_oscillator"), "--stop", 0.5, "--step", 0.01, "--set", "w=4",
               "-o", out)
    assert proc.returncode == 0, proc.stderr
    cols, t, data = results.read(out)
    assert cols[0].startswith("demo_oscillator.") and t[-1] == 0.5 and len(t) == 51
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["executor"]["name"] == "c" and side["columns"] == cols
    # --set reached the FMU: the oscillator's frequency is w (x = sin(w t) or cos(w t))
    x = data[:, cols.index("demo_oscillator.x")]
    ref = np.sin(4 * t) if abs(x[0]) < 1e-12 else np.cos(4 * t)
    assert np.allclose(x, ref, atol=1e-3)
    bad = cli("run", demo("demo_oscillator"), "--set", "nope=1", "-o", tmp_path / "b.csv")
    assert bad.returncode == 2 and "no variable 'nope'" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "b.csv").exists()


def test_other_scenario_formats_say_what_they_are(tmp_path, capsys):
    maestro = tmp_path / "multimodel.json"
    maestro.write_text(json.dumps({"fmus": {"{x}": "x.fmu"}, "connections": {},
                                   "parameters": {}}))
    md = tmp_path / "modelDescription.xml"
    md.write_text('<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0"/>')
    blob = tmp_path / "data.bin"
    blob.write_bytes(b"\x00\xff\xfe binary")
    zipped = tmp_path / "other.zip"
    with zipfile.ZipFile(zipped, "w") as z:
        z.writestr("readme.txt", "hi")
    for path, what in [(maestro, "a Maestro / INTO-CPS multi-model"),
                       (md, "an FMU's modelDescription.xml"), (blob, "a binary file"),
                       (zipped, "neither an FMU nor an SSP")]:
        assert main(["run", str(path), "-o", str(tmp_path / "r.csv")]) == 2
        err = capsys.readouterr().err
        assert what in err and str(path) in err, err
        assert "supported scenario formats: TOML" in err and "invalid TOML" not in err
    assert not (tmp_path / "r.csv").exists()


def test_a_registered_reader_is_used(demo, tmp_path, monkeypatch):
    """The hook a reader plugs into: READERS[kind](path) -> raw scenario dict (here replacing
    the built-in OSP reader)."""
    from cyclo_cosim.scenario import formats

    osp = tmp_path / "OspSystemStructure.xml"
    osp.write_text("<OspSystemStructure/>")
    monkeypatch.setitem(formats.READERS, "osp", lambda p: {
        "run": {"stop": 0.1, "step": 0.01},
        "instances": {"g": {"fmu": str(demo("demo_gain"))}}})
    assert scenario.load(osp).system.instances[0].name == "g"


def test_set_strings_need_no_quotes(demo, tmp_path):
    p = chain(tmp_path)
    for value in ("jacobi", '"jacobi"'):
        sc = scenario.load(p, sets=[f"run.algorithm={value}"])
        assert sc.system.algorithm == "jacobi"
    sc = scenario.load(p, sets=["gain.k=3", "run.stop=0.25", "gain.k=2.5e0"])
    assert sc.system.instances[1].values["k"] == 2.5 and sc.system.stop == 0.25
    assert isinstance(scenario.load(p, sets=["gain.k=3"]).system.instances[1].values["k"], int)
    with pytest.raises(Exception, match="run.algorithm: unknown 'jacobbi'"):
        scenario.load(p, sets=["run.algorithm=jacobbi"])
    with pytest.raises(Exception, match="run.stop: expected a number, got 'soon'"):
        scenario.load(p, sets=["run.stop=soon"])


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_messages_are_logged_with_instance_status_and_category(demo, tmp_path, capfd, fmi):
    """An FMU that refuses a value logs why: the message reaches the log (instance, status,
    category), not stdout; the log file sits beside the results."""
    out = tmp_path / "r.csv"
    assert main(["run", str(chain(tmp_path, fmi=fmi)), "--set", "lag.solver_step=-1", "-o",
                 str(out)]) == 1
    cap = capfd.readouterr()
    msg = "[lag] ERROR logStatusError: lag: set: solver_step must be positive, got -1"
    assert msg in cap.err and "lag" not in cap.out
    log = out.with_suffix(".log").read_text()
    assert f"ERROR cyclo_cosim.fmu: {msg}" in log
    assert "FMU failure at t=0.0 in instance 'lag'" in log and "order osc -> gain" in log


def test_fmi_logging_switches_debug_logging_on(demo, tmp_path, capfd):
    p = chain(tmp_path, fmi=3)
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "--fmi-logging=logAll,logStatusError",
                 "-q"]) == 0
    log = out.with_suffix(".log").read_text()
    assert "fmi3InstantiateCoSimulation(" in log and "loggingOn=True" in log
    assert "fmi3SetDebugLogging(" in log and "logAll" in log
    assert main(["run", str(p), "-o", str(tmp_path / "plain.csv"), "-q"]) == 0
    assert "SetDebugLogging" not in (tmp_path / "plain.log").read_text()
    capfd.readouterr()


def test_log_levels(demo, tmp_path, capsys):
    p = chain(tmp_path)
    assert main(["run", str(p), "-o", str(tmp_path / "a.csv")]) == 0
    assert "order osc -> gain" not in capsys.readouterr().err  # info: hidden by default
    assert main(["-v", "run", str(p), "-o", str(tmp_path / "b.csv")]) == 0
    assert "INFO cyclo_cosim.run:" in capsys.readouterr().err
    assert main(["run", str(p), "--log-level", "info", "-o", str(tmp_path / "c.csv")]) == 0
    assert "order osc -> gain" in capsys.readouterr().err


def test_progress_lines_for_ci_logs(demo, tmp_path):
    p = chain(tmp_path)
    proc = cli("run", p, "--progress=lines", "-o", tmp_path / "r.csv")
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("cyclo-cosim progress:")]
    fields = [dict(kv.split("=") for kv in ln.split(": ", 1)[1].split()) for ln in lines]
    assert [int(f["percent"]) for f in fields] == list(range(10, 101, 10))
    assert fields[-1]["step"] == fields[-1]["steps"] == "50" and float(fields[-1]["t"]) == 0.5
    bar = cli("run", p, "--progress=bar", "-o", tmp_path / "b.csv")
    assert "50/50" in bar.stderr and "step/s" in bar.stderr
    quiet = cli("run", p, "-o", tmp_path / "q.csv")  # not a terminal: no bar
    assert "step/s" not in quiet.stderr and "progress:" not in quiet.stderr
    assert (tmp_path / "r.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_help_texts_are_plain_text():
    """Module docstrings are reST (``name``); --help shows them without the markup."""
    from cyclo_cosim.cli import make_parser

    parser = make_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    texts = {"cyclo-cosim": parser.format_help(),
             **{name: p.format_help() for name, p in sub.choices.items()}}
    assert len(texts) > 15
    marked = [name for name, text in texts.items() if "``" in text]
    assert not marked, marked


def test_q_means_the_same_in_every_command(demo, tmp_path):  # noqa: F811
    """-q (before or after the command name): errors and verdicts only. build, run, report,
    compare-runs print nothing on success; mission prints only its failed criteria and FAIL."""
    sc = chain(tmp_path)
    for args in (["-q", "run", sc, "-o", tmp_path / "a.csv"],
                 ["run", sc, "-o", tmp_path / "b.csv", "-q"],
                 ["build", "demo_gain", "-q"],
                 ["-q", "build", "demo_gain"],
                 ["report", tmp_path / "a.csv", "--step", "lag.y:gain.y", "-o",
                  tmp_path / "rep", "--no-plots", "-q"],
                 ["compare-runs", tmp_path / "a.csv", tmp_path / "b.csv", "--labels", "a,b",
                  "--step", "lag.y:gain.y", "-o", tmp_path / "cmp", "--no-plots", "-q"]):
        r = cli(*args)
        assert r.returncode == 0, (args, r.stderr)
        assert r.stdout == "" and r.stderr == "", (args, r.stdout, r.stderr)
    loud = cli("run", sc, "-o", tmp_path / "c.csv")
    assert loud.stdout.startswith("ok:")  # the summary without -q
    m = cli("mission", "-q", "--stop", "2", "--no-plots", "--no-view", "-o", tmp_path / "m")
    lines = m.stdout.splitlines()
    assert m.returncode == 1 and lines[-1] == "FAIL"
    assert lines[:-1] and all(line.startswith("  [FAIL]") for line in lines[:-1]), lines
