"""SSP import, element by element, from small SSDs written by hand from the standard.

Each test states the element, writes the smallest SSD that uses it and checks either the run
(against a closed form or the equivalent TOML scenario, bit for bit) or the error message
(element and line).
"""
import numpy as np
import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from _ssp_files import component, line_of, pack, ssd, ssm, ssv
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate

OSC = component("osc", "demo_oscillator", [("x", "output", "Real", None)])
GAIN = component("gain", "demo_gain", [("u", "input", "Real", None),
                                       ("y", "output", "Real", None)])


def flat(conn_attrs='startElement="osc" startConnector="x" endElement="gain" endConnector="u"',
         inner="", gain=GAIN):
    return f"""  <ssd:System name="top">
    <ssd:Elements>{OSC}{gain}</ssd:Elements>
    <ssd:Connections><ssd:Connection {conn_attrs}>{inner}</ssd:Connection></ssd:Connections>
  </ssd:System>
"""


def toml_twin(tmp_path, extra_conn="", params="", stop=0.2, step=0.01):
    """The same system as a TOML scenario (the reference run)."""
    return write_scenario(tmp_path, f"""
        connections = [{extra_conn or "'osc.x -> gain.u'"}]
        [run]
        stop = {stop}
        step = {step}
        [instances.osc]
        fmu = "{{fmus}}/fmi2/demo_oscillator.fmu"
        [instances.gain]
        fmu = "{{fmus}}/fmi2/demo_gain.fmu"
        parameters = {{ {params} }}
        """, name="twin.toml")


def run(path, **kw):
    sc = scenario.load(path, **kw)
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.status == "ok"
    return sc, r


def same(a, b):
    assert a.columns == b.columns
    assert a.data.tobytes() == b.data.tobytes()


# -- system, components, connectors, connections, DefaultExperiment --------------------------
def test_flat_system_runs_like_the_toml_twin_ssd_and_ssp(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(), start=0.0, stop=0.2, step=0.01)
    _, ref = run(toml_twin(tmp_path))
    sc, r = run(p)
    same(r, ref)
    assert (sc.system.start, sc.system.stop, sc.system.step) == (0.0, 0.2, 0.01)
    _, z = run(pack(p, tmp_path / "hand.ssp"))
    same(z, ref)


def test_default_experiment_start_stop(demo, tmp_path):
    sc, r = run(ssd(tmp_path, demo, flat(), start=0.1, stop=0.3, step=0.05))
    assert (sc.system.start, sc.system.stop) == (0.1, 0.3)
    assert list(r.times) == [0.1, 0.15, 0.2, 0.25, 0.3]


def test_no_step_in_the_file_is_an_error_naming_the_option(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(), experiment=False,
            units='  <ssd:DefaultExperiment startTime="0" stopTime="0.2"/>\n')
    with pytest.raises(CliError, match="run.step: the file does not give the communication "
                       "step; give --step"):
        scenario.load(p)
    sc, _ = run(p, step=0.01)
    assert sc.system.step == 0.01


def test_no_default_experiment_needs_stop(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(), experiment=False)
    with pytest.raises(CliError, match="run.stop: the file does not give the stop time"):
        scenario.load(p, step=0.01)


def test_schema_error_names_the_line(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(conn_attrs='startElement="osc" startConnector="x" '
                                 'endElement="gain"'))
    n = line_of(p, "<ssd:Connection ")
    with pytest.raises(CliError, match=r"SystemStructure.ssd: does not follow the SSP 1.0 "
                       rf"schema.*\n  .*SystemStructure.ssd:{n}: .*endConnector"):
        scenario.load(p)


def test_non_numeric_parameter_is_a_schema_error(demo, tmp_path):
    binding = """<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
      <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
      <ssv:Parameter name="k"><ssv:Real value="two"/></ssv:Parameter>
      </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>
      </ssd:ParameterBindings>"""
    gain = component("gain", "demo_gain", [("u", "input", "Real", None)], binding)
    p = ssd(tmp_path, demo, flat(gain=gain))
    with pytest.raises(CliError, match=rf":{line_of(p, 'two')}: .*'two' is not a valid value of "
                       "the atomic type 'xs:double'"):
        scenario.load(p)


