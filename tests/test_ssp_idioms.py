"""SSP idioms other tools (OMSimulator among them) write, each on an SSD written by hand from the
SSP standard's text (tests/_ssp_files.py), each checked against a hand-computed result.

The demo FMUs: ``osc`` (demo_oscillator, output x, parameters amplitude and w), ``gain``
(demo_gain: y = k * u, exactly one multiplication in the FMU, so ``y == k * u`` holds bit for
bit), ``lag`` (demo_lag, parameter tau). Also: the reader's strictness about its own annotation,
enumerations and units (issue 23), and the reader's warnings in the sidecar.
"""
import json
import zipfile

import numpy as np
import pytest

from _master_fixtures import demo, write_scenario  # noqa: F401  (fixture)
from _ssp_files import component, line_of, ssd, ssm, ssv
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate
from cyclo_cosim.scenario import loader

OSC = component("osc", "demo_oscillator", [("x", "output", "Real", None)])


def gain(name="gain", extra="", k_connector=False):
    rows = [("u", "input", "Real", None), ("y", "output", "Real", None)]
    if k_connector:
        rows.append(("k", "parameter", "Real", None))
    return component(name, "demo_gain", rows, extra)


def binding(params, source=None, mapping=""):
    """An ssd:ParameterBindings with an inline parameter set (or a .ssv ``source``)."""
    if source:
        return (f'<ssd:ParameterBindings><ssd:ParameterBinding source="{source}">{mapping}'
                '</ssd:ParameterBinding></ssd:ParameterBindings>')
    body = "".join(f'<ssv:Parameter name="{n}"><ssv:Real value="{v}"/></ssv:Parameter>'
                   for n, v in params)
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{body}</ssv:Parameters>'
            f'</ssv:ParameterSet></ssd:ParameterValues>{mapping}</ssd:ParameterBinding>'
            '</ssd:ParameterBindings>')


def system(elements, connections, connectors="", bindings=""):
    conns = "".join(f"<ssd:Connection {c}/>" for c in connections)
    return f"""  <ssd:System name="top">
    {f'<ssd:Connectors>{connectors}</ssd:Connectors>' if connectors else ''}
    {bindings}
    <ssd:Elements>{elements}</ssd:Elements>
    {f'<ssd:Connections>{conns}</ssd:Connections>' if conns else ''}
  </ssd:System>
"""


def conn(a, b):
    """startElement/startConnector -> endElement/endConnector from 'elem.conn' ('.conn': the
    system's own connector)."""
    (se, sc), (ee, ec) = (x.split(".", 1) for x in (a, b))
    return (f'{f"startElement={chr(34)}{se}{chr(34)} " if se else ""}startConnector="{sc}" '
            f'{f"endElement={chr(34)}{ee}{chr(34)} " if ee else ""}endConnector="{ec}"')


def connector(name, kind, typ="Real"):
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{typ}/></ssd:Connector>'


def run(path, **kw):
    sc = loader.load(path, **kw)
    r = simulate(sc.system, models=sc.resolved.models)
    assert r.status == "ok"
    return sc, r


def col(r, name):
    return r.data[:, r.columns.index(name)]


# -- system input connectors valued by a parameter binding -----------------------------------
def test_a_system_input_given_its_value_by_a_binding(demo, tmp_path):
    """A system-level input with no incoming connection, valued by a ParameterBinding on the
    system: the component input it feeds holds that value all run (gain.y = 2 * 3)."""
    p = ssd(tmp_path, demo, system(gain(extra=binding([("k", 2)])), [conn(".u_in", "gain.u")],
                                   connectors=connector("u_in", "input"),
                                   bindings=binding([("u_in", 3)])))
    sc, r = run(p)
    assert sc.system.connections == []
    assert np.all(col(r, "gain.y") == 6.0)


