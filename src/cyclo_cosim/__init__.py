"""cyclo-cosim: FMI co-simulation workbench for a multimodal cyclocopter."""
__version__ = "0.1.0"