@pytest.mark.parametrize("attr,msg", [
    ('kind="inout"', "kind='inout' is not supported"),
    ('kind="parameter"', "kind='parameter' but the FMU's variable is input"),
])
def test_connector_kind(demo, tmp_path, attr, msg):
    gain = GAIN.replace('name="u" kind="input"', f'name="u" {attr}')
    with pytest.raises(CliError, match=r"SystemStructure.ssd:\d+: <ssd:Connector name='u'>: "
                       + msg):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain)))


@pytest.mark.parametrize("typ,msg", [
    ("Integer", "type Integer but the FMU's variable is Real"),
    ("String", "type String but the FMU's variable is Real"),
    ("Binary", r"<ssd:Connection>: gain.u is a Binary connector; this tool cannot carry "
               "Binary values"),  # connected: refused (unconnected: tests/test_ssp_idioms.py)
])
def test_connector_type(demo, tmp_path, typ, msg):
    gain = GAIN.replace('kind="input"><ssc:Real/>', f'kind="input"><ssc:{typ}/>')
    with pytest.raises(CliError, match=msg):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain)))


def test_connector_of_a_missing_variable_and_undeclared_connector(demo, tmp_path):
    gain = GAIN.replace('name="y"', 'name="nope"')
    with pytest.raises(CliError, match="demo_gain.fmu has no variable 'nope'"):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain)))
    p = ssd(tmp_path, demo, flat(conn_attrs='startElement="osc" startConnector="x" '
                                 'endElement="gain" endConnector="k"'))
    with pytest.raises(CliError, match=rf":{line_of(p, '<ssd:Connection ')}: <ssd:Connection>: "
                       "endConnector='k': element 'gain' declares no such connector"):
        scenario.load(p)


def test_connection_from_an_input_is_an_error(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(conn_attrs='startElement="gain" startConnector="u" '
                                 'endElement="gain" endConnector="u"'))
    with pytest.raises(CliError, match=r"connects gain.u \(input\) and gain.u \(input\): "
                       "both are sinks"):
        scenario.load(p)


@pytest.mark.parametrize("attrs,msg", [
    ('type="application/x-ssp-definition"', "only FMU components"),
    ('implementation="ScheduledExecution"', "implementation='ScheduledExecution' is not "
                                            "supported"),  # SSP 2.0
    ('implementation="ModelExchange"', "has no Model Exchange interface"),
])
def test_component_attributes(demo, tmp_path, attrs, msg):
    gain = GAIN.replace('<ssd:Component name="gain"', f'<ssd:Component name="gain" {attrs}')
    with pytest.raises(CliError, match=r"<ssd:Component name='gain'>: .*" + msg):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain), version="2.0"))


# -- nested systems ---------------------------------------------------------------------------
NESTED = f"""  <ssd:System name="top">
    <ssd:Elements>{OSC}
      <ssd:System name="ctrl">
        <ssd:Connectors>
          <ssd:Connector name="in" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:Elements>{GAIN}</ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>
          <ssd:Connection startElement="gain" startConnector="y" endConnector="out"/>
        </ssd:Connections>
      </ssd:System>
      {component("lag", "demo_lag", [("u", "input", "Real", None),
                                     ("y", "output", "Real", None)])}
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="osc" startConnector="x" endElement="ctrl" endConnector="in"/>
      <ssd:Connection startElement="ctrl" startConnector="out" endElement="lag" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
"""


def test_nested_system_is_flattened_with_qualified_names(demo, tmp_path):
    sc, r = run(ssd(tmp_path, demo, NESTED))
    assert [i.name for i in sc.system.instances] == ["osc", "ctrl/gain", "lag"]
    assert [str(c) for c in sc.system.connections] == ["osc.x -> ctrl/gain.u",
                                                       "ctrl/gain.y -> lag.u"]
    ref = write_scenario(tmp_path, """
        connections = ["osc.x -> g.u", "g.y -> lag.u"]
        [run]
        stop = 0.2
        step = 0.01
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        [instances.g]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        """)
    _, rr = run(ref)
    assert r.data.tobytes() == rr.data.tobytes()
    assert r.columns == [c.replace("g.", "ctrl/gain.") if c.startswith("g.") else c
                         for c in rr.columns]


