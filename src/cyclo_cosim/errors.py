"""Errors by layer. Each is bad input (or a failed build) that the CLI reports as a one-line
message with exit code 2; the message names the file, key, instance or variable at fault.

``CosimError`` is the common base; catch it to handle any of them. A failure of an FMU while a
run is stepping is not an exception: ``simulate`` records it in ``SimResult.failure``.

``CliError`` is the name this module had when the CLI was its only user; it is the same class as
``CosimError``, so ``except CliError`` keeps catching every layer's error.
"""


class CosimError(Exception):
    """Bad input or a failed build: the message says which file, key, instance or variable."""


class ScenarioError(CosimError):
    """A scenario file (TOML/SSP) or an override (--set, --swap) that cannot be honoured."""


class MasterError(CosimError):
    """The master refuses a system before it runs: FMU files, variables, types, connections,
    run settings (raised before any instance exists)."""


class BuildError(CosimError, RuntimeError):
    """A model could not be turned into an FMU; the message names the model."""


class ResultError(CosimError):
    """A result file (CSV + sidecar) that is missing, unreadable or does not fit."""


class ProjectError(CosimError):
    """A project directory (--project, CYCLO_COSIM_ROOT) that is missing or lacks a part."""


CliError = CosimError
