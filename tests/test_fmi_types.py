"""Every FMI 3 scalar type, FMI 2 String/Enumeration, arrays and unsupported types, on two
hand-written C FMUs (tests/cfmus: alltypes3 for FMI 3, strings2 for FMI 2; built by
tests/cfmus/build.py, checked with ``fmpy validate``). Their outputs are closed forms of the
inputs and the step count k (see the C files), so every value below is known exactly."""
import json
import textwrap

import numpy as np
import pandas as pd
import pytest

from cfmus.build import build
from cyclo_cosim.results import files as results
from cyclo_cosim.scenario import loader as scenario
from cyclo_cosim.cli import main
from cyclo_cosim.errors import CliError
from cyclo_cosim.master import simulate

NUMERIC = ["f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64"]
STARTS = {"f32": 0.5, "f64": 0.25, "i8": -3, "u8": 3, "i16": -300, "u16": 300, "i32": -70000,
          "u32": 70000, "i64": -5000000000, "u64": 5000000000}


@pytest.fixture(scope="module")
def cfmus(tmp_path_factory):
    from fmpy.validation import validate_fmu

    d = tmp_path_factory.mktemp("cfmus")
    out = {n: build(n, fmi, d) for n, fmi in (("alltypes3", 3), ("strings2", 2))}
    for p in out.values():
        assert validate_fmu(str(p)) == []
    return out


def scen(tmp_path, cfmus, body, name="s.toml"):
    text = textwrap.dedent(body).replace("{a3}", str(cfmus["alltypes3"])).replace(
        "{s2}", str(cfmus["strings2"]))
    p = tmp_path / name
    p.write_text(text)
    return p


def run(path, kernel="auto", **kw):
    sc = scenario.load(path, build=False, **kw)
    return sc, simulate(sc.system, kernel=kernel, models=sc.resolved.models)


CHAIN = """
    connections = [{conns}]
    [run]
    stop = 0.3
    step = 0.1
    [instances.a]
    fmu = "{{a3}}"
    parameters = {{ {params} }}
    [instances.b]
    fmu = "{{a3}}"
    {extra}
"""


NUMBERS = """
    [record]
    signals = ["a.f*_out", "a.i*_out", "a.u*_out", "a.bool_out", "a.enum_out", "b.f*_out",
               "b.i*_out", "b.u*_out", "b.bool_out", "b.enum_out"]
"""  # every output but the Strings: the C kernel moves numbers only


def chain(tmp_path, cfmus, names, params="", extra="", name="s.toml"):
    conns = ", ".join(f'"a.{n}_out -> b.{n}_in"' for n in names)
    return scen(tmp_path, cfmus, CHAIN.format(conns=conns, params=params, extra=extra), name)


def test_every_fmi3_scalar_type_is_set_connected_and_recorded(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, NUMERIC + ["bool", "str", "enum"],
              'i8_in = 100, u64_in = 7, str_in = "x", enum_in = "green", gain = 2.0')
    sc, r = run(p)
    assert r.status == "ok", r.failure
    df = r.frame()
    k = np.arange(4)
    starts = {**STARTS, "i8": 100, "u64": 7}
    for n in NUMERIC:
        a = starts[n] * (2.0 if n == "f64" else 1) + k  # a.out = a.in (* gain) + k
        assert np.array_equal(df[f"a.{n}_out"], a), n
        assert np.array_equal(df[f"b.{n}_in"] if f"b.{n}_in" in df else a, a)
        # b.in = a.out at each communication point (Gauss-Seidel: b steps after a)
        assert np.array_equal(df[f"b.{n}_out"], a + k), n
    assert df["a.bool_out"].tolist() == [0, 1, 0, 1] and df["b.bool_out"].tolist() == [0] * 4
    assert df["a.str_out"].tolist() == [f"x#{i}" for i in k]
    assert df["b.str_out"].tolist() == [f"x#{i}#{i}" for i in k]
    assert df["a.enum_out"].tolist() == [2, 3, 1, 2]  # green + k, cycling red/green/blue
    assert df["b.enum_out"].tolist() == [(((e - 1) + i) % 3) + 1
                                         for e, i in zip([2, 3, 1, 2], k)]
    assert r.types[r.columns.index("a.f32_out")] == "Float32"
    assert r.types[r.columns.index("a.u64_out")] == "UInt64"
    # the CSV keeps the exact values: integers as integers, text as text
    csv = tmp_path / "out.csv"
    results.write(csv, r, sc)
    back = pd.read_csv(csv)
    assert back["a.i64_out"].tolist() == [-5000000000 + i for i in k]
    assert back["b.str_out"].tolist() == df["b.str_out"].tolist()
    side = json.loads(csv.with_suffix(".json").read_text())
    assert side["executor"]["name"] == "python" and "String" in side["executor"]["reason"]


