"""A writer killed with SIGKILL leaves its hidden ``.NAME.*.tmp`` beside the target; the next
write into that directory removes it, and only the temporary files of writers that are gone."""
import os
import signal
import subprocess
import sys
import textwrap

from cyclo_cosim import atomic
from cyclo_cosim.results import files as results


def killed_writer(directory, name):
    """A process that starts an atomic write of ``directory/name`` and is SIGKILLed in it."""
    code = textwrap.dedent(f"""
        import sys, time
        from cyclo_cosim.atomic import atomic_path
        with atomic_path({str(directory / name)!r}) as tmp:
            tmp.write_bytes(b"x" * 100000)
            print(tmp, flush=True)
            time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    tmp = proc.stdout.readline().strip()
    assert tmp and os.path.exists(tmp)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return tmp


def hidden(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def test_a_killed_writers_tmp_is_reaped_by_the_next_write(tmp_path):
    tmp = killed_writer(tmp_path, "report.md")
    assert os.path.exists(tmp)  # SIGKILL: no finally ran
    atomic.write_atomic(tmp_path / "other.txt", "new\n")
    assert hidden(tmp_path) == []
    assert (tmp_path / "other.txt").read_text() == "new\n"


def test_only_the_tmp_files_of_dead_writers_are_removed(tmp_path):
    me = os.getpid()
    dead = tmp_path / ".r.csv.999999999-12345.abcdefgh.tmp"  # no such pid
    reused = tmp_path / f".r.csv.{os.getppid()}-1.abcdefgh.tmp"  # live pid, other start time
    alive = tmp_path / f".r.csv.{os.getppid()}-{atomic.start_time(os.getppid())}.abcdefgh.tmp"
    foreign = tmp_path / ".r.csv.notours.tmp"  # not a name this tool makes: left alone
    for p in (dead, reused, alive, foreign):
        p.write_text("partial")
    assert me != os.getppid()
    results.check_output(tmp_path / "r.csv")  # the probe of -o is the first write here
    assert not dead.exists() and not reused.exists()
    assert alive.exists() and foreign.exists()


def test_result_pairs_reap_what_a_killed_run_left(tmp_path):
    """The CSV/sidecar writer's temporary files are named (and reaped) the same way."""
    tmp = killed_writer(tmp_path, "r.json")
    with results._tmp_beside(tmp_path / "r.csv") as (fd, path):
        assert path.name.startswith(f".r.csv.{os.getpid()}-")
        assert not os.path.exists(tmp)