def test_a_subsystem_input_valued_from_a_ssv_file_through_the_parent(demo, tmp_path):
    """``ctrl.in`` (a subsystem's connector, hierarchical name) in a .ssv of the root system,
    with a unit conversion: 1500 mm -> 1.5 m at the connector (which passes it on to gain.u,
    unit "1", unconverted), gain.y = 2 * 1.5 = 3."""
    sub = f"""<ssd:System name="ctrl">
        <ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Real unit="m"/>
        </ssd:Connector></ssd:Connectors>
        <ssd:Elements>{gain(extra=binding([("k", 2)]))}</ssd:Elements>
        <ssd:Connections><ssd:Connection {conn(".in", "gain.u")}
          suppressUnitConversion="true"/></ssd:Connections>
      </ssd:System>"""
    units = """  <ssd:Units>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
  </ssd:Units>
"""
    values = ssv('<ssv:Parameters><ssv:Parameter name="ctrl.in"><ssv:Real value="1500" '
                 'unit="mm"/></ssv:Parameter></ssv:Parameters>'
                 '<ssv:Units><ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/>'
                 '</ssc:Unit></ssv:Units>')
    p = ssd(tmp_path, demo, system(sub, [], bindings=binding(None, source="values.ssv")),
            units=units, files={"values.ssv": values})
    _, r = run(p)
    assert np.all(col(r, "ctrl/gain.y") == 2 * 1.5)


def test_a_system_input_without_value_or_source_names_both_remedies(demo, tmp_path):
    p = ssd(tmp_path, demo, system(gain(), [conn(".u_in", "gain.u")],
                                   connectors=connector("u_in", "input")))
    with pytest.raises(CliError, match="no output reaches gain.u .*give it a value with a "
                       "ParameterBinding"):
        loader.load(p)


def test_a_system_input_with_a_value_and_an_incoming_connection_is_refused(demo, tmp_path):
    sub = f"""<ssd:System name="ctrl">
        <ssd:Connectors>{connector("in", "input")}</ssd:Connectors>
        <ssd:Elements>{gain()}</ssd:Elements>
        <ssd:Connections><ssd:Connection {conn(".in", "gain.u")}/></ssd:Connections>
      </ssd:System>"""
    p = ssd(tmp_path, demo, system(OSC + sub, [conn("osc.x", "ctrl.in")],
                                   bindings=binding([("ctrl.in", 1)])))
    with pytest.raises(CliError, match="system connector 'in' of ctrl is given a value "
                       "at .* and fed by this connection"):
        loader.load(p)


# -- one mapping source for several targets ---------------------------------------------------
def test_one_mapping_source_feeds_several_parameters(demo, tmp_path):
    """An .ssm maps the .ssv's ``gain_k`` to both a.k and b.k: a.y = b.y = 4 * osc.x."""
    values = ssv('<ssv:Parameters><ssv:Parameter name="gain_k"><ssv:Real value="4"/>'
                 '</ssv:Parameter></ssv:Parameters>')
    mapping = ssm('<ssm:MappingEntry source="gain_k" target="a.k"/>'
                  '<ssm:MappingEntry source="gain_k" target="b.k"/>')
    bind = binding(None, source="values.ssv",
                   mapping='<ssd:ParameterMapping source="map.ssm"/>')
    p = ssd(tmp_path, demo, system(OSC + gain("a") + gain("b"),
                                   [conn("osc.x", "a.u"), conn("osc.x", "b.u")],
                                   bindings=bind),
            files={"values.ssv": values, "map.ssm": mapping})
    sc, r = run(p)
    assert sc.data["instances"]["a"]["parameters"] == {"k": 4.0}
    assert sc.data["instances"]["b"]["parameters"] == {"k": 4.0}
    x = col(r, "osc.x")
    assert np.any(x != 0)
    assert np.array_equal(col(r, "a.y"), 4.0 * x) and np.array_equal(col(r, "b.y"), 4.0 * x)


def test_one_source_mapped_to_one_target_twice_is_refused(demo, tmp_path):
    mapping = ssm('<ssm:MappingEntry source="gain_k" target="a.k"/>'
                  '<ssm:MappingEntry source="gain_k" target="a.k"/>')
    values = ssv('<ssv:Parameters><ssv:Parameter name="gain_k"><ssv:Real value="4"/>'
                 '</ssv:Parameter></ssv:Parameters>')
    bind = binding(None, source="values.ssv",
                   mapping='<ssd:ParameterMapping source="map.ssm"/>')
    p = ssd(tmp_path, demo, system(OSC + gain("a"), [conn("osc.x", "a.u")], bindings=bind),
            files={"values.ssv": values, "map.ssm": mapping})
    with pytest.raises(CliError, match=r"map.ssm:\d+: <ssm:MappingEntry>: source 'gain_k' is "
                       "mapped to 'a.k' twice"):
        loader.load(p)