def test_system_input_without_source_is_an_error(demo, tmp_path):
    text = NESTED.replace('<ssd:Connection startElement="osc" startConnector="x" '
                          'endElement="ctrl" endConnector="in"/>', "")
    with pytest.raises(CliError, match="no output reaches ctrl/gain.u"):
        scenario.load(ssd(tmp_path, demo, text))


# -- transformations --------------------------------------------------------------------------
def test_linear_transformation(demo, tmp_path):
    p = ssd(tmp_path, demo, flat(inner='<ssc:LinearTransformation factor="2" offset="3"/>'))
    sc, r = run(p)
    assert "y = x * 2.0 + 3.0" in str(sc.resolved.conversions[0])
    _, ref = run(toml_twin(tmp_path, "{from = 'osc.x', to = 'gain.u', factor = 2, offset = 3}"))
    same(r, ref)
    x = simulate(scenario.load(toml_twin(tmp_path)).system)
    # gain k = 1: y = u = 2 x + 3 at every point (Gauss-Seidel, gain after osc)
    assert np.array_equal(r.column("gain.y"), x.column("osc.x") * 2.0 + 3.0)


def test_linear_transformation_inside_nested_systems_composes(demo, tmp_path):
    text = NESTED.replace('endElement="ctrl" endConnector="in"/>',
                          'endElement="ctrl" endConnector="in">'
                          '<ssc:LinearTransformation factor="2"/></ssd:Connection>').replace(
        '<ssd:Connection startConnector="in" endElement="gain" endConnector="u"/>',
        '<ssd:Connection startConnector="in" endElement="gain" endConnector="u">'
        '<ssc:LinearTransformation offset="1"/></ssd:Connection>')
    sc, _ = run(ssd(tmp_path, demo, text))
    [conv] = sc.resolved.conversions
    assert str(conv.connection) == "osc.x -> ctrl/gain.u"
    assert (conv.transform.factor, conv.transform.offset) == (2.0, 1.0)


THRESH = """  <ssd:System name="top">
    <ssd:Elements>{osc}
      {cmp}
      {cnt}
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="osc" startConnector="x" endElement="cmp" endConnector="u"/>
      <ssd:Connection startElement="cmp" startConnector="above" endElement="cnt"
                      endConnector="enable">{xf}</ssd:Connection>
    </ssd:Connections>
  </ssd:System>
"""


def _thresh(xf):
    cmp = component("cmp", "demo_threshold", [("u", "input", "Real", None),
                                             ("above", "output", "Boolean", None)])
    cnt = component("cnt", "demo_threshold", [("enable", "input", "Boolean", None),
                                             ("count", "output", "Integer", None)])
    return THRESH.format(osc=OSC, cmp=cmp, cnt=cnt, xf=xf)


def test_boolean_mapping_transformation(demo, tmp_path):
    xf = ('<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
          '<ssc:MapEntry source="false" target="true"/></ssc:BooleanMappingTransformation>')
    p = ssd(tmp_path, demo, _thresh(xf), stop=1.0)
    sc = scenario.load(p)
    assert scenario.load(p).data["connections"][1]["map"] == [[True, False], [False, True]]
    r = simulate(sc.system, models=sc.resolved.models)
    above, count = r.column("cmp.above"), r.column("cnt.count")
    assert 0 < above.sum() < len(above)
    # cnt counts the steps whose input was true, i.e. where cmp.above was false
    assert count[-1] == len(above) - 1 - above[:-1].sum()


def test_integer_mapping_transformation(demo, tmp_path):
    # an integer map on a Boolean connection is refused where it is written
    xf = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="0" target="2"/>'
          '</ssc:IntegerMappingTransformation>')
    p = ssd(tmp_path, demo, _thresh(xf))
    with pytest.raises(CliError, match=r"<ssd:Connection>: IntegerMappingTransformation on a "
                       r"Boolean connector"):
        scenario.load(p)


