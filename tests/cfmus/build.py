"""Hand-written C test FMUs (FMI 2 and 3, Model Exchange + Co-Simulation in one binary).

Each model below is a variable table plus four C snippets; ``build(name, fmi, out_dir)``
renders ``model.h``, compiles it with ``shell.c`` and zips a real FMU. The models are the
classic event test cases, written here from their textbook definitions:

* ``bouncing_ball`` -- a state event (height crosses zero), restitution ``e``, comes to rest;
* ``stair``         -- time events every second (Integer ``counter`` 1, 2, ...), requests
  termination when the counter reaches 10 (at t = 9);
* ``van_der_pol``   -- no events, mildly stiff for large ``mu``;
* ``ramp``          -- ``x' = 1`` from -0.55, a step event (completedIntegratorStep) when x
  changes sign, counted in ``crossings``;
* ``lowpass``       -- ``x' = (u - x) / tau`` with an input, to connect an ME FMU in a scenario;
* ``array_only``    -- (FMI 3) no scalar output, only a Float64 array ``y[3]``;
* ``switched``      -- ``x' = on ? rate : -x`` with a Boolean input ``on`` and an Integer input
  ``rate``, discrete inputs it accepts in Event Mode only (not in Continuous-Time Mode);
* ``mxcsr_probe``   -- (x86-64) output ``mxcsr``: the MXCSR register its doStep runs with, so
  a test sees the floating-point mode the master calls a third-party FMU in.

Every model also has a Boolean parameter ``fail_init``: exitInitializationMode then fails,
which the call-sequence tests use. Calls out of sequence print "Illegal call sequence".

The same ``build`` compiles the hand-written FMUs of this folder, a complete ``NAME.c`` with
its ``NAME.xml`` (types and names the toolchain does not produce; see tests/test_fmi_types.py):

* ``alltypes3`` -- (FMI 3 CS) an input and an output of every scalar type, arrays (one sized by
  a structural parameter), a Binary output;
* ``strings2``  -- (FMI 2 CS) String and Enumeration inputs and outputs.

Either way the FMI functions a C file leaves out are generated into ``stubs.h`` from fmpy's
FMI headers (returning an error), the library is compiled with the project's compiler flags
(cyclo_cosim.toolchain.compile) and zipped into ``out_dir/fmiN/NAME.fmu``.
"""
from __future__ import annotations

import hashlib
import re
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).parent


@dataclass
class V:
    name: str
    type: str  # Real | Integer | Boolean
    causality: str
    variability: str
    start: float | None = None
    initial: str | None = None
    kind: str = "l"  # p parameter, i input, j discrete input (set in Event Mode only),
    # x state, d derivative, o output, z indicator
    derivative_of: str | None = None
    size: int = 0  # FMI 3 array of this many elements (FMI 3 only; start repeated)


@dataclass
class CModel:
    name: str
    variables: list
    states: list  # names of continuous states, in order
    indicators: list = field(default_factory=list)  # names of indicator variables (FMI 3)
    derivatives: str = ""  # C body: fill dx[] from V_name macros
    event_indicators: str = ""  # C body: fill z[]
    init: str = ""  # C body at exitInitializationMode
    event: str = ""  # C body of one event update (time/state event, event iteration)
    step_event: str = "return 0;"
    cs_step: float = 1e-3
    needs_step: bool = False  # needsCompletedIntegratorStep (step events)


FAIL = V("fail_init", "Boolean", "parameter", "fixed", 0, "exact", "p")