# -- a connection into a parameter connector (parameter propagation) -------------------------
def test_a_parameter_sets_another_components_parameter(demo, tmp_path):
    """osc.amplitude (bound to 3) -> gain.k through a LinearTransformation (factor 2): gain.k
    is 6 before initialisation, so gain.y = 6 * osc.x; and osc's amplitude is 3 (x(0) = 3)."""
    osc = component("osc", "demo_oscillator", [("x", "output", "Real", None),
                                               ("amplitude", "parameter", "Real", None)],
                    binding([("amplitude", 3)]))
    p = ssd(tmp_path, demo, system(
        osc + gain(k_connector=True), [conn("osc.x", "gain.u")]).replace(
        "</ssd:Connections>", f'<ssd:Connection {conn("osc.amplitude", "gain.k")}>'
        '<ssc:LinearTransformation factor="2"/></ssd:Connection></ssd:Connections>'))
    sc, r = run(p)
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 6.0}
    assert col(r, "osc.x")[0] == 3.0
    assert np.array_equal(col(r, "gain.y"), 6.0 * col(r, "osc.x"))


def test_a_start_value_passes_when_nothing_binds_the_source(demo, tmp_path):
    """Unbound osc.amplitude has start 1.0 in the FMU: gain.k = 1 (gain.y = osc.x)."""
    osc = component("osc", "demo_oscillator", [("x", "output", "Real", None),
                                               ("amplitude", "parameter", "Real", None)])
    p = ssd(tmp_path, demo, system(osc + gain(extra=binding([("k", 5)]), k_connector=True),
                                   [conn("osc.x", "gain.u"), conn("osc.amplitude", "gain.k")]))
    sc, r = run(p)
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 1.0}
    assert any("set by a ParameterBinding and by this connection" in w
               for w in sc.resolved.warnings)
    assert np.array_equal(col(r, "gain.y"), col(r, "osc.x"))


def test_a_chain_of_parameter_connections_is_evaluated_in_its_order(demo, tmp_path):
    """System parameter K = 2 -> osc.amplitude -> gain.k (written in this file in the reverse
    order of evaluation): x(0) = 2 and gain.y = 2 * osc.x."""
    osc = component("osc", "demo_oscillator", [("x", "output", "Real", None),
                                               ("amplitude", "parameter", "Real", None)])
    p = ssd(tmp_path, demo, system(osc + gain(k_connector=True),
                                   [conn("osc.amplitude", "gain.k"), conn("osc.x", "gain.u"),
                                    conn(".K", "osc.amplitude")],
                                   connectors=connector("K", "parameter"),
                                   bindings=binding([("K", 2)])))
    sc, r = run(p)
    assert sc.data["instances"]["osc"]["parameters"] == {"amplitude": 2.0}
    assert sc.data["instances"]["gain"]["parameters"] == {"k": 2.0}
    assert col(r, "osc.x")[0] == 2.0
    assert np.array_equal(col(r, "gain.y"), 2.0 * col(r, "osc.x"))


def test_a_cycle_of_parameter_connections_is_refused(demo, tmp_path):
    a = component("a", "demo_gain", [("k", "parameter", "Real", None)])
    b = component("b", "demo_gain", [("k", "parameter", "Real", None)])
    p = ssd(tmp_path, demo, system(a + b, [conn("a.k", "b.k"), conn("b.k", "a.k")]))
    with pytest.raises(CliError, match="parameter connections form a cycle"):
        loader.load(p)


def test_an_output_that_changes_cannot_set_a_parameter(demo, tmp_path):
    p = ssd(tmp_path, demo, system(OSC + gain(k_connector=True),
                                   [conn("osc.x", "gain.u"), conn("osc.x", "gain.k")]))
    line = line_of(p, 'endConnector="k"')
    with pytest.raises(CliError, match=rf":{line}: .*osc.x sets the "
                       "parameter gain.k, but it is a continuous output, not fixed before the "
                       "run starts"):
        loader.load(p)


