"""cyclo-cosim view without a browser (the browser half: test_view_browser.py), result
formats (-o .parquet / .mat, unknown suffixes refused), and the units the FMUs declare."""
import json
import re
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.results import view
from cyclo_cosim.results.units import from_sidecar

CHAIN = paths.SCENARIO_DIR / "examples" / "demo_chain.toml"


# -- downsampling --------------------------------------------------------------------------
def test_downsample_keeps_every_bucket_extreme_and_the_ends():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 10, 100_001)
    y = np.cumsum(rng.normal(size=t.size))
    y[54_321] = 1e6  # a spike must survive
    xs, ys = view.downsample(t, y, 1000)
    assert len(xs) <= 1002 and xs[0] == t[0] and xs[-1] == t[-1]
    assert np.all(np.diff(xs) > 0)
    assert ys.max() == 1e6 and ys.min() == y.min()
    size = int(np.ceil(t.size / 500))
    for k in range(0, t.size, size):  # brute force: each bucket's min and max are drawn
        seg = y[k:k + size]
        assert seg.max() in ys and seg.min() in ys


def test_downsample_of_a_step_signal_keeps_its_change_rows_exactly():
    t = np.arange(20_000) * 0.01
    y = (t > 33.33).astype(int) + (t > 150.01).astype(int)
    xs, ys = view.downsample(t, y, 100, steps=True)
    assert len(xs) == 6  # first, last and both sides of the two changes
    assert np.interp(33.34, xs, ys) == 1 and ys[np.searchsorted(xs, 150.02)] == 2