def test_integer_mapping_transformation_runs(demo, tmp_path):
    sw = component("sw", "mode_switch", [("mode", "input", "Integer", None),
                                         ("omega1", "output", "Real", None)])
    cnt = component("cnt", "demo_threshold", [("count", "output", "Integer", None)],
                    """<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
                    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
                    <ssv:Parameter name="enable"><ssv:Boolean value="true"/></ssv:Parameter>
                    </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>
                    </ssd:ParameterBinding></ssd:ParameterBindings>""")
    text = f"""<ssd:System name="top"><ssd:Elements>{cnt}{sw}</ssd:Elements>
      <ssd:Connections><ssd:Connection startElement="cnt" startConnector="count"
        endElement="sw" endConnector="mode"><ssc:IntegerMappingTransformation>
        <ssc:MapEntry source="0" target="3"/><ssc:MapEntry source="1" target="2"/>
        <ssc:MapEntry source="2" target="1"/></ssc:IntegerMappingTransformation>
      </ssd:Connection></ssd:Connections></ssd:System>
    """
    from cyclo_cosim.toolchain.build import build
    build(["mode_switch"], (2,))
    p = ssd(tmp_path, demo, text, stop=0.02, fmus=("demo_threshold", "mode_switch"))
    sc = scenario.load(p, sets=["sw.aquatic_omega1=3.0", "sw.aerial_omega1=2.0",
                                "sw.terrestrial_omega1=1.0"])
    r = simulate(sc.system, models=sc.resolved.models)
    assert list(r.column("cnt.count")) == [0, 1, 2]
    assert list(r.column("sw.omega1")) == [3.0, 2.0, 1.0]


def test_enumeration_mapping_transformation_on_booleans_is_refused(demo, tmp_path):
    # (on enumerations it runs: tests/test_ssp_types.py)
    xf = ('<ssc:EnumerationMappingTransformation><ssc:MapEntry source="a" target="b"/>'
          '</ssc:EnumerationMappingTransformation>')
    with pytest.raises(CliError, match=r":\d+: <ssd:Connection>: EnumerationMapping"
                       "Transformation needs Enumeration variables"):
        scenario.load(ssd(tmp_path, demo, _thresh(xf)))


# -- units ------------------------------------------------------------------------------------
UNITS = """  <ssd:Units>
    <ssc:Unit name="deg"><ssc:BaseUnit rad="1" factor="0.017453292519943295"/></ssc:Unit>
    <ssc:Unit name="rad"><ssc:BaseUnit rad="1"/></ssc:Unit>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
  </ssd:Units>
"""


def _unit_gains(osc_unit, gain_unit):
    osc = component("osc", "demo_oscillator", [("x", "output", "Real", osc_unit)])
    gain = component("gain", "demo_gain", [("u", "input", "Real", gain_unit),
                                           ("y", "output", "Real", None)])
    return osc, gain


def test_connector_units_convert_with_ssd_units(demo, tmp_path, capsys):
    # demo FMUs declare no units for x and u ("1"): the connector units are the SSD's. A unit
    # on a connector whose FMU variable says "1" is refused, so use FMU copies without units.
    from _unit_fmus import with_units
    res = tmp_path / "hand" / "resources"
    p = ssd(tmp_path, demo, flat().replace(OSC, component(
        "osc", "osc_deg", [("x", "output", "Real", "deg")])).replace(GAIN, component(
            "gain", "gain_rad", [("u", "input", "Real", "rad"), ("y", "output", "Real", None)])),
        units=UNITS)
    with_units(demo("demo_oscillator"), res / "osc_deg.fmu", {"x": "deg"})
    with_units(demo("demo_gain"), res / "gain_rad.fmu", {"u": "rad"})
    sc, r = run(p)
    [conv] = sc.resolved.conversions
    assert conv.transform.factor == 0.017453292519943295
    assert np.array_equal(r.column("gain.y"), r.column("osc.x") * 0.017453292519943295)
    assert main(["plan", str(p)]) == 0
    n = line_of(p, "<ssd:Connection ")
    assert ("osc.x -> gain.u: connection transform (SSP line "
            f"{n}: unit deg -> rad): y = x * 0.017453292519943295 + 0.0") in capsys.readouterr().out


def test_suppress_unit_conversion_and_incompatible_units(demo, tmp_path):
    from _unit_fmus import with_units
    res = tmp_path / "hand" / "resources"
    base = flat().replace(OSC, component("osc", "osc_m", [("x", "output", "Real", "m")])) \
        .replace(GAIN, component("gain", "gain_rad", [("u", "input", "Real", "rad"),
                                                      ("y", "output", "Real", None)]))
    p = ssd(tmp_path, demo, base, units=UNITS)
    with_units(demo("demo_oscillator"), res / "osc_m.fmu", {"x": "m"})
    with_units(demo("demo_gain"), res / "gain_rad.fmu", {"u": "rad"})
    with pytest.raises(CliError, match=r":\d+: <ssd:Connection>: incompatible units: 'm' \(m\)"
                       r" and 'rad' \(rad\) are different quantities"):
        scenario.load(p)
    p = ssd(tmp_path, demo, base.replace('endConnector="u"',
                                         'endConnector="u" suppressUnitConversion="true"'),
            units=UNITS)
    _, r = run(p)
    assert np.array_equal(r.column("gain.y"), r.column("osc.x"))


