"""``extends = "base.toml"`` (scenario/extends.py, docs/scenarios.md "Extending a scenario"):
the merge rules on small files, chains, cycles and missing bases (the chain in the message),
relative paths that stay relative to the file that wrote them, and the six scenarios that
extend mission.toml: each runs byte-identical to its flattened copy (``validate --resolved``
written out and run as its own file)."""
import os
import textwrap
import tomllib

import pytest

from _master_fixtures import demo  # noqa: F401  (fixture)
from cyclo_cosim import paths
from cyclo_cosim.cli import main
from cyclo_cosim.errors import ScenarioError
from cyclo_cosim.scenario import extends, read_file
from cyclo_cosim.scenario import loader as scenario

BASE = """
    name = "base"
    description = "the base"
    connections = ["osc.x -> gain.u", "gain.y -> lag.u"]
    [run]
    stop = 1.0
    step = 0.01
    [instances.osc]
    fmu = "{fmus}/fmi2/demo_oscillator.fmu"
    parameters = { w = 3.0 }
    [instances.gain]
    fmu = "{fmus}/fmi2/demo_gain.fmu"
    parameters = { k = 2.0 }
    [instances.lag]
    fmu = "{fmus}/fmi2/demo_lag.fmu"
    [record]
    signals = ["osc.x", "gain.y", "lag.y"]
"""


def write(directory, name, text):
    directory.mkdir(parents=True, exist_ok=True)
    p = directory / name
    p.write_text(textwrap.dedent(text).replace("{fmus}", str(paths.FMU_DIR)))
    return p


def resolved(tmp_path, ext_text):
    write(tmp_path, "base.toml", BASE)
    return read_file(write(tmp_path, "ext.toml", 'extends = "base.toml"\n' + ext_text))


# -- merge rules -------------------------------------------------------------------------------
def test_tables_merge_key_by_key_and_scalars_replace(tmp_path):
    data = resolved(tmp_path, """
        [run]
        stop = 2.0
        [instances.gain.parameters]
        k = 5.0
        [instances.osc]
        description = "faster"
        parameters = { phase = 0.5 }
        [instances.integ]
        fmu = "i.fmu"
        """)
    assert data["run"] == {"stop": 2.0, "step": 0.01}
    assert data["instances"]["gain"]["parameters"] == {"k": 5.0}
    assert data["instances"]["osc"]["parameters"] == {"w": 3.0, "phase": 0.5}  # merged
    assert data["instances"]["osc"]["description"] == "faster"
    assert data["instances"]["osc"]["fmu"].endswith("demo_oscillator.fmu")  # kept
    assert list(data["instances"]) == ["osc", "gain", "lag", "integ"]  # new ones at the end
    assert "extends" not in data


def test_a_list_replaces_the_bases_list(tmp_path):
    data = resolved(tmp_path, """
        connections = ["osc.x -> lag.u"]
        [record]
        signals = ["lag.y"]
        """)
    assert data["connections"] == ["osc.x -> lag.u"]
    assert data["record"] == {"signals": ["lag.y"]}


def test_append_and_remove_edit_the_bases_list_in_order(tmp_path):
    data = resolved(tmp_path, """
        connections = { remove = ["osc.x -> gain.u"], append = ["osc.x -> lag.u", "lag.y -> gain.u"] }
        [record]
        signals = { append = ["gain.u"] }
        """)
    assert data["connections"] == ["gain.y -> lag.u", "osc.x -> lag.u", "lag.y -> gain.u"]
    assert data["record"]["signals"] == ["osc.x", "gain.y", "lag.y", "gain.u"]


@pytest.mark.parametrize("text, message", [
    ('connections = { remove = ["osc.x -> lag.u"] }',
     "connections.remove: 'osc.x -> lag.u' is not in the base's connections"),
    ('[record]\nsignals = { append = "gain.u" }', "record.signals.append: expected a list"),
    ('[inputs]\ncsv = { append = ["x"] }', "inputs.csv: remove/append edit a list of the base, "
                                           "and the base has no inputs.csv"),
    ('[run]\nstop = { append = [1] }', "the base has a float, not a list, at run.stop"),
    ('unset = ["instances.nope"]', "unset: instances.nope: the base has no instances.nope"),
    ('unset = ["run.stop.x"]', "unset: run.stop.x: the base has no run.stop.x"),
    ('unset = "run.stop"', "unset: expected a list of dotted keys"),
    ('unset = ["run..stop"]', "unset: 'run..stop' is not a TOML dotted key"),
])
def test_a_bad_edit_names_the_file_the_key_and_the_chain(tmp_path, message, text):
    with pytest.raises(ScenarioError) as err:
        resolved(tmp_path, text)
    assert message in str(err.value)
    assert str(tmp_path / "ext.toml") in str(err.value)
    assert "base.toml" in str(err.value)  # the chain (or the base) is named


