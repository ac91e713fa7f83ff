"""dsmc-codegen: C code for the discrete-time sliding mode controller of Xu (IET CTA 2013).

The pipeline is the layout, and imports only run down it:
design -> fixed -> render -> controllers (plug-ins: dsmc, pid) -> prove -> sim -> cli.
The Python API is :mod:`dsmc_codegen.api`; ``dsmc_codegen.verify`` proves a directory of
generated files (docs/architecture.md).
"""

__version__ = "0.1.0"
