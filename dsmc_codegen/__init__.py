"""dsmc-codegen: C code for the discrete-time sliding mode controller of Xu (IET CTA 2013).

Pipeline: model -> discretise -> quantise -> emit -> build/verify -> simulate.
"""

__version__ = "0.1.0"