# -- parameters on system connectors (OMSimulator's SimpleSimulation17 / importStartValues) --
def test_system_parameter_connectors_set_component_parameters(demo, tmp_path):
    """The root system declares parameter connectors K and T, valued in a .ssv, connected to
    gain.k and lag.tau: the run equals the TOML scenario that sets k = 2.5, tau = 0.5."""
    values = ssv('<ssv:Parameters><ssv:Parameter name="K"><ssv:Real value="2.5"/>'
                 '</ssv:Parameter><ssv:Parameter name="T"><ssv:Real value="0.5"/>'
                 '</ssv:Parameter></ssv:Parameters>')
    lag = component("lag", "demo_lag", [("u", "input", "Real", None),
                                        ("tau", "parameter", "Real", None)])
    p = ssd(tmp_path, demo, system(OSC + gain(k_connector=True) + lag,
                                   [conn("osc.x", "gain.u"), conn("gain.y", "lag.u"),
                                    conn(".K", "gain.k"), conn(".T", "lag.tau")],
                                   connectors=connector("K", "parameter")
                                   + connector("T", "parameter"),
                                   bindings=binding(None, source="values.ssv")),
            files={"values.ssv": values})
    sc, r = run(p)
    assert np.array_equal(col(r, "gain.y"), 2.5 * col(r, "osc.x"))
    twin = write_scenario(tmp_path, """
        connections = ["osc.x -> gain.u", "gain.y -> lag.u"]
        [run]
        stop = 0.2
        step = 0.01
        [instances.osc]
        fmu = "{fmus}/fmi2/demo_oscillator.fmu"
        [instances.gain]
        fmu = "{fmus}/fmi2/demo_gain.fmu"
        parameters = { k = 2.5 }
        [instances.lag]
        fmu = "{fmus}/fmi2/demo_lag.fmu"
        parameters = { tau = 0.5 }
        """)
    _, ref = run(twin)
    assert r.columns == ref.columns and r.data.tobytes() == ref.data.tobytes()


def test_a_system_output_connector_cannot_be_given_a_value(demo, tmp_path):
    p = ssd(tmp_path, demo, system(OSC, [conn("osc.x", ".out")],
                                   connectors=connector("out", "output"),
                                   bindings=binding([("out", 1)])))
    with pytest.raises(CliError, match="connector 'out' of system \\(root\\) is output"):
        loader.load(p)


# -- connections written in reverse ----------------------------------------------------------
def test_a_connection_written_from_input_to_output_runs_forward_with_a_warning(demo, tmp_path):
    fwd = ssd(tmp_path / "f", demo, system(OSC + gain(extra=binding([("k", 2)])),
                                           [conn("osc.x", "gain.u")]))
    rev = ssd(tmp_path / "r", demo, system(OSC + gain(extra=binding([("k", 2)])),
                                           [conn("gain.u", "osc.x")]))
    _, a = run(fwd)
    sc, b = run(rev)
    assert [str(c) for c in sc.system.connections] == ["osc.x -> gain.u"]
    assert a.data.tobytes() == b.data.tobytes()
    assert np.array_equal(col(b, "gain.y"), 2.0 * col(b, "osc.x"))
    line = line_of(rev, 'startElement="gain"')
    assert any(f":{line}: <ssd:Connection>: written from gain.u (input) to osc.x (output)" in w
               for w in sc.resolved.warnings)


def test_a_reversed_connection_through_a_subsystem(demo, tmp_path):
    """Inside ctrl: gain.u <- in written as (gain.u, in); outside: (ctrl.in, osc.x)."""
    sub = f"""<ssd:System name="ctrl">
        <ssd:Connectors>{connector("in", "input")}</ssd:Connectors>
        <ssd:Elements>{gain()}</ssd:Elements>
        <ssd:Connections><ssd:Connection {conn("gain.u", ".in")}/></ssd:Connections>
      </ssd:System>"""
    sc, r = run(ssd(tmp_path, demo, system(OSC + sub, [conn("ctrl.in", "osc.x")])))
    assert [str(c) for c in sc.system.connections] == ["osc.x -> ctrl/gain.u"]
    assert sum("written from" in w for w in sc.resolved.warnings) == 2
    assert np.array_equal(col(r, "ctrl/gain.y"), col(r, "osc.x"))


def test_two_outputs_connected_are_refused(demo, tmp_path):
    p = ssd(tmp_path, demo, system(OSC + gain(), [conn("osc.x", "gain.y")]))
    with pytest.raises(CliError, match=r"connects osc.x \(output\) and gain.y \(output\): "
                       "both are sources"):
        loader.load(p)


# -- unconnected connectors of an unsupported type; FMI 2 and FMI 3 in one SSP ---------------
BLOB = ('    <Binary name="blob" valueReference="9" causality="parameter" variability="fixed" '
        'initial="exact"><Start value="00ff"/></Binary>\n  </ModelVariables>')


