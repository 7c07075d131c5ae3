"""Teardown frees each FMU's shared library exactly once: a small scenario under valgrind.

fmpy's ``freeInstance()`` already unloads the library; a second ``dlclose`` of the same
handle (or of a handle another instance of the same FMU still holds) reads freed loader
memory in ``_dl_close``. valgrind's memcheck sees that as "Invalid read"; a plain run does not
notice it until a later dlopen or another instance's call lands in unmapped memory.
"""
import os
import re
import shutil
import subprocess
import sys

import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)

# Two instances of one FMU (two dlopen references to one library) plus a third FMU, for
# FMI 2 and FMI 3, a few steps each, with the C kernel.
SCRIPT = """
from cyclo_cosim import paths
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
for fmi in (2, 3):
    f = lambda m: paths.fmu_path(m, fmi)
    s = System([InstanceSpec("osc", f("demo_oscillator")), InstanceSpec("g1", f("demo_gain")),
                InstanceSpec("g2", f("demo_gain"))],
               [parse_connection(c) for c in ["osc.x -> g1.u", "g1.y -> g2.u"]], 0.0, 0.05, 0.01)
    r = simulate(s, kernel="c")
    assert r.status == "ok" and r.data.shape == (6, 4), (r.status, r.failure)
print("SCENARIO-OK")
"""

# glibc's SSE2 strncmp reads 8 bytes past short strings while the loader expands $ORIGIN in
# rpaths (is_dst); a known memcheck false positive that happens in every dlopen.
SUPPRESSIONS = """
{
   glibc-is_dst-strncmp-overread
   Memcheck:Addr8
   fun:strncmp
   fun:is_dst
}
"""


@pytest.mark.skipif(shutil.which("valgrind") is None,
                    reason="valgrind is not installed (Debian package 'valgrind'; .ci/run "
                    "installs it)")
def test_teardown_has_no_invalid_reads_or_writes(demo, tmp_path):  # noqa: F811
    demo("demo_gain")
    supp = tmp_path / "glibc.supp"
    supp.write_text(SUPPRESSIONS)
    # PYTHONMALLOC=malloc: pymalloc's arenas would otherwise hide (or fake) heap errors.
    env = dict(os.environ, PYTHONMALLOC="malloc")
    proc = subprocess.run(
        ["valgrind", "--tool=memcheck", "--leak-check=no", "--num-callers=30",
         f"--suppressions={supp}", sys.executable, "-c", SCRIPT],
        capture_output=True, text=True, env=env, timeout=600)
    assert "SCENARIO-OK" in proc.stdout, proc.stderr[-3000:]
    # Only accesses to invalid memory count: CPython and numpy give "conditional jump on
    # uninitialised value" reports that say nothing about FMU teardown.
    blocks = [b for b in re.split(r"\n==\d+== \n", proc.stderr)
              if re.search(r"Invalid (read|write|free)", b)]
    assert not blocks, "\n\n".join(blocks[:3])