def test_connector_unit_that_differs_from_the_fmu_is_an_error(demo, tmp_path):
    p = ssd(tmp_path, demo, flat().replace(OSC, component(
        "osc", "demo_oscillator", [("x", "output", "Real", "deg")])), units=UNITS)
    with pytest.raises(CliError, match="unit 'deg' but the FMU's variable is in '1'"):
        scenario.load(p)


# -- parameters -------------------------------------------------------------------------------
def _binding(inner, attrs=""):
    return (f"<ssd:ParameterBindings><ssd:ParameterBinding {attrs}>{inner}"
            "</ssd:ParameterBinding></ssd:ParameterBindings>")


def _values(body):
    return ('<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>'
            f"{body}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>")


def test_inline_parameter_values(demo, tmp_path):
    gain = component("gain", "demo_gain", [("u", "input", "Real", None),
                                           ("y", "output", "Real", None)],
                     _binding(_values('<ssv:Parameter name="k"><ssv:Real value="-3.5"/>'
                                      '</ssv:Parameter>')))
    _, r = run(ssd(tmp_path, demo, flat(gain=gain)))
    _, ref = run(toml_twin(tmp_path, params="k = -3.5"))
    same(r, ref)


def test_parameter_source_ssv_file_and_ssp_archive(demo, tmp_path):
    gain = component("gain", "demo_gain", [("u", "input", "Real", None),
                                           ("y", "output", "Real", None)],
                     _binding("", 'source="resources/gain.ssv"'))
    files = {"resources/gain.ssv": ssv('<ssv:Parameters><ssv:Parameter name="k">'
                                       '<ssv:Real value="4"/></ssv:Parameter></ssv:Parameters>')}
    p = ssd(tmp_path, demo, flat(gain=gain), files=files)
    _, ref = run(toml_twin(tmp_path, params="k = 4.0"))
    same(run(p)[1], ref)
    same(run(pack(p, tmp_path / "a.ssp"))[1], ref)


def test_ssv_schema_error_names_the_file_and_line(demo, tmp_path):
    gain = component("gain", "demo_gain", [("u", "input", "Real", None)],
                     _binding("", 'source="resources/gain.ssv"'))
    files = {"resources/gain.ssv": ssv('<ssv:Parameters><ssv:Parameter name="k">'
                                       '<ssv:Real/></ssv:Parameter></ssv:Parameters>')}
    p = pack(ssd(tmp_path, demo, flat(gain=gain), files=files), tmp_path / "a.ssp")
    with pytest.raises(CliError, match=r"a.ssp:resources/gain.ssv: does not follow the SSP "
                       r"1.0 schema.*\n  .*gain.ssv:5: .*value"):
        scenario.load(p)


def test_parameter_unit_is_converted(demo, tmp_path):
    from _unit_fmus import with_units
    gain = component("gain", "gain_rad", [("u", "input", "Real", None)],
                     _binding(_values('<ssv:Parameter name="k"><ssv:Real value="90" unit="deg"/>'
                                      '</ssv:Parameter>')))
    p = ssd(tmp_path, demo, flat(gain=gain), units=UNITS)
    with_units(demo("demo_gain"), tmp_path / "hand" / "resources" / "gain_rad.fmu", {"k": "rad"})
    sc = scenario.load(p)
    assert sc.data["instances"]["gain"]["parameters"]["k"] == 90 * 0.017453292519943295


def test_parameter_mapping_ssm_with_transformation(demo, tmp_path):
    gain = component("gain", "demo_gain", [("u", "input", "Real", None),
                                           ("y", "output", "Real", None)],
                     _binding(_values('<ssv:Parameter name="gain_factor"><ssv:Real value="2"/>'
                                      '</ssv:Parameter>')
                              + '<ssd:ParameterMapping source="resources/names.ssm"/>'))
    files = {"resources/names.ssm": ssm(
        '<ssm:MappingEntry source="gain_factor" target="k">'
        '<ssc:LinearTransformation factor="10" offset="0.5"/></ssm:MappingEntry>')}
    sc = scenario.load(ssd(tmp_path, demo, flat(gain=gain), files=files))
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 20.5}