def fmi3_gain_with_binary(demo, out):
    """The FMI 3 demo_gain with a Binary parameter added (as FMI 3 exporters declare them)."""
    with zipfile.ZipFile(demo("demo_gain", 3)) as zi, zipfile.ZipFile(out, "w") as zo:
        for info in zi.infolist():
            data = zi.read(info)
            if info.filename == "modelDescription.xml":
                data = data.decode().replace("  </ModelVariables>", BLOB).encode()
            zo.writestr(info, data)
    return out


def mixed(demo, tmp_path, connections, record=""):
    gain3 = ('<ssd:Component name="gain" source="resources/gain3.fmu"><ssd:Connectors>'
             + connector("u", "input") + connector("y", "output")
             + connector("blob", "parameter", "Binary") + '</ssd:Connectors>'
             + binding([("k", 2)]) + '</ssd:Component>')
    tail = ""
    if record:
        tail = ('<ssd:Annotations><ssc:Annotation type="org.cyclo-cosim">'
                '<cc:Run xmlns:cc="https://cyclo-cosim.invalid/ssp/1" step="0.01">'
                f'<cc:Record signal="{record}"/></cc:Run></ssc:Annotation></ssd:Annotations>')
    p = ssd(tmp_path, demo, system(OSC + gain3, connections), fmus=("demo_oscillator",),
            experiment=False,
            units=f'  <ssd:DefaultExperiment startTime="0" stopTime="0.2">{tail or ""}'
                  '</ssd:DefaultExperiment>\n' if tail else
            '  <ssd:DefaultExperiment startTime="0" stopTime="0.2"/>\n')
    fmi3_gain_with_binary(demo, p.parent / "resources" / "gain3.fmu")
    return p


def test_fmi2_and_fmi3_in_one_ssp_with_an_unconnected_binary_connector(demo, tmp_path):
    p = mixed(demo, tmp_path, [conn("osc.x", "gain.u")])
    sc, r = run(p, step=0.01)
    assert {m.fmi for m in sc.resolved.models.values()} == {2, 3}
    assert np.array_equal(col(r, "gain.y"), 2.0 * col(r, "osc.x"))
    line = line_of(p, 'name="blob"')
    assert any(f":{line}: <ssc:Binary>: Binary connector 'blob' is left out" in w
               for w in sc.resolved.warnings)
    assert "gain.blob" not in r.columns


def test_a_binary_connector_that_is_connected_or_recorded_is_refused(demo, tmp_path):
    p = mixed(demo, tmp_path / "c", [conn("osc.x", "gain.u"), conn("gain.blob", "gain.u")])
    with pytest.raises(CliError, match="gain.blob is a Binary connector; this tool cannot "
                       "carry Binary values"):
        loader.load(p, step=0.01)
    p = mixed(demo, tmp_path / "r", [conn("osc.x", "gain.u")], record="gain.blob")
    with pytest.raises(CliError, match="blob"):
        loader.load(p)


# -- a parameter given twice in one .ssv -----------------------------------------------------
def test_a_parameter_given_twice_in_one_set_takes_the_last_with_a_warning(demo, tmp_path):
    values = ssv('<ssv:Parameters>\n<ssv:Parameter name="k"><ssv:Real value="1"/>'
                 '</ssv:Parameter>\n<ssv:Parameter name="k"><ssv:Real value="5"/>'
                 '</ssv:Parameter>\n</ssv:Parameters>')
    p = ssd(tmp_path, demo, system(OSC + gain(extra=binding(None, source="values.ssv")),
                                   [conn("osc.x", "gain.u")]), files={"values.ssv": values})
    sc, r = run(p)
    assert np.array_equal(col(r, "gain.y"), 5.0 * col(r, "osc.x"))
    first = line_of(p.parent / "values.ssv", 'value="1"')
    last = line_of(p.parent / "values.ssv", 'value="5"')
    assert any(f"values.ssv:{last}: parameter 'k' is given twice in one parameter set (lines "
               f"{first} and {last}): the last one, line {last}, is used" in w
               for w in sc.resolved.warnings)


# -- silent leniency that is now an error naming the line (issue 23) -------------------------
def cc_run(attrs, record=""):
    return ('  <ssd:DefaultExperiment startTime="0" stopTime="0.2"><ssd:Annotations>'
            '<ssc:Annotation type="org.cyclo-cosim">'
            f'<cc:Run xmlns:cc="https://cyclo-cosim.invalid/ssp/1" {attrs}>{record}</cc:Run>'
            '</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>\n')


