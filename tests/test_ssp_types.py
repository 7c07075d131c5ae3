"""SSP with every FMI 3 scalar type (the hand-written alltypes3 FMU of test_fmi_types): SSP 1.0
writes FMI 3's float/integer types as Real/Integer and enumerations as ssc:Enumeration with
ssd:Enumerations; SSP 2.0 files name the FMI 3 types (Float32, Int8, ...); an
EnumerationMappingTransformation maps item names through the FMUs' enumeration types."""
import zipfile

import pytest

from cfmus.build import build
from _ssp_files import component, ssd
from cyclo_cosim.scenario import loader as scenario, ssp
from cyclo_cosim.master import simulate
from cyclo_cosim.scenario.ssp.schema import load

NUMERIC = ["f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64"]


@pytest.fixture(scope="module")
def a3(tmp_path_factory):
    return build("alltypes3", 3, tmp_path_factory.mktemp("cfmus"))


def _toml(tmp_path, a3, conns, params):
    p = tmp_path / "s.toml"
    p.write_text(f"""
connections = [{conns}]
[run]
stop = 0.3
step = 0.1
[instances.a]
fmu = "{a3}"
parameters = {{ {params} }}
[instances.b]
fmu = "{a3}"
[record]
signals = ["a.f*_out", "a.i*_out", "a.u*_out", "a.bool_out", "a.enum_out", "b.f*_out",
           "b.i*_out", "b.u*_out", "b.bool_out", "b.enum_out"]
""")
    return p


def test_every_type_exports_to_valid_ssp_1_0_and_runs_back_the_same(a3, tmp_path):
    conns = ", ".join(f'"a.{n}_out -> b.{n}_in"' for n in NUMERIC + ["bool", "enum"])
    sc = scenario.load(_toml(tmp_path, a3, conns, 'i8_in = 100, enum_in = "green"'),
                       build=False)
    ref = simulate(sc.system, models=sc.resolved.models)
    assert ref.status == "ok"
    archive = ssp.export(sc, tmp_path / "t.ssp")
    with zipfile.ZipFile(archive) as zf:
        root, _ = load(None, "ssd", "t.ssd", zf.read("SystemStructure.ssd"))  # 1.0 XSD
    text = zipfile.ZipFile(archive).read("SystemStructure.ssd").decode()
    assert '<ssc:Enumeration name="Color"' in text and 'ssc:Item name="green" value="2"' in text
    assert 'ssv:Enumeration value="green"' in text
    back = scenario.load(archive, build=False)
    again = simulate(back.system, models=back.resolved.models)
    assert again.columns == ref.columns and again.data.tobytes() == ref.data.tobytes()


def _two(types):
    """An SSP 2.0 system a -> b over the given (var, SSP type) pairs."""
    a = component("a", "alltypes3", [(f"{v}_out", "output", t, None) for v, t in types])
    b = component("b", "alltypes3", [(f"{v}_in", "input", t, None) for v, t in types])
    conns = "".join(f'<ssd:Connection startElement="a" startConnector="{v}_out" '
                    f'endElement="b" endConnector="{v}_in">{{{v}}}</ssd:Connection>'
                    for v, _ in types)
    return (f'<ssd:System name="top"><ssd:Elements>{a}{b}</ssd:Elements>'
            f"<ssd:Connections>{conns}</ssd:Connections></ssd:System>\n")


def _fmus(a3):
    return lambda name: a3


def test_ssp_2_0_fmi3_types_and_enumeration_mapping(a3, tmp_path):
    types = [("f32", "Float32"), ("i8", "Int8"), ("u64", "UInt64"), ("enum", "Enumeration")]
    xf = ('<ssc:EnumerationMappingTransformation>'
          '<ssc:MapEntry source="red" target="blue"/><ssc:MapEntry source="green" target="red"/>'
          '<ssc:MapEntry source="blue" target="green"/></ssc:EnumerationMappingTransformation>')
    text = _two(types).format(f32="", i8="", u64="", enum=xf)
    text = text.replace('<ssc:Enumeration/>', '<ssc:Enumeration name="Color"/>')
    enums = ('  <ssd:Enumerations><ssc:Enumeration name="Color"><ssc:Item name="red" value="1"/>'
             '<ssc:Item name="green" value="2"/><ssc:Item name="blue" value="3"/>'
             '</ssc:Enumeration></ssd:Enumerations>\n')  # a connector's name must be defined
    p = ssd(tmp_path, _fmus(a3), text, version="2.0", stop=0.3, step=0.1,
            fmus=("alltypes3",), units=enums)
    sc = scenario.load(p, build=False)
    enum = next(c for c in sc.system.connections if c.dst_var == "enum_in")
    assert enum.transform.pairs == ((1.0, 3.0), (2.0, 1.0), (3.0, 2.0))
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.status == "ok", r.failure
    a_enum = r.column("a.enum_out")
    # b.enum_in (recorded via b's input start at t0, then) = map(a.enum_out)
    mapped = {1: 3, 2: 1, 3: 2}
    assert r.column("b.enum_out").tolist()[0] == ((mapped[int(a_enum[0])] - 1) % 3) + 1


def test_ssp_1_0_integer_connector_fits_fmi3_integer_types(a3, tmp_path):
    text = _two([("i16", "Integer"), ("f32", "Real")]).format(i16="", f32="")
    p = ssd(tmp_path, _fmus(a3), text, stop=0.3, step=0.1, fmus=("alltypes3",))
    sc = scenario.load(p, build=False)
    assert simulate(sc.system, models=sc.resolved.models).status == "ok"
    text = _two([("i16", "Boolean")]).format(i16="")
    with pytest.raises(Exception, match="type Boolean but the FMU's variable is Int16"):
        scenario.load(ssd(tmp_path, _fmus(a3), text, fmus=("alltypes3",)), build=False)

