"""Hand-written C FMUs for the tests (types and names the toolchain does not produce).

``build_c_fmu(name, out_dir)`` compiles ``tests/c_fmus/<name>.c`` with gcc against the FMI
headers shipped with fmpy, with a generated ``stubs.h`` that defines every FMI function the C
file leaves out (returning an error), and zips it with ``<name>.xml`` as modelDescription.xml.
The FMI version is read from the XML.
"""
import re
import subprocess
import zipfile
from pathlib import Path

from cyclo_cosim.fmu_build.compile import fmi_headers

HERE = Path(__file__).with_name("c_fmus")
PLATFORM = {2: "linux64", 3: "x86_64-linux"}


def _stubs(fmi, source):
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


def build_c_fmu(name, out_dir) -> Path:
    out_dir = Path(out_dir)
    xml = (HERE / f"{name}.xml").read_text()
    fmi = int(re.search(r'fmiVersion="(\d)', xml).group(1))
    work = out_dir / f"{name}.build"
    (work / "binaries" / PLATFORM[fmi]).mkdir(parents=True, exist_ok=True)
    source = (HERE / f"{name}.c").read_text()
    (work / "stubs.h").write_text(_stubs(fmi, source))
    lib = work / "binaries" / PLATFORM[fmi] / f"{name}.so"
    proc = subprocess.run(["gcc", "-O1", "-fPIC", "-shared", "-Wall", f"-I{fmi_headers()}",
                           f"-I{work}", str(HERE / f"{name}.c"), "-o", str(lib)],
                          capture_output=True, text=True)
    if proc.returncode:
        raise RuntimeError(f"{name}.c does not compile:\n{proc.stderr[:3000]}")
    fmu = out_dir / f"{name}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", xml)
        z.write(lib, f"binaries/{PLATFORM[fmi]}/{name}.so")
    return fmu