def test_system_level_binding_with_prefix_and_precedence(demo, tmp_path):
    # component level says k = 1; the system level (prefix "gain.") says k = 7 and wins
    gain = component("gain", "demo_gain", [("u", "input", "Real", None)],
                     _binding(_values('<ssv:Parameter name="k"><ssv:Real value="1"/>'
                                      '</ssv:Parameter>')))
    text = flat(gain=gain).replace(
        '<ssd:Elements>', _binding(_values('<ssv:Parameter name="k"><ssv:Real value="7"/>'
                                           '</ssv:Parameter><ssv:Parameter name="osc.w">'
                                           '<ssv:Real value="3"/></ssv:Parameter>'),
                                   'prefix="gain."').replace("gain.", "", 0)
        + '<ssd:Elements>', 1)
    with pytest.raises(CliError, match="instance gain has no variable 'osc.w'"):
        scenario.load(ssd(tmp_path, demo, text))
    text = text.replace('name="osc.w"', 'name="k2"').replace(
        '<ssv:Parameter name="k2"><ssv:Real value="3"/></ssv:Parameter>', "")
    sc = scenario.load(ssd(tmp_path, demo, text))
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 7.0}


def test_system_level_hierarchical_names(demo, tmp_path):
    text = NESTED.replace('<ssd:Elements>', _binding(_values(
        '<ssv:Parameter name="ctrl.gain.k"><ssv:Real value="5"/></ssv:Parameter>'
        '<ssv:Parameter name="osc.w"><ssv:Real value="2"/></ssv:Parameter>')) + '<ssd:Elements>',
        1)
    sc = scenario.load(ssd(tmp_path, demo, text))
    assert sc.data["instances"]["ctrl/gain"]["parameters"] == {"k": 5.0}
    assert sc.data["instances"]["osc"]["parameters"] == {"w": 2.0}


@pytest.mark.parametrize("body,msg", [
    ('<ssv:Parameter name="nope"><ssv:Real value="1"/></ssv:Parameter>',
     "has no variable 'nope'"),
    ('<ssv:Parameter name="k"><ssv:Integer value="1"/></ssv:Parameter>',
     "Integer value for gain.k, which is Real"),
    ('<ssv:Parameter name="k"><ssv:String value="x"/></ssv:Parameter>',
     "String value for gain.k, which is Real"),
    ('<ssv:Parameter name="k"><ssv:Binary value="00"/></ssv:Parameter>',
     "Binary values are not supported"),
])
def test_bad_parameters_are_errors_with_lines(demo, tmp_path, body, msg):
    gain = component("gain", "demo_gain", [("u", "input", "Real", None)],
                     _binding(_values(body)))
    with pytest.raises(CliError, match=r"SystemStructure.ssd:\d+: .*" + msg):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain)))


# -- SSP 2.0 and versions ---------------------------------------------------------------------
def test_ssp_2_0_types_and_kinds(demo, tmp_path):
    osc = component("osc", "demo_oscillator", [("x", "output", "Float64", None)])
    gain = component("gain", "demo_gain", [("u", "input", "Float64", None),
                                           ("y", "output", "Float64", None)],
                     _binding(_values('<ssv:Parameter name="k"><ssv:Float64 value="2"/>'
                                      '</ssv:Parameter>').replace('version="1.0"',
                                                                  'version="2.0"')))
    text = flat(gain=gain).replace(OSC, osc)
    _, r = run(ssd(tmp_path, demo, text, version="2.0"))
    _, ref = run(toml_twin(tmp_path, params="k = 2.0"))
    same(r, ref)
    # a 2.0 type in a 1.0 file is a schema error
    with pytest.raises(CliError, match="does not follow the SSP 1.0 schema"):
        scenario.load(ssd(tmp_path, demo, text, version="1.0"))