MODELS = {
    "bouncing_ball": CModel(
        "bouncing_ball",
        [V("h", "Real", "output", "continuous", 1.0, "exact", "x"),
         V("der(h)", "Real", "local", "continuous", None, None, "d", "h"),
         V("v", "Real", "output", "continuous", 0.0, "exact", "x"),
         V("der(v)", "Real", "local", "continuous", None, None, "d", "v"),
         V("g", "Real", "parameter", "fixed", -9.81, "exact", "p"),
         V("e", "Real", "parameter", "tunable", 0.7, "exact", "p"),
         V("resting", "Boolean", "local", "discrete", 0, "exact", "l"),
         V("ground", "Real", "local", "continuous", None, None, "z"),
         FAIL],
        states=["h", "v"], indicators=["ground"],
        derivatives="dx[0] = V_resting ? 0.0 : V_v; dx[1] = V_resting ? 0.0 : V_g;",
        event_indicators="z[0] = V_resting ? 1.0 : V_h;",
        event="if (!V_resting && V_h <= 0.0 && V_v < 0.0) {\n"
              "  V_h = 0.0; V_v = -V_e * V_v;\n"
              "  if (V_v < 0.1) { V_v = 0.0; V_resting = 1; }\n"
              "  m->values_changed = 1;\n}",
    ),
    "stair": CModel(
        "stair",
        [V("counter", "Integer", "output", "discrete", 1, "exact", "o"), FAIL],
        states=[],
        init="m->has_next = 1; m->next_time = floor(m->time) + 1.0;",
        event="if (time_event_due(m)) {\n"
              "  V_counter += 1;\n"
              "  m->next_time = floor(m->time + EPS(m->time)) + 1.0;\n}\n"
              "m->terminate = V_counter >= 10;",
    ),
    "van_der_pol": CModel(
        "van_der_pol",
        [V("x0", "Real", "output", "continuous", 2.0, "exact", "x"),
         V("der(x0)", "Real", "local", "continuous", None, None, "d", "x0"),
         V("x1", "Real", "output", "continuous", 0.0, "exact", "x"),
         V("der(x1)", "Real", "local", "continuous", None, None, "d", "x1"),
         V("mu", "Real", "parameter", "fixed", 1.0, "exact", "p"),
         FAIL],
        states=["x0", "x1"],
        derivatives="dx[0] = V_x1; dx[1] = V_mu * (1.0 - V_x0 * V_x0) * V_x1 - V_x0;",
    ),
    "ramp": CModel(
        "ramp",
        [V("x", "Real", "output", "continuous", -0.55, "exact", "x"),
         V("der(x)", "Real", "local", "continuous", None, None, "d", "x"),
         V("above", "Boolean", "output", "discrete", 0, "exact", "o"),
         V("crossings", "Integer", "output", "discrete", 0, "exact", "o"),
         FAIL],
        states=["x"],
        derivatives="dx[0] = 1.0;",
        event="if ((V_x > 0.0) != (V_above != 0.0)) {\n"
              "  V_above = V_x > 0.0; V_crossings += 1;\n}",
        step_event="return (V_x > 0.0) != (V_above != 0.0);",
        needs_step=True,
    ),
    "array_only": CModel(  # FMI 3 only: its one output is an array
        "array_only",
        [V("y", "Real", "output", "discrete", 1.5, "exact", "o", size=3), FAIL],
        states=[],
    ),
    "switched": CModel(
        "switched",
        [V("on", "Boolean", "input", "discrete", 0, None, "j"),
         V("rate", "Integer", "input", "discrete", 0, None, "j"),
         V("x", "Real", "output", "continuous", 1.0, "exact", "x"),
         V("der(x)", "Real", "local", "continuous", None, None, "d", "x"),
         FAIL],
        states=["x"],
        derivatives="dx[0] = V_on != 0.0 ? V_rate : -V_x;",
    ),
    "mxcsr_probe": CModel(  # the indicators are evaluated at every sub-step of doStep
        "mxcsr_probe",
        [V("mxcsr", "Real", "output", "discrete", 0, "exact", "o"), FAIL],
        states=[],
        event_indicators="V_mxcsr = (double)__builtin_ia32_stmxcsr();",
    ),
    "lowpass": CModel(
        "lowpass",
        [V("u", "Real", "input", "continuous", 0.0, None, "i"),
         V("x", "Real", "output", "continuous", 0.0, "exact", "x"),
         V("der(x)", "Real", "local", "continuous", None, None, "d", "x"),
         V("tau", "Real", "parameter", "fixed", 0.5, "exact", "p"),
         FAIL],
        states=["x"],
        derivatives="dx[0] = (V_u - V_x) / V_tau;",
    ),
}