def test_numeric_types_run_in_the_c_kernel_bit_identical_to_python(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, NUMERIC + ["bool", "enum"], "u8_in = 250", NUMBERS)
    _, c = run(p, kernel="c")
    _, py = run(p, kernel="python")
    assert c.executor["name"] == "c" and py.executor["name"] == "python"
    assert c.status == py.status == "ok"
    assert c.columns == py.columns and c.data.tobytes() == py.data.tobytes()


@pytest.mark.parametrize("kernel", ["c", "python"])
def test_connected_integer_that_does_not_fit_the_target_stops_the_run_naming_it(
        cfmus, tmp_path, kernel):
    # a.i16_out = 125 + k feeds b.i8_in (Int8): 128 at k = 3 does not fit
    p = scen(tmp_path, cfmus, CHAIN.format(conns='"a.i16_out -> b.i8_in"',
                                           params="i16_in = 125", extra=NUMBERS))
    _, r = run(p, kernel=kernel)
    assert r.status == "failed"
    assert r.failure["instance"] == "b"
    assert "128.0 from a.i16_out does not fit input i8_in (Int8)" in r.failure["reason"]
    assert r.failure["time"] == pytest.approx(0.2)  # in the step 0.2 -> 0.3 (GS: after a)
    assert r.data.shape[0] == 3  # rows up to the last good communication point


def test_values_that_do_not_fit_are_errors_naming_the_variable(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, ["i8"], "i8_in = 300")
    with pytest.raises(CliError, match=r"instances.a.parameters.i8_in: value 300 does not fit "
                                       r"i8_in \(Int8, -128..127\)"):
        run(p)
    p = chain(tmp_path, cfmus, ["u16"], "u16_in = -1")
    with pytest.raises(CliError, match=r"u16_in \(UInt16"):
        run(p)
    p = chain(tmp_path, cfmus, ["enum"], 'enum_in = "purple"')
    with pytest.raises(CliError, match="'purple' is not one of its items"):
        run(p)
    p = chain(tmp_path, cfmus, ["str"], "str_in = 3")
    with pytest.raises(CliError, match="str_in is String, got 3"):
        run(p)


def test_64_bit_integers_beyond_2_pow_53_are_refused_not_rounded(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, ["i64"], f"i64_in = {2**60}")
    _, r = run(p)
    assert r.status == "failed" and "2^53" in r.failure["reason"]


def test_connections_are_type_checked(cfmus, tmp_path):
    for conn, msg in [('"a.f64_out -> b.i32_in"', "a.f64_out is Real but b.i32_in is Integer"),
                      ('"a.enum_out -> b.i64_in"', "is Enumeration (Color) but b.i64_in is "),
                      ('"a.str_out -> b.f64_in"', "a.str_out is String but b.f64_in is Real"),
                      ('"a.bool_out -> b.i8_in"', "is Boolean but b.i8_in is Int8")]:
        p = scen(tmp_path, cfmus, CHAIN.format(conns=conn, params="", extra=""))
        with pytest.raises(CliError, match="type mismatch") as err:
            run(p)
        assert msg in str(err.value)
    # integer to integer and Float32 <-> Float64 are accepted (values checked when set)
    p = scen(tmp_path, cfmus, CHAIN.format(conns='"a.u8_out -> b.i64_in", '
                                           '"a.f32_out -> b.f64_in"', params="", extra=""))
    _, r = run(p)
    assert r.status == "ok"
    assert np.array_equal(r.column("b.i64_out"), r.column("a.u8_out") + np.arange(4))


