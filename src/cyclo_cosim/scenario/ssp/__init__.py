"""SSP (System Structure and Parameterization) as an exchange format for scenarios.

* ``reader`` -- .ssp/.ssd -> scenario dict: schema-checked (``schema``), nested systems
  flattened, transformations and units (``common``), parameter bindings (``bindings``) with
  their parameter sets and mappings (``params``);
  whatever it cannot honour is an error naming the element and line.
* ``writer`` -- scenario -> .ssp archive (``export-ssp``).
"""
from .reader import read
from .schema import NS, SspError
from .writer import export, order_warning, ssd_xml

__all__ = ["read", "export", "order_warning", "ssd_xml", "NS", "SspError"]