def _cname(name):
    return re.sub(r"\W", "_", name)


def _header(model: CModel, guid: str, fmi: int) -> str:
    vs = model.variables
    vr = {v.name: i + 1 for i, v in enumerate(vs)}
    nv = len(vs) + 1
    lines = [f'#define MODEL_NAME "{model.name}"', f'#define GUID "{guid}"',
             f"#define NV {nv}", f"#define NX {len(model.states)}",
             f"#define NZ {len(model.indicators)}", f"#define CS_STEP {model.cs_step!r}",
             f"#define FAIL_INIT_VR {vr['fail_init']}"]
    types = ["'R'"] + [f"'{v.type[0]}'" for v in vs]
    kinds = ["'t'"] + [f"'{v.kind}'" for v in vs]
    starts = ["0.0"] + [repr(float(v.start or 0.0)) for v in vs]
    lines += [f"static const char VTYPE[NV] = {{{', '.join(types)}}};",
              f"static const char VKIND[NV] = {{{', '.join(kinds)}}};",
              f"static const double VSTART[NV] = {{{', '.join(starts)}}};"]
    xs = [str(vr[s]) for s in model.states] or ["0"]
    dxs = [str(vr[v.name]) for s in model.states for v in vs if v.derivative_of == s] or ["0"]
    lines += [f"static const int XVR[NX + 1] = {{{', '.join(xs)}, 0}};",
              f"static const int DXVR[NX + 1] = {{{', '.join(dxs)}, 0}};"]
    for v in vs:
        lines.append(f"#define V_{_cname(v.name)} (m->v[{vr[v.name]}])")
    return "\n".join(lines) + "\n"


def _functions(model: CModel) -> str:
    lines = [
        f"static void model_derivatives(M* m, double* dx) {{ (void)m; (void)dx; "
        f"{model.derivatives} }}",
        f"static void model_indicators(M* m, double* z) {{ (void)m; (void)z; "
        f"{model.event_indicators} }}",
        f"static void model_init(M* m) {{ (void)m; {model.init} }}",
        f"static void model_event(M* m) {{ (void)m;\n{model.event}\n}}",
        f"static int model_step_event(M* m) {{ (void)m; {model.step_event} }}",
    ]
    return "\n".join(lines) + "\n"


def _stubs(fmi: int, source: str) -> str:
    """Error-returning definitions of every FMI ``fmi`` function (from fmpy's
    fmiNFunctionTypes.h) that ``source`` does not define; the C file includes them as
    "stubs.h". For shell.c only its section of that FMI version defines fmiN functions."""
    from cyclo_cosim.toolchain.compile import fmi_headers

    prefix = f"fmi{fmi}"
    text = (fmi_headers() / f"{prefix}FunctionTypes.h").read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    defined = set(re.findall(rf"^[\w \*]*\b{prefix}(\w+)\s*\(", source, re.M))
    for t in re.findall(r"^NUMERIC\((\w+)", source, re.M):  # macro-made Get/Set pairs
        defined |= {"Get" + t, "Set" + t}
    out = []
    for m in re.finditer(rf"typedef\s+([\w\*]+\s*\*?)\s*{prefix}(\w+)TYPE\s*\((.*?)\);", text,
                         re.S):
        ret, name, args = m.group(1).strip(), m.group(2), " ".join(m.group(3).split())
        args = args.replace("fmi2Byte[]", "fmi2Byte bytes[]")  # the one unnamed parameter
        if name in defined:
            continue
        names = [re.sub(r"\[\]$", "", a.split()[-1]).lstrip("*") for a in args.split(",")
                 if a.strip() not in ("void", "")]
        body = " ".join(f"(void){a};" for a in names)
        if ret == "void":
            tail = ""
        elif ret.endswith("*") or ret in ("fmi3Instance", "fmi2Component"):
            tail = "return 0;"
        else:
            tail = f"return {prefix}Error;"
        out.append(f"{ret} {prefix}{name}({args}) {{ {body} {tail} }}")
    return "\n".join(out) + "\n"


