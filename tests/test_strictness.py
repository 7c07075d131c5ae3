"""FMUs from other exporters: per-instance strictness and duplicate zip entries.

Each FMU here is a real one built by the project (demo_gain) whose modelDescription.xml (or zip
layout) is rewritten to break one rule the way other exporters do; fmpy's own validation
(``fmpy.validation.validate_fmu``) confirms that it is broken. With ``validate = false`` (TOML),
``<cc:Instance validate="false"/>`` (SSP) or ``--no-strict`` (CLI) it runs, with the problem as
a warning in the log and the sidecar, and gives the bytes the unbroken FMU gives; what the master
relies on (binary, exported functions, GUID, connected variables) is still refused.
"""
import json
import warnings as pywarnings
import zipfile

import pytest
from fmpy.validation import validate_fmu

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from _ssp_files import ssd
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate
from cyclo_cosim.scenario import loader

LOCAL = """    <ScalarVariable name="{name}" valueReference="{vr}" causality="local" variability="continuous">
      <Real/>
    </ScalarVariable>
  </ModelVariables>"""
ENUM_TYPE = ('  <TypeDefinitions><SimpleType name="Mode"><Enumeration><Item name="a" value="1"/>'
             '<Item name="b" value="2"/></Enumeration></SimpleType></TypeDefinitions>\n'
             '  <VendorAnnotations>')
ENUM_VAR = """    <ScalarVariable name="mode" valueReference="92" causality="local" variability="continuous">
      <Enumeration declaredType="Mode"/>
    </ScalarVariable>
  </ModelVariables>"""


def _structured(text, name, vr):
    return (text.replace('variableNamingConvention="flat"', 'variableNamingConvention="structured"')
            .replace("  </ModelVariables>", LOCAL.format(name=name, vr=vr)))


BREAKS = {  # what other exporters write, and the words of fmpy's complaint
    "der_der": (lambda t: _structured(t, "der(der(x))", 90), "der(der(x))"),
    "previous": (lambda t: _structured(t, "previous(y)", 91), "previous(y)"),
    "no_initial_unknown": (lambda t: t.replace('      <Unknown index="4" dependencies="3 1"/>\n',
                                               "").replace("    <InitialUnknowns>\n    "
                                                           "</InitialUnknowns>\n", ""),
                           "InitialUnknowns"),
    "continuous_enumeration": (lambda t: t.replace("  <VendorAnnotations>", ENUM_TYPE)
                               .replace("  </ModelVariables>", ENUM_VAR),
                               "must have variability"),
}


def rewrite(src, out, edit=lambda t: t, extra=(), drop=()):
    """Copy the FMU ``src`` to ``out`` with its modelDescription.xml passed through ``edit``,
    entries in ``drop`` left out and (name, bytes) pairs in ``extra`` appended."""
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zo:
        for info in zi.infolist():
            if info.filename in drop:
                continue
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                data = edit(data.decode()).encode()
            zo.writestr(info, data)
        with pywarnings.catch_warnings():
            pywarnings.simplefilter("ignore")  # zipfile warns of the duplicate names we want
            for name, data in extra:
                zo.writestr(name, data)
    return out


def scenario(tmp_path, fmu, validate=None, name="s.toml"):
    flag = "" if validate is None else f"validate = {str(validate).lower()}"
    return write_scenario(tmp_path, f"""
        connections = ["osc.x -> gain.u"]
        [run]
        stop = 0.2
        step = 0.01
        [instances.osc]
        fmu = "{{fmus}}/fmi2/demo_oscillator.fmu"
        [instances.gain]
        fmu = "{fmu}"
        parameters = {{ k = 2.0 }}
        {flag}
        """, name=name)


def result(path, **kw):
    sc = loader.load(path, **kw)
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.status == "ok"
    return sc, r


