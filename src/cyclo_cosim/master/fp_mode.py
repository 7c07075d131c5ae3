"""Which FMUs run their own arithmetic with flush-to-zero, so the C kernel may batch the switch.

FMUs built by this toolchain set MXCSR flush-to-zero and denormals-are-zero around their own
calls (templates/core.c.j2, FP_ENTER) and restore the caller's mode on return. Writing MXCSR
serialises the pipeline: two writes per call, six calls per step in a three-FMU chain, were a
quarter of the master's per-step time. The FMU skips both writes when it is called with the
mode already set, so the kernel sets it once around a run of calls into such FMUs and restores
the caller's mode before anything else (a third-party FMU, a unit conversion, an integer
conversion, the return to Python). The FMUs compute under the same mode either way: the
results are the same bits.

The kernel only does this for an FMU that declares it in its modelDescription.xml, FMI 2::

    <VendorAnnotations><Tool name="cyclo-cosim">
      <FloatingPoint flushToZero="true" denormalsAreZero="true"/></Tool></VendorAnnotations>

FMI 3: ``<Annotations><Annotation type="cyclo-cosim"><FloatingPoint .../></Annotation>``.
Anything else (no annotation, other values, an older build) is called in the caller's mode,
as every FMU was before.
"""
from __future__ import annotations

import zipfile
import xml.etree.ElementTree as ET

TOOL = "cyclo-cosim"
MXCSR_FTZ_DAZ = 0x8040  # the bits such an FMU sets (flush-to-zero bit 15, DAZ bit 6)


def declares_flush_to_zero(fmu_path) -> bool:
    """True when the FMU's modelDescription carries the FloatingPoint annotation above."""
    try:
        with zipfile.ZipFile(fmu_path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return False  # FmuModel reports an unreadable description itself
    holders = [t for t in root.findall("./VendorAnnotations/Tool") if t.get("name") == TOOL]
    holders += [a for a in root.findall("./Annotations/Annotation") if a.get("type") == TOOL]
    for h in holders:
        for fp in h.findall("FloatingPoint"):
            if fp.get("flushToZero") == "true" and fp.get("denormalsAreZero") == "true":
                return True
    return False