def _xml_start(v):
    if v.start is None:
        return ""
    if v.type == "Boolean":
        return ' start="true"' if v.start else ' start="false"'
    if v.type == "Integer":
        return f' start="{int(v.start)}"'
    return f' start="{float(v.start)!r}"'


def model_description(model: CModel, guid: str, fmi: int) -> str:
    vs = model.variables
    vr = {v.name: i + 1 for i, v in enumerate(vs)}
    outputs = [v for v in vs if v.causality == "output"]
    ders = [v for s in model.states for v in vs if v.derivative_of == s]
    ini = ders  # derivatives are calculated at initialization; outputs are exact
    nz = len(model.indicators)
    if fmi == 2:
        mv = []
        for v in vs:
            init = f' initial="{v.initial}"' if v.initial else ""
            extra = f' derivative="{vr[v.derivative_of]}"' if v.derivative_of else ""
            mv.append(f'    <ScalarVariable name="{v.name}" valueReference="{vr[v.name]}" '
                      f'causality="{v.causality}" variability="{v.variability}"{init}>\n'
                      f'      <{v.type}{_xml_start(v)}{extra}/>\n    </ScalarVariable>')
        struct = ["    <Outputs>"] + [f'      <Unknown index="{vr[v.name]}"/>' for v in outputs]
        struct += ["    </Outputs>"]
        if ders:
            struct += ["    <Derivatives>"] + [f'      <Unknown index="{vr[v.name]}"/>'
                                                for v in ders] + ["    </Derivatives>"]
        if ini:
            struct += ["    <InitialUnknowns>"] + [f'      <Unknown index="{vr[v.name]}"/>'
                                                    for v in ini] + ["    </InitialUnknowns>"]
        return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{model.name}" guid="{guid}"
  generationTool="cyclo-cosim tests/cfmus" numberOfEventIndicators="{nz}">
  <ModelExchange modelIdentifier="{model.name}"{'' if model.needs_step else ' completedIntegratorStepNotNeeded="true"'}/>
  <CoSimulation modelIdentifier="{model.name}" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="3"/>
  <ModelVariables>
{chr(10).join(mv)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(struct)}
  </ModelStructure>
</fmiModelDescription>
"""
    type3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    mv = ['    <Float64 name="time" valueReference="0" causality="independent" '
          'variability="continuous"/>']
    for v in vs:
        init = f' initial="{v.initial}"' if v.initial else ""
        extra = f' derivative="{vr[v.derivative_of]}"' if v.derivative_of else ""
        start = _xml_start(v)
        if v.size:  # an array: <Dimension/>, one start value per element
            start = start.replace('"', "").split("=")[1]
            start = f' start="{" ".join([start] * v.size)}"'
        body = f'><Dimension start="{v.size}"/></{type3[v.type]}>' if v.size else "/>"
        mv.append(f'    <{type3[v.type]} name="{v.name}" valueReference="{vr[v.name]}" '
                  f'causality="{v.causality}" variability="{v.variability}"{init}'
                  f'{start}{extra}{body}')
    struct = [f'    <Output valueReference="{vr[v.name]}"/>' for v in outputs]
    struct += [f'    <ContinuousStateDerivative valueReference="{vr[v.name]}"/>' for v in ders]
    struct += [f'    <InitialUnknown valueReference="{vr[v.name]}"/>' for v in ini]
    struct += [f'    <EventIndicator valueReference="{vr[n]}"/>' for n in model.indicators]
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{model.name}" instantiationToken="{guid}"
  generationTool="cyclo-cosim tests/cfmus">
  <ModelExchange modelIdentifier="{model.name}"{' needsCompletedIntegratorStep="true"' if model.needs_step else ''}/>
  <CoSimulation modelIdentifier="{model.name}" canHandleVariableCommunicationStepSize="true"
    hasEventMode="false"/>
  <DefaultExperiment startTime="0" stopTime="3"/>
  <ModelVariables>
{chr(10).join(mv)}
  </ModelVariables>
  <ModelStructure>
{chr(10).join(struct)}
  </ModelStructure>
</fmiModelDescription>
"""