def test_arrays_are_flattened_columns_row_major(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, [], '"vec_in[2]" = 1.5', extra="""
    [record]
    signals = ["a.mat_out", "a.vec_out", "b.vec_in[1]", "b.vec_out[*]"]
    """)
    p.write_text(p.read_text().replace("connections = []", 'connections = '
                                       '["a.vec_out[2] -> b.vec_in[3]", '
                                       '"a.mat_out[2,3] -> b.vec_in[1]"]'))
    _, r = run(p)
    assert r.status == "ok", r.failure
    mat = [f"a.mat_out[{i},{j}]" for i in (1, 2) for j in (1, 2, 3)]
    vec = [f"a.vec_out[{i}]" for i in (1, 2, 3)]  # size 3 from the structural parameter n
    assert r.columns == mat + vec + ["b.vec_in[1]"] + [f"b.vec_out[{i}]" for i in (1, 2, 3)]
    k = np.arange(4)
    assert np.array_equal(r.column("a.mat_out[2,3]"), 23 + k)
    assert np.array_equal(r.column("a.vec_out[2]"), 3.0 + k)  # 2 * 1.5 + k
    assert np.array_equal(r.column("b.vec_in[1]"), 23 + k)
    # b.vec_in[2] is not connected: keeps the FMU's start (0); the array is set whole
    assert np.array_equal(r.column("b.vec_out[2]"), k)
    assert np.array_equal(r.column("b.vec_out[3]"), 2 * (3.0 + k) + k)
    _, c = run(p, kernel="c")
    _, py = run(p, kernel="python")
    assert c.data.tobytes() == py.data.tobytes()


def test_array_and_structural_parameter_errors(cfmus, tmp_path):
    p = chain(tmp_path, cfmus, [], extra="""
    [record]
    signals = ["a.vec_out[4]"]
    """)
    with pytest.raises(CliError, match="matches no variable"):
        run(p)
    p = chain(tmp_path, cfmus, [], "n = 5")
    with pytest.raises(CliError, match="'n' is a structural parameter"):
        run(p)
    p = scen(tmp_path, cfmus, CHAIN.format(conns='"a.vec_out -> b.f64_in"', params="",
                                           extra=""))
    with pytest.raises(CliError, match=r"has 'vec_out' as an array \[3\]; name its elements"):
        run(p)


def test_unsupported_type_is_reported_as_unsupported_with_its_type(cfmus, tmp_path):
    p = scen(tmp_path, cfmus, CHAIN.format(conns='"a.blob_out -> b.f64_in"', params="",
                                           extra=""))
    with pytest.raises(CliError, match="a.blob_out has type Binary, which the master does "
                                       "not support"):
        run(p)
    p = chain(tmp_path, cfmus, [], extra="""
    [record]
    signals = ["a.blob_out"]
    """)
    with pytest.raises(CliError, match=r"names only variables the master does not support: "
                                       r"a.blob_out \(type Binary"):
        run(p)
    # the default record says what it left out and why
    sc, r = run(chain(tmp_path, cfmus, []))
    note = [w for w in r.warnings if "default record leaves out" in w]
    assert note and "2 outputs" in note[0] and "a.blob_out: type Binary" in note[0]
    assert "a.mat_out[1,1]" in r.columns and "a.blob_out" not in r.columns


def test_fmi2_string_and_enumeration(cfmus, tmp_path):
    p = scen(tmp_path, cfmus, """
        connections = ["a.label_out -> b.label", "a.level_out -> b.level", "a.x_out -> b.x_in"]
        [run]
        stop = 0.2
        step = 0.1
        [instances.a]
        fmu = "{s2}"
        parameters = { label = 'say "hi", then go', level = "mid" }
        [instances.b]
        fmu = "{s2}"
    """)
    sc, r = run(p)
    assert r.status == "ok", r.failure
    df = r.frame()
    assert df["b.label_out"].tolist() == [f'say "hi", then go#{i}#{i}' for i in range(3)]
    assert df["a.level_out"].tolist() == [2, 3, 1]
    csv = tmp_path / "o.csv"
    results.write(csv, r, sc)
    assert pd.read_csv(csv)["b.label_out"].tolist() == df["b.label_out"].tolist()
    _, r = run(p, kernel="c")  # Strings: the Python executor runs, and says why
    assert r.executor["name"] == "python" and "String" in r.executor["reason"]


def test_inspect_lists_every_variable_with_type_and_dimensions(cfmus, capsys):
    assert main(["inspect", str(cfmus["alltypes3"])]) == 0
    out = capsys.readouterr().out
    rows = {line.split()[0]: line for line in out.splitlines()[5:] if line.strip()}
    assert "UInt64" in rows["n"] and "structuralParameter" in rows["n"]
    assert "[3]" in rows["vec_out"] and "[2,3]" in rows["mat_out"]
    assert "Binary" in rows["blob_out"] and "unsupported" in rows["blob_out"]
    assert "Enumeration" in rows["enum_in"] and "Color" in rows["enum_in"]
    for n in NUMERIC:
        assert f"{n}_in" in rows and f"{n}_out" in rows