def test_unset_removes_base_keys_and_unset_then_set_replaces_a_table(tmp_path):
    data = resolved(tmp_path, """
        unset = ["instances.osc.parameters.w", "record", "instances.gain", 'instances.lag."fmu"']
        [instances.gain]
        fmu = "other.fmu"
        [instances.lag]
        fmu = "lag2.fmu"
        """)
    assert data["instances"]["osc"]["parameters"] == {}
    assert "record" not in data
    assert data["instances"]["gain"] == {"fmu": "other.fmu"}  # replaced, not merged
    assert data["instances"]["lag"] == {"fmu": "lag2.fmu"}


def test_unset_needs_extends(tmp_path):
    p = write(tmp_path, "s.toml", 'unset = ["x"]\n' + BASE)
    with pytest.raises(ScenarioError, match="only a file with 'extends' can unset"):
        read_file(p)


def test_name_and_description_are_not_inherited(demo, tmp_path):
    data = resolved(tmp_path, "")
    assert "name" not in data and "description" not in data
    sc = scenario.load(tmp_path / "ext.toml", build=False)
    assert sc.name == "ext"  # the file's own stem, not the base's name


# -- chains, cycles, missing bases ---------------------------------------------------------------
def test_a_chain_merges_each_file_onto_the_next_and_plan_shows_it(demo, tmp_path, capsys):
    c = write(tmp_path, "c.toml", BASE)
    write(tmp_path / "b", "b.toml", """
        extends = "../c.toml"
        [instances.gain.parameters]
        k = 4.0
        [run]
        stop = 0.5
        """)
    a = write(tmp_path, "a.toml", """
        extends = "b/b.toml"
        [run]
        stop = 0.3
        [instances.osc.parameters]
        w = 1.0
        """)
    data = read_file(a)
    assert data["run"] == {"stop": 0.3, "step": 0.01}
    assert data["instances"]["gain"]["parameters"] == {"k": 4.0}
    assert data["instances"]["osc"]["parameters"] == {"w": 1.0}
    assert extends.chain(a) == [a, tmp_path / "b" / "b.toml", c]
    assert main(["plan", str(a)]) == 0
    out = capsys.readouterr().out
    assert f"file chain: {a} -> {tmp_path / 'b' / 'b.toml'} -> {c}\n" in out
    assert main(["plan", str(c)]) == 0
    assert "file chain" not in capsys.readouterr().out  # nothing to show without extends


def test_a_cycle_is_refused_with_the_whole_chain(tmp_path, capsys):
    a = write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    write(tmp_path, "b.toml", 'extends = "sub/c.toml"\n')
    write(tmp_path / "sub", "c.toml", 'extends = "../a.toml"\n')
    with pytest.raises(ScenarioError) as err:
        read_file(a)
    chain = f"{a} -> {tmp_path / 'b.toml'} -> {tmp_path / 'sub' / 'c.toml'} -> {a}"
    assert f"{tmp_path / 'sub' / 'c.toml'}: extends: cycle: {chain}" == str(err.value)
    out = tmp_path / "out.csv"
    assert main(["run", str(a), "-o", str(out)]) == 2
    assert "cycle: " + chain in capsys.readouterr().err and not out.exists()
    selfish = write(tmp_path, "self.toml", 'extends = "self.toml"\n')
    with pytest.raises(ScenarioError, match="cycle: .*self.toml -> .*self.toml"):
        read_file(selfish)


def test_a_missing_base_is_refused_with_the_chain(tmp_path, capsys):
    a = write(tmp_path, "a.toml", 'extends = "b.toml"\n')
    b = write(tmp_path, "b.toml", 'extends = "gone.toml"\n')
    with pytest.raises(ScenarioError) as err:
        read_file(a)
    assert str(err.value) == (f"{b}: extends: base file not found: {tmp_path / 'gone.toml'} "
                              f"(chain: {a} -> {b} -> {tmp_path / 'gone.toml'})")
    assert main(["validate", str(a)]) == 2
    assert "base file not found" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("extends = 3", "extends: expected the path of the base scenario (a string), got 3"),
    ('extends = "base.ssp"', "is not a TOML scenario (only .toml files can be extended"),
    ('extends = "bad.toml"', "bad.toml: invalid TOML"),
])
def test_a_bad_extends_is_refused(tmp_path, text, message):
    write(tmp_path, "bad.toml", "x = = 1\n")
    with pytest.raises(ScenarioError) as err:
        read_file(write(tmp_path, "a.toml", text + "\n"))
    assert message in str(err.value) and "a.toml" in str(err.value)