def build(name: str, fmi: int, out_dir: Path) -> Path:
    """Compile and zip ``out_dir/fmiN/NAME.fmu`` (cached by content hash): a model of MODELS
    (rendered into shell.c), or a hand-written ``NAME.c`` + ``NAME.xml`` in this folder (whose
    XML must say FMI ``fmi``)."""
    if name in MODELS:
        model = MODELS[name]
        shell = (HERE / "shell.c").read_text()
        digest = _digest(shell + repr(model) + str(fmi))
        guid = "{" + str(uuid.UUID(digest[:32])) + "}"
        files = {"model.h": _header(model, guid, fmi), "model_fn.h": _functions(model),
                 "shell.c": f"#define FMI_VERSION {fmi}\n" + shell}
        source = "shell.c"
        xml = model_description(model, guid, fmi)
    elif (HERE / f"{name}.c").is_file() and (HERE / f"{name}.xml").is_file():
        xml = (HERE / f"{name}.xml").read_text()
        version = int(re.search(r'fmiVersion="(\d)', xml).group(1))
        if version != fmi:
            raise ValueError(f"tests/cfmus/{name}.xml is FMI {version}, not {fmi}")
        text = (HERE / f"{name}.c").read_text()
        digest = _digest(text + xml)
        files, source = {f"{name}.c": text}, f"{name}.c"
    else:
        raise KeyError(f"tests/cfmus: no model '{name}' (models: {', '.join(MODELS)}; "
                       "or a NAME.c + NAME.xml in tests/cfmus)")
    return _compile_and_zip(name, fmi, files, source, xml, digest, Path(out_dir))


def _digest(text: str) -> str:
    """Content hash of the FMU's sources and of this builder (a change to either rebuilds)."""
    return hashlib.sha256((text + Path(__file__).read_text()).encode()).hexdigest()


def _compile_and_zip(name, fmi, files: dict, source: str, xml: str, digest: str,
                     out_dir: Path) -> Path:
    """Write ``files`` (name -> text) and the stubs.h of ``files[source]`` (the C file) into
    NAME.src, compile it with the project's compiler flags and zip the FMU; skipped when the
    FMU of ``digest`` is already there."""
    from cyclo_cosim.toolchain.build import PLATFORM
    from cyclo_cosim.toolchain.compile import compile_shared, fmi_headers

    target = out_dir / f"fmi{fmi}" / f"{name}.fmu"
    if target.exists():
        with zipfile.ZipFile(target) as z:
            if z.comment.decode() == digest:
                return target
    work = target.parent / f"{name}.src"
    work.mkdir(parents=True, exist_ok=True)
    for fname, text in files.items():
        (work / fname).write_text(text)
    (work / "stubs.h").write_text(_stubs(fmi, files[source]))
    src = work / source
    lib = work / f"{name}.so"
    compile_shared([src], [fmi_headers(), work], lib, f"test FMU {name} (FMI {fmi})")
    tmp = target.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr(f"binaries/{PLATFORM[fmi]}/{name}.so", lib.read_bytes())
        z.comment = digest.encode()
    tmp.replace(target)
    return target