@pytest.fixture(scope="module")
def reference(demo, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ref")
    return result(scenario(tmp, demo("demo_gain")))[1]


@pytest.mark.parametrize("kind", sorted(BREAKS))
def test_a_broken_model_description_is_refused_by_default(demo, tmp_path, kind):
    edit, words = BREAKS[kind]
    fmu = rewrite(demo("demo_gain"), tmp_path / f"{kind}.fmu", edit)
    assert any(words in str(p) for p in validate_fmu(str(fmu)))  # fmpy agrees it is broken
    with pytest.raises(CliError, match="FMU check failed") as err:
        loader.load(scenario(tmp_path, fmu))
    assert words in str(err.value)


@pytest.mark.parametrize("kind", sorted(BREAKS))
def test_validate_false_runs_it_with_the_problem_as_a_warning(demo, tmp_path, kind,
                                                              reference):
    edit, words = BREAKS[kind]
    fmu = rewrite(demo("demo_gain"), tmp_path / f"{kind}.fmu", edit)
    sc, r = result(scenario(tmp_path, fmu, validate=False))
    assert r.data.tobytes() == reference.data.tobytes()  # the same numbers as the sound FMU
    assert r.columns == reference.columns
    mine = [w for w in r.warnings if "validate = false" in w]
    assert mine and all("instances.gain" in w and words in w for w in mine)
    assert mine == [w for w in sc.resolved.warnings if "validate = false" in w]


def test_no_strict_on_the_cli_reaches_log_and_sidecar(demo, tmp_path):
    fmu = rewrite(demo("demo_gain"), tmp_path / "bad.fmu", BREAKS["no_initial_unknown"][0])
    s = scenario(tmp_path, fmu)
    out = tmp_path / "r.csv"
    assert main(["run", str(s), "-o", str(out), "-q"]) == 2
    assert not out.exists()
    assert main(["run", str(s), "-o", str(out), "-q", "--no-strict"]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert any("InitialUnknowns" in w and "instances.gain" in w for w in side["warnings"])
    assert "InitialUnknowns" in out.with_suffix(".log").read_text()


def test_validate_must_be_a_boolean(demo, tmp_path):
    p = write_scenario(tmp_path, f"""
        [instances.gain]
        fmu = "{demo('demo_gain')}"
        validate = "no"
        """)
    with pytest.raises(CliError, match="instances.gain.validate: expected true or false"):
        loader.load(p)


def test_strictness_is_per_instance(demo, tmp_path):
    """Two instances of one broken FMU: the strict one is still refused."""
    fmu = rewrite(demo("demo_gain"), tmp_path / "bad.fmu", BREAKS["der_der"][0])
    p = write_scenario(tmp_path, f"""
        connections = ["a.y -> b.u"]
        [run]
        stop = 0.1
        step = 0.01
        [instances.a]
        fmu = "{fmu}"
        validate = false
        [instances.b]
        fmu = "{fmu}"
        """)
    with pytest.raises(CliError, match=r"instances\.b\.fmu .*der\(der\(x\)\)") as err:
        loader.load(p)
    assert "instances.a.fmu" not in str(err.value)


GUID = "{14b9d47f-ada1-2c6b-d43f-2bc7d69539c8}"


@pytest.mark.parametrize("what,edit,drop,words", [
    ("guid", lambda t: t.replace('guid="{', 'guid="{0'), (), "was built for another"),
    ("binary", lambda t: t, ("binaries/linux64/demo_gain.so",), "no binary for this platform"),
    ("identifier", lambda t: t.replace('modelIdentifier="demo_gain"',
                                       'modelIdentifier="other"'), (), "other.so is missing"),
])
def test_what_the_master_relies_on_is_checked_without_strictness(demo, tmp_path, what, edit,
                                                                  drop, words):
    def broken(t):
        return edit(BREAKS["der_der"][0](t))
    fmu = rewrite(demo("demo_gain"), tmp_path / f"{what}.fmu", broken, drop=drop)
    with pytest.raises(CliError, match=words):
        loader.load(scenario(tmp_path, fmu, validate=False))


def test_a_connected_variable_that_is_not_there_is_refused_without_strictness(demo, tmp_path):
    fmu = rewrite(demo("demo_gain"), tmp_path / "bad.fmu", BREAKS["der_der"][0])
    p = write_scenario(tmp_path, f"""
        connections = ["osc.x -> gain.nope"]
        [run]
        stop = 0.1
        step = 0.01
        [instances.osc]
        fmu = "{{fmus}}/fmi2/demo_oscillator.fmu"
        [instances.gain]
        fmu = "{fmu}"
        validate = false
        """)
    with pytest.raises(CliError, match="nope"):
        loader.load(p)


def test_ssp_annotation_on_a_component(demo, tmp_path, reference):
    fmu = rewrite(demo("demo_gain"), tmp_path / "bad.fmu", BREAKS["continuous_enumeration"][0])
    ann = ('<ssd:Annotations><ssc:Annotation type="org.cyclo-cosim">'
           '<cc:Instance xmlns:cc="https://cyclo-cosim.invalid/ssp/1" validate="{v}"/>'
           '</ssc:Annotation></ssd:Annotations>')
    for v in ("false", "true"):
        system = f"""  <ssd:System name="top">
    <ssd:Elements>
      <ssd:Component name="osc" source="resources/demo_oscillator.fmu"><ssd:Connectors>
        <ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="gain" source="resources/bad.fmu"><ssd:Connectors>
        <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="k"><ssv:Real value="2"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
        {ann.format(v=v)}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections><ssd:Connection startElement="osc" startConnector="x"
        endElement="gain" endConnector="u"/></ssd:Connections>
  </ssd:System>
"""
        p = ssd(tmp_path / v, demo, system, fmus=("demo_oscillator",))
        (p.parent / "resources" / "bad.fmu").write_bytes(fmu.read_bytes())
        if v == "true":
            with pytest.raises(CliError, match="must have variability"):
                loader.load(p)
        else:
            sc, r = result(p)
            assert r.data.tobytes() == reference.data.tobytes()
            assert any("must have variability" in w for w in r.warnings)


# -- duplicate zip entries -------------------------------------------------------------------
def test_duplicate_zip_entries_with_the_same_bytes_are_a_warning(demo, tmp_path, reference):
    """As the FMI 3 Roberts Reference FMU has under extra/."""
    fmu = rewrite(demo("demo_gain"), tmp_path / "dup.fmu",
                  extra=[("extra/notes.txt", b"same"), ("extra/notes.txt", b"same")])
    assert [i.filename for i in zipfile.ZipFile(fmu).infolist()].count("extra/notes.txt") == 2
    sc, r = result(scenario(tmp_path, fmu))
    assert r.data.tobytes() == reference.data.tobytes()
    assert any("duplicate zip entry 'extra/notes.txt' (same contents" in w
               for w in r.warnings)
    out = tmp_path / "r.csv"
    assert main(["run", str(scenario(tmp_path, fmu)), "-o", str(out), "-q"]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert any("duplicate zip entry" in w for w in side["warnings"])


def test_duplicate_zip_entries_with_different_bytes_are_refused(demo, tmp_path):
    fmu = rewrite(demo("demo_gain"), tmp_path / "dup.fmu",
                  extra=[("extra/notes.txt", b"one"), ("extra/notes.txt", b"two")])
    for validate in (None, False):  # not a modelDescription rule: refused in both modes
        with pytest.raises(CliError, match="duplicate zip entry 'extra/notes.txt' with "
                           "different contents"):
            loader.load(scenario(tmp_path, fmu, validate=validate))


def test_a_duplicated_model_description_with_other_bytes_is_refused(demo, tmp_path):
    with zipfile.ZipFile(demo("demo_gain")) as zf:
        md = zf.read("modelDescription.xml")
    fmu = rewrite(demo("demo_gain"), tmp_path / "dup.fmu",
                  extra=[("modelDescription.xml", md.replace(b"gain", b"gain "))])
    with pytest.raises(CliError, match="duplicate zip entry 'modelDescription.xml' with "
                       "different"):
        loader.load(scenario(tmp_path, fmu))
