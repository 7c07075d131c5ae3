"""The toolchain: a symbolic model becomes an FMU. Model -> C -> FMU, one module per step:

* ``model``   -- ``Model``: variables (causality, unit, start) and CasADi expressions
* ``units``   -- the unit table the model description declares
* ``codegen`` -- CasADi's C code generation of the model's functions
* ``render``  -- jinja2 FMI 2.0 / 3.0 wrappers (``templates/``) and ``modelDescription.xml``
* ``compile`` -- gcc into the platform's shared library
* ``build``   -- ``build(names)``: content-hashed, rebuilds only what changed, zips the FMU
* ``staleness`` -- is a built FMU still its model's? (light: no CasADi, for every run)
* ``staleness`` -- is an FMU the build of its model's current sources (light: what a run checks)

May import: the foundation only. Knows nothing of the master or of scenarios.
"""