def test_an_unknown_attribute_of_our_run_annotation_is_an_error(demo, tmp_path):
    p = ssd(tmp_path, demo, system(OSC, []), experiment=False,
            units=cc_run('step="0.01" stop="0.5"'))
    with pytest.raises(CliError, match=rf":{line_of(p, 'cc:Run')}: <cc:Run>: unknown attribute "
                       "'stop'"):
        loader.load(p)
    p = ssd(tmp_path / "b", demo, system(OSC, []), experiment=False,
            units=cc_run('step="0.01"', '<cc:Record signal="osc.x" every="2"/>'))
    with pytest.raises(CliError, match="<cc:Record>: unknown attribute 'every'"):
        loader.load(p)
    sc, _ = run(ssd(tmp_path / "c", demo, system(OSC, []), experiment=False,
                    units=cc_run('step="0.05" decimation="2"')))
    assert (sc.system.step, sc.system.decimation) == (0.05, 2)


def test_an_enumeration_connector_must_name_a_defined_enumeration(demo, tmp_path):
    g = gain().replace('name="u" kind="input"><ssc:Real/>',
                       'name="u" kind="input"><ssc:Enumeration name="Nope"/>')
    p = ssd(tmp_path, demo, system(OSC + g, [conn("osc.x", "gain.u")]))
    with pytest.raises(CliError, match=rf":{line_of(p, 'Nope')}: <ssc:Enumeration "
                       "name='Nope'>: enumeration 'Nope' is not defined in the SSD's "
                       "ssd:Enumerations"):
        loader.load(p)


def test_units_that_redefine_a_unit_differently_are_errors(demo, tmp_path):
    # the FMUs define s as <BaseUnit s="1"/>; an SSD saying factor 60 would decide conversions
    units = '  <ssd:Units><ssc:Unit name="s"><ssc:BaseUnit s="1" factor="60"/></ssc:Unit>' \
            '</ssd:Units>\n'
    p = ssd(tmp_path, demo, system(OSC + gain(), [conn("osc.x", "gain.u")]), units=units)
    line = line_of(p, 'factor="60"')
    with pytest.raises(CliError, match=rf":{line}: <ssc:Unit name='s'>: "
                       "unit 's' is defined differently here .* than in demo_oscillator.fmu"):
        loader.load(p)
    twice = ('  <ssd:Units>\n    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/>'
             '</ssc:Unit>\n    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.01"/>'
             '</ssc:Unit>\n  </ssd:Units>\n')
    p = ssd(tmp_path / "b", demo, system(OSC + gain(), [conn("osc.x", "gain.u")]), units=twice)
    with pytest.raises(CliError, match=rf":{line_of(p, '0.01')}: <ssc:Unit name='mm'>: unit "
                       f"'mm' is defined a second time, differently .*line "
                       f"{line_of(p, '0.001')}"):
        loader.load(p)
    same = twice.replace('factor="0.01"', 'factor="0.001"')  # the same twice: fine
    run(ssd(tmp_path / "c", demo, system(OSC + gain(), [conn("osc.x", "gain.u")]), units=same))


def test_reader_warnings_reach_the_sidecar(demo, tmp_path):
    p = ssd(tmp_path, demo, system(OSC + gain(), [conn("gain.u", "osc.x")]))
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert any("written from gain.u (input) to osc.x (output)" in w for w in side["warnings"])
    assert "written from gain.u" in out.with_suffix(".log").read_text()


def test_an_other_tools_annotation_warning_reaches_the_sidecar(demo, tmp_path):
    """The reader's warnings were only in the log: the sidecar's list missed them."""
    ann = ('<ssd:Annotations><ssc:Annotation type="org.openmodelica"><x/></ssc:Annotation>'
           '</ssd:Annotations>')
    p = ssd(tmp_path, demo, system(OSC + gain(), [conn("osc.x", "gain.u")]).replace(
        "  </ssd:System>", f"    {ann}\n  </ssd:System>"))
    out = tmp_path / "r.csv"
    assert main(["run", str(p), "-o", str(out), "-q"]) == 0
    side = json.loads(out.with_suffix(".json").read_text())
    assert any("annotation type 'org.openmodelica'" in w for w in side["warnings"])
