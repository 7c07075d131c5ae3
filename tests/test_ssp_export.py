"""export-ssp writes an SSP 1.0 archive that fmpy.ssp reads and `run` runs to the same CSV."""
import zipfile

from fmpy.ssp.ssd import read_ssd

from _master_fixtures import chain, demo  # noqa: F401  (fixture)
from cyclo_cosim.cli import main


def test_export_ssp_reads_in_fmpy_and_runs_identically(demo, tmp_path, capsys):
    p = chain(tmp_path, extra="[record]\nsignals = ['lag.y', 'integ.y']\n")
    archive = tmp_path / "chain.ssp"
    assert main(["export-ssp", str(p), str(archive)]) == 0
    with zipfile.ZipFile(archive) as zf:
        names = sorted(zf.namelist())
    assert names == ["SystemStructure.ssd", "resources/gain.fmu", "resources/integ.fmu",
                     "resources/lag.fmu", "resources/osc.fmu"]
    ssd = read_ssd(str(archive))  # validates against the SSP schema
    assert [e.name for e in ssd.system.elements] == ["osc", "gain", "lag", "integ"]
    assert [(c.startElement, c.startConnector, c.endElement, c.endConnector)
            for c in ssd.system.connections] == [
        ("osc", "x", "gain", "u"), ("gain", "y", "lag", "u"), ("lag", "y", "integ", "u")]
    gain = ssd.system.elements[1]
    assert [(q.name, q.value) for q in gain.parameterBindings[0].parameterValues[0].parameters] \
        == [("k", "2.0")]
    a, b = tmp_path / "toml.csv", tmp_path / "ssp.csv"
    assert main(["run", str(p), "-o", str(a), "-q"]) == 0
    assert main(["run", str(archive), "-o", str(b), "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()
    # the archive is deterministic too
    again = tmp_path / "again.ssp"
    assert main(["export-ssp", str(p), str(again)]) == 0
    assert again.read_bytes() == archive.read_bytes()
