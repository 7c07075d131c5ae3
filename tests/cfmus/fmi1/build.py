"""FMI 1.0 test FMUs from the models of tests/cfmus/build.py (``bouncing_ball``, ``stair``, ...).

``build_fmi1(name, kind, out_dir)`` renders the model's ``model.h`` as build.py does, compiles
shell.c with ``FMI_VERSION 1`` (its FMI 1.0 section is ``fmi1/fmi1_api.c``, against fmpy's
shipped ``fmi1Functions.h``) and zips ``out_dir/fmi1/NAME_KIND.fmu``. An FMI 1.0 FMU has one
interface: ``kind`` "me" (Model Exchange) or "cs" (Co-Simulation, with ``<Implementation>``);
its model identifier, the prefix of every exported function, is ``NAME_KIND`` (the file name,
as FMI 1.0 asks).

FMI 1.0 vocabulary in the modelDescription: parameters are ``variability="parameter"``,
locals ``causality="internal"``; there is no ModelStructure.
"""
from __future__ import annotations

import hashlib
import uuid
import zipfile
from pathlib import Path

from ..build import FAIL, HERE, MODELS, CModel, _functions, _header

KINDS = ("me", "cs")


def _start(v):
    if v.start is None:
        return ""
    if v.type == "Boolean":
        return f' start="{"true" if v.start else "false"}" fixed="true"'
    if v.type == "Integer":
        return f' start="{int(v.start)}" fixed="true"'
    return f' start="{float(v.start)!r}" fixed="true"'


def model_description(model: CModel, identifier: str, guid: str, kind: str) -> str:
    vs = model.variables
    vr = {v.name: i + 1 for i, v in enumerate(vs)}
    rows = []
    for v in vs:
        variability = "parameter" if v.causality == "parameter" else v.variability
        causality = v.causality if v.causality in ("input", "output") else "internal"
        start = _start(v)
        if v.kind == "d" or (v.kind == "z"):
            start = ""  # computed: no start
        rows.append(f'    <ScalarVariable name="{v.name}" valueReference="{vr[v.name]}" '
                    f'variability="{variability}" causality="{causality}">\n'
                    f'      <{v.type}{start}/>\n    </ScalarVariable>')
    impl = ""
    if kind == "cs":
        impl = """
  <Implementation>
    <CoSimulation_StandAlone>
      <Capabilities canHandleVariableCommunicationStepSize="true" canHandleEvents="true"
        canRejectSteps="false" canInterpolateInputs="false" maxOutputDerivativeOrder="0"
        canRunAsynchronuously="false" canSignalEvents="false" canBeInstantiatedOnlyOncePerProcess="false"
        canNotUseMemoryManagementFunctions="true"/>
    </CoSimulation_StandAlone>
  </Implementation>"""
    nl = "\n"
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="{model.name}" modelIdentifier="{identifier}"
  guid="{guid}" generationTool="cyclo-cosim tests/cfmus (FMI 1.0)"
  numberOfContinuousStates="{len(model.states)}" numberOfEventIndicators="{len(model.indicators)}">
  <DefaultExperiment startTime="0" stopTime="3"/>
  <ModelVariables>
{nl.join(rows)}
  </ModelVariables>{impl}
</fmiModelDescription>
"""


def build_fmi1(name: str, kind: str, out_dir: Path) -> Path:
    """Compile and zip ``out_dir/fmi1/NAME_KIND.fmu`` (cached by content hash)."""
    from cyclo_cosim.toolchain.build import PLATFORM
    from cyclo_cosim.toolchain.compile import compile_shared, fmi_headers

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    if name not in MODELS or name == "array_only":
        raise KeyError(f"tests/cfmus: no FMI 1.0 model '{name}'")
    model = MODELS[name]
    assert FAIL in model.variables
    identifier = f"{name}_{kind}"
    shell = (HERE / "shell.c").read_text()
    api = (HERE / "fmi1" / "fmi1_api.c").read_text()
    digest = hashlib.sha256((shell + api + repr(model) + kind + Path(__file__).read_text()
                             + (HERE / "build.py").read_text()).encode()).hexdigest()
    guid = "{" + str(uuid.UUID(digest[:32])) + "}"
    xml = model_description(model, identifier, guid, kind)
    target = Path(out_dir) / "fmi1" / f"{identifier}.fmu"
    if target.exists():
        with zipfile.ZipFile(target) as z:
            if z.comment.decode() == digest:
                return target
    work = target.parent / f"{identifier}.src"
    work.mkdir(parents=True, exist_ok=True)
    files = {"model.h": _header(model, guid, 1) + f"#define MODEL_IDENTIFIER {identifier}\n",
             "model_fn.h": _functions(model), "fmi1_api.c": api,
             "shell.c": "#define FMI_VERSION 1\n" + shell}
    for fname, text in files.items():
        (work / fname).write_text(text)
    lib = work / f"{identifier}.so"
    compile_shared([work / "shell.c"], [fmi_headers(), work], lib,
                   f"test FMU {identifier} (FMI 1.0)")
    tmp = target.with_suffix(".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.writestr(f"binaries/{PLATFORM[2]}/{identifier}.so", lib.read_bytes())
        z.comment = digest.encode()
    tmp.replace(target)
    return target
