"""One truth for ``validate`` and ``run``: an FMU that ``run`` could not load is refused by
``validate`` first, and ``run`` refuses it before instantiating anything (exit 2, no output
files), both naming the scenario file and the instance's ``fmu`` key.

The defective FMUs are copies of a built FMU, rewritten in tmp_path (zip entries dropped,
added or edited): real files with exactly one defect each, no mocks.
"""
import re
import zipfile

import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from cyclo_cosim.cli import main
from cyclo_cosim.master import fmu_check


def rewrite(src, dst, edit=None, add=()):
    """Copy the zip ``src`` to ``dst``; ``edit(name, data)`` returns new data or None to drop."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if edit is not None:
                data = edit(info.filename, data)
            if data is not None:
                zout.writestr(info.filename, data)
        for name, data in add:
            zout.writestr(name, data)
    return dst


def _md(fn):
    def edit(name, data):
        return fn(data.decode()).encode() if name == "modelDescription.xml" else data
    return edit


def _lib(fn):
    def edit(name, data):
        return fn(data) if name.endswith((".so", ".dylib", ".dll")) else data
    return edit


DEFECTS = {
    # name: (edit, added entries, words of the message)
    "missing platform binary": (_lib(lambda d: None), (), "no binary for this platform"),
    "binary lacks fmiXDoStep": (
        _lib(lambda d: d.replace(b"DoStep\0", b"DoStop\0")), (), "does not export"),
    "GUID of another build": (
        _md(lambda t: re.sub(r'(guid|instantiationToken)="\{[0-9a-f]', r'\1="{0', t, count=1)),
        (), "was built for another modelDescription"),
    "duplicate variable name": (
        _md(lambda t: t.replace('name="k"', 'name="u"', 1)), (),
        "variable name 'u' is used more than once"),
    # libraries run could not load, which validate passed (and run called "does not exist")
    "empty library": (_lib(lambda d: b""), (), "is empty (0 bytes), not a shared library"),
    "text as library": (_lib(lambda d: b"not a library\n"), (),
                        "is not an ELF shared library but a text file"),
    "library of another architecture": (
        _lib(lambda d: d[:18] + (183).to_bytes(2, "little") + d[20:]), (),
        "is built for another architecture (EM_AARCH64)"),
    "32-bit library": (_lib(lambda d: d[:4] + b"\x01" + d[5:]), (), "is a 32-bit library"),
    "library needing a missing library": (
        _lib(lambda d: d.replace(b"libc.so.6\0", b"libq.so.6\0")), (),
        "cannot be loaded: libq.so.6: cannot open shared object file"),
    "zip entry escaping with ..": (None, [("../evil.txt", b"x")], "illegal zip entry"),
    "absolute zip entry": (None, [("/tmp/evil.txt", b"x")], "illegal zip entry"),
}


@pytest.fixture
def defective(demo, tmp_path):  # noqa: F811
    def make(defect, fmi):
        edit, add, _ = DEFECTS[defect]
        fmu = rewrite(demo("demo_gain", fmi), tmp_path / f"bad{fmi}.fmu", edit, add)
        sc = write_scenario(tmp_path, f"""
            connections = ["osc.x -> g.u"]
            [run]
            stop = 0.1
            step = 0.01
            [instances.osc]
            fmu = "{{fmus}}/fmi{fmi}/demo_oscillator.fmu"
            [instances.g]
            fmu = "{fmu}"
        """)
        return sc
    return make


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("defect", list(DEFECTS))
def test_validate_and_run_refuse_the_same_defect(defective, tmp_path, capsys, defect, fmi):
    sc = defective(defect, fmi)
    words = DEFECTS[defect][2]
    assert main(["validate", str(sc)]) == 2
    err = capsys.readouterr().err
    assert f"{sc}: instances.g.fmu" in err and words in err, err
    out = tmp_path / "r.csv"
    assert main(["run", str(sc), "-o", str(out), "-q", "--no-build"]) == 2
    err = capsys.readouterr().err
    assert f"{sc}: instances.g.fmu" in err and words in err, err
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_unpacked_size_limit(defective, tmp_path, capsys, monkeypatch):
    sc = defective("absolute zip entry", 2)
    monkeypatch.setattr(fmu_check, "MAX_UNPACKED_BYTES", 1000)
    assert main(["validate", str(sc)]) == 2
    assert "more than the limit of 1000" in capsys.readouterr().err


def test_healthy_fmus_pass_every_check(demo):  # noqa: F811
    from cyclo_cosim.master.fmu_instance import FmuModel
    for name in ("demo_gain", "demo_lag", "demo_oscillator"):
        for fmi in (2, 3):
            assert fmu_check.problems(FmuModel(demo(name, fmi))) == []