# -- relative paths stay relative to the file that wrote them ------------------------------------
def test_fmu_paths_of_a_base_in_another_directory_resolve_from_the_base(demo, tmp_path):
    """scenarios/examples/demo_chain.toml writes fmu = "../../fmus/..." (relative to
    scenarios/examples/); an extension two directories away runs the same FMUs, and gives
    the same CSV as the base itself."""
    base = paths.SCENARIO_DIR / "examples" / "demo_chain.toml"
    here = tmp_path / "x" / "y"
    ext = write(here, "ext.toml", f'extends = "{os.path.relpath(base, here)}"\n')
    data = read_file(ext)
    for name, inst in data["instances"].items():
        assert (here / inst["fmu"]).resolve() == (base.parent / read_file(base)["instances"][
            name]["fmu"]).resolve()
    assert main(["run", str(base), "-q", "-o", str(tmp_path / "base.csv")]) == 0
    assert main(["run", str(ext), "-q", "-o", str(tmp_path / "ext.csv")]) == 0
    assert (tmp_path / "ext.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()


def test_an_input_csv_of_a_base_resolves_from_the_base(demo, tmp_path):
    write(tmp_path / "base", "profile.csv", "time,gain.u\n0,1.0\n0.5,3.0\n")
    write(tmp_path / "base", "base.toml", """
        [run]
        stop = 1.0
        step = 0.25
        [instances.gain]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        parameters = { k = 2.0 }
        [inputs]
        csv = "profile.csv"
        """)
    ext = write(tmp_path, "ext.toml", 'extends = "base/base.toml"\n[instances.gain.parameters]\n'
                                      'k = 10.0\n')
    assert read_file(ext)["inputs"]["csv"] == "base/profile.csv"
    assert main(["run", str(ext), "-q", "-o", str(tmp_path / "ext.csv")]) == 0
    assert main(["run", str(tmp_path / "base" / "base.toml"), "--set", "gain.k=10", "-q", "-o",
                 str(tmp_path / "base.csv")]) == 0
    assert (tmp_path / "ext.csv").read_bytes() == (tmp_path / "base.csv").read_bytes()
    import pandas as pd
    assert pd.read_csv(tmp_path / "ext.csv")["gain.y"].max() == 30.0  # the CSV's 3.0, k = 10


# -- the six scenarios that extend mission.toml ---------------------------------------------------
EXTENSIONS = {"mission_abort": "mission.toml", "mission_ideal": "mission.toml",
              "mission_realistic": "mission.toml", "aerial_pid_vs_nmpc": "mission.toml",
              "aerial_delay": "aerial_pid_vs_nmpc.toml",
              "aerial_aggressive": "aerial_pid_vs_nmpc.toml"}


def test_mission_toml_itself_extends_nothing():
    with open(paths.SCENARIO_DIR / "mission.toml", "rb") as f:
        assert "extends" not in tomllib.load(f)
    for name, base in EXTENSIONS.items():
        with open(paths.SCENARIO_DIR / f"{name}.toml", "rb") as f:
            assert tomllib.load(f)["extends"] == base, name


@pytest.mark.parametrize("name", list(EXTENSIONS))
def test_each_extension_runs_byte_identical_to_its_flattened_copy(name, tmp_path, capsys):
    """``validate --resolved`` gives one self-contained TOML file (no extends); run as its own
    file from a directory laid out like the project (``../fmus``), it gives the same CSV bytes
    and the same scenario hash as the extension."""
    src = paths.SCENARIO_DIR / f"{name}.toml"
    assert main(["validate", "--resolved", str(src)]) == 0
    cap = capsys.readouterr()
    assert f"{src}: ok:" in cap.err and "ok:" not in cap.out  # stdout is TOML only
    flat_data = tomllib.loads(cap.out)
    assert "extends" not in flat_data and "unset" not in flat_data
    assert cap.out.startswith(f"# resolved from {src} -> ")
    (tmp_path / "fmus").symlink_to(paths.FMU_DIR)
    flat = write(tmp_path / "scenarios", f"{name}_flat.toml", cap.out)
    assert scenario.load(flat).hash == scenario.load(src).hash
    assert main(["run", str(src), "-q", "-o", str(tmp_path / "ext.csv")]) == 0
    assert main(["run", str(flat), "-q", "-o", str(tmp_path / "flat.csv")]) == 0
    assert (tmp_path / "ext.csv").read_bytes() == (tmp_path / "flat.csv").read_bytes()


def test_a_sweeps_resume_hash_changes_when_a_base_changes(tmp_path):
    """The sweep skips a run whose hash (scenario bytes, FMUs, overrides, parameters) matches
    its journal: an edit of the base must change the hash of a sweep over the extension, or a
    resumed sweep would keep results of the old base. A file without extends hashes as before."""
    from cyclo_cosim.sweep.driver import Sweep, _sha256
    base = write(tmp_path, "base.toml", BASE)
    ext = write(tmp_path, "ext.toml", 'extends = "base.toml"\n')
    before = Sweep(ext, []).spec({})["scenario_sha256"]
    assert Sweep(base, []).spec({})["scenario_sha256"] == _sha256(base)
    base.write_text(base.read_text().replace("k = 2.0", "k = 3.0"))
    assert Sweep(ext, []).spec({})["scenario_sha256"] != before
