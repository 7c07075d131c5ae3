"""Small SSP files written by hand from the standard (not by our exporter) for the import tests.

``ssd(tmp_path, system_xml, ...)`` writes ``SystemStructure.ssd`` (and optional extra files)
next to ``resources/`` holding the demo FMUs, so the same text can be read as a bare .ssd or,
zipped by ``pack``, as an .ssp archive.
"""
import shutil
import textwrap
import zipfile
from pathlib import Path

HEADER = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="{version}" name="{name}"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:osp="https://opensimulationplatform.com/SSP/1.0">
"""

STEP = """  <ssd:DefaultExperiment startTime="{start}" stopTime="{stop}">
    <ssd:Annotations>
      <ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step}"/></osp:Algorithm>
      </ssc:Annotation>
    </ssd:Annotations>
  </ssd:DefaultExperiment>
"""

SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="{version}" name="{name}"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
{body}
</ssv:ParameterSet>
"""

SSM = """<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping version="{version}"
    xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
{body}
</ssm:ParameterMapping>
"""


def ssd(tmp_path, demo, system, version="1.0", name="hand", start=0.0, stop=0.2, step=0.01,
        units="", tail="", files=None, fmus=("demo_oscillator", "demo_gain", "demo_lag",
                                   "demo_threshold"), experiment=True):
    """Write tmp_path/hand/SystemStructure.ssd; returns its path."""
    root = Path(tmp_path) / name
    res = root / "resources"
    res.mkdir(parents=True, exist_ok=True)
    for f in fmus:
        shutil.copy(demo(f), res / f"{f}.fmu")
    text = HEADER.format(version=version, name=name) + textwrap.dedent(system)
    text += textwrap.dedent(units)
    if experiment:
        text += STEP.format(start=start, stop=stop, step=step)
    text += tail + "</ssd:SystemStructureDescription>\n"
    (root / "SystemStructure.ssd").write_text(text)
    for rel, content in (files or {}).items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(content)
    return root / "SystemStructure.ssd"


def pack(ssd_path, out):
    """Zip the folder holding ``ssd_path`` into the archive ``out``."""
    root = Path(ssd_path).parent
    with zipfile.ZipFile(out, "w") as zf:
        for p in sorted(root.rglob("*")):
            if p.is_file():
                zf.write(p, p.relative_to(root).as_posix())
    return out


def ssv(body, version="1.0", name="params"):
    return SSV.format(version=version, name=name, body=textwrap.dedent(body))


def ssm(body, version="1.0"):
    return SSM.format(version=version, body=textwrap.dedent(body))


def component(name, fmu, connectors, extra=""):
    """An ssd:Component with ``connectors`` = [(name, kind, type, unit or None)]."""
    rows = []
    for cn, kind, typ, unit in connectors:
        u = f' unit="{unit}"' if unit else ""
        rows.append(f'<ssd:Connector name="{cn}" kind="{kind}"><ssc:{typ}{u}/></ssd:Connector>')
    return (f'<ssd:Component name="{name}" source="resources/{fmu}.fmu">'
            f'<ssd:Connectors>{"".join(rows)}</ssd:Connectors>{extra}</ssd:Component>\n')


def line_of(path, text, nth=1):
    """Line number (1-based) of the nth line of ``path`` containing ``text``."""
    hits = [i + 1 for i, line in enumerate(Path(path).read_text().splitlines()) if text in line]
    return hits[nth - 1]
