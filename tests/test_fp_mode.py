"""The C kernel sets flush-to-zero once for a run of calls into FMUs that declare it
(master/fp_mode.py), and only for them: a third-party FMU computes in the caller's mode, the
declaring FMUs compute under the mode they would have set themselves, the results are the same
bits as the Python executor's (where every FMU switches itself), and Python gets its mode back.

The probe is a hand-written C FMU (tests/cfmus) whose output is the MXCSR its doStep runs with.
"""
import platform
import sys
import zipfile

import numpy as np
import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim.master import InstanceSpec, System, parse_connection, simulate
from cyclo_cosim.master.fp_mode import MXCSR_FTZ_DAZ, declares_flush_to_zero

pytestmark = pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"),
                                reason="the MXCSR probe and the batching are x86-64 only")

ANNOTATION = ('<VendorAnnotations><Tool name="cyclo-cosim"><FloatingPoint flushToZero="true" '
              'denormalsAreZero="true"/></Tool></VendorAnnotations>\n  <ModelVariables>')


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    """(plain probe, the same binary declaring flush-to-zero in its modelDescription)."""
    from cfmus.build import build
    d = tmp_path_factory.mktemp("probe")
    plain = build("mxcsr_probe", 2, d)
    declared = d / "declared" / "mxcsr_probe.fmu"
    declared.parent.mkdir()
    with zipfile.ZipFile(plain) as src, zipfile.ZipFile(declared, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                assert text.count("<ModelVariables>") == 1
                data = text.replace("<ModelVariables>", ANNOTATION, 1).encode()
            dst.writestr(item, data)
    return plain, declared


def _chain(demo, probe, stop=10.0):  # noqa: F811
    """Our decaying lag (its state passes the subnormal range after ~7 s), the probe, our
    gain fed by the lag: the probe's calls sit between calls into declaring FMUs."""
    return System([InstanceSpec("lag", demo("demo_lag"), {"tau": 0.01, "y0": 1.0}),
                   InstanceSpec("probe", probe),
                   InstanceSpec("gain", demo("demo_gain"), {"k": 0.5})],
                  [parse_connection("lag.y -> gain.u")], 0.0, stop, 0.01)


def _subnormal(a):
    a = np.abs(np.asarray(a, dtype=float))
    return (a > 0) & (a < sys.float_info.min)


def test_toolchain_fmus_declare_it_hand_written_ones_do_not(demo, probes):  # noqa: F811
    assert declares_flush_to_zero(demo("demo_lag", 2))
    assert declares_flush_to_zero(demo("demo_lag", 3))
    assert not declares_flush_to_zero(probes[0])
    assert declares_flush_to_zero(probes[1])


def test_third_party_fmu_computes_in_the_callers_mode(demo, probes):  # noqa: F811
    c = simulate(_chain(demo, probes[0]), kernel="c")
    py = simulate(_chain(demo, probes[0]), kernel="python")
    assert c.status == py.status == "ok" and c.executor["name"] == "c"
    seen = c.column("probe.mxcsr")[1:].astype(np.int64)
    assert ((seen & MXCSR_FTZ_DAZ) == 0).all(), hex(int(seen[0]))
    # our FMUs flushed their own arithmetic; every recorded value is the same bits
    y = c.column("lag.y")
    assert abs(y[-1]) < 1e-300 and not _subnormal(y).any() and not _subnormal(
        c.column("gain.y")).any()
    np.testing.assert_array_equal(c.data, py.data)
    # the interpreter's own arithmetic still has gradual underflow (the mode was given back)
    assert _subnormal(np.array([sys.float_info.min]) / 4).all()


def test_declaring_fmu_is_called_with_the_mode_set_by_the_kernel(demo, probes):  # noqa: F811
    """The probe that declares it (falsely: it sets nothing itself) sees FTZ|DAZ under the C
    kernel, which proves the kernel batches the switch, and the caller's mode under the
    Python executor, where nobody sets it for it."""
    c = simulate(_chain(demo, probes[1], stop=0.1), kernel="c")
    py = simulate(_chain(demo, probes[1], stop=0.1), kernel="python")
    assert c.status == py.status == "ok"
    assert ((c.column("probe.mxcsr")[1:].astype(np.int64) & MXCSR_FTZ_DAZ)
            == MXCSR_FTZ_DAZ).all()
    assert ((py.column("probe.mxcsr")[1:].astype(np.int64) & MXCSR_FTZ_DAZ) == 0).all()
    assert _subnormal(np.array([sys.float_info.min]) / 4).all()