def test_ssp_2_0_clock_and_dimensions_are_refused(demo, tmp_path):
    gain = GAIN.replace('<ssc:Real/></ssd:Connector>',
                        '<ssc:Float64/><ssc:Dimension size="2"/></ssd:Connector>', 1)
    with pytest.raises(CliError, match=r"<ssc:Dimension>: not supported: arrays"):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain).replace("ssc:Real", "ssc:Float64"),
                          version="2.0"))


@pytest.mark.parametrize("version", ["3.0", "0.9"])
def test_unknown_version_is_an_error(demo, tmp_path, version):
    with pytest.raises(CliError, match=f"version='{version}': this reader knows SSP 1.0 and "
                       "2.0"):
        scenario.load(ssd(tmp_path, demo, flat(), version=version))


# -- what is not supported --------------------------------------------------------------------
def test_signal_dictionary_is_refused_with_element_and_line(demo, tmp_path):
    text = flat().replace("</ssd:Connections>", """</ssd:Connections>
    <ssd:SignalDictionaries>
      <ssd:SignalDictionary name="bus" source="resources/bus.ssb"/>
    </ssd:SignalDictionaries>""")
    p = ssd(tmp_path, demo, text)
    n = line_of(p, "<ssd:SignalDictionaries>")
    with pytest.raises(CliError, match=rf"SystemStructure.ssd:{n}: <ssd:SignalDictionaries>: not "
                       "supported: signal dictionaries"):
        scenario.load(p)


def test_other_tools_annotations_are_warnings(demo, tmp_path, capsys):
    text = flat().replace("</ssd:Connections>", """</ssd:Connections>
    <ssd:Annotations><ssc:Annotation type="com.example.layout"><x/></ssc:Annotation>
    </ssd:Annotations>""")
    p = ssd(tmp_path, demo, text)
    assert main(["validate", str(p)]) == 0
    out = capsys.readouterr().out
    assert "warning: " in out and "annotation type 'com.example.layout' on <ssd:System> is " \
        "not used" in out


def test_geometry_is_accepted(demo, tmp_path):
    gain = GAIN.replace("</ssd:Connectors>", '</ssd:Connectors><ssd:ElementGeometry x1="0" '
                        'y1="0" x2="1" y2="1"/>')
    run(ssd(tmp_path, demo, flat(gain=gain)))


def test_ssp_2_0_component_without_source_and_metadata(demo, tmp_path, capsys):
    gain = GAIN.replace(' source="resources/demo_gain.fmu"', "")
    with pytest.raises(CliError, match=r"<ssd:Component name='gain'>: no source"):
        scenario.load(ssd(tmp_path, demo, flat(gain=gain), version="2.0"))
    meta = ('<ssc:MetaData kind="general" type="text/plain" source="resources/notes.txt"/>')
    p = ssd(tmp_path, demo, flat(), version="2.0", tail=meta + "\n",
            files={"resources/notes.txt": "hi"})
    assert main(["validate", str(p)]) == 0
    assert "<ssc:MetaData>: not used by this tool" in capsys.readouterr().out


def test_parameter_binding_attributes_that_are_refused(demo, tmp_path):
    for attrs, msg in (('source="x.ssv" sourceBase="component"', "sourceBase='component'"),
                       ('type="application/x-other"', "only SSP parameter sets")):
        gain = component("gain", "demo_gain", [("u", "input", "Real", None)],
                         _binding("", attrs))
        with pytest.raises(CliError, match=r"<ssd:ParameterBinding>: .*" + msg):
            scenario.load(ssd(tmp_path, demo, flat(gain=gain)))


def test_ssv_file_with_its_own_units(demo, tmp_path):
    from _unit_fmus import with_units
    gain = component("gain", "gain_rad", [("u", "input", "Real", None)],
                     _binding("", 'source="resources/p.ssv"'))
    body = ('<ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="180" unit="grad"/>'
            '</ssv:Parameter></ssv:Parameters><ssv:Units><ssc:Unit name="grad">'
            '<ssc:BaseUnit rad="1" factor="0.015707963267948967"/></ssc:Unit></ssv:Units>')
    p = ssd(tmp_path, demo, flat(gain=gain), files={"resources/p.ssv": ssv(body)})
    with_units(demo("demo_gain"), tmp_path / "hand" / "resources" / "gain_rad.fmu", {"k": "rad"})
    assert scenario.load(p).data["instances"]["gain"]["parameters"]["k"] == \
        180 * 0.015707963267948967