# -- units -----------------------------------------------------------------------------------
def _units_from_xml(fmu):
    """unit of every variable, read from modelDescription.xml with ElementTree (not fmpy)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    types = {t.get("name"): (t[0].get("unit") if len(t) else None)
             for t in root.iter("SimpleType")}
    out = {}
    for v in root.iter("ScalarVariable"):
        real = v.find("Real")
        unit = None if real is None else real.get("unit") or types.get(real.get("declaredType"))
        out[v.get("name")] = unit or ""
    return out


def test_units_of_a_mission_result_are_those_its_fmus_declare(tmp_path, built_fmus):
    from cyclo_cosim.scenario import run_scenario

    out = tmp_path / "mission.csv"
    assert run_scenario(paths.SCENARIO_DIR / "mission.toml", output=out).status == "ok"
    meta = json.loads(out.with_suffix(".json").read_text())
    sig = from_sidecar(meta, meta["columns"])
    assert sig.problems == []
    for col in meta["columns"]:
        inst, var = col.split(".", 1)
        assert sig.unit(col) == _units_from_xml(meta["fmus"][inst]["path"])[var], col
    assert sig.unit("bus.x") == "m" and sig.unit("switch.omega1") == "rad/s"

    page = view.run_page(view.load_runs([out]))
    assert not re.findall(r"<(?:script|link|img)[^>]*\s(?:src|href)=", page)  # all inlined
    assert len(page.encode()) < 10e6  # a 360 s mission view stays under 10 MB
    assert '"text":"bus [m]"' in page and '"text":"switch [rad\\u002fs]"' in page


def test_an_fmu_changed_since_the_run_gives_no_units_and_says_why(tmp_path, built_fmus):
    out = tmp_path / "a.csv"
    assert main(["run", str(CHAIN), "-o", str(out), "-q"]) == 0
    meta = json.loads(out.with_suffix(".json").read_text())
    meta["fmus"]["gain"]["sha256"] = "0" * 64
    sig = from_sidecar(meta, meta["columns"])
    assert sig.unit("gain.y") is None and sig.unit("lag.y") == "1"
    assert any("'gain'" in p and "changed since the run" in p for p in sig.problems)


# -- result formats --------------------------------------------------------------------------
def test_parquet_and_mat_hold_the_csv_values_exactly_with_units(tmp_path, built_fmus):
    import pyarrow.parquet as pq
    from scipy.io import loadmat

    for name in ("r.csv", "r2.parquet", "r3.mat", "r4.mat"):
        assert main(["run", str(CHAIN), "-o", str(tmp_path / name), "-q"]) == 0
    ref = pd.read_csv(tmp_path / "r.csv")
    table = pq.read_table(tmp_path / "r2.parquet")
    assert table.column_names == list(ref.columns)
    assert np.array_equal(table.to_pandas().to_numpy(), ref.to_numpy())
    assert table.schema.field("gain.y").metadata[b"unit"] == b"1"
    assert table.schema.field("time").metadata[b"unit"] == b"s"
    m = loadmat(tmp_path / "r3.mat")
    assert [s.rstrip() for s in m["names"]] == list(ref.columns)
    assert [s.rstrip() for s in m["units"]][:2] == ["s", "1"]
    assert np.array_equal(m["data"], ref.to_numpy(float))  # bit-identical doubles
    assert (tmp_path / "r3.mat").read_bytes() == (tmp_path / "r4.mat").read_bytes()
    side = json.loads((tmp_path / "r3.json").read_text())
    assert side["file_format"] == "mat"
    # compare and report read all three
    assert main(["compare", str(tmp_path / "r2.parquet"), str(tmp_path / "r.csv"),
                 "--rtol", "0", "--atol", "0", "-o", str(tmp_path / "cmp")]) == 0
    assert main(["compare", str(tmp_path / "r3.mat"), str(tmp_path / "r2.parquet"),
                 "--rtol", "0", "--atol", "0", "-o", str(tmp_path / "cmp2")]) == 0
    assert main(["report", str(tmp_path / "r3.mat"), "--step", "gain.y:1", "--no-plots",
                 "-o", str(tmp_path / "rep")]) == 0


@pytest.mark.parametrize("name", ["out.h5", "out.txt", "out.CSV.gz"])
def test_an_unknown_output_suffix_is_refused_before_the_run(tmp_path, capsys, name):
    assert main(["run", str(CHAIN), "-o", str(tmp_path / name), "-q"]) == 2
    assert "unknown result format" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_changed_parquet_is_refused_by_its_sidecar(tmp_path, built_fmus, capsys):
    out = tmp_path / "r.parquet"
    assert main(["run", str(CHAIN), "-o", str(out), "-q"]) == 0
    data = bytearray(out.read_bytes())
    data[100] ^= 1
    out.write_bytes(bytes(data))
    assert main(["view", str(out), "-o", str(tmp_path / "v.html")]) == 2
    assert "does not match its sidecar" in capsys.readouterr().err


# -- the command -----------------------------------------------------------------------------
def test_view_command_outputs_and_errors(tmp_path, built_fmus, capsys):
    out = tmp_path / "run" / "a.csv"
    assert main(["run", str(CHAIN), "-o", str(out), "-q"]) == 0
    assert main(["view", str(out)]) == 0
    assert (tmp_path / "run" / "a_view.html").is_file()
    assert main(["view", str(out.parent)]) == 0
    assert (tmp_path / "run" / "view.html").is_file()
    capsys.readouterr()
    assert main(["view", str(tmp_path / "nope.csv")]) == 2
    assert "no such" in capsys.readouterr().err
    assert main(["view", str(out), "-o", str(tmp_path / "v.png")]) == 2
    assert main(["view", str(tmp_path)]) == 2  # no result with a sidecar in it
    assert "no result file" in capsys.readouterr().err


def test_sweep_writes_its_view_unless_no_view(tmp_path, built_fmus, capsys):
    args = ["sweep", str(CHAIN), "--param", "gain.k=1:3:3", "--param", "lag.tau=0.02:0.2:2",
            "-q", "--workers", "1"]
    assert main(args + ["-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert f"view       {tmp_path / 'a' / 'view.html'}" in out
    page = (tmp_path / "a" / "view.html").read_text()
    assert "heatmap" in page and '"rows": [[0, "ok", null, 1, 0.02,' in page
    assert main(args + ["-o", str(tmp_path / "b"), "--no-view"]) == 0
    assert not (tmp_path / "b" / "view.html").exists()


def test_a_view_that_cannot_be_made_is_reported_not_fatal(tmp_path, capsys):
    from cyclo_cosim.cli.view import view_beside

    assert view_beside([tmp_path / "missing.csv"], tmp_path / "view.html") is None
    assert "view.html not written" in capsys.readouterr().err


def test_the_sidecar_kept_with_a_frame_is_shared_not_copied(tmp_path, built_fmus):
    """pandas deep-copies DataFrame.attrs on every column access; a copied mission sidecar
    made df[col] 7x slower in the report and plots."""
    from cyclo_cosim.results.files import read_csv

    out = tmp_path / "a.csv"
    assert main(["run", str(CHAIN), "-o", str(out), "-q"]) == 0
    df = read_csv(out)
    assert df["gain.y"].attrs["sidecar"] is df.attrs["sidecar"]
    assert df.attrs["sidecar"]["csv_sha256"] == json.loads(out.with_suffix(".json")
                                                           .read_text())["csv_sha256"]
